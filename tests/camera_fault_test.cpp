// The Aravis driver's fault paths over the real GigE Vision stream path, against the in-process fake camera
// on 127.0.0.1 (taking its GVCP port in turn with camera_test): frames whose data packets are lost,
// a frame that does not come within the timeout, the camera disappearing and coming back, and another
// application holding the camera's control.

#include <arv.h>
#include <gtest/gtest.h>

#include <thread>

#include "drivers/camera/aravis_camera.hpp"
#include "sim/camera_sim.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr const char* kAddress = "127.0.0.1";  // numeric: no discovery, no broadcast
constexpr int kWidth = 640, kHeight = 480;

cv::Mat noise(int seed) {
  cv::Mat frame(kHeight, kWidth, CV_8UC1);
  cv::theRNG().state = static_cast<std::uint64_t>(seed);
  cv::randu(frame, 0, 255);
  return frame;
}

AravisCameraConfig config() {
  AravisCameraConfig c;
  c.id = kAddress;
  c.settings.width = kWidth;
  c.settings.height = kHeight;
  c.retries = 3;
  c.reopen_backoff = 200ms;
  return c;
}

bool same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

struct Rig {
  std::unique_ptr<CameraSim> sim;
  cv::Mat frame = noise(1);
  AravisCamera camera;

  explicit Rig(AravisCameraConfig c = config()) : camera(std::move(c)) {}

  void start() {
    auto s = CameraSim::start(kAddress, "HE-FAULT");
    ASSERT_TRUE(s) << s.error().message;
    sim = std::move(*s);
    sim->set_frame(frame);
    auto opened = camera.open();
    ASSERT_TRUE(opened) << opened.error().message;
    auto first = camera.grab(2000ms);
    ASSERT_TRUE(first) << first.error().message;
    ASSERT_TRUE(same(first->image, frame));
  }
};

TEST(AravisCameraFaults, IncompleteFramesAreRetriedWithinTheTimeout) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  rig.sim->fail_next_frames(2);
  const auto t0 = Clock::now();
  auto grabbed = rig.camera.grab(2000ms);
  const auto took = Clock::now() - t0;
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_TRUE(same(grabbed->image, rig.frame));
  EXPECT_LT(took, 2000ms);
  const AravisCameraStats st = rig.camera.stats();
  EXPECT_EQ(st.incomplete, 2);
  EXPECT_EQ(st.timeouts, 0);
  EXPECT_EQ(st.reopens, 0);
  // The faults are over: the next grab needs no retry.
  ASSERT_TRUE(rig.camera.grab(2000ms));
  EXPECT_EQ(rig.camera.stats().incomplete, 2);
}

TEST(AravisCameraFaults, MoreIncompleteFramesThanRetriesIsAnErrorSayingSo) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  rig.sim->fail_next_frames(100);
  auto r = rig.camera.grab(3000ms);
  ASSERT_FALSE(r);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("camera 127.0.0.1"), std::string::npos) << m;
  EXPECT_NE(m.find("4 incomplete frames"), std::string::npos) << m;  // the first try and 3 retries
  EXPECT_NE(m.find("packets lost; last buffer status: timeout"), std::string::npos) << m;
  EXPECT_EQ(r.error().kind, ErrorKind::device);  // it sent frames, broken ones
  EXPECT_EQ(rig.camera.stats().incomplete, 4);
  // Over: the driver reopened the camera and grabs again.
  rig.sim->fail_next_frames(0);
  auto grabbed = rig.camera.grab(2000ms);
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_TRUE(same(grabbed->image, rig.frame));
  EXPECT_EQ(rig.camera.stats().reopens, 1);
}

TEST(AravisCameraFaults, RetriesStopAtTheTimeout) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  rig.sim->fail_next_frames(100);
  const auto t0 = Clock::now();
  auto r = rig.camera.grab(400ms);  // room for two or three incomplete frames, not for 4 attempts
  const auto took = Clock::now() - t0;
  ASSERT_FALSE(r);
  EXPECT_LT(took, 900ms);
  EXPECT_NE(r.error().message.find("camera 127.0.0.1"), std::string::npos) << r.error().message;
  EXPECT_LT(rig.camera.stats().incomplete, 4);
}

TEST(AravisCameraFaults, FrameNotThereInTimeIsLostNotIncomplete) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  // The stream waits for the missing packets until its frame retention (100 ms) has passed: a grab with a
  // shorter timeout gets no frame at all.
  rig.sim->fail_next_frames(1);
  auto r = rig.camera.grab(40ms);
  ASSERT_FALSE(r);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("camera 127.0.0.1: frame lost: none within 40 ms"), std::string::npos) << m;
  EXPECT_EQ(r.error().kind, ErrorKind::timeout);
  EXPECT_EQ(rig.camera.stats().timeouts, 1);
  EXPECT_EQ(rig.camera.stats().incomplete, 0);
  // The fake camera ticks at 25 Hz, later under load: a tick that had not come within the 40 ms leaves the
  // fault to the next stream's first frame, which is not what this test is about. Cancelled: whether or not
  // the broken frame was sent, the acquisition has stopped (the grab closed the camera).
  rig.sim->fail_next_frames(0);
  // The late, incomplete frame does not come back as the next grab's: that one is on a new stream.
  std::this_thread::sleep_for(300ms);
  const cv::Mat next = noise(2);
  rig.sim->set_frame(next);
  auto grabbed = rig.camera.grab(2000ms);
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_TRUE(same(grabbed->image, next));
  EXPECT_EQ(rig.camera.stats().reopens, 1);
  EXPECT_EQ(rig.camera.stats().incomplete, 0);
}

TEST(AravisCameraFaults, CablePulledThenCameraBack) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(rig.start());
  rig.sim.reset();  // the camera is gone: GVCP commands go unanswered
  auto r = rig.camera.grab(500ms);
  ASSERT_FALSE(r);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("camera 127.0.0.1: lost"), std::string::npos) << m;
  EXPECT_NE(m.find("timeout"), std::string::npos) << m;
  EXPECT_EQ(r.error().kind, ErrorKind::timeout);  // the software trigger's GVCP command went unanswered
  EXPECT_EQ(rig.camera.stats().lost, 1);

  auto s = CameraSim::start(kAddress, "HE-FAULT-2");  // back, at the same address
  ASSERT_TRUE(s) << s.error().message;
  rig.sim = std::move(*s);  // outlives the camera, whose close then has a camera to talk to
  const cv::Mat next = noise(3);
  rig.sim->set_frame(next);
  const auto t0 = Clock::now();
  Result<Frame> grabbed = fail(ErrorKind::unavailable, "not tried");
  while (!grabbed && Clock::now() - t0 < 2s) {
    grabbed = rig.camera.grab(1000ms);
    if (!grabbed) std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_TRUE(same(grabbed->image, next));
  EXPECT_EQ(rig.camera.info().serial, "HE-FAULT-2");
  EXPECT_EQ(rig.camera.stats().reopens, 1);
  EXPECT_LT(Clock::now() - t0, 1500ms);
}

TEST(AravisCameraFaults, NoCameraBacksOffBeforeTheNextAttempt) {
  AravisCameraConfig c = config();
  c.reopen_backoff = 1000ms;
  AravisCamera camera(c);
  auto r = camera.open();  // nothing serves GigE Vision at this address now
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("camera 127.0.0.1: cannot open"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable) << r.error().message;
  const auto t0 = Clock::now();
  auto g = camera.grab(200ms);
  ASSERT_FALSE(g);
  EXPECT_LT(Clock::now() - t0, 100ms);  // no second 2.5 s GVCP attempt within the backoff
  EXPECT_NE(g.error().message.find("camera 127.0.0.1: not connected; next reopen attempt in"),
            std::string::npos)
      << g.error().message;
  EXPECT_EQ(g.error().kind, ErrorKind::unavailable);
}

// Another application on the camera (a vendor viewer; arv-tool-0.8 does the same): Aravis, taking control.
struct OtherApplication {
  ArvCamera* camera = arv_camera_new(kAddress, nullptr);
  OtherApplication() = default;
  OtherApplication(const OtherApplication&) = delete;
  OtherApplication& operator=(const OtherApplication&) = delete;
  ~OtherApplication() {
    if (camera) g_object_unref(camera);  // leaves control
  }
  bool controls() const {
    return camera && arv_gv_device_is_controller(ARV_GV_DEVICE(arv_camera_get_device(camera)));
  }
};

void expect_conflict(const Result<void>& r, Clock::duration took) {
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);
  EXPECT_NE(r.error().message.find(
                "camera 127.0.0.1: another application holds the camera's control (GigE Vision CCP)"),
            std::string::npos)
      << r.error().message;
  EXPECT_LT(took, 500ms);  // not the GVCP timeouts (2.5 s each) of commands the camera ignores
}

TEST(AravisCameraFaults, AnotherApplicationHoldingControlIsReportedAsSuchAtOnce) {
  auto sim = CameraSim::start(kAddress, "HE-CCP");
  ASSERT_TRUE(sim) << sim.error().message;
  (*sim)->set_frame(noise(4));
  AravisCamera camera(config());
  {
    OtherApplication viewer;
    ASSERT_TRUE(viewer.controls());
    auto t0 = Clock::now();
    auto r = camera.open();
    expect_conflict(r, Clock::now() - t0);
    t0 = Clock::now();
    r = camera.open();  // the next CAPTURE asks again, no back-off in between
    expect_conflict(r, Clock::now() - t0);
  }
  ASSERT_TRUE(camera.open());  // the viewer closed
  auto grabbed = camera.grab(2000ms);
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_TRUE(same(grabbed->image, noise(4)));
}

TEST(AravisCameraFaults, ControlIsReleasedWhenIdleAndTakenAgainAtTheNextGrab) {
  AravisCameraConfig c = config();
  c.release_when_idle = 1s;
  Rig rig(c);
  ASSERT_NO_FATAL_FAILURE(rig.start());
  std::this_thread::sleep_for(1500ms);
  EXPECT_EQ(rig.camera.stats().releases, 1);
  {
    OtherApplication viewer;  // looks at the camera while the cell is idle
    ASSERT_TRUE(viewer.controls());
    const auto t0 = Clock::now();
    auto r = rig.camera.grab(2000ms);
    ASSERT_FALSE(r);
    expect_conflict(std::unexpected(r.error()), Clock::now() - t0);
  }
  const cv::Mat next = noise(5);
  rig.sim->set_frame(next);
  auto grabbed = rig.camera.grab(2000ms);  // taken again, configured afresh
  ASSERT_TRUE(grabbed) << grabbed.error().message;
  EXPECT_TRUE(same(grabbed->image, next));
  EXPECT_EQ(rig.camera.stats().reopens, 1);
}

}  // namespace
}  // namespace handeye
