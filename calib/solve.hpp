#pragma once
// The hand-eye solver: from captures (flange pose, fixed point seen in the sensor frame) to
// X = T_flange_sensor, the transform that maps sensor-frame points into the flange frame.
//
// Model. For capture i on target k, the fixed point in the base frame is q_k = T_base_flange_i * X * p_i,
// the same for every capture of that target. The residual of a capture is
//     r_i = T_base_flange_i * X * p_i - q_k      (base frame, mm)
// and K (the paper's eq. 16) is the pooled standard deviation of the points T_base_flange_i * X * p_i.
//
// Tangent convention. Uncertainty of X is expressed as X = (Exp(phi) * R, t): phi is a small rotation
// about the flange axes (rad inside, degrees at the interface), t the translation in the flange frame.
// Covariance and standard deviations are given in the order (phi_x, phi_y, phi_z, t_x, t_y, t_z).

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calib/observation.hpp"
#include "calib/robot_model.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"

namespace handeye {

enum class SolveMethod {
  ml,      // nonlinear least squares over SE(3) and the fixed points (Ceres), started from `linear`
  linear,  // 9-unknown linear system in r1, r3, t (r2 = r3 x r1), projected onto SO(3), t refitted
  paper,   // Wu et al. 2023 eq. 14 as published: 12 unknowns, y = 0.0001; not a rotation, for comparison
};

enum class LossKind { squared, huber, cauchy };

std::string_view to_string(SolveMethod method);
std::string_view to_string(LossKind loss);
std::optional<SolveMethod> parse_solve_method(std::string_view text);
std::optional<LossKind> parse_loss_kind(std::string_view text);

struct SolveOptions {
  SolveMethod method = SolveMethod::ml;

  // Robust loss that `ml` applies to each capture's residual norm. Huber is quadratic up to its scale, so
  // on clean data `ml` is the plain least-squares (minimum-K) estimate and a gross error only pulls linearly.
  LossKind loss = LossKind::huber;

  // Scale of the robust loss, mm. 0: from the data, 3.37 robust sigma (chi with 3 dof, 99 %), where
  // sigma = median residual norm / 1.538 (the median of chi with 3 dof) of the linear start.
  double loss_scale_mm = 0.0;

  // A used capture whose residual norm exceeds this is flagged as an outlier, mm. Flagged captures stay in
  // the solve (exclude them by id). 0: from the data, 5 robust sigma (beyond chi with 3 dof at 99.99 %, with
  // room for the scatter of sigma itself over a few captures).
  double outlier_threshold_mm = 0.0;

  // Capture ids left out of the solve; they are still reported, with their residual under the result.
  std::vector<std::string> exclude;

  // Iteration limit of the nonlinear solve (ml).
  int max_iterations = 100;

  // The controller's nominal kinematic model (DESIGN.md 13). With it, and every used capture's joints,
  // X's uncertainty (ml) includes the robot's kinematic error: the DH parameters err as `kinematic_prior`
  // in shape, by a scale the residuals show (see calib/kinematic_error.hpp). Without it the uncertainty
  // is the residuals' alone, which an arm's kinematic error makes some three times too small.
  std::optional<RobotModel> robot;
  bool robot_corrected = false;  // `robot` is a robot calibration's model, the poses its (the warning's cure)
  DhJoint kinematic_prior{0.18, 0.03, 0.18, 0.03};  // a and d 0.18 mm, alpha and theta offset 0.03 deg

  // The data do not determine X when the column-scaled Jacobian (see Observability) has a singular value
  // ratio min/max below this: solve() then fails instead of returning a number.
  double min_singular_ratio = 1e-4;

  // Warnings, not errors: condition number of the scaled Jacobian above this...
  double warn_condition = 50.0;
  // ...the fixed point spread along x_L or z_L (range in the sensor frame) below this, mm...
  double warn_point_range_mm = 10.0;
  // ...the second principal spread of the flange orientations below this (rotations about one axis), deg...
  double warn_rotation_spread_deg = 3.0;
  // ...or a standard deviation of X above these.
  double warn_std_translation_mm = 0.1;
  double warn_std_rotation_deg = 0.05;

  Result<void> validate() const;
};

struct CaptureResidual {
  std::string id;
  int target = 0;
  bool used = true;             // false when excluded by id
  bool outlier = false;         // used, and residual norm above the outlier threshold
  Eigen::Vector3d p_sensor;     // the input point, sensor frame, mm
  Eigen::Vector3d residual_mm;  // T_base_flange * X * p_sensor - q_target, base frame
};

// How well the data determine X. The Jacobian is that of the residuals with respect to
// (phi * L, t, q_1..q_m) at the solution, with the rotation scaled by the lever arm L (RMS distance of the
// points from the sensor origin), so that every column is in mm per mm and singular values compare.
struct Observability {
  Eigen::VectorXd singular_values;  // descending
  double condition_number = 0.0;    // largest / smallest singular value
  double lever_arm_mm = 0.0;        // L
  Eigen::Vector3d p_sensor_min;     // per-axis range of the used points in the sensor frame
  Eigen::Vector3d p_sensor_max;
  Eigen::Vector3d rotation_spread_deg;  // principal standard deviations of the flange orientations
};

struct SolveReport {
  SolveMethod method = SolveMethod::ml;

  // For ml and linear a rigid transform. For paper the matrix the published method gives, which is not
  // a rotation; tool, quaternion and the standard deviations then refer to its projection onto SE(3).
  Eigen::Matrix4d T_flange_sensor = Eigen::Matrix4d::Identity();
  Eigen::Isometry3d T_flange_sensor_rigid = Eigen::Isometry3d::Identity();
  EpsonPose tool;                     // T_flange_sensor_rigid as an Epson tool (TLSet)
  double orthonormality_error = 0.0;  // |R^T R - I| (Frobenius) of T_flange_sensor's 3x3 block

  std::vector<Eigen::Vector3d> fixed_points_base;  // q_k, base frame, mm
  double K_mm = 0.0;                               // eq. 16, pooled over targets, used captures only
  double rms_mm = 0.0;                             // RMS residual norm of the used captures

  // Standard deviations of X from the covariance (tangent convention above), scaled by the residual
  // variance. NaN when not estimated (linear, paper).
  Eigen::Vector3d std_rotation_deg = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Vector3d std_translation_mm = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Matrix<double, 6, 6> covariance =
      Eigen::Matrix<double, 6, 6>::Constant(std::numeric_limits<double>::quiet_NaN());  // (rad, mm)

  // With a robot model (SolveOptions::robot): what the residuals show of the robot's kinematic error.
  struct KinematicError {
    double scale = 0.0;             // the DH errors in units of SolveOptions::kinematic_prior
    double kinematic_rms_mm = 0.0;  // per capture, the residual RMS the robot's kinematic error explains
    double noise_rms_mm = 0.0;      // and that the repeatability and the image explain
    double kinematic_std_mm = 0.0;  // the norm of X's translation std from the kinematic error alone
    double noise_std_mm = 0.0;      // and from the repeatability and the image alone
  };
  std::optional<KinematicError> kinematic;

  std::vector<CaptureResidual> captures;  // in input order
  Observability observability;
  double loss_scale_mm = 0.0;         // as used (ml)
  double outlier_threshold_mm = 0.0;  // as used
  std::string termination;            // how the nonlinear solve ended (ml), e.g. "CONVERGENCE, 3 it"
  std::vector<std::string> warnings;

  Eigen::Quaterniond quaternion() const { return Eigen::Quaterniond(T_flange_sensor_rigid.linear()); }
  int used_count() const;
  std::string brief() const;  // one line
  std::string full() const;   // the readable summary: X, tool, K, residual table, conditioning, warnings
};

Result<SolveReport> solve(const std::vector<Observation>& observations, const SolveOptions& options = {});

// Eq. 16 pooled over targets: sqrt(sum |P_i - mean_k|^2 / (n - m)), P_i = T_base_flange_i * T * p_i,
// over the given observations. T need not be rigid (the paper's matrix is not).
double repeatability_K(const std::vector<Observation>& observations, const Eigen::Matrix4d& T_flange_sensor);

}  // namespace handeye
