// handeye robot-calib DIR... --robot NOMINAL.json: the arm's geometric errors with X and each board's pose
// from chessboard runs with joints (DESIGN.md 13), one DIR per board at a fixed place of its own. Writes
// the corrected model and the report.

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "calib/robot_calib.hpp"
#include "calib/sensor_calib.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct RobotCalibArgs {
  std::vector<std::string> dirs;
  std::string robot;  // the controller's nominal model
  std::string out;    // default DIR/robot.json (the first DIR)
  std::string json;   // default DIR/robot-calib.json
  bool quiet = false;
};

// What the views of all boards give the robot calibration: the corners with their joints, the sensor
// (the first dataset's sensor.yaml where it names one, else calibrated from its views), and a start for X
// and each board from the sensor calibration's AX = XB under the nominal model.
struct Gathered {
  std::vector<RobotCalibView> views;
  ChessboardSpec board;
  SensorModel sensor;
  RobotCalibStart start;
  int without_board = 0;  // views whose board was not found whole
};

Result<void> gather_board(const std::string& dir, int board, Gathered& g) {
  auto dataset = load_dataset(dir);
  if (!dataset) return std::unexpected(dataset.error());
  if (!dataset->index.chessboard)
    return fail(ErrorKind::invalid, fmt::format("{}: not a chessboard dataset: robot-calib needs chessboard "
                                                "runs with joints (DESIGN.md 13)",
                                                dir));
  const ChessboardSpec& spec = *dataset->index.chessboard;
  if (board > 0 &&
      (spec.cols != g.board.cols || spec.rows != g.board.rows || spec.square_mm != g.board.square_mm))
    return fail(ErrorKind::invalid, fmt::format("{}: another board than the first dataset's", dir));
  std::map<std::string, Joints> joints;
  for (const DatasetCapture& c : dataset->index.captures) {
    if (!c.joints)
      return fail(ErrorKind::invalid,
                  fmt::format("{}: capture '{}' has no joints: robot-calib needs them with "
                              "every pose (DESIGN.md 13)",
                              dir, c.id));
    joints[c.id] = *c.joints;
  }
  auto views = load_sensor_views(*dataset);
  if (!views) return std::unexpected(views.error());
  auto calibration = calibrate_sensor(*views, spec, {});
  if (!calibration) return std::unexpected(calibration.error());
  if (!calibration->hand_eye)
    return fail(ErrorKind::invalid,
                fmt::format("{}: too few posed views for a start of X and the board", dir));
  if (board == 0) {
    g.board = spec;
    g.sensor = dataset->index.sensor.empty() ? calibration->sensor : dataset->sensor;
    g.start.T_flange_sensor = calibration->hand_eye->T_flange_sensor;
  }
  g.start.T_base_board.push_back(calibration->hand_eye->T_base_board);
  for (const SensorView& v : *views) {
    ChessboardDetection found = detect_chessboard(v.laser_off, spec);
    if (!found.found()) {
      ++g.without_board;
      continue;
    }
    g.views.push_back(
        {fmt::format("{}:{}", board + 1, v.id), board, joints.at(v.id), std::move(found.corners)});
  }
  return {};
}

std::string summary(const RobotCalibResult& r, const Gathered& g) {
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
  Gathered g;
  for (size_t b = 0; b < args.dirs.size(); ++b) {
    if (!args.quiet && ::isatty(::fileno(stderr)))
      fmt::print(stderr, "handeye robot-calib: board {} of {}: {}\n", b + 1, args.dirs.size(), args.dirs[b]);
    if (auto ok = gather_board(args.dirs[b], static_cast<int>(b), g); !ok) return fail_with(ok.error());
  }
  auto r = calibrate_robot(g.views, g.board, g.sensor, *nominal, g.start);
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
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing but errors");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("robot-calib", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
