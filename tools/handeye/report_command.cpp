// handeye report DIR... [--truth FILE] [--each] [--html FILE]: the paper's comparison (DESIGN.md 10) for
// one or more run directories: each calibration (planar target or sphere, with the controller's flange
// poses or through a robot run's corrected model) with its K, RMS and acceptance, and the robot runs;
// Tables 3 and 4 side by side per calibration with the paper's figures beside ours; with the simulator's
// truth, each X's error and each verified mean's. Over several calibrations of a method (say one per noise
// seed) a summary leads: per method, each figure's mean, sd and range, and a verdict per figure; the
// per-calibration tables then follow only for two calibrations at most, or with --each. With --html, one
// self-contained page with the same tables and the plots.

#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "io/files.hpp"
#include "report/html.hpp"
#include "report/model.hpp"
#include "report/summary.hpp"
#include "report/tables.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct ReportArgs {
  std::vector<std::string> dirs;
  std::string html;
  std::string truth;
  bool each = false;
};

std::string report_text(const report::Report& r, bool each) {
  std::string out;
  if (report::wants_summary(r)) {
    const std::vector<report::Quantity> quantities = report::summary_quantities(r);
    out += report::summary_table(r, quantities).text() +
           "Verdict per figure (lower is better; a difference is clear when it exceeds the pooled sd of the "
           "two methods' calibrations):\n";
    for (const report::Quantity& q : quantities)
      for (const std::string& v : report::verdicts(q)) out += "  " + v + "\n";
    out += "\n";
  }
  if (!r.robot_runs.empty()) out += report::robot_runs_table(r).text() + "\n";
  if (!r.timings.empty()) out += report::timing_table(r).text() + "\n";
  if (!each)
    return out + fmt::format("Per-calibration tables left out for {} calibrations: --each shows them.\n",
                             r.calibrations.size());
  return out + fmt::format("{}\n{}\n{}", report::calibrations_table(r).text(), report::table3(r).text(),
                           report::table4(r).text());
}

int report_run(const ReportArgs& args) {
  std::vector<std::filesystem::path> dirs(args.dirs.begin(), args.dirs.end());
  auto loaded = report::load_report(dirs);
  if (!loaded) {
    fmt::print(stderr, "handeye report: error: {}\n", loaded.error().message);
    return 1;
  }
  if (loaded->calibrations.empty()) {
    fmt::print(stderr,
               "handeye report: error: no calibration (handeye-result/1) among the directories given\n");
    return 1;
  }
  if (!args.truth.empty()) {
    auto truth = report::load_truth(args.truth);
    if (!truth) {
      fmt::print(stderr, "handeye report: error: {}\n", truth.error().message);
      return 1;
    }
    loaded->truth = std::move(*truth);
  }
  const bool each = args.each || loaded->calibrations.size() <= 2;
  fmt::print("{}", report_text(*loaded, each));
  if (args.html.empty()) return 0;
  if (auto ok = write_file_atomic(args.html, report::html_page(*loaded, each)); !ok) {
    fmt::print(stderr, "handeye report: error: {}\n", ok.error().message);
    return 1;
  }
  fmt::print("\nWrote {}\n", args.html);
  return 0;
}

}  // namespace

void add_report_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "report", "The paper's Tables 3 and 4 for calibration, verification and sawtooth run directories");
  cmd->add_option(
         "DIR", args->dirs,
         "Run directories (dataset.json + result.json): calibrations, their verifications and sawtooth "
         "measurements")
      ->required();
  cmd->add_option("--html", args->html, "Also write the tables and plots to this self-contained HTML file");
  cmd->add_option("--truth", args->truth,
                  "The simulator's truth (handeye-truth/1): each X's error and each verified mean's");
  cmd->add_flag(
      "--each", args->each,
      "The per-calibration tables (and plots) for more than two calibrations too, after the summary");
  cmd->callback([args, exit_code] { *exit_code = run_guarded("report", [&] { return report_run(*args); }); });
}

}  // namespace handeye::cli
