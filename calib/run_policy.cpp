#include "calib/run_policy.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace handeye {

Result<void> check_approach(const EpsonPose& here, const EpsonPose& taught, double max_approach_mm,
                            std::string_view taught_key, std::string_view command) {
  const double mm = (here.to_isometry().translation() - taught.to_isometry().translation()).norm();
  if (mm <= max_approach_mm) return {};
  return fail(ErrorKind::refused,
              fmt::format("the robot is {:.0f} mm from {} (limit plan.max_approach_mm = {:.0f}): teach the "
                          "target, or jog the robot near it, before {}",
                          mm, taught_key, max_approach_mm, command));
}

std::optional<EpsonPose> recentred_pose(const EpsonPose& flange, const CaptureMeasurement& m, int attempt,
                                        const RecentreOptions& options) {
  const double miss = m.p_sensor.y();  // signed: the centre's y_L
  if (m.rejection != Rejection::miss || attempt >= options.nudges || !std::isfinite(miss))
    return std::nullopt;
  const Eigen::Isometry3d& X = options.nominal_X;
  const Eigen::Isometry3d shift(Eigen::Translation3d(0.0, miss, 0.0));
  return EpsonPose::from_isometry(flange.to_isometry() * X * shift * X.inverse());
}

std::vector<std::string> validation_problems(const SolveReport& r, const ValidationLimits& v) {
  std::vector<std::string> problems;
  if (r.used_count() < v.min_used)
    problems.push_back(fmt::format("{} captures used, at least {} needed", r.used_count(), v.min_used));
  if (!(r.K_mm <= v.max_K_mm))
    problems.push_back(fmt::format("K = {:.4f} mm exceeds {} mm", r.K_mm, v.max_K_mm));
  if (!(r.std_translation_mm.maxCoeff() <= v.max_std_mm))
    problems.push_back(fmt::format("translation std {:.4f} mm exceeds {} mm", r.std_translation_mm.maxCoeff(),
                                   v.max_std_mm));
  if (!(r.std_rotation_deg.maxCoeff() <= v.max_std_deg))
    problems.push_back(
        fmt::format("rotation std {:.4f} deg exceeds {} deg", r.std_rotation_deg.maxCoeff(), v.max_std_deg));
  return problems;
}

std::vector<std::string> sensor_problems(const SensorCalibration& c, const SensorLimits& v) {
  std::vector<std::string> problems;
  const auto used = std::ranges::count_if(c.views, &SensorViewReport::used);
  if (used < v.min_used)
    problems.push_back(fmt::format("{} views used, at least {} needed", used, v.min_used));
  if (!(c.reprojection_rms_px <= v.max_rms_px))
    problems.push_back(
        fmt::format("reprojection RMS {:.3f} px exceeds {} px", c.reprojection_rms_px, v.max_rms_px));
  if (!(c.laser_plane_rms_mm <= v.max_plane_rms_mm))
    problems.push_back(
        fmt::format("laser plane RMS {:.4f} mm exceeds {} mm", c.laser_plane_rms_mm, v.max_plane_rms_mm));
  if (v.require_hand_eye && !c.hand_eye)
    problems.push_back("no hand-eye estimate (fewer than three views with flange poses)");
  return problems;
}

std::vector<std::string> verification_problems(const VerifyReport& report, const ValidationLimits& limits) {
  if (report.K_mm <= limits.max_K_mm) return {};
  return {fmt::format("K = {:.4f} mm exceeds {} mm", report.K_mm, limits.max_K_mm)};
}

std::vector<std::string> gauge_problems(const GaugeReport& report, double max_spacing_error_mm) {
  std::vector<std::string> problems;
  if (static_cast<int>(report.crests.size()) < report.crests_on_gauge)
    problems.push_back(fmt::format("only {} of the gauge's {} crests were measured", report.crests.size(),
                                   report.crests_on_gauge));
  // A round is the k-th point of every crest: a crest with fewer points than the others (a capture left
  // out) would pair points of different rounds in Table 4.
  const int rounds = static_cast<int>(report.rounds.size());
  for (const GaugeReport::CrestLine& c : report.crests)
    if (static_cast<int>(c.points.size()) != rounds)
      problems.push_back(
          fmt::format("crest {} was measured in {} of {} rounds", c.index, c.points.size(), rounds));
  for (const GaugeReport::Distance& d : report.table4)
    if (!std::isfinite(d.measured_mm)) problems.push_back(fmt::format("{} was not measured", d.name));
  for (const GaugeReport::Spacing& d : report.spacings)
    if (!(std::abs(d.measured_mm - d.nominal_mm) <= max_spacing_error_mm))
      problems.push_back(fmt::format("crests {} to {}: {:.4f} mm, {:+.4f} mm from nominal (limit {} mm)",
                                     d.from, d.to, d.measured_mm, d.measured_mm - d.nominal_mm,
                                     max_spacing_error_mm));
  return problems;
}

Eigen::Isometry3d target_placement(const std::optional<EpsonPose>& configured, const EpsonPose& taught,
                                   const Eigen::Isometry3d& nominal_X, double depth_mm) {
  if (configured) return configured->to_isometry();
  Eigen::Isometry3d T_sensor_target = Eigen::Isometry3d::Identity();
  T_sensor_target.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();  // x_G = X_L, z_G = -Z_L
  T_sensor_target.translation() = Eigen::Vector3d(0.0, 0.0, depth_mm);
  return taught.to_isometry() * nominal_X * T_sensor_target;
}

}  // namespace handeye
