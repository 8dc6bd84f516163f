// The two linear estimators: `paper` (Wu et al. 2023 eq. 14, kept for comparison) and `linear`
// (9 unknowns, the initialiser of `ml`).

#include <fmt/format.h>
#include <Eigen/QR>
#include <Eigen/SVD>

#include "calib/solve_detail.hpp"

namespace handeye::detail {
namespace {

// Least squares A x = b with columns scaled to unit norm, so that the rank test compares like with like
// (rotation columns carry mm-sized coefficients, translation columns unit ones).
Result<Eigen::VectorXd> solve_full_rank(Eigen::MatrixXd A, const Eigen::VectorXd& b, std::string_view what) {
  const Eigen::VectorXd scale = A.colwise().norm().cwiseMax(1e-300).cwiseInverse();
  A = A * scale.asDiagonal();
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
  qr.setThreshold(1e-10);
  if (qr.rank() < A.cols()) {
    return fail(ErrorKind::invalid, fmt::format("{} has rank {} of {}: the captures do not determine X", what,
                                                qr.rank(), A.cols()));
  }
  return Eigen::VectorXd(scale.asDiagonal() * qr.solve(b));
}

// The 9-unknown linear system before projection: [r1, r3 x r1, r3, t] (not orthonormal).
Result<Eigen::Matrix4d> solve_linear_unconstrained(const std::vector<Capture>& captures, int targets) {
  // Unknowns (r1, r3, t, q_1..q_m): R_i (x_i r1 + z_i r3 + t) - q_k = -T_i. The y_i r2 term is dropped
  // (y = 0 on the laser plane); the refit in solve_linear() takes measured y back in.
  const int n = static_cast<int>(captures.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * n, 9 + 3 * targets);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    const Capture& c = captures[i];
    const Eigen::Matrix3d& R = c.T_base_flange.linear();
    A.block<3, 3>(3 * i, 0) = c.p_sensor.x() * R;
    A.block<3, 3>(3 * i, 3) = c.p_sensor.z() * R;
    A.block<3, 3>(3 * i, 6) = R;
    A.block<3, 3>(3 * i, 9 + 3 * c.target) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -c.T_base_flange.translation();
  }
  auto u = solve_full_rank(std::move(A), b, "the linear system (r1, r3, t)");
  if (!u) return std::unexpected(u.error());
  const Eigen::Vector3d r1 = u->segment<3>(0), r3 = u->segment<3>(3);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.block<3, 1>(0, 0) = r1;
  T.block<3, 1>(0, 1) = r3.cross(r1);
  T.block<3, 1>(0, 2) = r3;
  T.block<3, 1>(0, 3) = u->segment<3>(6);
  return T;
}

}  // namespace

Eigen::Vector3d point_base(const Capture& capture, const Eigen::Matrix4d& T_flange_sensor) {
  const Eigen::Vector4d p_flange = T_flange_sensor * capture.p_sensor.homogeneous();
  return capture.T_base_flange * p_flange.head<3>();
}

std::vector<Eigen::Vector3d> mean_points_base(const std::vector<Capture>& captures, int targets,
                                              const Eigen::Matrix4d& T_flange_sensor) {
  std::vector<Eigen::Vector3d> sum(targets, Eigen::Vector3d::Zero());
  std::vector<int> count(targets, 0);
  for (const Capture& c : captures) {
    sum[c.target] += point_base(c, T_flange_sensor);
    ++count[c.target];
  }
  for (int k = 0; k < targets; ++k) sum[k] /= count[k];
  return sum;
}

double repeatability_K(const std::vector<Capture>& captures, int targets,
                       const Eigen::Matrix4d& T_flange_sensor) {
  const std::vector<Eigen::Vector3d> mean = mean_points_base(captures, targets, T_flange_sensor);
  double sum_sq = 0.0;
  for (const Capture& c : captures) sum_sq += (point_base(c, T_flange_sensor) - mean[c.target]).squaredNorm();
  return std::sqrt(sum_sq / static_cast<double>(captures.size() - targets));
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d d(1.0, 1.0, (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0);
  return svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
}

Result<RigidSolution> solve_linear(const std::vector<Capture>& captures, int targets) {
  auto unconstrained = solve_linear_unconstrained(captures, targets);
  if (!unconstrained) return std::unexpected(unconstrained.error());
  // Only r1 and r3 are observed: the nearest rotation to [r1, 0, r3] fits those two columns alone.
  Eigen::Matrix3d M = unconstrained->block<3, 3>(0, 0);
  M.col(1).setZero();
  const Eigen::Matrix3d R = nearest_rotation(M);

  // With R held, R_i t - q_k = -T_i - R_i R p_i is linear in (t, q).
  const int n = static_cast<int>(captures.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * n, 3 + 3 * targets);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    const Capture& c = captures[i];
    A.block<3, 3>(3 * i, 0) = c.T_base_flange.linear();
    A.block<3, 3>(3 * i, 3 + 3 * c.target) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -(c.T_base_flange * (R * c.p_sensor));
  }
  auto u = solve_full_rank(std::move(A), b, "the translation refit");
  if (!u) return std::unexpected(u.error());
  RigidSolution s;
  s.T_flange_sensor.linear() = R;
  s.T_flange_sensor.translation() = u->head<3>();
  for (int k = 0; k < targets; ++k) s.fixed_points_base.push_back(u->segment<3>(3 + 3 * k));
  return s;
}

PaperSolution solve_paper(const std::vector<Capture>& captures, int targets) {
  // Eq. 14: for each capture i after the first of its target, with A_i = T_base_flange_i = (R_i, T_i),
  //   (R_1 x_1 - R_i x_i) r1 + (R_1 y_1 - R_i y_i) r2 + (R_1 z_1 - R_i z_i) r3 + (R_1 - R_i) t = T_i - T_1.
  // With y = 0.0001 everywhere the r2 columns are 1e-4 times the t columns: the system has rank 9, and
  // the minimum-norm solution is the one least squares gives.
  std::vector<const Capture*> first(targets, nullptr);
  int rows = 0;
  for (const Capture& c : captures) {
    if (first[c.target] == nullptr) {
      first[c.target] = &c;
    } else {
      ++rows;
    }
  }
  Eigen::MatrixXd A(3 * rows, 12);
  Eigen::VectorXd b(3 * rows);
  int row = 0;
  for (const Capture& c : captures) {
    const Capture& c1 = *first[c.target];
    if (&c == &c1) continue;
    const Eigen::Matrix3d& R1 = c1.T_base_flange.linear();
    const Eigen::Matrix3d& Ri = c.T_base_flange.linear();
    for (int j = 0; j < 3; ++j) A.block<3, 3>(row, 3 * j) = R1 * c1.p_sensor(j) - Ri * c.p_sensor(j);
    A.block<3, 3>(row, 9) = R1 - Ri;
    b.segment<3>(row) = c.T_base_flange.translation() - c1.T_base_flange.translation();
    row += 3;
  }
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(A);
  cod.setThreshold(1e-10);
  const Eigen::VectorXd u = cod.solve(b);
  PaperSolution s;
  s.T_flange_sensor = Eigen::Matrix4d::Identity();
  for (int j = 0; j < 4; ++j) s.T_flange_sensor.block<3, 1>(0, j) = u.segment<3>(3 * j);
  s.rank = static_cast<int>(cod.rank());
  return s;
}

}  // namespace handeye::detail
