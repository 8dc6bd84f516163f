// The live view (DESIGN.md 14): the service's worker between commands, the live view by itself, and its
// grabs on the daemon's core in-process against the fake cell (tests/support/fake_cell): while a page
// watches and the cell is idle, frames at two a second or more; none once nobody has watched for a while;
// a run's captures during a run; and never a switch of the laser.

#include <gtest/gtest.h>

#include <asio/executor_work_guard.hpp>
#include <asio/io_context.hpp>
#include <asio/post.hpp>
#include <atomic>
#include <functional>
#include <future>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <thread>

#include "calib/pose_plan.hpp"
#include "daemon/calibrator.hpp"
#include "daemon/service.hpp"
#include "tests/support/fake_cell.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

cv::Size jpeg_size(const std::string& jpeg) {
  return cv::imdecode(cv::Mat(1, static_cast<int>(jpeg.size()), CV_8UC1, const_cast<char*>(jpeg.data())),
                      cv::IMREAD_COLOR)
      .size();
}

// Waits until `done()` or `limit` passes; whether it is done.
template <typename F>
bool wait_for(F done, std::chrono::milliseconds limit) {
  for (const auto end = Clock::now() + limit; !done(); std::this_thread::sleep_for(20ms))
    if (Clock::now() > end) return false;
  return true;
}

// Watches, as a page's requests do, until the live image is one `wanted` takes; null when none comes
// within `limit`.
std::shared_ptr<const LiveImage> watch_until(LiveView& view,
                                             const std::function<bool(const LiveImage&)>& wanted,
                                             std::chrono::milliseconds limit = 20s) {
  std::shared_ptr<const LiveImage> image;
  const bool came = wait_for(
      [&] {
        view.watch();
        image = view.latest();
        return image && wanted(*image);
      },
      limit);
  return came ? image : nullptr;
}

const auto any_image = [](const LiveImage&) { return true; };

TEST(Worker, JobsComeFirstAndIdleRunsEveryIntervalBetweenThem) {
  std::atomic<int> idles = 0;
  Worker worker([&] { ++idles; }, 50ms);
  std::this_thread::sleep_for(520ms);
  EXPECT_GE(idles.load(), 5) << "about every 50 ms while no job waits";
  EXPECT_LE(idles.load(), 11);
  // Six jobs posted at once: none of the idle calls comes between them.
  std::atomic<int> at_first = -1;
  std::promise<int> at_last;
  for (int i = 0; i < 6; ++i)
    worker.post([&, i] {
      if (i == 0) at_first = idles.load();
      std::this_thread::sleep_for(30ms);
      if (i == 5) at_last.set_value(idles.load());
    });
  const int last = at_last.get_future().get();
  EXPECT_EQ(last, at_first.load());
  const int after = idles;
  std::this_thread::sleep_for(200ms);
  EXPECT_GT(idles.load(), after) << "and again once they are done";
}

// A tiny sensor: the live view's own behaviour, not the pipeline's.
std::shared_ptr<const OverlaySetup> tiny_setup() {
  OverlaySetup s;
  s.sensor.image_width = 64;
  s.sensor.image_height = 48;
  return std::make_shared<const OverlaySetup>(s);
}

TEST(LiveViewAlone, DrawsTheNewestFrameOnceWhenFirstAskedAndSaysWhatItIs) {
  LiveView view({.watch_for = 200ms});
  EXPECT_FALSE(view.latest()) << "no frame yet";
  EXPECT_FALSE(view.watched());
  view.watch();
  EXPECT_TRUE(view.watched());
  std::this_thread::sleep_for(300ms);
  EXPECT_FALSE(view.watched()) << "watch_for after the last watch()";

  const cv::Mat grey(48, 64, CV_8UC1, cv::Scalar(90));
  const auto setup = tiny_setup();
  view.show({.laser_on = grey, .laser_off = grey, .setup = setup, .state = "idle", .frame_id = 7});
  const auto first = view.latest();
  ASSERT_TRUE(first);
  EXPECT_EQ(view.latest(), first) << "drawn once";
  EXPECT_EQ(first->sequence, 1u);
  EXPECT_EQ(first->frame_id, 7u);
  EXPECT_TRUE(first->capture.empty());
  ASSERT_EQ(first->caption.size(), 2u);
  EXPECT_EQ(first->caption[0], "idle | live | circle");
  EXPECT_EQ(first->caption[1], "no circle found in the laser-off image");
  EXPECT_EQ(jpeg_size(first->jpeg), cv::Size(64, 48));

  // Only the newest of the frames given meanwhile is drawn.
  view.show({.laser_on = grey, .laser_off = grey, .setup = setup, .state = "idle"});
  view.show({.setup = setup,
             .target = TargetKind::chessboard,
             .state = "idle",
             .error = Error{ErrorKind::timeout, "camera: no frame within 500 ms"}});
  const auto failed = view.latest();
  EXPECT_EQ(failed->sequence, 3u);
  EXPECT_EQ(failed->caption,
            (std::vector<std::string>{"idle | live | chessboard", "camera: no frame within 500 ms"}));
  EXPECT_EQ(jpeg_size(failed->jpeg), cv::Size(64, 48)) << "a dark frame of the sensor's size";

  // A run's take shows the run's own measurement, not one made again.
  CaptureMeasurement run_said;
  run_said.reject(Rejection::few_edge_points, "as the run measured it");
  view.show({.laser_on = grey,
             .laser_off = grey,
             .measured = run_said,
             .setup = setup,
             .capture = "0003",
             .state = "running"});
  const auto take = view.latest();
  EXPECT_EQ(take->capture, "0003");
  EXPECT_EQ(take->caption,
            (std::vector<std::string>{"running | capture 0003 | circle", "as the run measured it"}));
}

// A live grab with the laser known to be off says so rather than that no stripe was found; the
// chessboard needs no laser.
TEST(LiveViewAlone, ALiveGrabWithTheLaserOffSaysSo) {
  LiveView view;
  const cv::Mat grey(48, 64, CV_8UC1, cv::Scalar(90));
  const auto setup = tiny_setup();
  view.show({.laser_on = grey, .laser_off = grey, .setup = setup, .state = "idle", .laser = false});
  EXPECT_EQ(view.latest()->caption.at(1), "laser off: the laser buttons switch it on to show the stripe");
  view.show({.laser_on = grey, .laser_off = grey, .setup = setup, .state = "idle", .laser = true});
  EXPECT_EQ(view.latest()->caption.at(1), "no circle found in the laser-off image");
  view.show({.laser_on = grey,
             .laser_off = grey,
             .setup = setup,
             .target = TargetKind::chessboard,
             .state = "idle",
             .laser = false});
  EXPECT_EQ(view.latest()->caption.at(1).find("laser off"), std::string::npos);
}

// The daemon's core on the fake cell: the calibrator and the service's worker, whose idle ticks grab.
class LiveViewTest : public testing::FakeCellTest {
 protected:
  void SetUp() override {
    FakeCellTest::SetUp();
    cell_.reuse_views = true;  // frames as fast as they are asked for, as the simulated camera gives them
  }
  static constexpr LiveViewOptions kOptions{.watch_for = 1000ms};
};

TEST_F(LiveViewTest, WhileWatchedItGrabsTwiceASecondAndNotOnceNobodyWatches) {
  cell_.laser_on = true;  // the page's laser button: the live view leaves the laser as it is
  // Where a run's first capture is: the taught pose lays the stripe along a guide line, black.
  PosePlanOptions plan;
  plan.poses = 2;
  const SimWorld& w = cell_.world;
  cell_.pose = plan_poses(w.T_base_target, w.T_flange_sensor, w.target, plan, &w.sensor)[0].flange;
  Calibrator calibrator(config_, devices(), store_, kOptions);
  asio::io_context io;
  Service service(io, calibrator, store_);
  std::this_thread::sleep_for(600ms);
  EXPECT_EQ(cell_.grabs.load(), 0) << "nobody watches";
  EXPECT_FALSE(calibrator.live().latest());

  calibrator.live().watch();
  ASSERT_TRUE(wait_for([&] { return cell_.grabs > 0; }, 20s));  // the first grab renders the view
  const int before = cell_.grabs;
  const auto start = Clock::now();
  while (Clock::now() - start < 2s) {
    calibrator.live().watch();
    std::this_thread::sleep_for(100ms);
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_GE((cell_.grabs - before) / seconds, 2.0);
  const auto image = calibrator.live().latest();
  ASSERT_TRUE(image);
  EXPECT_GE(image->sequence, 4u) << "a frame for each grab";
  EXPECT_GT(image->frame_id, static_cast<std::uint64_t>(before));
  EXPECT_TRUE(image->capture.empty());
  ASSERT_EQ(image->caption.size(), 2u);
  EXPECT_EQ(image->caption[0], "idle | live | circle");
  EXPECT_NE(image->caption[1].find("miss 0.0"), std::string::npos) << image->caption[1];
  EXPECT_EQ(jpeg_size(image->jpeg),
            cv::Size(cell_.world.sensor.image_width, cell_.world.sensor.image_height));

  std::this_thread::sleep_for(kOptions.watch_for + 300ms);
  const int after = cell_.grabs;
  std::this_thread::sleep_for(1000ms);
  EXPECT_EQ(cell_.grabs.load(), after) << "no grab once nobody has watched for watch_for";
  EXPECT_EQ(cell_.switches.load(), 0);
  EXPECT_TRUE(cell_.laser_on);
}

// During a run the live image is each capture the run takes (the worker is on the run: no live grab comes
// between its takes); before and after it, live grabs.
TEST_F(LiveViewTest, DuringARunItShowsTheRunsCaptures) {
  Calibrator calibrator(config_, devices(), store_, kOptions);
  asio::io_context io;
  auto work = asio::make_work_guard(io);
  std::thread io_thread([&] { io.run(); });
  Service service(io, calibrator, store_);
  calibrator.live().watch();
  ASSERT_TRUE(wait_for([&] { return cell_.grabs > 0; }, 20s));

  std::promise<proto::Reply> started;
  Caller caller{.id = new_caller_id(), .peer = "test"};
  asio::post(io, [&] {
    service.handle(caller, proto::CalibStart{}, [&](proto::Reply r) { started.set_value(r); });
  });
  ASSERT_TRUE(started.get_future().get().ok);
  std::set<std::string> captures;
  bool measured = false;
  ASSERT_TRUE(wait_for(
      [&] {
        calibrator.live().watch();
        if (const auto image = calibrator.live().latest()) {
          const bool of_run = image->caption[0].starts_with("running | capture ");
          EXPECT_EQ(image->capture.empty(), !of_run) << image->caption[0];
          if (of_run) captures.insert(image->capture);
          measured |= of_run && image->caption[1].find("miss 0.0") != std::string::npos;
        }
        return !calibrator.status().busy();
      },
      120s));
  EXPECT_EQ(calibrator.status().state, RunState::done);
  EXPECT_GE(captures.size(), 2u);
  for (const std::string& id : captures) EXPECT_TRUE(id >= "0001" && id <= "0010") << id;
  EXPECT_TRUE(measured) << "the run's measurement in the caption";
  EXPECT_TRUE(watch_until(
      calibrator.live(), [](const LiveImage& i) { return i.capture.empty(); }, 5s))
      << "live again once the run is done";
  service.shutdown();
  io.stop();
  io_thread.join();
}

TEST_F(LiveViewTest, AFailedGrabIsSaidInTheCaptionAndTheViewRecovers) {
  cell_.camera_times_out = true;
  Calibrator calibrator(config_, devices(), store_, kOptions);
  asio::io_context io;
  Service service(io, calibrator, store_);
  const auto image = watch_until(calibrator.live(), any_image, 5s);
  ASSERT_TRUE(image);
  EXPECT_EQ(image->caption[1], "camera: no frame within 2000 ms");
  EXPECT_EQ(jpeg_size(image->jpeg),
            cv::Size(cell_.world.sensor.image_width, cell_.world.sensor.image_height));
  cell_.camera_times_out = false;
  EXPECT_TRUE(watch_until(calibrator.live(), [](const LiveImage& i) {
    return i.caption[1] != "camera: no frame within 2000 ms";
  }));
}

// The flange's last reading at the sphere's taught pose: live frames are measured for the sphere.
TEST_F(LiveViewTest, ItMeasuresForTheTargetWhoseTaughtPoseTheFlangeIsAt) {
  config_.sphere.taught_pose = SimDevices::taught_pose(cell_.world, TargetKind::sphere);
  cell_.pose = *config_.sphere.taught_pose;
  Calibrator calibrator(config_, devices(), store_, kOptions);
  ASSERT_TRUE(calibrator.pose());  // as a POSE would
  asio::io_context io;
  Service service(io, calibrator, store_);
  const auto image = watch_until(calibrator.live(), any_image);
  ASSERT_TRUE(image);
  EXPECT_EQ(image->caption[0], "idle | live | sphere");
}

}  // namespace
}  // namespace handeye
