#include "calib/robot_model.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

namespace handeye {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Isometry3d dh(const DhJoint& j, double q_deg) {
  return Eigen::Isometry3d(dh_matrix(j.a_mm, j.alpha_deg, j.d_mm, q_deg + j.theta_offset_deg));
}

// The pose error as one vector: translation (mm) and rotation vector (rad) scaled by a length, so that a
// step weighs a millimetre and a milliradian at 1 m alike.
constexpr double kRotationScale_mm = 1000.0;
Eigen::Matrix<double, 6, 1> pose_error(const Eigen::Isometry3d& want, const Eigen::Isometry3d& have) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = want.translation() - have.translation();
  const Eigen::AngleAxisd r(want.linear() * have.linear().transpose());
  e.tail<3>() = r.angle() * r.axis() * kRotationScale_mm;
  return e;
}

// The geometric Jacobian of the flange pose (translation; rotation scaled as pose_error) per joint radian.
Eigen::Matrix<double, 6, 6> jacobian(const RobotModel& model, const Joints& q) {
  const auto frames = model.frames(q);
  const Eigen::Vector3d p = model.flange(q).translation();
  Eigen::Matrix<double, 6, 6> J;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d z = frames[i].linear().col(2), o = frames[i].translation();
    J.block<3, 1>(0, i) = z.cross(p - o);
    J.block<3, 1>(3, i) = z * kRotationScale_mm;
  }
  return J;
}

// A joint's parameters in DESIGN.md 13's order, and their names.
constexpr double DhJoint::*kFields[] = {&DhJoint::a_mm, &DhJoint::alpha_deg, &DhJoint::d_mm,
                                        &DhJoint::theta_offset_deg};
const char* const kFieldNames[] = {"a_mm", "alpha_deg", "d_mm", "theta_offset_deg"};

nlohmann::json matrix_json(const Eigen::Isometry3d& T) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return rows;
}

Result<Eigen::Isometry3d> matrix_of(const nlohmann::json& doc, const char* key, std::string_view source) {
  if (!doc.contains(key)) return Eigen::Isometry3d::Identity();
  const nlohmann::json& T = doc[key];
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const bool shaped = T.is_array() && T.size() == 4 && T[r].is_array() && T[r].size() == 4;
      if (!shaped || !T[r][c].is_number())
        return fail(ErrorKind::invalid, fmt::format("{}: {}: expected a 4x4 matrix of numbers", source, key));
      M(r, c) = T[r][c].get<double>();
    }
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
    return fail(ErrorKind::invalid, fmt::format("{}: {}: not a rigid transform", source, key));
  return Eigen::Isometry3d(M);
}

}  // namespace

std::array<Eigen::Isometry3d, 7> RobotModel::frames(const Joints& q) const {
  std::array<Eigen::Isometry3d, 7> T;
  T[0] = T_base_link0;
  for (int i = 0; i < 6; ++i) T[i + 1] = T[i] * dh(joints[i], q[i]);
  return T;
}

Eigen::Isometry3d RobotModel::flange(const Joints& q) const {
  return frames(q)[6] * T_link6_flange;
}

std::string parameter_name(int index) {
  return fmt::format("j{}.{}", index / 4 + 1, kFieldNames[index % 4]);
}

double& parameter(RobotModel& model, int index) {
  return model.joints[index / 4].*kFields[index % 4];
}

double parameter(const RobotModel& model, int index) {
  return model.joints[index / 4].*kFields[index % 4];
}

// Damped Newton (Levenberg-Marquardt) on the joints: from the seed, steps limited to 20 deg so that the
// solution found is the one the arm reaches without changing its configuration.
Result<Joints> inverse_kinematics(const RobotModel& model, const Eigen::Isometry3d& T_base_flange,
                                  const Joints& seed) {
  constexpr double kMaxStep = 20.0 * kDeg, kDone_mm = 1e-9;
  Joints q = seed;
  double lambda = 1e-3;
  Eigen::Matrix<double, 6, 1> e = pose_error(T_base_flange, model.flange(q));
  for (int it = 0; it < 200 && e.norm() > kDone_mm; ++it) {
    const Eigen::Matrix<double, 6, 6> J = jacobian(model, q);
    const Eigen::Matrix<double, 6, 6> A = J.transpose() * J;
    Eigen::Matrix<double, 6, 1> dq = (A + lambda * Eigen::Matrix<double, 6, 6>(A.diagonal().asDiagonal()) +
                                      1e-9 * Eigen::Matrix<double, 6, 6>::Identity())
                                         .ldlt()
                                         .solve(J.transpose() * e);
    if (const double largest = dq.cwiseAbs().maxCoeff(); largest > kMaxStep) dq *= kMaxStep / largest;
    Joints next = q;
    for (int i = 0; i < 6; ++i) next[i] += dq[i] / kDeg;
    const Eigen::Matrix<double, 6, 1> e_next = pose_error(T_base_flange, model.flange(next));
    if (e_next.norm() < e.norm()) {
      q = next;
      e = e_next;
      lambda = std::max(lambda / 10.0, 1e-12);
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  if (e.norm() > 1e-6)
    return fail(ErrorKind::unavailable,
                fmt::format("no joints reach the flange pose ({:.3f}, {:.3f}, {:.3f}) mm: out of reach or "
                            "at a singularity ({:.3f} mm and {:.4f} deg from it at best)",
                            T_base_flange.translation().x(), T_base_flange.translation().y(),
                            T_base_flange.translation().z(), e.head<3>().norm(),
                            e.tail<3>().norm() / kRotationScale_mm / kDeg));
  return q;
}

PoseDifference pose_difference(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return {(a.translation() - b.translation()).norm(),
          Eigen::AngleAxisd(a.linear() * b.linear().transpose()).angle() / kDeg};
}

nlohmann::json robot_model_json(const RobotModel& model) {
  nlohmann::json joints = nlohmann::json::array();
  for (const DhJoint& j : model.joints)
    joints.push_back({{"a_mm", j.a_mm},
                      {"alpha_deg", j.alpha_deg},
                      {"d_mm", j.d_mm},
                      {"theta_offset_deg", j.theta_offset_deg}});
  return {{"format", kRobotFormat},
          {"convention", "dh"},
          {"joints", joints},
          {"T_base_link0", matrix_json(model.T_base_link0)},
          {"T_link6_flange", matrix_json(model.T_link6_flange)}};
}

Result<RobotModel> robot_model_of(const nlohmann::json& doc, std::string_view source) {
  const auto bad = [&](const std::string& field, std::string_view expected) {
    return fail(ErrorKind::invalid, fmt::format("{}: {}: expected {}", source, field, expected));
  };
  if (!doc.is_object() || doc.value("format", "") != kRobotFormat)
    return bad("format", fmt::format("\"{}\"", kRobotFormat));
  if (doc.value("convention", "") != "dh") return bad("convention", "\"dh\" (standard Denavit-Hartenberg)");
  const nlohmann::json& joints = doc.contains("joints") ? doc["joints"] : nlohmann::json();
  if (!joints.is_array() || joints.size() != 6) return bad("joints", "an array of 6 joints");
  RobotModel model;
  for (int i = 0; i < kRobotParameters; ++i) {
    const nlohmann::json& joint = joints[i / 4];
    const char* key = kFieldNames[i % 4];
    if (!joint.is_object() || !joint.contains(key) || !joint[key].is_number() ||
        !std::isfinite(joint[key].get<double>()))
      return bad(fmt::format("joints[{}].{}", i / 4, key), "a finite number");
    parameter(model, i) = joint[key].get<double>();
  }
  auto base = matrix_of(doc, "T_base_link0", source);
  if (!base) return std::unexpected(base.error());
  auto tool = matrix_of(doc, "T_link6_flange", source);
  if (!tool) return std::unexpected(tool.error());
  model.T_base_link0 = *base;
  model.T_link6_flange = *tool;
  return model;
}

Result<RobotModel> parse_robot_model(std::string_view text, std::string_view source) {
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  if (doc.is_discarded()) return fail(ErrorKind::invalid, fmt::format("{}: not JSON", source));
  return robot_model_of(doc, source);
}

}  // namespace handeye
