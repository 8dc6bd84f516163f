// handeye solve INPUT: solve X from a points CSV, or from a dataset directory through the image pipeline,
// and write the result forms that were asked for.

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>

#include "calib/points_csv.hpp"
#include "calib/result_format.hpp"
#include "calib/solve.hpp"
#include "calib/verify.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct SolveArgs {
  std::string input;
  std::string method = "ml";
  std::string loss = "huber";
  double loss_scale_mm = 0.0;
  double outlier_threshold_mm = 0.0;
  std::vector<std::string> exclude;
  std::string json_path;
  std::string robot;  // --robot: flange poses from this model and the joints (DESIGN.md 13)
  std::string yaml_path;
  int tlset_tool = 0;
  bool quiet = false;
  CaptureOptions capture;
};

// What the solve starts from: the observations, and for a dataset directory what the image pipeline said
// of each capture.
struct Input {
  std::vector<Observation> observations;
  std::vector<DatasetCapture> captures;
  std::vector<CaptureMeasurement> measurements;
  std::optional<RobotModel> robot;  // the model the poses come from: the controller's, or --robot's
  bool robot_corrected = false;     // --robot
};

std::string measurement_table(const Input& in) {
  std::string out =
      "Captures through the image pipeline (centre in the sensor frame, mm; miss: distance of the centre "
      "from the laser plane):\n";
  out += fmt::format("  {:>6} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>6} {:>6}  {}\n", "id", "x_L", "y_L",
                     "z_L", "miss mm", "miss px", "edge px", "edges", "stripe", "status");
  for (size_t i = 0; i < in.captures.size(); ++i) {
    const CaptureMeasurement& m = in.measurements[i];
    out += fmt::format("  {:>6} {:9.4f} {:9.4f} {:9.4f} {:9.4f} {:8.2f} {:8.3f} {:6} {:6}  {}\n",
                       in.captures[i].id, m.p_sensor.x(), m.p_sensor.y(), m.p_sensor.z(), m.miss_mm,
                       m.miss_px, m.edge_rms_px, m.edge_points, m.stripe_points,
                       m.accepted() ? std::string("accepted") : "left out: " + m.reason);
  }
  return out;
}

template <typename Vector>
nlohmann::json array_of(const Vector& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

nlohmann::json measurements_json(const Input& in) {
  nlohmann::json out = nlohmann::json::array();
  for (size_t i = 0; i < in.captures.size(); ++i) {
    const CaptureMeasurement& m = in.measurements[i];
    out.push_back({{"id", in.captures[i].id},
                   {"accepted", m.accepted()},
                   {"reason", m.reason},
                   {"point_sensor", array_of(m.p_sensor)},
                   {"centre_px", array_of(m.centre_px)},
                   {"ellipse_centre_px", array_of(m.ellipse_centre_px)},
                   {"miss_mm", m.miss_mm},
                   {"miss_px", m.miss_px},
                   {"edge_rms_px", m.edge_rms_px},
                   {"edge_points", m.edge_points},
                   {"stripe_points", m.stripe_points}});
  }
  return out;
}

Result<Input> load(const std::string& input, const std::string& robot, const CaptureOptions& capture,
                   bool quiet) {
  Input in;
  if (!std::filesystem::is_directory(input)) {
    if (!robot.empty())
      return fail(ErrorKind::invalid, fmt::format("{}: a points CSV has no joints: --robot needs a dataset "
                                                  "directory",
                                                  input));
    auto text = read_text_file(input);
    if (!text) return std::unexpected(text.error());
    auto obs = parse_points_csv(*text, input);
    if (!obs) return std::unexpected(obs.error());
    in.observations = std::move(*obs);
    return in;
  }
  auto ds = load_dataset(input, robot);
  if (!ds) return std::unexpected(ds.error());
  const bool show = !quiet && ::isatty(::fileno(stderr));  // a progress line only where a person watches
  auto measured = measure_dataset(*ds, capture, [show](int i, int n) {
    if (show) fmt::print(stderr, "\rhandeye solve: image pipeline {}/{}", i, n);
  });
  if (show) fmt::print(stderr, "\n");
  if (!measured) return std::unexpected(measured.error());
  in.observations = std::move(measured->observations);
  in.captures = ds->index.captures;
  in.measurements = std::move(measured->captures);
  in.robot = ds->index.robot_model;
  in.robot_corrected = ds->index.robot_model_corrected;
  return in;
}

Result<void> write_outputs(const SolveArgs& args, const Input& in, const SolveReport& report) {
  if (!args.json_path.empty()) {
    nlohmann::json j = result_json(report);
    if (!in.captures.empty()) j["measurements"] = measurements_json(in);
    if (auto ok = write_file_atomic(args.json_path, j.dump(2) + "\n"); !ok) return ok;
  }
  if (!args.yaml_path.empty())
    return write_file_atomic(args.yaml_path,
                             ros_yaml(to_string(report.method), report.T_flange_sensor_rigid));
  return {};
}

// A dataset made by the simulator carries its truth: say how far the result is from it.
std::string compare_with_truth(const std::string& input, const SolveReport& report) {
  const std::filesystem::path path = std::filesystem::path(input) / "truth.json";
  if (!std::filesystem::is_directory(input) || !std::filesystem::exists(path)) return {};
  auto X_true = read_truth(path);
  if (!X_true) return fmt::format("(truth not compared: {})\n", X_true.error().message);
  return fmt::format("Against the simulator's truth ({}):\n{}", path.string(),
                     truth_comparison(*X_true, report.T_flange_sensor_rigid));
}

int run(const SolveArgs& args) {
  auto in = load(args.input, args.robot, args.capture, args.quiet);
  if (!in) {
    fmt::print(stderr, "handeye solve: error: {}\n", in.error().message);
    return 1;
  }
  if (!args.quiet && !in->captures.empty()) fmt::print("{}\n", measurement_table(*in));
  SolveOptions options;
  options.method = *parse_solve_method(args.method);  // CLI11 checked membership
  options.loss = *parse_loss_kind(args.loss);
  options.loss_scale_mm = args.loss_scale_mm;
  options.outlier_threshold_mm = args.outlier_threshold_mm;
  options.exclude = args.exclude;
  options.robot = in->robot;
  options.robot_corrected = in->robot_corrected;
  auto report = solve(in->observations, options);
  if (!report) {
    fmt::print(stderr, "handeye solve: error: {}: {}\n", args.input, report.error().message);
    return 1;
  }
  if (!args.quiet) fmt::print("{}{}", report->full(), compare_with_truth(args.input, *report));
  if (args.tlset_tool > 0) fmt::print("{}\n", tlset_line(report->tool, args.tlset_tool));
  if (auto ok = write_outputs(args, *in, *report); !ok) {
    fmt::print(stderr, "handeye solve: error: {}\n", ok.error().message);
    return 1;
  }
  return 0;
}

}  // namespace

void add_solve_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<SolveArgs>();
  CLI::App* cmd =
      app.add_subcommand("solve", "Solve the hand-eye transform X = T_flange_sensor from captures");
  cmd->add_option("input", args->input, "Points CSV (id,X,Y,Z,U,V,W,x,y,z[,target]) or dataset directory")
      ->required();
  cmd->add_option("--method", args->method, "ml (default), linear, or paper (the published method)")
      ->check(CLI::IsMember({"ml", "linear", "paper"}));
  cmd->add_option("--loss", args->loss, "Robust loss of ml: huber (default), cauchy, squared")
      ->check(CLI::IsMember({"huber", "cauchy", "squared"}));
  cmd->add_option("--loss-scale", args->loss_scale_mm, "Robust loss scale in mm (0: from the data)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--outlier-threshold", args->outlier_threshold_mm,
                  "Residual norm in mm above which a capture is flagged (0: from the data)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--exclude", args->exclude, "Capture ids to leave out, comma-separated")->delimiter(',');
  cmd->add_option("--robot", args->robot,
                  "Flange poses from this robot model (handeye robot-calib's) and each capture's joints");
  cmd->add_option("--json", args->json_path, "Write the result JSON (handeye-result/1) to this file");
  cmd->add_option("--yaml", args->yaml_path,
                  "Write X as ROS-style YAML (translation + quaternion) to this file");
  cmd->add_option("--tlset", args->tlset_tool, "Print the SPEL+ TLSet line for this tool number")
      ->check(CLI::Range(1, 15));
  cmd->add_option("--stripe-sigma", args->capture.stripe.sigma_px,
                  "Dataset: Gaussian sigma of the stripe across it, px (default 1.5)")
      ->check(CLI::Range(0.5, 20.0));
  cmd->add_option("--max-miss-mm", args->capture.max_miss_mm,
                  "Dataset: largest accepted distance of the laser from the circle centre, mm (default 1)")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("-q,--quiet", args->quiet, "Do not print the summary");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("solve", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
