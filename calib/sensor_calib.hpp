#pragma once
// Sensor calibration from chessboard views (DESIGN.md section 9): a new camera and laser to sensor.yaml,
// and, where the views have flange poses, a hand-eye estimate independent of the circle method.
//   1. Intrinsics and distortion (k1 k2 p1 p2 k3): OpenCV calibrateCamera over the views whose board is
//      found whole; a view whose reprojection RMS is an outlier (over 3x the median and over
//      max_view_rms_px) is left out, with the reason, and the rest calibrated again.
//   2. The laser plane: in each view the board's plane is known, so each stripe point on the board (the
//      laser-on minus the laser-off image: the squares cancel, a stripe on black stays) is a 3-D point of
//      the laser plane; a RANSAC plane over all views, refined by least squares on its inliers.
//   3. The laser frame by DESIGN.md 9: origin the foot of the camera centre on the plane, Z_L the optical
//      axis projected onto it, Y_L the plane normal signed so that X_L = Y_L x Z_L points along +x_C.
//   4. With flange poses: the board poses and the flange poses are an AX = XB problem. OpenCV's five
//      calibrateHandEye methods (Tsai, Park, Horaud, Andreff, Daniilidis) each start a maximum-likelihood
//      refinement (Ceres): X = T_flange_camera, the board's base pose and a correction of every reported
//      flange pose, from the corners' reprojection (their noise from the camera calibration) and the
//      robot's repeatability as the corrections' prior. T_flange_sensor = X * T_camera_laser, with its
//      covariance. (Taking the poses as exact makes the estimate several times worse than the closed
//      forms when the robot's noise, not the corners', dominates: 0.12 deg against 0.02 in a test.)

#include <Eigen/Geometry>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/chessboard.hpp"
#include "calib/sensor_model.hpp"
#include "calib/stripe.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"

namespace handeye {

struct SensorView {
  std::string id;
  cv::Mat laser_on, laser_off;    // single channel, 8 or 16 bit, all views of one size
  std::optional<EpsonPose> pose;  // T_base_flange, for the hand-eye part
};

struct SensorCalibOptions {
  StripeOptions stripe;
  double max_view_rms_px = 0.5;  // a view over this and over 3x the median reprojection RMS is left out
  double plane_inlier_mm = 0.1;  // RANSAC: a stripe point this close to the plane is an inlier
  int min_views = 6;             // usable views needed for the camera
  int min_stripe_points = 30;    // stripe points on the board for a view to count in the laser plane
  double board_inset = 0.5;      // stripe points only this many squares inside the outer corners
  // The robot's repeatability (per axis) that weighs the flange poses against the corners in the
  // hand-eye refinement; the simulated robot's by default.
  double robot_noise_mm = 0.02;
  double robot_noise_deg = 0.005;

  Result<void> validate() const;
};

struct SensorViewReport {
  std::string id;
  bool used = false;   // in the camera calibration
  std::string reason;  // why not (empty when used)
  double reprojection_rms_px = 0.0;
  int stripe_points = 0;  // points of the laser plane this view gave
};

struct HandEyeEstimate {
  std::string method;                 // the refined estimate's starting method
  Eigen::Isometry3d T_flange_sensor;  // refined, composed with T_camera_laser
  Eigen::Isometry3d T_base_board;     // the board's pose, refined with it
  Eigen::Matrix<double, 6, 1> std;    // of T_flange_sensor: x y z (mm), rotation vector (deg), flange axes
  double reprojection_rms_px = 0.0;   // of the refinement, over every used view's corners
  std::map<std::string, Eigen::Isometry3d> methods;  // OpenCV's five, each composed with T_camera_laser
};

struct SensorCalibration {
  SensorModel sensor;
  double reprojection_rms_px = 0.0;
  double laser_plane_rms_mm = 0.0;
  int laser_plane_points = 0;                                // inliers of the plane
  Eigen::Vector4d std_intrinsics = Eigen::Vector4d::Zero();  // fx fy cx cy (px)
  std::vector<SensorViewReport> views;
  std::optional<HandEyeEstimate> hand_eye;  // with at least three posed, used views
};

// Errors (invalid): fewer than min_views usable views (each named with its reason), images of different
// sizes, too few stripe points for the laser plane.
Result<SensorCalibration> calibrate_sensor(const std::vector<SensorView>& views, const ChessboardSpec& board,
                                           const SensorCalibOptions& options);

// The laser frame of DESIGN.md 9 for the plane n . p = d (camera frame): T_camera_laser.
Eigen::Isometry3d laser_frame(const Eigen::Vector3d& n, double d);

// The report, "handeye-sensor/1" (DESIGN.md 9).
nlohmann::json sensor_report_json(const SensorCalibration& calibration);

}  // namespace handeye
