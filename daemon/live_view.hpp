#pragma once
// The operator console's live image (DESIGN.md 14, GET /api/v1/live.jpg): the newest frame of the cell's
// camera with the overlays of what the image pipeline measured on it (daemon/overlay), as a JPEG.
//
// Frames come from the device worker, of two kinds: a live grab, one frame with the laser as it is (the
// live view never switches it: only the page's laser buttons do), made between commands while a page
// watches and the cell is idle; and each take of a run, both its frames and the run's measurement, which
// a run shows instead. A page watches by asking: each live.jpg request calls watch(), and live grabs stop
// watch_for after the last one.
//
// A frame is measured and drawn once, by the first request that asks for it, on that request's thread:
// the device worker only hands frames over, so that no command waits on a picture, and frames nobody asks
// for cost nothing.
//
// Thread-safe: watch() and latest() from any thread (the HTTP server's); watched() and show() from the
// device worker.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/capture.hpp"
#include "calib/target.hpp"
#include "core/error.hpp"
#include "daemon/access.hpp"
#include "daemon/overlay.hpp"

namespace handeye {

// One frame for the live view.
struct LiveFrame {
  cv::Mat laser_on = {}, laser_off = {};  // a live grab's one image in both; empty: no frame (see error)
  std::optional<CaptureMeasurement> measured = std::nullopt;  // a take's: the run's measurement of it
  std::shared_ptr<const OverlaySetup> setup = nullptr;        // what it is measured with (never null)
  TargetKind target = TargetKind::circle;                     // what it is measured for
  std::string capture = {};                                   // a take's capture id; empty: a live grab
  std::string state = {};                                     // STATUS's state word when it was taken
  std::optional<Error> error = std::nullopt;                  // why there is no frame (a failed grab)
  std::uint64_t frame_id = 0;                                 // the camera's frame counter, where it has one
  std::chrono::system_clock::time_point timestamp = {};       // when the driver received it
  std::optional<bool> laser = std::nullopt;  // a live grab's: the laser as last switched, where known
};

// What live.jpg returns.
struct LiveImage {
  std::string jpeg = {};                  // image/jpeg, at the camera's size
  std::uint64_t sequence = 0;             // the frames the live view was given up to this one (1: the first)
  std::uint64_t frame_id = 0;             // the camera's frame counter, where it has one
  std::string capture = {};               // the run's capture it shows; empty: a live grab
  std::vector<std::string> caption = {};  // the lines drawn across its top
  std::chrono::system_clock::time_point timestamp = {};  // when its frame came (none for a failed grab)
};

struct LiveViewOptions {
  std::chrono::milliseconds watch_for{3000};    // live grabs go on this long after the last watch()
  std::chrono::milliseconds grab_timeout{500};  // a live grab's: short, as a command may be waiting
  int jpeg_quality = 80;
};

class LiveView {
 public:
  using Clock = std::chrono::steady_clock;
  using Options = LiveViewOptions;

  explicit LiveView(Options options = {});

  // A live.jpg request: live grabs go on, while the cell is idle, until watch_for from now.
  void watch();
  // The newest frame as a JPEG with its overlays; null before the first frame. Measured and drawn now when
  // no request has drawn it yet (tens of milliseconds on this thread), never waiting on a device.
  std::shared_ptr<const LiveImage> latest();
  // Waits at most `within` for the first frame ever given (none waits once there is one): a page's first
  // request wakes the live grabs, whose first frame comes a tick and a grab later.
  void wait_for_first(std::chrono::milliseconds within);

  // The device worker's: whether a page watches (a watch() within watch_for), and a new frame. A failed
  // grab is shown (its caption says why) and logged, at most once a minute.
  bool watched() const;
  void show(LiveFrame frame);
  const Options& options() const { return options_; }

 private:
  LiveImage draw(const LiveFrame& frame, std::uint64_t sequence) const;

  Options options_;
  mutable std::mutex mutex_;       // guards watched_until_, shown_, pending_ and image_
  std::condition_variable first_;  // shown_ left 0
  Clock::time_point watched_until_{};
  std::uint64_t shown_ = 0;                   // frames given
  std::shared_ptr<const LiveFrame> pending_;  // the newest, when not yet drawn
  std::shared_ptr<const LiveImage> image_;    // the newest drawn
  std::mutex drawing_;                        // one drawing at a time; requests meanwhile take its image
  LogThrottle failures_{1, std::chrono::seconds(60)};  // device worker only
};

}  // namespace handeye
