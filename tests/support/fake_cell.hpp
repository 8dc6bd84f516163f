#pragma once
// A fake cell for the daemon's core in-process (the run engine, the calibrator, the service's worker): a
// robot that stands where it is told, a laser that is on or off, and a camera that renders the simulated
// world's view (the target it faces) at the robot's true pose and the laser's state at the grab. No
// sockets. The counters are atomic: the service's device worker drives the devices while a test watches.

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <thread>

#include "daemon/config.hpp"
#include "daemon/run_engine.hpp"
#include "daemon/run_store.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_devices.hpp"
#include "sim/sim_world.hpp"

namespace handeye::testing {

// What the fake devices share: the world, where the robot stands, the laser, and the faults to inject.
struct FakeCell {
  SimWorld world = default_sim_world();
  SceneRenderer renderer{world.sensor};
  EpsonPose pose;
  std::atomic<bool> laser_on = false;
  std::atomic<int> switches = 0;  // laser set() calls
  int moves = 0;
  std::atomic<int> grabs = 0;
  int fail_move = -1;  // this move (0-based) fails, as an e-stop would
  std::atomic<bool> camera_times_out = false;
  bool reports_joints = true;  // false: a pose server older than the joints
  // The camera renders a view once and gives it again while the pose and the laser stay, as the simulated
  // camera does (it renders on the robot's arrival): frames come as fast as they are asked for.
  bool reuse_views = false;
  // How long a move takes, and the laser's settle time after a switch (both none by default).
  std::chrono::milliseconds move_time{0}, laser_settle{0};
  std::function<void()> on_grab = [] {};
  std::mt19937_64 rng{7};
};

class FakeRobot final : public Robot {
 public:
  explicit FakeRobot(FakeCell& cell) : cell_(cell) {}
  Result<void> connect() override { return {}; }
  Result<RobotStatus> status() override {
    return RobotStatus{.ready = true, .running = true, .motors_on = true};
  }
  // As a real controller reports it: within its repeatability of where it stands, and the joints (J1 here
  // the number of moves so far, to tell the readings apart).
  Result<FlangeReading> flange_pose() override {
    FlangeReading reading{EpsonPose::from_isometry(reported_pose(
        cell_.pose.to_isometry(), cell_.world.robot_noise_mm, cell_.world.robot_noise_deg, cell_.rng))};
    if (cell_.reports_joints) reading.joints = Joints{static_cast<double>(cell_.moves), -30, 60, 0, 45, 90};
    return reading;
  }
  Result<void> move_to(const EpsonPose& target, std::chrono::milliseconds) override {
    if (cell_.moves++ == cell_.fail_move) return fail(ErrorKind::device, "emergency stop");
    std::this_thread::sleep_for(cell_.move_time);
    cell_.pose = target;
    return {};
  }
  Result<void> stop() override { return {}; }
  Result<void> keep_alive() override { return {}; }

 private:
  FakeCell& cell_;
};

class FakeLaser final : public Laser {
 public:
  explicit FakeLaser(FakeCell& cell) : cell_(cell) {}
  Result<void> set(bool on) override {
    ++cell_.switches;
    cell_.laser_on = on;
    return {};
  }
  Result<bool> state() override { return cell_.laser_on.load(); }
  std::chrono::milliseconds settle_time() const override { return cell_.laser_settle; }

 private:
  FakeCell& cell_;
};

class FakeCamera final : public Camera {
 public:
  explicit FakeCamera(FakeCell& cell) : cell_(cell) {}
  Result<void> open() override { return {}; }
  Result<void> set_exposure_us(double) override { return {}; }
  Result<void> set_gain(double) override { return {}; }
  Result<Frame> grab(std::chrono::milliseconds) override {
    cell_.on_grab();
    if (cell_.camera_times_out) return fail(ErrorKind::timeout, "camera: no frame within 2000 ms");
    const int grab = cell_.grabs++;
    const View now{cell_.pose.to_isometry().matrix(), cell_.laser_on};
    if (!cell_.reuse_views || !last_ || last_->pose != now.pose || last_->laser_on != now.laser_on) {
      last_ = now;
      last_->image =
          render_view(cell_.world, cell_.renderer, cell_.pose.to_isometry(), now.laser_on, 1000 + grab);
    }
    Frame f;
    f.image = last_->image;
    f.frame_id = static_cast<std::uint64_t>(grab) + 1;
    return f;
  }
  CameraInfo info() const override { return {}; }

 private:
  struct View {
    Eigen::Matrix4d pose;
    bool laser_on = false;
    cv::Mat image = {};
  };
  FakeCell& cell_;
  std::optional<View> last_;
};

// A test of the daemon's core on a fake cell: a store of its own, and a configuration for the world with
// the robot at the circle's taught pose.
class FakeCellTest : public ::testing::Test {
 protected:
  static std::filesystem::path test_dir() {
    return std::filesystem::temp_directory_path() /
           ("fake_cell_" + std::to_string(::getpid()) +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void SetUp() override {
    std::filesystem::remove_all(dir_);
    ASSERT_TRUE(store_.open());
    config_.sensor = cell_.world.sensor;
    config_.target = cell_.world.target;
    config_.run.taught_pose = SimDevices::taught_pose(cell_.world);
    config_.run.nominal_X = cell_.world.T_flange_sensor;
    config_.run.settle = std::chrono::milliseconds(0);
    config_.run.plan.poses = 10;
    config_.run.limits.min_used = 8;
    cell_.pose = config_.run.taught_pose;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  Devices devices() {
    return {std::make_unique<FakeRobot>(cell_), std::make_unique<FakeLaser>(cell_),
            std::make_unique<FakeCamera>(cell_)};
  }

  FakeCell cell_;
  std::filesystem::path dir_ = test_dir();
  RunStore store_{dir_};
  DaemonConfig config_;
};

}  // namespace handeye::testing
