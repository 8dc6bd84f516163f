#include "daemon/live_view.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cassert>
#include <utility>

#include "calib/dataset.hpp"

namespace handeye {
namespace {

// A stripe the laser cannot show is no finding: the operator is told why it is missing.
std::string caption(const LiveFrame& frame, const FrameMeasurement& m) {
  const bool lit = frame.target != TargetKind::chessboard;
  if (frame.laser == false && lit) return "laser off: the laser buttons switch it on to show the stripe";
  return findings(m);
}

}  // namespace

LiveView::LiveView(Options options) : options_(options) {}

void LiveView::watch() {
  std::lock_guard lock(mutex_);
  watched_until_ = Clock::now() + options_.watch_for;
}

bool LiveView::watched() const {
  std::lock_guard lock(mutex_);
  return Clock::now() < watched_until_;
}

void LiveView::show(LiveFrame frame) {
  assert(frame.setup);
  int suppressed = 0;
  if (frame.error && failures_.allow("live", Clock::now(), suppressed))
    spdlog::warn("live view: {}{}", frame.error->message,
                 suppressed ? fmt::format(" ({} more failed grabs not logged)", suppressed) : "");
  auto shown = std::make_shared<const LiveFrame>(std::move(frame));
  {
    std::lock_guard lock(mutex_);
    pending_ = std::move(shown);
    ++shown_;
  }
  first_.notify_all();
}

void LiveView::wait_for_first(std::chrono::milliseconds within) {
  std::unique_lock lock(mutex_);
  first_.wait_for(lock, within, [&] { return shown_ > 0; });
}

std::shared_ptr<const LiveImage> LiveView::latest() {
  std::lock_guard drawing(drawing_);
  std::shared_ptr<const LiveFrame> frame;
  std::uint64_t sequence = 0;
  {
    std::lock_guard lock(mutex_);
    if (!pending_) return image_;
    frame = std::exchange(pending_, nullptr);
    sequence = shown_;
  }
  auto image = std::make_shared<const LiveImage>(draw(*frame, sequence));
  std::lock_guard lock(mutex_);
  image_ = std::move(image);  // none newer was drawn meanwhile: drawing_ is held
  return image_;
}

// The caption: what the cell does and what the frame is, then what was measured on it or why nothing was.
// A picture must never take the daemon down: what the drawing throws (OpenCV on an image it cannot take)
// is said on a frame without the image.

LiveImage LiveView::draw(const LiveFrame& frame, std::uint64_t sequence) const {
  LiveImage image{.sequence = sequence,
                  .frame_id = frame.frame_id,
                  .capture = frame.capture,
                  .caption = {fmt::format("{} | {} | {}", frame.state,
                                          frame.capture.empty() ? "live" : "capture " + frame.capture,
                                          to_string(frame.target))},
                  .timestamp = frame.timestamp};
  const SensorModel& sensor = frame.setup->sensor;
  try {
    FrameMeasurement m;
    m.target = frame.target;
    if (!frame.error)
      m = measure_frame(*frame.setup, frame.target, frame.laser_on, frame.laser_off, frame.measured);
    image.caption.push_back(frame.error ? frame.error->message : caption(frame, m));
    image.jpeg = render_overlay(frame.laser_on, sensor, m, image.caption, options_.jpeg_quality);
  } catch (const std::exception& e) {
    spdlog::error("live view: cannot draw the frame: {}", e.what());
    image.caption.resize(1);
    image.caption.push_back(fmt::format("cannot draw the frame: {}", e.what()));
    image.jpeg = render_overlay({}, sensor, {}, image.caption, options_.jpeg_quality);
  }
  return image;
}

}  // namespace handeye
