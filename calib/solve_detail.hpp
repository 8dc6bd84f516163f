#pragma once
// Building blocks of solve(), exposed for its tests and benchmarks. Not a stable interface.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "calib/solve.hpp"
#include "core/error.hpp"

namespace handeye::detail {

// A used capture, with its pose converted once.
struct Capture {
  Eigen::Isometry3d T_base_flange;
  Eigen::Vector3d p_sensor;
  int target = 0;
};

struct RigidSolution {
  Eigen::Isometry3d T_flange_sensor;
  std::vector<Eigen::Vector3d> fixed_points_base;
};

// `linear`: the above, projected onto SO(3), then t and the fixed points refitted with R held.
Result<RigidSolution> solve_linear(const std::vector<Capture>& captures, int targets);

// `paper`: eq. 14 in its minimum-norm least-squares solution, with the rank the system has.
struct PaperSolution {
  Eigen::Matrix4d T_flange_sensor;
  int rank = 0;
};
PaperSolution solve_paper(const std::vector<Capture>& captures, int targets);

// `ml`: Ceres over (phi, t, q_1..q_m) from `start`, with the given loss (scale in mm).
struct RefineResult {
  RigidSolution solution;
  bool converged = false;   // Ceres reached a tolerance (not the iteration limit, not a failure)
  std::string termination;  // e.g. "CONVERGENCE, 4 iterations"
};
RefineResult refine_ml(const std::vector<Capture>& captures, const RigidSolution& start, LossKind loss,
                       double loss_scale_mm, int max_iterations);

// The fixed point of a capture in the base frame under any 4x4 T_flange_sensor.
Eigen::Vector3d point_base(const Capture& capture, const Eigen::Matrix4d& T_flange_sensor);

// Per-target means of point_base() (the fixed points a non-rigid or non-ML estimate implies).
std::vector<Eigen::Vector3d> mean_points_base(const std::vector<Capture>& captures, int targets,
                                              const Eigen::Matrix4d& T_flange_sensor);

// Eq. 16 pooled over targets (see handeye::repeatability_K).
double repeatability_K(const std::vector<Capture>& captures, int targets,
                       const Eigen::Matrix4d& T_flange_sensor);

// Jacobian of the stacked residuals (3 per capture) with respect to (phi, t, q_1..q_m) at phi = 0,
// with the phi columns divided by lever_arm_mm (pass 1 for the plain Jacobian, phi in rad).
Eigen::MatrixXd jacobian(const std::vector<Capture>& captures, int targets,
                         const Eigen::Isometry3d& T_flange_sensor, double lever_arm_mm);

// Nearest rotation R (Frobenius) to a 3x3 matrix M, i.e. R maximising trace(R^T M).
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M);

}  // namespace handeye::detail
