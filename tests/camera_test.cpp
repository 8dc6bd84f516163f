// The real Aravis driver over the real GigE Vision stream path against the in-process fake camera on
// 127.0.0.1. (A whole capture through every driver from the simulated cell is in sim_test.)

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "drivers/camera/aravis_camera.hpp"
#include "sim/camera_sim.hpp"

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
  c.settings.width = 1280;
  c.settings.height = 1024;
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

}  // namespace
}  // namespace handeye
