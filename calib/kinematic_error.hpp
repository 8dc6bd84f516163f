#pragma once
// What the robot's kinematic error does to a hand-eye solve (DESIGN.md 13), inside solve(). Not a stable
// interface.
//
// A real arm's flange stands where its TRUE geometry puts the joints, the controller reports where its
// NOMINAL geometry does: the error differs from pose to pose, and most of it over a calibration's few
// hundred millimetres is a smooth, shared shift that X and the fixed points absorb without a trace in the
// residuals. An uncertainty from the residuals alone then claims three times the accuracy the user meets.
//
// The model: the 24 DH parameters err by delta ~ N(0, s^2 diag(prior^2)), each capture's flange by
// B_i delta (B_i from the nominal model at the capture's joints), on top of noise of variance sigma^2 per
// residual component. s and sigma are estimated together from the residuals (restricted maximum
// likelihood: the residuals' pattern tells the kinematic part from the noise), and the covariance of X
// is the noise's plus the kinematic part's, propagated through the same linearised solve:
//     cov = sigma^2 (J^T J)^-1 + s^2 A B diag(prior^2) B^T A^T,   A = (J^T J)^-1 J^T.

#include <Eigen/Core>
#include <vector>

#include "calib/robot_model.hpp"
#include "calib/solve_detail.hpp"

namespace handeye::detail {

struct KinematicUncertainty {
  double noise_sigma_mm = 0.0;    // sigma: the residuals' noise per component
  double scale = 0.0;             // s: the DH errors in units of the prior (0: none found)
  double kinematic_rms_mm = 0.0;  // the residual RMS the kinematic part explains, per capture
  double noise_rms_mm = 0.0;      // and the noise, per capture
  Eigen::MatrixXd noise_covariance, kinematic_covariance;  // of the solve's parameters (J's columns)
};

// Needs more residual components than J has columns (the caller checks). J: the weighted Jacobian of the used
// captures' residuals (detail::jacobian, rows scaled by the square root of each capture's loss weight, the
// same `weights` applied here); r: their residuals, stacked.
KinematicUncertainty kinematic_uncertainty(const std::vector<Capture>& used,
                                           const std::vector<Joints>& joints, const Eigen::Isometry3d& X,
                                           const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                           const Eigen::VectorXd& weights, const RobotModel& nominal,
                                           const DhJoint& prior);

}  // namespace handeye::detail
