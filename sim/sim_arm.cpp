#include "sim/sim_arm.hpp"

#include "sim/sim_world.hpp"

namespace handeye {

RobotModel default_arm_model() {
  RobotModel m;
  m.joints = {DhJoint{100.0, -90.0, 320.0, 0.0}, DhJoint{400.0, 0.0, 0.0, -90.0},
              DhJoint{0.0, -90.0, 0.0, 0.0},     DhJoint{0.0, 90.0, 400.0, 0.0},
              DhJoint{0.0, -90.0, 0.0, 0.0},     DhJoint{0.0, 0.0, 65.0, 0.0}};
  return m;
}

RobotModel erring_model(const RobotModel& nominal, const ArmErrors& errors) {
  if (errors.ideal) return nominal;
  std::mt19937_64 rng(errors.seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  RobotModel truth = nominal;
  // J1..J5: the last joint's constant part is X's (a sensor mounted 0.1 mm elsewhere is another X, and
  // the truth's X is where it is): no error is drawn for it.
  for (int i = 0; i < 5; ++i) {
    DhJoint& j = truth.joints[i];
    j.a_mm += errors.length_mm * unit(rng);
    j.alpha_deg += errors.alpha_deg * unit(rng);
    j.d_mm += errors.length_mm * unit(rng);
    j.theta_offset_deg += errors.theta_deg * unit(rng);
  }
  return truth;
}

SimArm::SimArm(RobotModel nominal, RobotModel truth, double noise_mm, double noise_deg, std::uint64_t seed)
    : nominal_(std::move(nominal)),
      truth_(std::move(truth)),
      noise_mm_(noise_mm),
      noise_deg_(noise_deg),
      rng_(seed) {}

ArmPose SimArm::at(const Joints& q) const {
  return {q, truth_.flange(q), EpsonPose::from_isometry(nominal_.flange(q))};
}

Result<ArmPose> SimArm::reach(const EpsonPose& commanded, const Joints& from) {
  auto q = inverse_kinematics(nominal_, commanded.to_isometry(), from);
  if (!q) return std::unexpected(q.error());
  ArmPose p = at(*q);
  p.flange = reported_pose(p.flange, noise_mm_, noise_deg_, rng_);  // repeatability: where it settles
  p.reported = commanded;  // the servo holds the joints whose nominal pose it is (to 1e-9 mm)
  return p;
}

// Elbow up, the forearm level and the flange pointing down, the arm turned towards +y (the cell's
// targets lie at y 330 to 600 mm).
Result<Joints> SimArm::home_joints(const EpsonPose& commanded) const {
  return inverse_kinematics(nominal_, commanded.to_isometry(), Joints{90.0, 0.0, 0.0, 0.0, 90.0, 0.0});
}

}  // namespace handeye
