#include "daemon/evaluation.hpp"

#include "calib/robot_model.hpp"

#include <fmt/format.h>

#include <numbers>

#include "calib/result_format.hpp"
#include "calib/verify.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "io/robot_views.hpp"

namespace handeye {

namespace {

std::string sensor_brief(const SensorCalibration& c) {
  return fmt::format("sensor: reprojection RMS {:.3f} px, laser plane RMS {:.4f} mm, fx {:.2f} px",
                     c.reprojection_rms_px, c.laser_plane_rms_mm, c.sensor.camera_matrix(0, 0));
}

// The outcome of a run whose method's result is `document` and found `problems`, with the fields every
// run's result.json has beside its method's.
RunOutcome outcome(const std::string& run, const LoadedDataset& dataset, nlohmann::json document,
                   std::vector<std::string> problems) {
  RunOutcome o;
  o.run = run;
  o.recorded = static_cast<int>(dataset.index.captures.size());
  o.problems = std::move(problems);
  o.accepted = o.problems.empty();
  o.document = std::move(document);
  o.document["run"] = o.run;
  o.document["target"] = to_string(dataset.index.kind());
  o.document["accepted"] = o.accepted;
  o.document["validation"] = o.problems;
  o.document["captures_recorded"] = o.recorded;
  return o;
}

// The result a verification run checks (copied into it when it started), and its X.
struct VerifiedResult {
  nlohmann::json document;
  Eigen::Isometry3d X;
};
Result<VerifiedResult> verified_result(const std::filesystem::path& run_dir) {
  const std::filesystem::path path = run_dir / VerifyEvaluation::kVerifiedResult;
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  VerifiedResult v{nlohmann::json::parse(*text, nullptr, false), {}};
  auto X = T_flange_sensor_of(v.document, path.string());
  if (!X) return std::unexpected(X.error());
  v.X = *X;
  return v;
}

std::string robot_brief(const RobotCalibResult& r) {
  return fmt::format(
      "robot: reprojection RMS {:.3f} px corrected, {:.3f} px nominal, {} parameters identified",
      r.rms_corrected_px, r.rms_nominal_px, r.identified.size());
}

// The run's dataset, its flange poses from the robot model that was active when it was made, if any.
Result<LoadedDataset> load_run_dataset(const std::filesystem::path& run_dir) {
  const std::filesystem::path model = run_dir / Evaluation::kRobotModel;
  return load_dataset(run_dir, std::filesystem::exists(model) ? model : std::filesystem::path());
}

}  // namespace

std::string RunOutcome::brief() const {
  std::string text = hand_eye ? hand_eye->brief()
                     : sensor ? sensor_brief(*sensor)
                     : robot  ? robot_brief(*robot)
                              : std::string("evaluated");
  return accepted ? text : fmt::format("{} (not accepted: {})", text, fmt::join(problems, "; "));
}

nlohmann::json hand_eye_check(const Eigen::Isometry3d& X, const Eigen::Isometry3d& X_ax_xb,
                              const std::string& sensor_run) {
  const PoseDifference d = pose_difference(X, X_ax_xb);
  return {{"run", sensor_run}, {"translation_mm", d.translation_mm}, {"rotation_deg", d.rotation_deg}};
}

Result<RunOutcome> HandEyeEvaluation::evaluate(const std::filesystem::path& run_dir,
                                               const std::string& run) const {
  auto dataset = load_run_dataset(run_dir);
  if (!dataset) return std::unexpected(dataset.error());
  auto measured = measure_dataset(*dataset, capture_);
  if (!measured) return std::unexpected(measured.error());
  SolveOptions options;
  options.robot = dataset->index.robot_model;  // X's uncertainty with the robot's kinematic error
  options.robot_corrected = dataset->index.robot_model_corrected;
  auto report = solve(measured->observations, options);
  if (!report) return std::unexpected(report.error());
  RunOutcome o = outcome(run, *dataset, result_json(*report), validation_problems(*report, limits_));
  o.hand_eye = std::move(*report);
  return o;
}

Result<RunOutcome> VerifyEvaluation::evaluate(const std::filesystem::path& run_dir,
                                              const std::string& run) const {
  auto checked = verified_result(run_dir);
  if (!checked) return std::unexpected(checked.error());
  auto dataset = load_run_dataset(run_dir);
  if (!dataset) return std::unexpected(dataset.error());
  auto measured = measure_dataset(*dataset, capture_);
  if (!measured) return std::unexpected(measured.error());
  auto report = verify(measured->observations, checked->X);
  if (!report) return std::unexpected(report.error());
  std::vector<std::string> problems = verification_problems(*report, limits_);
  nlohmann::json document = verify_json(*report);
  document["result_run"] = checked->document.value("run", "");  // an object: it held X
  return outcome(run, *dataset, std::move(document), std::move(problems));
}

Result<RunOutcome> GaugeEvaluation::evaluate(const std::filesystem::path& run_dir,
                                             const std::string& run) const {
  auto checked = verified_result(run_dir);
  if (!checked) return std::unexpected(checked.error());
  auto dataset = load_run_dataset(run_dir);
  if (!dataset) return std::unexpected(dataset.error());
  auto measured = measure_gauge_dataset(*dataset, options_, checked->X);
  if (!measured) return std::unexpected(measured.error());
  auto report = measure_gauge(measured->observations, *dataset->index.sawtooth);
  if (!report) return std::unexpected(report.error());
  std::vector<std::string> problems = gauge_problems(*report, max_spacing_error_mm_);
  nlohmann::json document = measure_json(*report);
  document["result_run"] = checked->document.value("run", "");
  return outcome(run, *dataset, std::move(document), std::move(problems));
}

Result<RunOutcome> SensorEvaluation::evaluate(const std::filesystem::path& run_dir,
                                              const std::string& run) const {
  auto dataset = load_run_dataset(run_dir);
  if (!dataset) return std::unexpected(dataset.error());
  auto views = load_sensor_views(*dataset);
  if (!views) return std::unexpected(views.error());
  auto calibration = calibrate_sensor(*views, *dataset->index.chessboard, options_);
  if (!calibration) return std::unexpected(calibration.error());
  RunOutcome o =
      outcome(run, *dataset, sensor_report_json(*calibration), sensor_problems(*calibration, limits_));
  o.sensor = std::move(*calibration);
  return o;
}

Result<RunOutcome> RobotEvaluation::evaluate(const std::filesystem::path& run_dir,
                                             const std::string& run) const {
  auto dataset = load_dataset(run_dir);  // the controller's poses: the nominal model's
  if (!dataset) return std::unexpected(dataset.error());
  if (!dataset->index.robot_model)
    return fail(ErrorKind::invalid, fmt::format("{}: no robot.model: a robot calibration starts from the "
                                                "controller's nominal model (DESIGN.md 13)",
                                                (run_dir / "dataset.json").string()));
  auto input = robot_calib_input({*dataset});
  if (!input) return std::unexpected(input.error());
  auto r =
      calibrate_robot(input->views, input->board, input->sensor, *dataset->index.robot_model, input->start);
  if (!r) return std::unexpected(r.error());
  std::vector<std::string> problems;
  if (!(r->rms_corrected_px <= max_rms_px_))
    problems.push_back(
        fmt::format("reprojection RMS {:.3f} px with the corrected model, over "
                    "validate.robot_max_rms_px = {:.3f}",
                    r->rms_corrected_px, max_rms_px_));
  RunOutcome o = outcome(run, *dataset, robot_calib_json(*r, input->views), std::move(problems));
  o.document["views_without_board"] = input->without_board;
  o.robot = std::move(*r);
  return o;
}

}  // namespace handeye
