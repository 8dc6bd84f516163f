// handeye solve INPUT: solve X from a points CSV, or from a dataset directory through the image pipeline,
// and write the result forms that were asked for.

#include <fmt/format.h>

#include <filesystem>
#include <iostream>

#include "calib/points_csv.hpp"
#include "calib/result_format.hpp"
#include "calib/solve.hpp"
#include "tools/common/dataset_io.hpp"
#include "tools/common/files.hpp"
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
  std::string yaml_path;
  int tlset_tool = 0;
  bool quiet = false;
};

Result<std::vector<Observation>> load(const std::string& input) {
  if (std::filesystem::is_directory(input))
    return fail(
        fmt::format("{}: dataset directories need the image pipeline, which this build does not have "
                    "yet; give a points CSV",
                    input));
  auto text = read_text_file(input);
  if (!text) return std::unexpected(text.error());
  return parse_points_csv(*text, input);
}

Result<void> write_outputs(const SolveArgs& args, const Input& in, const SolveReport& report) {
  if (!args.json_path.empty()) {
    nlohmann::json j = result_json(report);
    if (!in.captures.empty()) j["measurements"] = measurements_json(in);
    if (auto ok = write_file_atomic(args.json_path, j.dump(2) + "\n"); !ok) return ok;
  }
  if (!args.yaml_path.empty()) return write_file_atomic(args.yaml_path, ros_yaml(report));
  return {};
}

int run(const SolveArgs& args) {
  auto in = load(args.input, args.quiet);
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
  auto report = solve(in->observations, options);
  if (!report) {
    fmt::print(stderr, "handeye solve: error: {}: {}\n", args.input, report.error().message);
    return 1;
  }
  if (!args.quiet) fmt::print("{}", report->full());
  if (args.tlset_tool > 0) fmt::print("{}\n", tlset_line(*report, args.tlset_tool));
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
  cmd->add_option("--json", args->json_path, "Write the result JSON (handeye-result/1) to this file");
  cmd->add_option("--yaml", args->yaml_path,
                  "Write X as ROS-style YAML (translation + quaternion) to this file");
  cmd->add_option("--tlset", args->tlset_tool, "Print the SPEL+ TLSet line for this tool number")
      ->check(CLI::Range(1, 15));
  cmd->add_flag("-q,--quiet", args->quiet, "Do not print the summary");
  cmd->callback([args, exit_code] { *exit_code = run(*args); });
}

}  // namespace handeye::cli
