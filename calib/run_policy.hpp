#pragma once
// The policy of a calibration run, as pure functions: whether the robot may start from where it stands,
// where to take a capture again when the laser misses the circle's centre, and whether a result is
// good enough to become the active one. The daemon's run engine asks these; it decides nothing itself.

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "calib/capture.hpp"
#include "calib/sawtooth.hpp"
#include "calib/sensor_calib.hpp"
#include "calib/solve.hpp"
#include "calib/verify.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"

namespace handeye {

// A run starts only with the flange within max_approach_mm of the taught pose: a taught pose left at its
// placeholder, or a robot parked elsewhere, must not send the robot across the cell. Refused otherwise,
// naming the taught pose's key and the command in the message.
Result<void> check_approach(const EpsonPose& here, const EpsonPose& taught, double max_approach_mm,
                            std::string_view taught_key = "target.taught_pose",
                            std::string_view command = "CALIB START");

// Re-centring. A capture whose centre was measured but missed by the laser (Rejection::miss) is taken
// again with the sensor moved across the laser plane by the measured miss, under the nominal X, so that
// the centre then lies on the plane; at most `nudges` times per pose. Nothing: keep this take.
struct RecentreOptions {
  int nudges = 2;
  Eigen::Isometry3d nominal_X = Eigen::Isometry3d::Identity();  // T_flange_sensor from the drawing
};
std::optional<EpsonPose> recentred_pose(const EpsonPose& flange, const CaptureMeasurement& m, int attempt,
                                        const RecentreOptions& options);

// What an accepted result must meet.
struct ValidationLimits {
  int min_used = 10;         // captures the solve must use
  double max_K_mm = 0.5;     // the repeatability K of the result
  double max_std_mm = 0.2;   // each translation standard deviation
  double max_std_deg = 0.2;  // each rotation standard deviation
};
// Why the result may not be accepted; empty when it may.
std::vector<std::string> validation_problems(const SolveReport& report, const ValidationLimits& limits);
// Why a verification does not pass (its K over max_K_mm); empty when it does. It replaces nothing either way.
std::vector<std::string> verification_problems(const VerifyReport& report, const ValidationLimits& limits);
// Why a gauge measurement does not pass: a crest missing, or missing from a round (Table 4 would pair
// points of different rounds), EF, CD or AB not measured, or a spacing more than max_spacing_error_mm
// from nominal; empty when it passes.
std::vector<std::string> gauge_problems(const GaugeReport& report, double max_spacing_error_mm);

// Where a target stands in the base frame when only its taught pose is known: the flange at `taught`
// puts it, under the nominal X, on the laser line at depth `depth_mm` (the middle of the range), the plate
// facing the sensor, x_G along the line. A configured pose, when given, is where it stands.
Eigen::Isometry3d target_placement(const std::optional<EpsonPose>& configured, const EpsonPose& taught,
                                   const Eigen::Isometry3d& nominal_X, double depth_mm);

// What an accepted sensor calibration must meet (the simulated cell's gives some 0.1 px and 0.01 mm).
struct SensorLimits {
  int min_used = 12;              // views in the camera calibration
  double max_rms_px = 0.5;        // the corners' reprojection RMS
  double max_plane_rms_mm = 0.1;  // the laser plane fit's RMS
  bool require_hand_eye = true;   // the AX = XB estimate exists (an automatic run has the poses)
};
std::vector<std::string> sensor_problems(const SensorCalibration& calibration, const SensorLimits& limits);

}  // namespace handeye
