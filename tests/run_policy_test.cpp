// A run's life and policy against hand-written truth: the transition table written out again, the words
// STATUS and RUNS use, the approach check, re-centring geometry and the validation limits.

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <utility>

#include "calib/run_policy.hpp"
#include "calib/run_state.hpp"

namespace handeye {
namespace {

using S = RunState;
using E = RunEvent;

constexpr S kStates[] = {S::manual, S::running, S::solving,     S::done,  S::failed,
                         S::error,  S::aborted, S::interrupted, S::broken};
constexpr E kEvents[] = {E::capture, E::poses_done, E::solve, E::accepted, E::rejected,
                         E::fault,   E::abort,      E::stop,  E::resume};

// The allowed transitions, as PROTOCOL.md describes them; every other pair is refused.
const std::map<std::pair<S, E>, S> kExpected = {
    {{S::running, E::poses_done}, S::solving}, {{S::running, E::fault}, S::error},
    {{S::running, E::abort}, S::aborted},      {{S::running, E::stop}, S::interrupted},
    {{S::solving, E::accepted}, S::done},      {{S::solving, E::rejected}, S::failed},
    {{S::solving, E::fault}, S::error},        {{S::solving, E::stop}, S::interrupted},
    {{S::manual, E::capture}, S::manual},      {{S::done, E::capture}, S::manual},
    {{S::failed, E::capture}, S::manual},      {{S::error, E::capture}, S::manual},
    {{S::manual, E::solve}, S::solving},       {{S::done, E::solve}, S::solving},
    {{S::failed, E::solve}, S::solving},       {{S::error, E::solve}, S::solving},
    {{S::aborted, E::solve}, S::solving},      {{S::interrupted, E::solve}, S::solving},
    {{S::error, E::resume}, S::running},       {{S::aborted, E::resume}, S::running},
    {{S::interrupted, E::resume}, S::running}, {{S::failed, E::resume}, S::running},
};

TEST(RunState, EveryTransitionIsTheDocumentedOne) {
  for (S s : kStates)
    for (E e : kEvents) {
      const auto it = kExpected.find({s, e});
      const auto got = next_state(s, e);
      if (it == kExpected.end())
        EXPECT_FALSE(got) << to_string(s) << " + event " << static_cast<int>(e);
      else
        EXPECT_EQ(got, it->second) << to_string(s) << " + event " << static_cast<int>(e);
    }
}

TEST(RunState, NothingLeavesARunningRunButItsEndAndNothingResumesAFinishedOne) {
  EXPECT_FALSE(next_state(S::running, E::capture));
  EXPECT_FALSE(next_state(S::running, E::solve));
  EXPECT_FALSE(next_state(S::running, E::resume));
  EXPECT_FALSE(next_state(S::done, E::resume));
  EXPECT_FALSE(next_state(S::manual, E::resume));
}

TEST(RunState, WordsOnDiskRoundTripAndStatusUsesTheProtocolsSix) {
  for (S s : kStates) EXPECT_EQ(parse_run_state(to_string(s)), s);
  EXPECT_FALSE(parse_run_state("Running"));
  EXPECT_FALSE(parse_run_state(""));
  EXPECT_EQ(status_word(std::nullopt), "idle");
  EXPECT_EQ(status_word(S::manual), "idle");
  EXPECT_EQ(status_word(S::interrupted), "idle");
  EXPECT_EQ(status_word(S::broken), "error");  // unreadable: nothing to resume or solve
  EXPECT_EQ(status_word(S::failed), "done");   // solved, not accepted
  EXPECT_EQ(status_word(S::running), "running");
  EXPECT_EQ(status_word(S::solving), "solving");
  EXPECT_EQ(status_word(S::done), "done");
  EXPECT_EQ(status_word(S::error), "error");
  EXPECT_EQ(status_word(S::aborted), "aborted");
}

TEST(RunPolicy, ApproachIsMeasuredBetweenFlangePositions) {
  const EpsonPose taught{400, 0, 300, 0, 0, 180};
  EXPECT_TRUE(check_approach({400, 249.9, 300, 90, 10, 170}, taught, 250.0));  // orientation is free
  auto far = check_approach({400, 150, 500, 0, 0, 180}, taught, 250.0);        // 250.0 mm: 150, 200
  EXPECT_TRUE(far);
  far = check_approach({400, 150, 501, 0, 0, 180}, taught, 250.0);
  ASSERT_FALSE(far);
  EXPECT_EQ(far.error().kind, ErrorKind::refused);
  EXPECT_NE(far.error().message.find("251 mm"), std::string::npos) << far.error().message;
  EXPECT_FALSE(check_approach({NAN, 0, 300, 0, 0, 180}, taught, 250.0));
}

TEST(RunPolicy, ReCentringPutsTheMeasuredCentreOnTheLaserPlane) {
  // X turned and shifted; the flange anywhere. The centre was measured 1.7 mm off the plane.
  const Eigen::Isometry3d X =
      Eigen::Translation3d(5, -3, 330) * Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized());
  const EpsonPose flange{350, 20, 410, 30, -5, 175};
  CaptureMeasurement m;
  m.p_sensor = {4.0, 1.7, 82.0};
  m.reject(Rejection::miss, "the laser misses the centre by 1.70 mm");
  const RecentreOptions options{2, X};
  const auto moved = recentred_pose(flange, m, 0, options);
  ASSERT_TRUE(moved);
  // The same base point, seen from the new pose: y_L = 0, x_L and z_L as before.
  const Eigen::Vector3d p_base = flange.to_isometry() * X * m.p_sensor;
  const Eigen::Vector3d p_new = (moved->to_isometry() * X).inverse() * p_base;
  EXPECT_NEAR(p_new.y(), 0.0, 1e-9);
  EXPECT_NEAR(p_new.x(), 4.0, 1e-9);
  EXPECT_NEAR(p_new.z(), 82.0, 1e-9);
  EXPECT_FALSE(recentred_pose(flange, m, 2, options)) << "at most `nudges` retakes";
  m.reject(Rejection::no_circle, "no circle");
  EXPECT_FALSE(recentred_pose(flange, m, 0, options)) << "only a miss is re-centred";
  CaptureMeasurement accepted;
  accepted.p_sensor = {0, 0.2, 80};
  EXPECT_FALSE(recentred_pose(flange, accepted, 0, options));
}

TEST(RunPolicy, ValidationNamesEachLimitAndRefusesNotANumber) {
  SolveReport r;
  r.K_mm = 0.1;
  r.std_translation_mm = {0.01, 0.02, 0.03};
  r.std_rotation_deg = {0.01, 0.01, 0.01};
  r.captures.resize(12);
  for (auto& c : r.captures) c.used = true;
  const ValidationLimits limits;
  EXPECT_TRUE(validation_problems(r, limits).empty());
  r.K_mm = NAN;
  r.std_rotation_deg.x() = 0.3;
  r.captures.resize(9);
  const auto problems = validation_problems(r, limits);
  ASSERT_EQ(problems.size(), 3u);
  EXPECT_NE(problems[0].find("9 captures used, at least 10"), std::string::npos);
  EXPECT_NE(problems[1].find("K = nan"), std::string::npos);
  EXPECT_NE(problems[2].find("rotation std 0.3000 deg"), std::string::npos);
}

// A verification passes on K alone; NaN (not measured) never passes.
TEST(Validation, AVerificationPassesOnItsK) {
  VerifyReport r;
  r.K_mm = 0.2;
  EXPECT_TRUE(verification_problems(r, {}).empty());
  r.K_mm = NAN;
  ASSERT_EQ(verification_problems(r, {}).size(), 1u);
  EXPECT_EQ(verification_problems(r, {})[0], "K = nan mm exceeds 0.5 mm");
}

// Worked by hand: the flange at (100, 200, 500) looking down (W = 180), the sensor 300 mm out along the
// flange's z; the target mid-range (80 mm) further along the sensor's z, its normal back at the sensor.
TEST(Placement, ATaughtPosePutsTheTargetOnTheLaserLineAtMidRange) {
  const EpsonPose taught{100, 200, 500, 0, 0, 180};
  const Eigen::Isometry3d X(Eigen::Translation3d(0, 0, 300));
  const Eigen::Isometry3d T = target_placement(std::nullopt, taught, X, 80.0);
  EXPECT_NEAR((T.translation() - Eigen::Vector3d(100, 200, 120)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((T.linear().col(2) - Eigen::Vector3d(0, 0, 1)).norm(), 0.0, 1e-9);  // z_G up, at the sensor
  EXPECT_NEAR((T.linear().col(0) - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-9);  // x_G along x_L
  const EpsonPose configured{1, 2, 3, 0, 0, 0};
  EXPECT_NEAR((target_placement(configured, taught, X, 80.0).translation() - Eigen::Vector3d(1, 2, 3)).norm(),
              0.0, 1e-12);
}

}  // namespace
}  // namespace handeye
