#include "calib/conic.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace handeye {

std::optional<Eigen::Matrix3d> fit_ellipse(const std::vector<Eigen::Vector2d>& points) {
  const size_t n = points.size();
  if (n < 6) return std::nullopt;
  // Normalise: centroid to the origin, mean distance sqrt(2).
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(n);
  double spread = 0.0;
  for (const auto& p : points) spread += (p - mean).norm();
  const double s = std::sqrt(2.0) * static_cast<double>(n) / spread;

  Eigen::MatrixXd D1(n, 3), D2(n, 3);  // quadratic and linear parts of the design matrix
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d q = s * (points[i] - mean);
    D1.row(i) << q.x() * q.x(), q.x() * q.y(), q.y() * q.y();
    D2.row(i) << q.x(), q.y(), 1.0;
  }
  const Eigen::Matrix3d S1 = D1.transpose() * D1, S2 = D1.transpose() * D2, S3 = D2.transpose() * D2;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(S3);
  if (!lu.isInvertible()) return std::nullopt;
  const Eigen::Matrix3d T = -lu.inverse() * S2.transpose();
  const Eigen::Matrix3d M0 = S1 + S2 * T;
  Eigen::Matrix3d M;  // C1^-1 M0 with the constraint matrix C1 = [0 0 2; 0 -1 0; 2 0 0]
  M.row(0) = M0.row(2) / 2.0;
  M.row(1) = -M0.row(1);
  M.row(2) = M0.row(0) / 2.0;
  Eigen::EigenSolver<Eigen::Matrix3d> eig(M);
  std::optional<Eigen::Vector3d> a1;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d v = eig.eigenvectors().col(k).real();
    if (4.0 * v(0) * v(2) - v(1) * v(1) > 0.0) a1 = v;  // the ellipse condition
  }
  if (!a1) return std::nullopt;
  const Eigen::Vector3d a2 = T * *a1;
  // Conic in normalised coordinates, then undo the normalisation: x_n = H x with H = s [I, -mean].
  Eigen::Matrix3d Cn;
  Cn << (*a1)(0), (*a1)(1) / 2, a2(0) / 2, (*a1)(1) / 2, (*a1)(2), a2(1) / 2, a2(0) / 2, a2(1) / 2, a2(2);
  Eigen::Matrix3d H;
  H << s, 0, -s * mean.x(), 0, s, -s * mean.y(), 0, 0, 1;
  Eigen::Matrix3d C = H.transpose() * Cn * H;
  return C / C.norm();
}

double sampson_distance(const Eigen::Matrix3d& C, const Eigen::Vector2d& p) {
  const Eigen::Vector3d x = p.homogeneous();
  const Eigen::Vector3d g = C * x;
  return std::abs(x.dot(g)) / (2.0 * g.head<2>().norm());
}

Eigen::Vector2d conic_centre(const Eigen::Matrix3d& C) {
  return -C.topLeftCorner<2, 2>().inverse() * C.block<2, 1>(0, 2);
}

// About its centre c the ellipse is (x - c)^T Q (x - c) = s, Q the quadratic part: along Q's eigenvectors
// its semi-axes are sqrt(s / l_i).
std::vector<Eigen::Vector2d> ellipse_points(const Eigen::Matrix3d& C, int n) {
  if (!C.allFinite()) return {};
  const Eigen::Matrix2d Q = C.topLeftCorner<2, 2>();
  const Eigen::Vector2d c = conic_centre(C);
  const double s = c.dot(Q * c) - C(2, 2);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(Q);
  const Eigen::Vector2d l = eig.eigenvalues() / s;
  if (!(l.minCoeff() > 0.0)) return {};
  const Eigen::Vector2d axes = l.cwiseInverse().cwiseSqrt();
  std::vector<Eigen::Vector2d> points;
  for (int k = 0; k < n; ++k) {
    const double t = 2.0 * std::numbers::pi * k / n;
    points.push_back(c +
                     eig.eigenvectors() * Eigen::Vector2d(axes.x() * std::cos(t), axes.y() * std::sin(t)));
  }
  return points;
}

Eigen::Vector2d pole(const Eigen::Matrix3d& C, const Eigen::Vector3d& line) {
  const Eigen::Vector3d p = C.inverse() * line;
  return p.head<2>() / p.z();
}

std::array<Eigen::Vector3d, 2> circle_plane_normals(const Eigen::Matrix3d& C_normalised) {
  // Scale the cone to eigenvalues l1 >= l2 > 0 > l3 (two of one sign: flip if they are negative).
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C_normalised);
  Eigen::Vector3d l = eig.eigenvalues();  // ascending
  Eigen::Matrix3d V = eig.eigenvectors();
  if (l(1) < 0) {  // l0 <= l1 < 0 < l2: negated, -l0 >= -l1 > 0 > -l2 is already in order
    l = -l;
  } else {  // l0 < 0 < l1 <= l2: reverse to descending
    l = l.reverse().eval();
    V = V.rowwise().reverse().eval();
  }
  // Now l(0) >= l(1) > 0 > l(2). In the eigenbasis the normals are (+-sqrt((l1-l2)/(l1-l3)), 0,
  // sqrt((l2-l3)/(l1-l3))): the e2 axis lies in the plane, where the form must equal l2 in every direction.
  const double a = std::sqrt(std::max(0.0, (l(0) - l(1)) / (l(0) - l(2))));
  const double b = std::sqrt(std::max(0.0, (l(1) - l(2)) / (l(0) - l(2))));
  return {(V * Eigen::Vector3d(a, 0, b)).normalized(), (V * Eigen::Vector3d(-a, 0, b)).normalized()};
}

}  // namespace handeye
