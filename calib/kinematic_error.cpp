#include "calib/kinematic_error.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <cmath>

namespace handeye::detail {
namespace {

using Sensitivity = Eigen::Matrix<double, 6, kRobotParameters>;

// How the flange moves per unit of each DH parameter (deg or mm) at joints q, as a perturbation on the
// left in the base frame: rows (omega, v), so that a point P on the flange goes to P + omega x P + v.
// Central differences: the forward kinematics is smooth and cheap.
Sensitivity flange_sensitivity(const RobotModel& model, const Joints& q) {
  constexpr double h = 1e-4;
  const Eigen::Isometry3d T_inverse = model.flange(q).inverse();
  Sensitivity S;
  for (int k = 0; k < kRobotParameters; ++k) {
    RobotModel plus = model, minus = model;
    parameter(plus, k) += h;
    parameter(minus, k) -= h;
    const Eigen::Isometry3d D = plus.flange(q) * T_inverse, E = minus.flange(q) * T_inverse;
    const Eigen::AngleAxisd up(D.linear()), down(E.linear());
    S.block<3, 1>(0, k) = (up.angle() * up.axis() - down.angle() * down.axis()) / (2 * h);
    S.block<3, 1>(3, k) = (D.translation() - E.translation()) / (2 * h);
  }
  return S;
}

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// The profile log-likelihood of rho = s^2 / sigma^2 for components z of variance sigma^2 (1 + rho l),
// sigma^2 at its maximum for that rho; and that sigma^2.
std::pair<double, double> profile(const Eigen::VectorXd& z2, const Eigen::VectorXd& l, double rho) {
  const Eigen::ArrayXd v = 1.0 + rho * l.array();
  const double sigma2 = (z2.array() / v).sum() / static_cast<double>(z2.size());
  return {-0.5 * (static_cast<double>(z2.size()) * std::log(sigma2) + v.log().sum()), sigma2};
}

// rho maximising the profile likelihood: a log grid over twelve decades around 1 / mean(l), then golden
// section about the best point; rho = 0 when no positive rho does better.
double best_rho(const Eigen::VectorXd& z2, const Eigen::VectorXd& l) {
  const double mid = 1.0 / std::max(l.mean(), 1e-300);
  double best = 0.0, best_ll = profile(z2, l, 0.0).first;
  constexpr int kSteps = 240;
  for (int i = 0; i <= kSteps; ++i) {
    const double rho = mid * std::pow(10.0, -6.0 + 12.0 * i / kSteps);
    if (const double ll = profile(z2, l, rho).first; ll > best_ll) best = rho, best_ll = ll;
  }
  if (best == 0.0) return 0.0;
  double a = std::log(best) - std::log(10.0) / 20.0, b = std::log(best) + std::log(10.0) / 20.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 60; ++it) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    (profile(z2, l, std::exp(c)).first > profile(z2, l, std::exp(d)).first ? b : a) = (c + d) / 2.0;
  }
  return std::exp((a + b) / 2.0);
}

}  // namespace

KinematicUncertainty kinematic_uncertainty(const std::vector<Capture>& used,
                                           const std::vector<Joints>& joints, const Eigen::Isometry3d& X,
                                           const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                           const Eigen::VectorXd& weights, const RobotModel& nominal,
                                           const DhJoint& prior) {
  const int n = static_cast<int>(used.size()), rows = 3 * n, p = static_cast<int>(J.cols());
  Eigen::Matrix<double, kRobotParameters, 1> prior_sd;
  for (int k = 0; k < kRobotParameters; ++k) {
    RobotModel shape;
    shape.joints.fill(prior);
    prior_sd(k) = parameter(shape, k);
  }
  // B: each residual's response to the DH errors, in units of the prior, weighted as J is.
  Eigen::MatrixXd B(rows, kRobotParameters);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d P = used[i].T_base_flange * X * used[i].p_sensor;
    Eigen::Matrix<double, 3, 6> dP;
    dP << -cross_matrix(P), Eigen::Matrix3d::Identity();
    B.middleRows<3>(3 * i) =
        std::sqrt(weights(i)) * dP * flange_sensitivity(nominal, joints[i]) * prior_sd.asDiagonal();
  }
  // The residual space: the orthonormal complement of J's columns (the residuals live there).
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(J);
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(rows, rows);
  const Eigen::MatrixXd U = Q.rightCols(rows - p);
  const Eigen::MatrixXd G = U.transpose() * B;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G * G.transpose());
  const Eigen::VectorXd l = eig.eigenvalues().cwiseMax(0.0);
  const Eigen::VectorXd z2 = (eig.eigenvectors().transpose() * (U.transpose() * r)).array().square();

  KinematicUncertainty k;
  const double rho = best_rho(z2, l);
  const double sigma2 = profile(z2, l, rho).second, s2 = rho * sigma2;
  k.noise_sigma_mm = std::sqrt(sigma2);
  k.scale = std::sqrt(s2);
  k.kinematic_rms_mm = std::sqrt(s2 * l.sum() / n);
  k.noise_rms_mm = std::sqrt(sigma2 * (rows - p) / n);
  const Eigen::MatrixXd N_inverse = (J.transpose() * J).ldlt().solve(Eigen::MatrixXd::Identity(p, p));
  const Eigen::MatrixXd AB = N_inverse * J.transpose() * B;
  k.noise_covariance = sigma2 * N_inverse;
  k.kinematic_covariance = s2 * AB * AB.transpose();
  return k;
}

}  // namespace handeye::detail
