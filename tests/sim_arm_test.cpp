// The robot model (calib/robot_model) against hand-computed kinematics, and the simulated arm (sim/sim_arm)
// against what DESIGN.md 13 asks of it: every plan of the cell reachable, and the paper's scatter of new
// circle poses measured with the true X.

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "calib/pose_plan.hpp"
#include "calib/robot_model.hpp"
#include "calib/verify.hpp"
#include "sim/sim_arm.hpp"
#include "sim/sim_devices.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

// At zero joints the default arm stands upright with the forearm along the base's x: the flange is the
// shoulder offset (100) plus forearm (400) plus wrist (65) along x, and shoulder height (320) plus upper arm
// (400) up; its z (the tool's axis) along the base's x.
TEST(RobotModel, ForwardKinematicsAsComputedByHand) {
  const RobotModel m = default_arm_model();
  const Eigen::Isometry3d T = m.flange(Joints{});
  EXPECT_LT((T.translation() - Eigen::Vector3d(565.0, 0.0, 720.0)).norm(), 1e-9);
  EXPECT_LT((T.linear().col(2) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  // Joint 1 turns all of it about the base's z; joint 6 only turns the flange about its own z.
  const Eigen::Isometry3d turned = m.flange(Joints{90.0, 0, 0, 0, 0, 0});
  EXPECT_LT((turned.translation() - Eigen::Vector3d(0.0, 565.0, 720.0)).norm(), 1e-9);
  const Eigen::Isometry3d rolled = m.flange(Joints{0, 0, 0, 0, 0, 30.0});
  EXPECT_LT((rolled.translation() - T.translation()).norm(), 1e-9);
  EXPECT_NEAR(pose_difference(rolled, T).rotation_deg, 30.0, 1e-9);
  // A zero offset is the same as the joint turned by it.
  RobotModel offset = m;
  offset.joints[1].theta_offset_deg += 5.0;
  EXPECT_LT((offset.flange(Joints{}).matrix() - m.flange(Joints{0, 5.0, 0, 0, 0, 0}).matrix()).norm(), 1e-9);
}

TEST(RobotModel, InverseKinematicsFindsTheJointsNearestTheSeed) {
  const RobotModel m = default_arm_model();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(-60.0, 60.0), nudge(-8.0, 8.0);
  for (int i = 0; i < 200; ++i) {
    Joints q{90.0 + angle(rng), angle(rng) / 2, angle(rng) / 2, angle(rng), 90.0 + angle(rng), angle(rng)};
    Joints seed = q;
    for (double& s : seed) s += nudge(rng);
    const auto found = inverse_kinematics(m, m.flange(q), seed);
    ASSERT_TRUE(found) << found.error().message;
    for (int j = 0; j < 6; ++j) EXPECT_NEAR((*found)[j], q[j], 1e-6) << "joint " << j + 1 << ", case " << i;
  }
  const auto far =
      inverse_kinematics(m, Eigen::Isometry3d(Eigen::Translation3d(0.0, 1200.0, 300.0)), Joints{});
  ASSERT_FALSE(far);
  EXPECT_EQ(far.error().kind, ErrorKind::unavailable);
  EXPECT_NE(far.error().message.find("out of reach"), std::string::npos) << far.error().message;
}

TEST(RobotModel, DocumentRoundTripAndLocatedErrors) {
  RobotModel m = erring_model(default_arm_model(), {});
  m.T_link6_flange.translation() = Eigen::Vector3d(0.0, 0.0, 1.5);
  const auto back = robot_model_of(robot_model_json(m), "m.json");
  ASSERT_TRUE(back) << back.error().message;
  for (int i = 0; i < kRobotParameters; ++i)
    EXPECT_EQ(parameter(*back, i), parameter(m, i)) << parameter_name(i);
  EXPECT_LT((back->T_link6_flange.matrix() - m.T_link6_flange.matrix()).norm(), 1e-15);
  EXPECT_EQ(parameter_name(0), "j1.a_mm");
  EXPECT_EQ(parameter_name(23), "j6.theta_offset_deg");

  nlohmann::json doc = robot_model_json(m);
  doc["joints"][2].erase("d_mm");
  auto bad = robot_model_of(doc, "m.json");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "m.json: joints[2].d_mm: expected a finite number");
  doc = robot_model_json(m);
  doc["T_base_link0"][0][0] = 2.0;
  bad = robot_model_of(doc, "m.json");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "m.json: T_base_link0: not a rigid transform");
  EXPECT_FALSE(parse_robot_model("{\"format\": \"handeye-robot/1\", \"convention\": \"mdh\"}", "m.json"));
  EXPECT_FALSE(parse_robot_model("{", "m.json"));
}

// Every plan the simulated cell runs (hand-eye, verification, sphere, sensor calibration, gauge) is
// reachable, move after move from the arm's power-on joints, in the configuration it started in.
TEST(SimArm, EveryPlanOfTheCellIsReachedWithoutAFlip) {
  const SimWorld w = default_sim_world();
  SimArm arm(default_arm_model(), erring_model(default_arm_model(), {}), 0.0, 0.0, 1);
  const auto home = arm.home_joints(SimDevices::start_pose(w));
  ASSERT_TRUE(home) << home.error().message;
  PosePlanOptions verify;
  verify.poses = 16;
  verify.first = 100;
  std::vector<std::pair<std::string, std::vector<PlannedPose>>> plans = {
      {"circle", plan_poses(w.T_base_target, w.T_flange_sensor, w.target, {}, &w.sensor)},
      {"verify", plan_poses(w.T_base_target, w.T_flange_sensor, w.target, verify, &w.sensor)},
      {"sphere", plan_sphere_poses(w.T_base_sphere, w.T_flange_sensor, w.sphere, {}, w.sensor)},
      {"board", plan_board_poses(w.T_base_board, w.T_flange_sensor, w.chessboard, {}, w.sensor)},
      {"gauge", plan_gauge_poses(w.T_base_gauge, w.T_flange_sensor, w.gauge, {})}};
  for (const auto& [name, plan] : plans) {
    Joints q = *home;
    for (size_t i = 0; i < plan.size(); ++i) {
      const auto p = arm.reach(plan[i].flange, q);
      ASSERT_TRUE(p) << name << " pose " << i << ": " << p.error().message;
      // The elbow stays up and the wrist unflipped (J3, J5 keep their sides); J4 and J6 turn freely.
      EXPECT_LT(p->joints[2], 90.0) << name << " pose " << i;
      EXPECT_GT(p->joints[4], 0.0) << name << " pose " << i;
      // The joints found put the nominal model's flange where the move was commanded.
      EXPECT_LT(pose_difference(arm.nominal().flange(p->joints), plan[i].flange.to_isometry()).translation_mm,
                1e-6);
      q = p->joints;
    }
  }
}

// The fixed point of new circle poses mapped into the base with the TRUE X and the REPORTED poses: their
// scatter K is the arm's kinematic error alone (no image, no repeatability). DESIGN.md 13: 0.15 to 0.25 mm
// with the default errors (the paper's 0.21 on its C3); over seeds of the errors, most arms fall there.
double true_x_scatter(const SimWorld& w, const ArmErrors& errors, double* absolute_mm = nullptr) {
  SimArm arm(default_arm_model(), erring_model(default_arm_model(), errors), 0.0, 0.0, 1);
  PosePlanOptions fresh;
  fresh.poses = 16;
  fresh.first = 100;
  Joints q = *arm.home_joints(SimDevices::start_pose(w));
  std::vector<Observation> obs;
  for (const PlannedPose& p : plan_poses(w.T_base_target, w.T_flange_sensor, w.target, fresh, &w.sensor)) {
    const ArmPose a = *arm.reach(p.flange, q);
    q = a.joints;
    if (absolute_mm)
      *absolute_mm =
          std::max(*absolute_mm, pose_difference(a.flange, a.reported.to_isometry()).translation_mm);
    const Eigen::Vector3d centre = (a.flange * w.T_flange_sensor).inverse() * w.T_base_target.translation();
    obs.push_back({std::to_string(obs.size()), a.reported, centre, 0});
  }
  return verify(obs, w.T_flange_sensor)->K_mm;
}

TEST(SimArm, NewCirclePosesScatterAsThePapersRobotDoes) {
  const SimWorld w = default_sim_world();
  std::vector<double> K;
  double absolute_mm = 0.0;  // the largest flange error of any pose, any arm
  for (std::uint64_t seed = 1; seed <= 20; ++seed)
    K.push_back(true_x_scatter(w, {.seed = seed}, &absolute_mm));
  std::sort(K.begin(), K.end());
  const double median = (K[9] + K[10]) / 2;
  EXPECT_GE(median, 0.15);
  EXPECT_LE(median, 0.25);
  EXPECT_LT(true_x_scatter(w, {.ideal = true}), 1e-6);
  ::testing::Test::RecordProperty("median_K_mm", std::to_string(median));
  // ISO 9283 accuracy of arms this size: 0.2 to 2 mm (DESIGN.md 13).
  EXPECT_GT(absolute_mm, 0.2);
  EXPECT_LT(absolute_mm, 2.0);
  std::printf(
      "K with the true X over 20 arms: min %.3f, median %.3f, max %.3f mm; flange error up to %.2f mm\n",
      K.front(), median, K.back(), absolute_mm);
}

}  // namespace
}  // namespace handeye
