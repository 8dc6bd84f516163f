// Robot calibration (calib/robot_calib) on an erring arm with known truth: chessboard views at two places,
// corners projected where the true arm puts the camera (plus the detector's noise), and the corrected
// model judged on what it did not see: circle poses at another place of the workspace.

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "calib/pose_plan.hpp"
#include "calib/robot_calib.hpp"
#include "calib/solve.hpp"
#include "calib/verify.hpp"
#include "sim/sim_arm.hpp"
#include "sim/sim_devices.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

constexpr double kCornerNoisePx = 0.1;

Eigen::Isometry3d placed(double x, double y, double z, double turn_rad) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(turn_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

Eigen::Isometry3d nudged(const Eigen::Isometry3d& T, double mm, double deg) {
  return T * Eigen::Translation3d(mm, -mm, mm / 2) *
         Eigen::AngleAxisd(deg * std::numbers::pi / 180.0, Eigen::Vector3d(1, 2, 3).normalized());
}

struct Cell {
  SimWorld w = default_sim_world();
  std::vector<Eigen::Isometry3d> boards{w.T_base_board, w.T_base_board_2};
  SimArm arm;
  Joints home;
  explicit Cell(std::uint64_t arm_seed)
      : arm(w.robot, erring_model(w.robot, {.seed = arm_seed}), w.robot_noise_mm, w.robot_noise_deg,
            arm_seed),
        home(*arm.home_joints(SimDevices::start_pose(w))) {}

  std::vector<RobotCalibView> board_views(std::uint64_t noise_seed) {
    std::mt19937_64 rng(noise_seed);
    std::normal_distribution<double> noise(0.0, kCornerNoisePx);
    BoardPlanOptions plan;
    plan.poses = 30;
    std::vector<RobotCalibView> views;
    for (int b = 0; b < 2; ++b) {
      Joints q = home;
      for (const PlannedPose& p :
           plan_board_poses(boards[b], w.T_flange_sensor, w.chessboard, plan, w.sensor)) {
        const auto a = arm.reach(p.flange, q);
        if (!a) continue;
        q = a->joints;
        const Eigen::Isometry3d camera_board =
            (a->flange * w.T_flange_sensor * w.sensor.T_camera_laser.inverse()).inverse() * boards[b];
        RobotCalibView v{std::to_string(views.size() + 1), b, a->joints, {}};
        for (const Eigen::Vector3d& c : w.chessboard.corners())
          v.corners.push_back(*w.sensor.project(camera_board * c) + Eigen::Vector2d(noise(rng), noise(rng)));
        views.push_back(std::move(v));
      }
    }
    return views;
  }

  // Circle captures at `target`: the reported pose, the joints, the centre where the true arm puts it.
  std::vector<Observation> circle(const Eigen::Isometry3d& target, int first, int poses) {
    PosePlanOptions plan;
    plan.first = first;
    plan.poses = poses;
    Joints q = home;
    std::vector<Observation> obs;
    for (const PlannedPose& p : plan_poses(target, w.T_flange_sensor, w.target, plan, &w.sensor)) {
      const ArmPose a = *arm.reach(p.flange, q);
      q = a.joints;
      const Eigen::Vector3d centre = (a.flange * w.T_flange_sensor).inverse() * target.translation();
      obs.push_back({std::to_string(obs.size() + 1), a.reported, centre, 0, a.joints});
    }
    return obs;
  }
};

// The same captures with their flange poses from a model and the joints.
std::vector<Observation> through(const RobotModel& model, std::vector<Observation> obs) {
  for (Observation& o : obs) o.pose = EpsonPose::from_isometry(model.flange(*o.joints));
  return obs;
}

TEST(RobotCalib, IdentifiesTheArmAndMeasuresBetterWhereItWasNotCalibrated) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    Cell cell(seed);
    const auto views = cell.board_views(100 + seed);
    RobotCalibStart start{nudged(cell.w.T_flange_sensor, 1.0, 0.3),
                          {nudged(cell.boards[0], 2.0, 0.5), nudged(cell.boards[1], -2.0, 0.5)}};
    const auto r = calibrate_robot(views, cell.w.chessboard, cell.w.sensor, cell.w.robot, start);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->identified.size(), 17u);
    const Eigen::VectorXd& sv = r->singular_values;
    // Plain: X from 18 circle captures at the cell's target, checked at a place 200 mm off.
    const Eigen::Isometry3d far = placed(-160.0, 520.0, 89.5, -0.4);
    const auto plain = solve(cell.circle(cell.w.T_base_target, 0, 18));
    ASSERT_TRUE(plain);
    const auto held_out = cell.circle(far, 100, 16);
    const double K_plain = verify(held_out, plain->T_flange_sensor_rigid)->K_mm;
    const double K_calibrated = verify(through(r->robot, held_out), r->T_flange_sensor)->K_mm;
    // The floor: the true model and X, the repeatability alone.
    const double K_floor = verify(through(cell.arm.truth(), held_out), cell.w.T_flange_sensor)->K_mm;
    std::printf(
        "arm %d: %zu views, rms %.3f -> %.3f px, condition %.0f; far K %.3f plain -> %.3f mm (floor %.3f)\n",
        static_cast<int>(seed), views.size(), r->rms_nominal_px, r->rms_corrected_px,
        sv(0) / sv(sv.size() - 1), K_plain, K_calibrated, K_floor);
    // The repeatability moves each view's camera by some 0.5 px (0.02 mm and 0.005 deg at 80 mm from the
    // board, 330 mm from the flange): the corrected model's residual floor; the nominal one's is several
    // times that.
    EXPECT_LT(r->rms_corrected_px, 0.8);
    EXPECT_GT(r->rms_nominal_px, 3 * r->rms_corrected_px);
    // Where it was not calibrated the corrected arm measures as the true arm would, to 0.02 mm.
    EXPECT_LT(K_calibrated, K_floor + 0.02);
    EXPECT_LT(K_calibrated, K_plain);
  }
}

// X under the corrected model against the X that model implies (its gauge, calib/robot_calib.hpp): the
// stated uncertainty of a solve after a robot calibration covers that error.
TEST(RobotCalib, AfterItTheStatedUncertaintyCoversX) {
  int covered = 0, runs = 0;
  double worst = 0.0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    Cell cell(seed);
    const auto views = cell.board_views(100 + seed);
    const auto r = calibrate_robot(views, cell.w.chessboard, cell.w.sensor, cell.w.robot,
                                   {cell.w.T_flange_sensor, cell.boards});
    ASSERT_TRUE(r) << r.error().message;
    SolveOptions options;
    options.robot = r->robot;  // as use_robot_model makes it (io/dataset_io.hpp)
    const auto captures = through(r->robot, cell.circle(cell.w.T_base_target, 0, 18));
    const auto X = solve(captures, options);
    ASSERT_TRUE(X);
    std::vector<Joints> q;
    for (const Observation& o : captures) q.push_back(*o.joints);
    for (const RobotCalibView& v : views) q.push_back(v.joints);
    const RobotGauge gauge = robot_gauge(cell.arm.truth(), r->robot, q);
    const Eigen::Isometry3d X_equivalent = gauge.flange * cell.w.T_flange_sensor;
    const double t = (X->T_flange_sensor_rigid.translation() - X_equivalent.translation()).norm();
    const double t_naive =
        (X->T_flange_sensor_rigid.translation() - cell.w.T_flange_sensor.translation()).norm();
    const double deg = pose_difference(X->T_flange_sensor_rigid, X_equivalent).rotation_deg;
    const double ratio =
        std::max(t / (2 * X->std_translation_mm.norm()), deg / (2 * X->std_rotation_deg.norm()));
    std::printf(
        "arm %d: gauge rms %.4f mm; X %.3f mm %.4f deg off its equivalent (%.3f mm off the true X), std "
        "%.3f mm %.4f deg: ratio %.2f\n",
        static_cast<int>(seed), gauge.rms_mm, t, deg, t_naive, X->std_translation_mm.norm(),
        X->std_rotation_deg.norm(), ratio);
    covered += ratio <= 1.0;
    worst = std::max(worst, ratio);
    ++runs;
  }
  std::printf("after the robot calibration X within 2 |std|: %d of %d (worst %.2f)\n", covered, runs, worst);
  EXPECT_GE(covered, 9) << "of " << runs;
}

TEST(RobotCalib, NamesWhatItHoldsAndRefusesViewsItCannotUse) {
  Cell cell(1);
  auto views = cell.board_views(5);
  RobotCalibStart start{cell.w.T_flange_sensor, {cell.boards[0]}};
  auto r = calibrate_robot(views, cell.w.chessboard, cell.w.sensor, cell.w.robot, start);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("is of board 1, which has no start pose"), std::string::npos)
      << r.error().message;
  views.resize(9);
  r = calibrate_robot(views, cell.w.chessboard, cell.w.sensor, cell.w.robot,
                      {cell.w.T_flange_sensor, cell.boards});
  ASSERT_FALSE(r);
  const std::vector<int> fixed = robot_calib_fixed_parameters();
  std::vector<std::string> names;
  for (int k : fixed) names.push_back(parameter_name(k));
  EXPECT_EQ(names, (std::vector<std::string>{"j1.d_mm", "j1.theta_offset_deg", "j3.d_mm", "j6.a_mm",
                                             "j6.alpha_deg", "j6.d_mm", "j6.theta_offset_deg"}));
}

}  // namespace
}  // namespace handeye
