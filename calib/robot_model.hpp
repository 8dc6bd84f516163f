#pragma once
// A 6-axis arm's geometry (DESIGN.md 13): standard Denavit-Hartenberg parameters per joint, its forward
// kinematics, its inverse kinematics by damped Newton steps from a seed, and the model document
// (handeye-robot/1). The controller reports the flange pose its NOMINAL model gives the joints; the flange
// stands where the TRUE model puts them. Pure.
//
// T_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i), q_i in degrees as the controller reports it;
// T_base_flange = T_base_link0 T_1 ... T_6 T_link6_flange.

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "core/error.hpp"
#include "core/joints.hpp"

namespace handeye {

inline constexpr std::string_view kRobotFormat = "handeye-robot/1";

struct DhJoint {
  double a_mm = 0.0;
  double alpha_deg = 0.0;
  double d_mm = 0.0;
  double theta_offset_deg = 0.0;
};

struct RobotModel {
  std::array<DhJoint, 6> joints{};
  Eigen::Isometry3d T_base_link0 = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_link6_flange = Eigen::Isometry3d::Identity();

  Eigen::Isometry3d flange(const Joints& q) const;
  // The frames T_base_link0 T_1 ... T_i for i = 0..6 (frame i is joint i+1's: its z is that joint's axis).
  std::array<Eigen::Isometry3d, 7> frames(const Joints& q) const;
};

// One joint's transform, Rz(theta) Tz(d) Tx(a) Rx(alpha), angles in degrees, for any scalar (Ceres' Jets
// in the robot calibration).
template <typename T>
Eigen::Matrix<T, 4, 4> dh_matrix(const T& a_mm, const T& alpha_deg, const T& d_mm, const T& theta_deg) {
  using std::cos, std::sin;
  const T deg = T(3.14159265358979323846 / 180.0);
  const T ct = cos(theta_deg * deg), st = sin(theta_deg * deg), ca = cos(alpha_deg * deg),
          sa = sin(alpha_deg * deg);
  Eigen::Matrix<T, 4, 4> M;
  M << ct, -st * ca, st * sa, a_mm * ct, st, ct * ca, -ct * sa, a_mm * st, T(0), sa, ca, d_mm, T(0), T(0),
      T(0), T(1);
  return M;
}

// T_base_flange of the model with its 24 parameters moved by delta (parameter() order and units), for any
// scalar.
template <typename T>
Eigen::Matrix<T, 4, 4> flange_matrix(const RobotModel& model, const T* delta, const Joints& q) {
  Eigen::Matrix<T, 4, 4> F = model.T_base_link0.matrix().template cast<T>();
  for (int i = 0; i < 6; ++i) {
    const DhJoint& j = model.joints[i];
    F = F * dh_matrix<T>(T(j.a_mm) + delta[4 * i], T(j.alpha_deg) + delta[4 * i + 1],
                         T(j.d_mm) + delta[4 * i + 2], T(q[i] + j.theta_offset_deg) + delta[4 * i + 3]);
  }
  return F * model.T_link6_flange.matrix().template cast<T>();
}

// The 24 kinematic parameters in one order, named as DESIGN.md 13 names them: j<i>.a_mm, j<i>.alpha_deg,
// j<i>.d_mm, j<i>.theta_offset_deg for i = 1..6.
inline constexpr int kRobotParameters = 24;
std::string parameter_name(int index);
double& parameter(RobotModel& model, int index);
double parameter(const RobotModel& model, int index);

// The joints that put the flange at T_base_flange, starting from `seed` (the arm's joints now: the
// solution nearest it, as a controller's move keeps its configuration). Unavailable when the pose is out
// of reach or at a singularity the steps cannot leave (the pose and the remaining miss named).
Result<Joints> inverse_kinematics(const RobotModel& model, const Eigen::Isometry3d& T_base_flange,
                                  const Joints& seed);

// The translation (mm) and rotation (deg) between two poses.
struct PoseDifference {
  double translation_mm = 0.0;
  double rotation_deg = 0.0;
};
PoseDifference pose_difference(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

// The model document. Parsing fails (invalid) naming `source` and the field.
nlohmann::json robot_model_json(const RobotModel& model);
Result<RobotModel> robot_model_of(const nlohmann::json& document, std::string_view source);
Result<RobotModel> parse_robot_model(std::string_view text, std::string_view source);

}  // namespace handeye
