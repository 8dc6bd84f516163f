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

}  // namespace handeye
