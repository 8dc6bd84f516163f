#pragma once
// Robot calibration (DESIGN.md 13): the arm's geometric errors identified jointly with X and each
// chessboard's pose, from views of boards at fixed places and the joints of every view, by the corners'
// reprojection (Ceres). Pure.
//
// What the data cannot tell apart is held at nominal, and named:
//   - j1.theta_offset_deg and j1.d_mm turn and lift everything about J1 before it moves: the boards'
//     unknown poses absorb them (a board at a known place, or a touched point, would make the base's
//     absolute position observable; boards at unknown places leave it free);
//   - j6's four parameters are a fixed transform after J6: X absorbs them;
//   - j3.d_mm: where J2 and J3 are parallel (the default arm, most 6-axis arms) only d2 + d3 shows.
// The corrected model is written in the same standard-DH form; X is relative to ITS flange.

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calib/chessboard.hpp"
#include "calib/robot_model.hpp"
#include "calib/sensor_model.hpp"
#include "core/error.hpp"
#include "core/joints.hpp"

namespace handeye {

struct RobotCalibView {
  std::string id;
  int board = 0;  // which board (0..m-1): each at a fixed place of its own
  Joints joints{};
  std::vector<Eigen::Vector2d> corners;  // detected (distorted px), in ChessboardSpec::corners() order
};

struct RobotCalibStart {
  Eigen::Isometry3d T_flange_sensor = Eigen::Isometry3d::Identity();  // X under the nominal model
  std::vector<Eigen::Isometry3d> T_base_board;                        // each board's pose
};

struct RobotCalibOptions {
  double sigma_px = 0.1;  // the corners' noise, against which each view's repeatability error is weighed
  // The robot's repeatability per axis: each view's flange error has this prior (the simulated robot's).
  double flange_noise_mm = 0.02;
  double flange_noise_deg = 0.005;
  int max_iterations = 200;
};

struct RobotCalibResult {
  RobotModel robot;                                                   // corrected
  Eigen::Isometry3d T_flange_sensor = Eigen::Isometry3d::Identity();  // relative to the corrected flange
  std::vector<Eigen::Isometry3d> T_base_board;
  std::vector<std::string> identified, fixed;  // parameter names (DESIGN.md 13)
  // Of the identified parameters' Jacobian with X and the boards projected out, each column in units of
  // a typical error (0.1 mm, 0.02 deg): descending. Their ratio is the identification's condition.
  Eigen::VectorXd singular_values;
  double rms_nominal_px = 0.0;      // X and the boards fitted with the nominal model
  double rms_corrected_px = 0.0;    // and with the corrected one
  std::vector<double> view_rms_px;  // per view, corrected
  std::string termination;
};

// Errors (invalid): a view of a board with no start pose, fewer than 10 views, a view whose corners are not
// the board's.
Result<RobotCalibResult> calibrate_robot(const std::vector<RobotCalibView>& views,
                                         const ChessboardSpec& board, const SensorModel& sensor,
                                         const RobotModel& nominal, const RobotCalibStart& start,
                                         const RobotCalibOptions& options = {});

// The report (DESIGN.md 13): {"format": "handeye-robot-calib/1", "robot", "T_flange_sensor",
// "tool_xyzuvw", "identified", "fixed", "singular_values", "reprojection_rms_px": {"nominal",
// "corrected"}, "views": [{"id", "board", "rms_px"}], "termination"}.
nlohmann::json robot_calib_json(const RobotCalibResult& result, const std::vector<RobotCalibView>& views);

// What a robot calibration leaves free (above): where the base frame stands and what X absorbs after J6.
// Over the joints `q` the true arm and a model of it relate as F_truth(q) = base F_model(q) flange, exactly
// for a model identified without error: X relative to that model's flange is then flange X_truth, and the
// points it measures are the true ones in a base frame moved by base^-1. For judging a corrected model,
// and X under it, against a simulator's truth. rms_mm: what the two frames leave of F_truth's difference
// (at the flange and 300 mm from it, where a sensor sees), the model's own error.
struct RobotGauge {
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();
  double rms_mm = 0.0;
};
RobotGauge robot_gauge(const RobotModel& truth, const RobotModel& model, const std::vector<Joints>& q);

// Which parameters robot calibration holds at nominal (DESIGN.md 13), in parameter() order.
std::vector<int> robot_calib_fixed_parameters();

}  // namespace handeye
