#pragma once
// Video4Linux2 capture devices (USB UVC cameras, CSI bridges): memory-mapped streaming, incomplete or
// corrupted frames retried within the grab's timeout, the device reopened after it went away (unplugged).
// Mono images: GREY and Y16 as they are, YUYV's luma, MJPEG decoded to grey.
//
// The device streams freely (V4L2 has no software trigger), so its queue holds frames exposed before the
// call (before the laser was switched, say): grab() drops every frame the driver stamped (monotonic
// clock) before the call, and returns the first one after it. A device whose buffers carry no monotonic
// stamp gives the oldest filled frame, as V4L2 does.
//
// The device is free to choose another size than the one asked for: info() has the size it chose, and
// every frame has that size.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/camera.hpp"
#include "drivers/camera/v4l2_io.hpp"

namespace handeye {

enum class V4l2Format { grey, y16, yuyv, mjpeg };

struct V4l2CameraConfig {
  std::string device = "/dev/video0";
  CameraSettings settings;  // its size is asked for (0: the size the device is set to now); exposure and
                            // gain are set through the Camera interface
  // The first of these the device accepts is used.
  std::vector<V4l2Format> formats = {V4l2Format::grey, V4l2Format::y16, V4l2Format::yuyv, V4l2Format::mjpeg};
  int buffer_count = 4;            // asked for; the device may give fewer
  V4l2Io* io = &system_v4l2_io();  // tests pass a fake device
};

class V4l2Camera : public Camera {
 public:
  explicit V4l2Camera(V4l2CameraConfig config);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  Result<void> open() override;
  // Turns automatic exposure off where the device has it; V4L2 counts exposure in 100 us.
  Result<void> set_exposure_us(double exposure_us) override;
  Result<void> set_gain(double gain) override;  // in the device's own units, within its range
  Result<Frame> grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override { return info_; }

  int incomplete_frames() const { return incomplete_; }  // frames dropped and retried since construction
  int stale_frames() const { return stale_; }            // frames dropped as older than their grab()

 private:
  struct Mapping {
    void* data;
    std::size_t length;
  };

  void close();
  int xioctl(unsigned long request, void* arg);  // retried when a signal interrupts it
  // The stream cannot go on: the device is closed, so that the next grab reopens it.
  std::unexpected<Error> stream_failed(std::string_view what, int error);
  Result<void> query_capabilities();
  Result<void> set_format();
  Result<void> start_streaming();
  // Sets control `id` to `value`, in units of `unit` (the control's step in the caller's units), within
  // the range the device gives for it.
  Result<void> set_control(std::uint32_t id, std::string_view name, double value, int unit,
                           std::string_view unit_name);
  // The next filled buffer's frame, the buffer given back to the device; nothing when there was none after
  // all, or it was incomplete or corrupted.
  // A good frame stamped at or after `since` (the monotonic clock), or nullopt when the buffer had none.
  Result<std::optional<Frame>> dequeue(std::chrono::steady_clock::time_point since);
  // The image in a filled buffer, owning its pixels; nothing when it is not a whole image.
  std::optional<cv::Mat> image(const Mapping& mapping, std::size_t bytes_used) const;

  V4l2CameraConfig config_;
  CameraInfo info_;
  int fd_ = -1;
  std::uint32_t fourcc_ = 0;
  std::size_t stride_ = 0;  // bytes per row
  std::vector<Mapping> mappings_;
  int incomplete_ = 0;
  int stale_ = 0;
};

}  // namespace handeye
