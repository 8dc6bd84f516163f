// handeye verify DIR --result RESULT.json: a hand-eye result checked on captures it was not made from
// (DESIGN.md 10, the paper's Table 3): each capture's circle centre mapped into the base frame with the
// result's X, their mean, scatter K and largest deviation; with the simulator's truth, the mean's error.

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "calib/verify.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct VerifyArgs {
  std::string dir;
  std::string result;
  std::string json;
  std::string robot;  // --robot: flange poses from this model and the joints (DESIGN.md 13)
  std::string truth;  // default DIR/truth.json when it exists
  bool quiet = false;
};

// The fixed point of a truth document (handeye-truth/1: fixed_points_base[0]).
Result<Eigen::Vector3d> true_fixed_point(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  const nlohmann::json doc = nlohmann::json::parse(*text, nullptr, false);
  try {
    const nlohmann::json& q = doc.at("fixed_points_base").at(0);
    return Eigen::Vector3d(q.at(0).get<double>(), q.at(1).get<double>(), q.at(2).get<double>());
  } catch (const nlohmann::json::exception&) {
    return fail(ErrorKind::invalid, fmt::format("{}: expected fixed_points_base [[x, y, z]]", path.string()));
  }
}

std::string summary(const VerifyReport& r, size_t recorded) {
  return fmt::format(
      "verification: {} of {} captures, fixed point in base at {:.4f}, {:.4f}, {:.4f} mm\n"
      "  K {:.4f} mm, largest deviation from the mean {:.4f} mm\n",
      r.points.size(), recorded, r.mean_base.x(), r.mean_base.y(), r.mean_base.z(), r.K_mm,
      r.max_deviation_mm);
}

int run(const VerifyArgs& args) {
  auto fail_with = [](const Error& e) {
    fmt::print(stderr, "handeye verify: error: {}\n", e.message);
    return 1;
  };
  auto result_text = read_text_file(args.result);
  auto X =
      result_text ? parse_T_flange_sensor(*result_text, args.result) : std::unexpected(result_text.error());
  if (!X) return fail_with(X.error());
  auto dataset = load_dataset(args.dir, args.robot);
  if (!dataset) return fail_with(dataset.error());
  const bool show = !args.quiet && ::isatty(::fileno(stderr));
  auto measured = measure_dataset(*dataset, {}, [show](int i, int n) {
    if (show) fmt::print(stderr, "\rhandeye verify: image pipeline {}/{}", i, n);
  });
  if (show) fmt::print(stderr, "\n");
  if (!measured) return fail_with(measured.error());
  auto report = verify(measured->observations, *X);
  if (!report) return fail_with(report.error());
  if (!args.json.empty())
    if (auto ok = write_file_atomic(args.json, verify_json(*report).dump(2) + "\n"); !ok)
      return fail_with(ok.error());
  if (args.quiet) return 0;
  fmt::print("{}", summary(*report, dataset->index.captures.size()));
  const std::filesystem::path truth =
      args.truth.empty() ? std::filesystem::path(args.dir) / "truth.json" : std::filesystem::path(args.truth);
  if (!args.truth.empty() || std::filesystem::exists(truth)) {
    auto q = true_fixed_point(truth);
    if (!q) return fail_with(q.error());
    const Eigen::Vector3d d = report->mean_base - *q;
    fmt::print("Against the simulator's truth ({}): the mean is {:.4f} mm off ({:+.4f}, {:+.4f}, {:+.4f})\n",
               truth.string(), d.norm(), d.x(), d.y(), d.z());
  }
  return 0;
}

}  // namespace

void add_verify_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<VerifyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "verify", "Check a hand-eye result on captures it was not made from (the fixed point's scatter K)");
  cmd->add_option("DIR", args->dir, "Dataset directory of new poses on the circle target")->required();
  cmd->add_option("--result", args->result, "The result to check (result JSON with T_flange_sensor)")
      ->required();
  cmd->add_option("--robot", args->robot,
                  "Flange poses from this robot model (handeye robot-calib's) and each capture's joints");
  cmd->add_option("--json", args->json, "Write the verification (handeye-verify/1) to this file");
  cmd->add_option("--truth", args->truth, "Compare the mean with this truth file (default DIR/truth.json)");
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing but errors");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("verify", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
