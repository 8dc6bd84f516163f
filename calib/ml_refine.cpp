// `ml`: nonlinear least squares over X in SE(3) and the fixed points, with Ceres.

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>

#include <memory>

#include "calib/solve_detail.hpp"

namespace handeye::detail {
namespace {

// r = R_bf * (Exp(phi) * p0 + t) + t_bf - q, where p0 = R_start * p_sensor: phi perturbs the start
// rotation about the flange axes, so phi = 0 at the start and stays small.
class FixedPointCost {
 public:
  FixedPointCost(const Eigen::Isometry3d& T_base_flange, const Eigen::Vector3d& p0)
      : T_base_flange_(T_base_flange), p0_(p0) {}

  template <typename T>
  bool operator()(const T* phi, const T* t, const T* q, T* residual) const {
    const T p0[3] = {T(p0_.x()), T(p0_.y()), T(p0_.z())};
    T p_flange[3];
    ceres::AngleAxisRotatePoint(phi, p0, p_flange);
    for (int j = 0; j < 3; ++j) p_flange[j] += t[j];
    const Eigen::Matrix3d& R = T_base_flange_.linear();
    const Eigen::Vector3d& o = T_base_flange_.translation();
    for (int r = 0; r < 3; ++r) {
      residual[r] = T(o(r)) - q[r];
      for (int c = 0; c < 3; ++c) residual[r] += T(R(r, c)) * p_flange[c];
    }
    return true;
  }

 private:
  Eigen::Isometry3d T_base_flange_;
  Eigen::Vector3d p0_;
};

ceres::LossFunction* make_loss(LossKind loss, double scale_mm) {
  switch (loss) {
    case LossKind::squared:
      return nullptr;
    case LossKind::huber:
      return new ceres::HuberLoss(scale_mm);
    case LossKind::cauchy:
      return new ceres::CauchyLoss(scale_mm);
  }
  return nullptr;
}

}  // namespace

RefineResult refine_ml(const std::vector<Capture>& captures, const RigidSolution& start, LossKind loss,
                       double loss_scale_mm, int max_iterations) {
  const Eigen::Matrix3d R0 = start.T_flange_sensor.linear();
  Eigen::Vector3d phi = Eigen::Vector3d::Zero();
  Eigen::Vector3d t = start.T_flange_sensor.translation();
  std::vector<Eigen::Vector3d> q = start.fixed_points_base;

  ceres::Problem problem;
  for (const Capture& c : captures) {
    auto* cost = new ceres::AutoDiffCostFunction<FixedPointCost, 3, 3, 3, 3>(
        new FixedPointCost(c.T_base_flange, R0 * c.p_sensor));
    // Ceres takes ownership of each loss object separately, so every block gets its own.
    problem.AddResidualBlock(cost, make_loss(loss, loss_scale_mm), phi.data(), t.data(), q[c.target].data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = max_iterations;
  options.function_tolerance = 1e-14;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  RefineResult result;
  Eigen::Matrix3d R_phi;
  ceres::AngleAxisToRotationMatrix(phi.data(), ceres::ColumnMajorAdapter3x3(R_phi.data()));
  result.solution.T_flange_sensor.linear() = R_phi * R0;
  result.solution.T_flange_sensor.translation() = t;
  result.solution.fixed_points_base = q;
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.termination =
      fmt::format("{}, {} iterations", ceres::TerminationTypeToString(summary.termination_type),
                  summary.iterations.size() - 1);
  return result;
}

Eigen::MatrixXd jacobian(const std::vector<Capture>& captures, int targets,
                         const Eigen::Isometry3d& T_flange_sensor, double lever_arm_mm) {
  // The derivative of FixedPointCost at phi = 0: d(Exp(phi) p0)/dphi = -[p0]x, so
  // dr/dphi = -R_bf [R p]x, dr/dt = R_bf, dr/dq = -I.
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(3 * static_cast<Eigen::Index>(captures.size()), 6 + 3 * targets);
  for (size_t i = 0; i < captures.size(); ++i) {
    const Capture& c = captures[i];
    const Eigen::Matrix3d& R = c.T_base_flange.linear();
    const Eigen::Vector3d p0 = T_flange_sensor.linear() * c.p_sensor;
    Eigen::Matrix3d p0_hat;
    p0_hat << 0, -p0.z(), p0.y(), p0.z(), 0, -p0.x(), -p0.y(), p0.x(), 0;
    J.block<3, 3>(3 * i, 0) = -R * p0_hat / lever_arm_mm;
    J.block<3, 3>(3 * i, 3) = R;
    J.block<3, 3>(3 * i, 6 + 3 * c.target) = -Eigen::Matrix3d::Identity();
  }
  return J;
}

}  // namespace handeye::detail
