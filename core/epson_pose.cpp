#include "core/epson_pose.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <numbers>

#include "core/parse_number.hpp"

namespace handeye {
namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

double deg(double rad) {
  return wrap_deg(rad / kRadPerDeg);
}

}  // namespace

std::optional<EpsonPose> parse_epson_pose(std::string_view text) {
  constexpr std::string_view kSeparators = " ,\t";
  std::array<double, 6> v{};
  size_t pos = 0;
  for (double& x : v) {
    const size_t start = std::min(text.find_first_not_of(kSeparators, pos), text.size());
    pos = std::min(text.find_first_of(kSeparators, start), text.size());
    const std::optional<double> number = parse_number<double>(text.substr(start, pos - start));
    if (!number || !std::isfinite(*number)) return std::nullopt;
    x = *number;
  }
  if (text.find_first_not_of(kSeparators, pos) != std::string_view::npos) return std::nullopt;
  return EpsonPose{v[0], v[1], v[2], v[3], v[4], v[5]};
}

double wrap_deg(double angle_deg) {
  double a = std::remainder(angle_deg, 360.0);  // in [-180, 180]
  return a == -180.0 ? 180.0 : a;
}

Eigen::Isometry3d EpsonPose::to_isometry() const {
  using Eigen::AngleAxisd;
  using Eigen::Vector3d;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      (AngleAxisd(u_deg * kRadPerDeg, Vector3d::UnitZ()) * AngleAxisd(v_deg * kRadPerDeg, Vector3d::UnitY()) *
       AngleAxisd(w_deg * kRadPerDeg, Vector3d::UnitX()))
          .toRotationMatrix();
  T.translation() = Vector3d(x_mm, y_mm, z_mm);
  return T;
}

EpsonPose EpsonPose::from_isometry(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d& R = T.linear();
  assert((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6 && "not a rotation");
  // First column is (cU cV, sU cV, -sV). U from its direction in the XY plane (0 at the lock), V from the
  // column itself; W from what remains once U and V are undone, Rx(W) = Ry(-V) Rz(-U) R. Taking W from the
  // remainder, rather than from a third independent atan2, keeps the round trip exact near the lock.
  const double cv = std::hypot(R(0, 0), R(1, 0));
  const double u = cv < 1e-12 ? 0.0 : std::atan2(R(1, 0), R(0, 0));
  const double v = std::atan2(-R(2, 0), R(0, 0) * std::cos(u) + R(1, 0) * std::sin(u));
  const Eigen::Matrix3d Rx =
      (Eigen::AngleAxisd(-v, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(-u, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix() *
      R;
  const double w = std::atan2(Rx(2, 1), Rx(1, 1));
  const Eigen::Vector3d p = T.translation();
  return EpsonPose{p.x(), p.y(), p.z(), deg(u), deg(v), deg(w)};
}

}  // namespace handeye
