// The simulated cell without the test's help: the controller moves the flange, the camera's view follows
// the pose and the laser's coil, and the real drivers see a physically consistent scene. And `handeye
// sim` as a process from a world file, as the daemon's tests and the demo use it.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "calib/capture.hpp"
#include "calib/pose_plan.hpp"
#include "drivers/camera/aravis_camera.hpp"
#include "drivers/epson/epson_robot.hpp"
#include "drivers/laser/modbus_laser.hpp"
#include "sim/sim_devices.hpp"
#include "tests/support/process.hpp"
#include "tests/support/test_paths.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

// The circle centre in the sensor frame with the flange exactly at T_base_flange: from the world's truth
// alone, not from the renderer.
Eigen::Vector3d true_centre(const SimWorld& w, const Eigen::Isometry3d& T_base_flange) {
  return (T_base_flange * w.T_flange_sensor).inverse() * w.T_base_target.translation();
}

TEST(SimDevices, TheCameraSeesWhatThePoseAndTheLaserMake) {
  SimDevicesOptions o;
  o.camera_address = "127.0.0.1";
  o.robot.speed_mm_s = 5000.0;
  o.robot.speed_deg_s = 5000.0;
  auto sim = SimDevices::start(o);
  ASSERT_TRUE(sim) << sim.error().message;
  const SimWorld& world = (*sim)->world();

  EpsonConfig rc;
  rc.remote_port = (*sim)->robot().remote_port();
  rc.server_port = (*sim)->robot().server_port();
  EpsonRobot robot(rc);
  ModbusLaserConfig lc;
  lc.port = (*sim)->laser().port();
  ModbusLaser laser(lc);
  AravisCameraConfig cc;
  cc.id = o.camera_address;
  cc.settings.width = world.sensor.image_width;
  cc.settings.height = world.sensor.image_height;
  AravisCamera camera(cc);
  ASSERT_TRUE(robot.connect());
  ASSERT_TRUE(camera.open());
  const CapturePipeline pipeline(world.sensor, world.target, {});

  PosePlanOptions po;
  po.poses = 6;
  const auto plan = plan_poses(world.T_base_target, world.T_flange_sensor, world.target, po, &world.sensor);
  for (const int k : {1, 4}) {
    const int renders = (*sim)->renders();
    // The view is rendered before the move is acknowledged: seconds under the sanitizers.
    auto moved = robot.move_to(plan[k].flange, 120s);
    ASSERT_TRUE(moved) << moved.error().message;
    EXPECT_EQ((*sim)->renders(), renders + 1);
    auto grab = [&](bool on) {
      EXPECT_TRUE(laser.set(on));
      auto f = camera.grab(2000ms);
      EXPECT_TRUE(f) << (f ? "" : f.error().message);
      return f ? f->image : cv::Mat();
    };
    const cv::Mat on = grab(true), off = grab(false);
    const CaptureMeasurement m = pipeline.measure(on, off);
    ASSERT_TRUE(m.accepted()) << "pose " << k << ": " << m.reason;
    // Where the flange stands, not where the controller says it does: the arm errs (DESIGN.md 13).
    EXPECT_LT((m.p_sensor - true_centre(world, (*sim)->robot().flange())).norm(), 0.03) << "pose " << k;
    EXPECT_GT((m.p_sensor - true_centre(world, (*sim)->robot().pose().to_isometry())).norm(), 0.03)
        << "pose " << k << ": the reported pose is the truth, as if the arm had no kinematic error";
    // The laser-off frame really has no stripe: with both frames off, the pipeline finds no line.
    EXPECT_FALSE(pipeline.measure(off, off).accepted());
  }
}

std::map<std::string, std::string> read_endpoints(testing::ChildProcess& sim) {
  std::map<std::string, std::string> endpoints;
  while (auto line = sim.read_line(20s)) {
    if (*line == "ready") break;
    std::istringstream in(*line);
    std::string name, where;
    in >> name >> where;
    endpoints[name] = where;
  }
  return endpoints;
}

std::uint16_t port_of(const std::string& endpoint) {
  return static_cast<std::uint16_t>(std::stoi(endpoint.substr(endpoint.rfind(':') + 1)));
}

class HandeyeSim : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("handeye_sim_" + std::to_string(::getpid()) +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  }
  fs::path dir_;
};

TEST_F(HandeyeSim, ServesTheWorldOfItsFileUntilStopped) {
  const std::string world = write("world.toml", R"(# a world on free ports
[robot]
remote_port = 0
server_port = 0
start = [10.0, 420.0, 480.0, 5.0, 0.0, 180.0]
[laser]
port = 0
[camera]
address = "127.0.0.1"
[noise]
robot_mm = 0.0
robot_deg = 0.0
)");
  testing::ChildProcess sim(
      {testing::kBin + "/handeye", "sim", "--world", world, "--truth", (dir_ / "truth.json").string()});
  ASSERT_TRUE(sim.started());
  const auto endpoints = read_endpoints(sim);
  ASSERT_EQ(endpoints.size(), 4u);
  EXPECT_EQ(endpoints.at("camera.gige"), "127.0.0.1:3956");
  EXPECT_TRUE(fs::exists(dir_ / "truth.json"));

  EpsonConfig rc;
  rc.remote_port = port_of(endpoints.at("robot.remote"));
  rc.server_port = port_of(endpoints.at("robot.server"));
  EpsonRobot robot(rc);
  ASSERT_TRUE(robot.connect());
  auto pose = robot.flange_pose();
  ASSERT_TRUE(pose) << pose.error().message;
  EXPECT_NEAR(pose->pose.x_mm, 10.0, 1e-3);
  EXPECT_NEAR(pose->pose.u_deg, 5.0, 1e-3);
  ModbusLaserConfig lc;
  lc.port = port_of(endpoints.at("laser.modbus"));
  ModbusLaser laser(lc);
  ASSERT_TRUE(laser.set(true));
  EXPECT_EQ(laser.state().value_or(false), true);

  sim.signal(SIGTERM);
  const auto status = sim.wait(10s);
  ASSERT_TRUE(status);
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0);
}

TEST_F(HandeyeSim, ABadWorldFileNamesLineKeyAndWhatWasExpected) {
  const std::string world = write("world.toml", "[robot]\nspeed_mm_s = \"fast\"\nsped_deg_s = 10\n");
  testing::ChildProcess sim({testing::kBin + "/handeye", "sim", "--world", world},
                            (dir_ / "err.txt").string());
  const auto status = sim.wait(20s);
  ASSERT_TRUE(status);
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 1);
  std::ifstream in(dir_ / "err.txt");
  const std::string err((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(err.find("world.toml:2:14: robot.speed_mm_s: expected a number, got a string"), std::string::npos)
      << err;
  EXPECT_NE(err.find("world.toml:3:14: unknown key \"robot.sped_deg_s\""), std::string::npos) << err;
}

}  // namespace
}  // namespace handeye
