#include "daemon/evaluation.hpp"

#include <fmt/format.h>

#include "calib/result_format.hpp"
#include "io/dataset_io.hpp"

namespace handeye {

std::string RunOutcome::brief() const {
  std::string text = hand_eye ? hand_eye->brief() : std::string("evaluated");
  return accepted ? text : fmt::format("{} (not accepted: {})", text, fmt::join(problems, "; "));
}

Result<RunOutcome> HandEyeEvaluation::evaluate(const std::filesystem::path& run_dir,
                                               const std::string& run) const {
  auto dataset = load_dataset(run_dir);
  if (!dataset) return std::unexpected(dataset.error());
  auto measured = measure_dataset(*dataset, capture_);
  if (!measured) return std::unexpected(measured.error());
  auto report = solve(measured->observations);
  if (!report) return std::unexpected(report.error());
  RunOutcome o;
  o.run = run;
  o.recorded = static_cast<int>(dataset->index.captures.size());
  o.problems = validation_problems(*report, limits_);
  o.accepted = o.problems.empty();
  o.document = result_json(*report);
  o.document["run"] = o.run;
  o.document["accepted"] = o.accepted;
  o.document["validation"] = o.problems;
  o.document["captures_recorded"] = o.recorded;
  o.hand_eye = std::move(*report);
  return o;
}

}  // namespace handeye
