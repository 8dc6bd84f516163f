// handeye robot-calib DIR... --robot NOMINAL.json: the arm's geometric errors with X and each board's pose
// from chessboard runs with joints (DESIGN.md 13), one DIR per board at a fixed place of its own (or a
// "board" per capture: a daemon's robot run). Writes
// the corrected model and the report.

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "calib/robot_calib.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "io/robot_views.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct RobotCalibArgs {
  std::vector<std::string> dirs;
  std::string robot;  // the controller's nominal model
  std::string out;    // default DIR/robot.json (the first DIR)
  std::string json;   // default DIR/robot-calib.json
  RobotCalibOptions options;
  bool quiet = false;
};

std::string summary(const RobotCalibResult& r, const RobotCalibInput& g) {
  const EpsonPose tool = EpsonPose::from_isometry(r.T_flange_sensor);
  const Eigen::VectorXd& sv = r.singular_values;
  return fmt::format(
      "{} views of {} boards ({} without the whole board left out)\n"
      "reprojection RMS: {:.3f} px with the nominal model, {:.3f} px corrected\n"
      "identified {} parameters, held {} at nominal ({}); condition {:.0f}\n"
      "tool (relative to the corrected flange): {:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f}\n"
      "the base frame's absolute position is not observable from boards at unknown places (a board at a "
      "known place, or a touched point, would make it so)\n",
      g.views.size(), g.start.T_base_board.size(), g.without_board, r.rms_nominal_px, r.rms_corrected_px,
      r.identified.size(), r.fixed.size(), fmt::join(r.fixed, ", "), sv(0) / sv(sv.size() - 1), tool.x_mm,
      tool.y_mm, tool.z_mm, tool.u_deg, tool.v_deg, tool.w_deg);
}

int run(const RobotCalibArgs& args) {
  auto fail_with = [](const Error& e) {
    fmt::print(stderr, "handeye robot-calib: error: {}\n", e.message);
    return 1;
  };
  auto nominal = read_robot_model(args.robot);
  if (!nominal) return fail_with(nominal.error());
  std::vector<LoadedDataset> datasets;
  for (const std::string& dir : args.dirs) {
    auto dataset = load_dataset(dir);
    if (!dataset) return fail_with(dataset.error());
    datasets.push_back(std::move(*dataset));
  }
  if (!args.quiet && ::isatty(::fileno(stderr)))
    fmt::print(stderr, "handeye robot-calib: finding the boards in {} datasets\n", datasets.size());
  auto input = robot_calib_input(datasets);
  if (!input) return fail_with(input.error());
  const RobotCalibInput& g = *input;
  auto r = calibrate_robot(g.views, g.board, g.sensor, *nominal, g.start, args.options);
  if (!r) return fail_with(r.error());
  const std::filesystem::path dir(args.dirs.front());
  const std::filesystem::path out = args.out.empty() ? dir / "robot.json" : std::filesystem::path(args.out);
  const std::filesystem::path json =
      args.json.empty() ? dir / "robot-calib.json" : std::filesystem::path(args.json);
  if (auto ok = write_file_atomic(out, robot_model_json(r->robot).dump(2) + "\n"); !ok)
    return fail_with(ok.error());
  if (auto ok = write_file_atomic(json, robot_calib_json(*r, g.views).dump(2) + "\n"); !ok)
    return fail_with(ok.error());
  if (!args.quiet) fmt::print("{}wrote {} and {}\n", summary(*r, g), out.string(), json.string());
  return 0;
}

}  // namespace

void add_robot_calib_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<RobotCalibArgs>();
  CLI::App* cmd = app.add_subcommand(
      "robot-calib",
      "Identify the arm's geometric errors with X and the boards from chessboard runs with joints");
  cmd->add_option("DIR", args->dirs, "Chessboard datasets with joints, one per board at a fixed place")
      ->required();
  cmd->add_option("--robot", args->robot, "The controller's nominal model (handeye-robot/1)")->required();
  cmd->add_option("--out", args->out, "Corrected model to write (default DIR/robot.json, the first DIR)");
  cmd->add_option("--json", args->json, "Report to write (default DIR/robot-calib.json)");
  cmd->add_option("--robot-noise-mm", args->options.flange_noise_mm,
                  "The robot's repeatability per axis, mm: each view's flange error is weighed with it")
      ->capture_default_str();
  cmd->add_option("--robot-noise-deg", args->options.flange_noise_deg,
                  "The robot's repeatability per axis, deg")
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing but errors");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("robot-calib", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
