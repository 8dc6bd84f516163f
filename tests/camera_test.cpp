// The real Aravis driver over the real GigE Vision stream path against the in-process fake camera on
// 127.0.0.1. (A whole capture through every driver from the simulated cell is in sim_test.)

#include <arv.h>
#include <gtest/gtest.h>

#include <atomic>
#include <opencv2/core.hpp>
#include <thread>

#include "drivers/camera/aravis_camera.hpp"
#include "sim/camera_sim.hpp"
#include "tests/support/test_paths.hpp"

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

AravisCameraConfig small(std::string trigger = "software") {
  AravisCameraConfig c;
  c.id = kAddress;
  c.settings.width = 640;
  c.settings.height = 480;
  c.trigger = std::move(trigger);
  return c;
}

cv::Mat flat(int grey) {
  return cv::Mat(480, 640, CV_8UC1, cv::Scalar(grey));
}

// Issue 20: a camera described by tests/data/genicam_no_gain_line_trigger.xml, with no gain and a hardware
// trigger only, pulsed like a trigger generator would (every 20 ms).
struct LineTriggeredCamera {
  std::unique_ptr<CameraSim> sim;
  std::atomic<bool> pulsing{true};
  std::jthread line;

  void start() {
    auto s = CameraSim::start(kAddress, "HE-LINE", testing::kTestData + "/genicam_no_gain_line_trigger.xml");
    ASSERT_TRUE(s) << s.error().message;
    sim = std::move(*s);
    sim->set_frame(flat(10));
    line = std::jthread([this](std::stop_token stop) {
      while (!stop.stop_requested()) {
        sim->pulse_line();
        std::this_thread::sleep_for(20ms);
      }
    });
  }
};

TEST(AravisCamera, ACameraWithoutGainGrabsAndSaysSoOnlyWhenGainIsConfigured) {
  LineTriggeredCamera rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  AravisCameraConfig c = small("Line1");
  {
    AravisCamera camera(c);
    auto opened = camera.open();
    ASSERT_TRUE(opened) << opened.error().message;
    EXPECT_TRUE(camera.set_gain(0.0));  // not configured: the camera's own, nothing to say
    auto grabbed = camera.grab(2000ms);
    ASSERT_TRUE(grabbed) << grabbed.error().message;
  }
  c.gain_configured = true;
  c.settings.gain = 2.0;
  AravisCamera configured(c);
  auto opened = configured.open();
  ASSERT_TRUE(opened) << opened.error().message;  // it works without gain
  auto r = configured.set_gain(2.0);              // and the caller warns with this
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("camera 127.0.0.1: has no gain (Gain or GainRaw)"), std::string::npos)
      << r.error().message;
  EXPECT_TRUE(configured.grab(2000ms));
}

TEST(AravisCamera, SoftwareTriggerOnACameraWithoutItNamesTheSourcesItHas) {
  LineTriggeredCamera rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  AravisCamera camera(small());
  auto r = camera.open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::invalid);
  EXPECT_NE(r.error().message.find("trigger = \"software\", but the camera's trigger sources are Line1"),
            std::string::npos)
      << r.error().message;
}

// The laser switched between the grabs: the frame must show it, not the one exposed (or queued) before.
void expect_frames_after_the_switch(CameraSim& sim, AravisCamera& camera) {
  for (int grey : {50, 200, 90}) {
    std::this_thread::sleep_for(200ms);  // frames of the old scene queue up meanwhile
    sim.set_frame(flat(grey));           // the switch
    auto grabbed = camera.grab(2000ms);
    ASSERT_TRUE(grabbed) << grabbed.error().message;
    EXPECT_EQ(grabbed->image.at<unsigned char>(0, 0), grey);
  }
  EXPECT_GT(camera.stats().stale, 0);
}

TEST(AravisCamera, HardwareTriggerTakesTheFirstFrameExposedAfterTheGrabBegan) {
  LineTriggeredCamera rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  AravisCamera camera(small("Line1"));
  ASSERT_TRUE(camera.open());
  expect_frames_after_the_switch(*rig.sim, camera);
}

TEST(AravisCamera, FreeRunTakesTheFirstFrameExposedAfterTheGrabBegan) {
  auto sim = CameraSim::start(kAddress, "HE-FREE");
  ASSERT_TRUE(sim) << sim.error().message;
  (*sim)->set_frame(flat(10));
  AravisCamera camera(small("free-run"));
  ASSERT_TRUE(camera.open());
  expect_frames_after_the_switch(**sim, camera);
}

TEST(AravisCamera, ExposureOutsideTheCameraRangeIsAnErrorNamingIt) {
  auto sim = CameraSim::start(kAddress, "HE-EXP");
  ASSERT_TRUE(sim) << sim.error().message;
  AravisCameraConfig c = small();
  c.settings.exposure_us = 5.0;  // the fake camera's ExposureTimeAbs takes 10 us .. 10 s
  AravisCamera camera(c);
  auto r = camera.open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::invalid);
  EXPECT_NE(r.error().message.find("exposure_us = 5 us is outside the camera's range 10..10000000 us"),
            std::string::npos)
      << r.error().message;
  c.settings.exposure_us = 20.0;
  AravisCamera fits(c);
  ASSERT_TRUE(fits.open());
  auto set = fits.set_exposure_us(2e7);
  ASSERT_FALSE(set);
  EXPECT_NE(set.error().message.find("range 10..10000000 us"), std::string::npos) << set.error().message;
}

TEST(AravisCamera, RegionOffsetAndBinningAreSensorYamlsImage) {
  auto sim = CameraSim::start(kAddress, "HE-ROI");
  ASSERT_TRUE(sim) << sim.error().message;
  (*sim)->set_frame(flat(77));
  AravisCameraConfig c = small();
  c.offset_x = 64;
  c.offset_y = 32;
  c.binning = 2;
  {
    AravisCamera camera(c);
    auto opened = camera.open();
    ASSERT_TRUE(opened) << opened.error().message;
    EXPECT_EQ(camera.info().width, 640);
    auto grabbed = camera.grab(2000ms);
    ASSERT_TRUE(grabbed) << grabbed.error().message;
    EXPECT_EQ(grabbed->image.size(), cv::Size(640, 480));
  }
  // What the camera was told, read by another application now that the driver let go of it.
  ArvCamera* look = arv_camera_new(kAddress, nullptr);
  ASSERT_NE(look, nullptr);
  gint x = 0, y = 0, w = 0, h = 0, dx = 0, dy = 0;
  arv_camera_get_region(look, &x, &y, &w, &h, nullptr);
  arv_camera_get_binning(look, &dx, &dy, nullptr);
  g_object_unref(look);
  EXPECT_EQ(cv::Rect(x, y, w, h), cv::Rect(64, 32, 640, 480));
  EXPECT_EQ(dx, 2);
  EXPECT_EQ(dy, 2);

  c.offset_x = 1500;  // 1500 + 640 is past the fake camera's 2048 px wide sensor
  AravisCamera past(c);
  auto r = past.open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::invalid);
  EXPECT_NE(r.error().message.find("sensor.yaml's 640x480 image at offset (1500, 32) does not fit"),
            std::string::npos)
      << r.error().message;
}

}  // namespace
}  // namespace handeye
