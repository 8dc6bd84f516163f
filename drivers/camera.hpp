#pragma once
// The camera. A new camera driver implements every member:
//   open()             find the device named in its configuration and make it ready to grab;
//   set_exposure_us()  and set_gain(): where the device has them;
//   grab(timeout)      one complete frame, with its timestamp and pixel format; incomplete frames are the
//                      driver's to retry, not the caller's;
//   info()             vendor, model, serial and the image size.
// Every call has a timeout; a failure comes back as an Error naming the device.

#include <chrono>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "core/error.hpp"

namespace handeye {

enum class PixelFormat { mono8, mono16 };

// What every camera is told, whatever its driver: the image it must deliver and how to expose it.
struct CameraSettings {
  PixelFormat format = PixelFormat::mono8;
  int width = 0, height = 0;  // 0: the sensor's full size (or the size the device is set to)
  double exposure_us = 2000.0;
  double gain = 0.0;
};

struct Frame {
  cv::Mat image;  // CV_8UC1 (mono8) or CV_16UC1 (mono16), owned
  PixelFormat format = PixelFormat::mono8;
  std::chrono::system_clock::time_point timestamp;  // when the driver received it
  std::uint64_t frame_id = 0;                       // the device's frame counter, where it has one
};

struct CameraInfo {
  std::string vendor, model, serial;
  int width = 0, height = 0;
};

class Camera {
 public:
  virtual ~Camera() = default;
  virtual Result<void> open() = 0;
  virtual Result<void> set_exposure_us(double exposure_us) = 0;
  virtual Result<void> set_gain(double gain) = 0;
  virtual Result<Frame> grab(std::chrono::milliseconds timeout) = 0;
  virtual CameraInfo info() const = 0;
};

}  // namespace handeye
