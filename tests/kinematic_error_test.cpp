// X's stated uncertainty against its true error on arms that err as real arms do (DESIGN.md 13): the
// simulated arm's DH errors, seeded, the circle target's calibration plan, and each capture's circle centre
// where the true geometry puts it (plus the image's noise). No images: the claim under test is the
// uncertainty's, not the image pipeline's.

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "calib/pose_plan.hpp"
#include "calib/solve.hpp"
#include "sim/sim_arm.hpp"
#include "sim/sim_devices.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

constexpr double kImageNoiseMm = 0.01;  // the circle centre's scatter per axis in the sensor frame

std::vector<Observation> captures_on(const SimWorld& w, const ArmErrors& errors, std::uint64_t noise_seed) {
  SimArm arm(w.robot, erring_model(w.robot, errors), w.robot_noise_mm, w.robot_noise_deg, noise_seed);
  std::mt19937_64 rng(noise_seed + 1);  // the image's, apart from the arm's
  std::normal_distribution<double> image(0.0, kImageNoiseMm);
  Joints q = *arm.home_joints(SimDevices::start_pose(w));
  std::vector<Observation> obs;
  for (const PlannedPose& p : plan_poses(w.T_base_target, w.T_flange_sensor, w.target, {}, &w.sensor)) {
    const ArmPose a = *arm.reach(p.flange, q);
    q = a.joints;
    const Eigen::Vector3d centre = (a.flange * w.T_flange_sensor).inverse() * w.T_base_target.translation();
    obs.push_back({std::to_string(obs.size() + 1), a.reported,
                   centre + Eigen::Vector3d(image(rng), image(rng), image(rng)), 0, a.joints});
  }
  return obs;
}

struct Coverage {
  int covered = 0, runs = 0;
  double worst_ratio = 0.0;  // the largest true error over twice the std's norm
};

// Over arms: the true error of X's translation within twice the norm of its stated std, and the rotation's.
Coverage coverage(const SimWorld& w, const ArmErrors& shape, bool with_model, int arms) {
  Coverage c;
  for (int seed = 1; seed <= arms; ++seed) {
    ArmErrors e = shape;
    e.seed = static_cast<std::uint64_t>(seed);
    SolveOptions options;
    if (with_model) options.robot = w.robot;
    const auto r = solve(captures_on(w, e, 1000 + seed), options);
    EXPECT_TRUE(r) << r.error().message;
    if (!r) continue;
    const double t = (r->T_flange_sensor_rigid.translation() - w.T_flange_sensor.translation()).norm();
    const double deg = pose_difference(r->T_flange_sensor_rigid, w.T_flange_sensor).rotation_deg;
    const double ratio =
        std::max(t / (2 * r->std_translation_mm.norm()), deg / (2 * r->std_rotation_deg.norm()));
    c.covered += ratio <= 1.0;
    c.worst_ratio = std::max(c.worst_ratio, ratio);
    ++c.runs;
  }
  return c;
}

// DESIGN.md 13 and issue 21: over at least 10 arms the true error within twice the stated std's norm in at
// least 90 %. Without the model the residuals' uncertainty covers far fewer (what the issue measured: 3.3
// times too small).
TEST(KinematicError, TheStatedUncertaintyCoversTheTrueErrorOnErringArms) {
  const SimWorld w = default_sim_world();
  const Coverage honest = coverage(w, {}, true, 20);
  const Coverage plain = coverage(w, {}, false, 20);
  std::printf("X within 2 |std|: %d of %d arms with the model (worst %.2f), %d of %d without (worst %.2f)\n",
              honest.covered, honest.runs, honest.worst_ratio, plain.covered, plain.runs, plain.worst_ratio);
  EXPECT_GE(honest.covered, 18) << "of " << honest.runs;
  EXPECT_LT(plain.covered, 12) << "of " << plain.runs << ": the residuals alone were honest after all";
}

// An arm erring in another shape than the prior (lengths ten times the angles' share): still covered.
TEST(KinematicError, CoversAnArmWhoseErrorsHaveAnotherShape) {
  const SimWorld w = default_sim_world();
  const Coverage c = coverage(w, {.theta_deg = 0.005, .length_mm = 0.3, .alpha_deg = 0.005}, true, 20);
  std::printf("lengths-heavy arms: %d of %d covered (worst %.2f)\n", c.covered, c.runs, c.worst_ratio);
  EXPECT_GE(c.covered, 18) << "of " << c.runs;
}

// The ideal arm with the model: the residuals show little kinematic error, so the scale falls well below
// the erring arms' (about 1), and the true error is still covered. (The simulated cell configures an
// ideal arm without the model, so that its figures stay those of the repeatability alone.) The erring
// arm: the warning says what dominates and what to do.
TEST(KinematicError, TheIdealArmShowsLittleAndTheErringArmIsNamed) {
  const SimWorld w = default_sim_world();
  const auto obs = captures_on(w, {.ideal = true}, 7);
  SolveOptions with_model;
  with_model.robot = w.robot;
  const auto modelled = solve(obs, with_model);
  ASSERT_TRUE(modelled);
  ASSERT_TRUE(modelled->kinematic);
  EXPECT_LT(modelled->kinematic->scale, 0.5);
  EXPECT_LT((modelled->T_flange_sensor_rigid.translation() - w.T_flange_sensor.translation()).norm(),
            2 * modelled->std_translation_mm.norm());

  const auto erring = solve(captures_on(w, {}, 7), with_model);
  ASSERT_TRUE(erring);
  bool named = false;
  for (const std::string& warning : erring->warnings)
    named |= warning.find("kinematic error dominates X's uncertainty") != std::string::npos;
  EXPECT_TRUE(named);

  auto without_joints = captures_on(w, {}, 7);
  without_joints[3].joints.reset();
  const auto blind = solve(without_joints, with_model);
  ASSERT_TRUE(blind);
  EXPECT_FALSE(blind->kinematic);
  EXPECT_NE(blind->warnings.back().find("without joints"), std::string::npos) << blind->warnings.back();
}

}  // namespace
}  // namespace handeye
