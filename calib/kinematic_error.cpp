#include "calib/kinematic_error.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <cmath>
#include <limits>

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

// The log-likelihood of components z (squares z2) of variances sigma^2 + s^2 l.
double log_likelihood(const Eigen::VectorXd& z2, const Eigen::VectorXd& l, double s2, double sigma2) {
  const Eigen::ArrayXd v = sigma2 + s2 * l.array();
  return -0.5 * (v.log() + z2.array() / v).sum();
}

// sigma^2 maximising the likelihood for a given s^2: golden section on log sigma^2 (the likelihood is
// unimodal in it).
double best_sigma2(const Eigen::VectorXd& z2, const Eigen::VectorXd& l, double s2) {
  double a = std::log(1e-10), b = std::log(std::max(z2.mean(), 1e-10)) + 1.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 80; ++it) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    if (log_likelihood(z2, l, s2, std::exp(c)) > log_likelihood(z2, l, s2, std::exp(d)))
      b = d;
    else
      a = c;
  }
  return std::exp((a + b) / 2);
}

// s^2 and sigma^2 as their posterior means over s, the likelihood (sigma^2 profiled) times a log-normal
// prior on s about 1 (an arm errs as the prior's shape says, within a factor e either way at one sigma).
// The residuals alone cannot bound s from above: most of a kinematic error is absorbed by X and the fixed
// points without a trace, so a maximum-likelihood s from noisy residuals falls short of the truth (0.29 of
// it on a rendered run) and the uncertainty with it. The prior keeps what the residuals cannot see; strong
// evidence (a large or a vanishing kinematic share) moves s away from it.
std::pair<double, double> posterior_scale(const Eigen::VectorXd& z2, const Eigen::VectorXd& l) {
  constexpr int kSteps = 300;
  constexpr double kLogMin = -7.0, kLogMax = 5.0;  // s from 1e-3 to 150
  std::vector<double> log_post(kSteps + 1), s2(kSteps + 1), sigma2(kSteps + 1);
  double best = -std::numeric_limits<double>::infinity();
  for (int i = 0; i <= kSteps; ++i) {
    const double log_s = kLogMin + (kLogMax - kLogMin) * i / kSteps;
    s2[i] = std::exp(2 * log_s);
    sigma2[i] = best_sigma2(z2, l, s2[i]);
    log_post[i] = log_likelihood(z2, l, s2[i], sigma2[i]) - 0.5 * log_s * log_s;
    best = std::max(best, log_post[i]);
  }
  double w_sum = 0.0, s2_mean = 0.0, sigma2_mean = 0.0;
  for (int i = 0; i <= kSteps; ++i) {
    const double w = std::exp(log_post[i] - best);
    w_sum += w;
    s2_mean += w * s2[i];
    sigma2_mean += w * sigma2[i];
  }
  return {s2_mean / w_sum, sigma2_mean / w_sum};
}

}  // namespace

KinematicUncertainty kinematic_uncertainty(const std::vector<Capture>& used,
                                           const std::vector<Joints>& joints, const Eigen::Isometry3d& X,
                                           const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                           const Eigen::VectorXd& weights, const RobotModel& nominal,
                                           const DhJoint& prior) {
  const int n = static_cast<int>(used.size()), rows = 3 * n, p = static_cast<int>(J.cols());
  Eigen::Matrix<double, kRobotParameters, 1> prior_sd;
  // The last joint's four are a fixed transform after J6: X absorbs them exactly, and a measurement with
  // that X meets no error from them (DESIGN.md 13); they are not in the prior.
  RobotModel shape;
  shape.joints.fill(prior);
  shape.joints[5] = DhJoint{0.0, 0.0, 0.0, 0.0};
  for (int k = 0; k < kRobotParameters; ++k) prior_sd(k) = parameter(shape, k);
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
  const auto [s2, sigma2] = posterior_scale(z2, l);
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
