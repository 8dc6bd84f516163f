// The real Aravis driver over the real GigE Vision stream path against the in-process fake camera on
// 127.0.0.1; and a whole capture from simulated devices: robot pose from the simulated Epson controller,
// laser from the simulated Modbus laser, frames rendered for them and grabbed through Aravis, then the
// image pipeline against the renderer's truth.

#include <gtest/gtest.h>

#include "calib/capture.hpp"
#include "calib/pose_plan.hpp"
#include "calib/scene_render.hpp"
#include "calib/sim_world.hpp"
#include "drivers/camera/aravis_camera.hpp"
#include "drivers/epson/epson_robot.hpp"
#include "drivers/laser/modbus_laser.hpp"
#include "drivers/sim/camera_sim.hpp"
#include "drivers/sim/epson_sim.hpp"
#include "drivers/sim/laser_sim.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;

constexpr const char* kAddress = "127.0.0.1";  // numeric: no discovery, no broadcast

TEST(AravisCamera, GrabsTheFrameTheFakeCameraServes) {
  auto sim = CameraSim::start(kAddress, "HE-TEST-1");
  ASSERT_TRUE(sim) << sim.error().message;
  cv::Mat frame(1024, 1280, CV_8UC1);
  cv::randu(frame, 0, 255);
  (*sim)->set_frame(frame);
  AravisCameraConfig c;
  c.id = kAddress;
  c.width = 1280;
  c.height = 1024;
  AravisCamera camera(c);
  auto opened = camera.open();
  ASSERT_TRUE(opened) << opened.error().message;
  EXPECT_EQ(camera.info().serial, "HE-TEST-1");
  EXPECT_EQ(camera.info().width, 1280);
  ASSERT_TRUE(camera.set_exposure_us(1500.0));
  auto grabbed = camera.grab(2000ms);
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_EQ(grabbed->format, PixelFormat::mono8);
  ASSERT_EQ(grabbed->image.size(), frame.size());
  EXPECT_EQ(cv::norm(grabbed->image, frame, cv::NORM_INF), 0.0);
  // A new frame is what the next grab returns.
  cv::Mat other(1024, 1280, CV_8UC1, cv::Scalar(42));
  (*sim)->set_frame(other);
  grabbed = camera.grab(2000ms);
  ASSERT_TRUE(grabbed);
  EXPECT_EQ(cv::norm(grabbed->image, other, cv::NORM_INF), 0.0);
}

TEST(AravisCamera, RefusesDiscoveryUnlessAllowed) {
  AravisCameraConfig c;
  c.id = "Fake-HE0001";
  AravisCamera camera(c);
  auto r = camera.open();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("discovery"), std::string::npos) << r.error().message;
}

TEST(AravisCamera, NoCameraAtTheAddressIsAnError) {
  AravisCameraConfig c;
  c.id = kAddress;  // nothing serves GigE Vision here in this test
  AravisCamera camera(c);
  auto r = camera.open();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("camera 127.0.0.1"), std::string::npos) << r.error().message;
  EXPECT_FALSE(camera.grab(200ms));
}

TEST(SimulatedDevices, OneCaptureThroughEveryRealDriver) {
  const SimWorld world = default_sim_world();
  const SceneRenderer renderer(world.sensor);
  EpsonSimOptions ro;
  ro.speed_mm_s = 5000.0;
  ro.speed_deg_s = 5000.0;
  EpsonSim controller(ro);
  LaserSim laser_sim;
  auto camera_sim = CameraSim::start(kAddress, "HE-TEST-2");
  ASSERT_TRUE(camera_sim) << camera_sim.error().message;

  EpsonConfig rc;
  rc.remote_port = controller.remote_port();
  rc.server_port = controller.server_port();
  EpsonRobot robot(rc);
  ModbusLaserConfig lc;
  lc.port = laser_sim.port();
  ModbusLaser laser(lc);
  AravisCameraConfig cc;
  cc.id = kAddress;
  cc.width = world.sensor.image_width;
  cc.height = world.sensor.image_height;
  AravisCamera camera(cc);
  ASSERT_TRUE(robot.connect());
  ASSERT_TRUE(camera.open());

  PosePlanOptions po;
  po.poses = 4;
  const auto plan = plan_poses(world.T_base_target, world.T_flange_sensor, world.target, po, &world.sensor);
  ASSERT_TRUE(robot.move_to(plan[2].flange, 5s));
  // What the camera simulator shows for the pose the controller holds, laser on and off.
  const SimCapture view = render_capture(world, renderer, controller.pose().to_isometry(), 77);
  auto grab_with_laser = [&](bool on) {
    EXPECT_TRUE(laser.set(on));
    (*camera_sim)->set_frame(laser_sim.is_on() ? view.laser_on : view.laser_off);
    auto f = camera.grab(2000ms);
    EXPECT_TRUE(f) << (f ? "" : f.error().message);
    return f ? f->image : cv::Mat();
  };
  const cv::Mat on = grab_with_laser(true), off = grab_with_laser(false);
  const CaptureMeasurement m = CapturePipeline(world.sensor, world.target, {}).measure(on, off);
  ASSERT_TRUE(m.accepted) << m.reason;
  EXPECT_LT((m.p_sensor - view.p_sensor).norm(), 0.03);
  auto pose = robot.flange_pose();
  ASSERT_TRUE(pose);
  EXPECT_LT((pose->to_isometry().translation() - plan[2].flange.to_isometry().translation()).norm(), 1e-3);
}

}  // namespace
}  // namespace handeye
