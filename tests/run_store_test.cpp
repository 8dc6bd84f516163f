// The daemon's pure-ish parts against hand-made truth: the target's pose from a taught pose, the run store's
// crash recovery, and its captures on disk.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "calib/pose_plan.hpp"
#include "daemon/config.hpp"
#include "daemon/run_store.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

namespace fs = std::filesystem;

TEST(TargetPose, FollowsFromTheTaughtPoseUnderTheNominalX) {
  const SimWorld w = default_sim_world();
  RunConfig run;
  run.nominal_X = w.T_flange_sensor;
  // Taught as the operator does: line along guide line 0 (phi = 0) through the centre at mid-range.
  run.taught_pose =
      EpsonPose::from_isometry(pose_for(w.T_base_target, w.T_flange_sensor, {0.0, 0.0, 80.0}, 0.0, 0.0, 0.0));
  const Eigen::Isometry3d T = target_pose(run);
  EXPECT_LT((T.translation() - w.T_base_target.translation()).norm(), 1e-9);
  EXPECT_LT((T.linear() - w.T_base_target.linear()).norm(), 1e-9);
  run.target_pose = EpsonPose{1.0, 2.0, 3.0, 4.0, 5.0, 6.0};  // configured: used as it is
  EXPECT_LT((target_pose(run).matrix() - run.target_pose->to_isometry().matrix()).norm(), 1e-12);
}

class RunStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("run_store_" + std::to_string(::getpid()) +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  static Frame frame(int value) {
    Frame f;
    f.image = cv::Mat(8, 10, CV_8UC1, cv::Scalar(value));
    return f;
  }
  fs::path dir_;
  SensorModel sensor_ = default_sim_world().sensor;
};

TEST_F(RunStoreTest, CapturesAreOnDiskAndARunningRunIsInterruptedAfterARestart) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  const std::vector<EpsonPose> plan{{1, 2, 3, 4, 5, 6}, {7, 8, 9, 10, 11, 12}};
  auto run = store.create({.kind = std::string(kAutoRun), .plan = plan, .sensor_run = "s1"}, {}, sensor_);
  ASSERT_TRUE(run) << run.error().message;
  ASSERT_TRUE(run->add_capture("0001", plan[0], frame(200), frame(10)));
  // The daemon dies here. A new one finds the run, its capture and its plan.
  RunStore again(dir_);
  ASSERT_TRUE(again.open());
  const auto runs = again.list();
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].state, RunState::interrupted);
  auto loaded = again.load(runs[0].id);
  ASSERT_TRUE(loaded) << loaded.error().message;
  ASSERT_EQ(loaded->record().plan.size(), 2u);
  EXPECT_DOUBLE_EQ(loaded->record().plan[1].z_mm, 9.0);
  EXPECT_EQ(loaded->record().sensor_run, "s1");
  ASSERT_EQ(loaded->index().captures.size(), 1u);
  EXPECT_TRUE(loaded->has_capture("0001"));
  EXPECT_DOUBLE_EQ(loaded->index().captures[0].pose.w_deg, 6.0);
  EXPECT_TRUE(fs::exists(loaded->path() / "images" / "0001-on.png"));
  EXPECT_TRUE(fs::exists(loaded->path() / "sensor.yaml"));
  // A capture taken again under the same id replaces the first, not doubles it; its images have names of
  // their own (the index is the commit point), and the superseded pair is gone.
  ASSERT_TRUE(loaded->add_capture("0001", plan[1], frame(1), frame(2)));
  ASSERT_EQ(loaded->index().captures.size(), 1u);
  const DatasetCapture& retaken = loaded->index().captures[0];
  EXPECT_NE(retaken.laser_on, "images/0001-on.png");
  EXPECT_TRUE(fs::exists(loaded->path() / retaken.laser_on));
  EXPECT_TRUE(fs::exists(loaded->path() / retaken.laser_off));
  EXPECT_FALSE(fs::exists(loaded->path() / "images" / "0001-on.png"));
  EXPECT_DOUBLE_EQ(retaken.pose.z_mm, 9.0);
}

TEST_F(RunStoreTest, TheActiveResultIsReplacedOnlyByAccept) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  EXPECT_FALSE(store.active_result());
  ASSERT_TRUE(store.accept({{"run", "a"}, {"K_mm", 0.05}}));
  EXPECT_EQ(store.active_result()->value("run", ""), "a");
  auto run = store.create({.kind = std::string(kManualRun)}, {}, sensor_);
  ASSERT_TRUE(run);
  ASSERT_TRUE(run->write_result({{"run", run->record().id}, {"accepted", false}}));
  EXPECT_EQ(RunStore(dir_).active_result()->value("run", ""), "a");  // a rejected result changed nothing
}

TEST_F(RunStoreTest, NoSuchRunNamesIt) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto run = store.load("20260101-000000");
  ASSERT_FALSE(run);
  EXPECT_NE(run.error().message.find("no run \"20260101-000000\""), std::string::npos) << run.error().message;
}

// A sensor run resumes only as one, and a hand-eye run only as one: each is told which command does.
TEST_F(RunStoreTest, ARunResumesOnlyUnderItsOwnKind) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto sensor_run =
      store.create({.kind = std::string(kSensorRun), .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_TRUE(sensor_run);
  ASSERT_TRUE(RunStore(dir_).open());  // a restart: the run is interrupted
  const std::string id = sensor_run->record().id;
  EXPECT_TRUE(store.load_resumable(id, kSensorRun));
  auto wrong = store.load_resumable(id, kAutoRun);
  ASSERT_FALSE(wrong);
  EXPECT_EQ(wrong.error().kind, ErrorKind::refused);
  EXPECT_NE(wrong.error().message.find("SENSOR START resume=" + id), std::string::npos)
      << wrong.error().message;
}

// The accepted sensor model is read back as written; one that cannot be read is an error, never a quiet
// fall-back to the configured model.
TEST_F(RunStoreTest, TheActiveSensorIsReadBackOrRefused) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto none = store.active_sensor();
  ASSERT_TRUE(none);
  EXPECT_FALSE(*none);
  SensorModel calibrated = sensor_;
  calibrated.camera_matrix(0, 0) = 1251.25;
  auto s1 = store.create({.kind = std::string(kSensorRun)}, {}, sensor_);
  ASSERT_TRUE(s1);
  ASSERT_TRUE(s1->write_result({{"run", s1->record().id}, {"reprojection_rms_px", 0.07}}));
  ASSERT_TRUE(store.accept_sensor(calibrated, s1->record().id));
  auto active = RunStore(dir_).active_sensor();
  ASSERT_TRUE(active && *active);
  EXPECT_DOUBLE_EQ((*active)->model.camera_matrix(0, 0), 1251.25);
  EXPECT_EQ((*active)->run, s1->record().id);  // one file names both: no second commit point
  EXPECT_EQ(store.active_sensor_result()->value("reprojection_rms_px", 0.0), 0.07);
  // A model put there by hand names no run: it is used, and has no result.
  std::ofstream(dir_ / "active-sensor.yaml") << calibrated.to_yaml();
  active = store.active_sensor();
  ASSERT_TRUE(active && *active);
  EXPECT_TRUE((*active)->run.empty());
  EXPECT_FALSE(store.active_sensor_result());
  std::ofstream(dir_ / "active-sensor.yaml") << "camera_matrix: [1, 2\n";
  auto broken = store.active_sensor();
  ASSERT_FALSE(broken);
  EXPECT_NE(broken.error().message.find("active-sensor.yaml"), std::string::npos) << broken.error().message;
}

}  // namespace
}  // namespace handeye
