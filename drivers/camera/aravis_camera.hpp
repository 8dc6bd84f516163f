#pragma once
// GigE Vision and USB3 Vision cameras through Aravis (arv_camera_* feature API): software trigger, one
// frame per grab, incomplete frames retried, the device reopened after it went away (cable pulled).
//
// Network safety: open GigE Vision cameras by numeric address. Any other id (a serial, a name) makes
// Aravis discover devices, which broadcasts on every interface: allowed only when the config says so.

#include <chrono>
#include <string>

#include "drivers/camera.hpp"

typedef struct _ArvCamera ArvCamera;
typedef struct _ArvStream ArvStream;

namespace handeye {

struct AravisCameraConfig {
  std::string id = "127.0.0.1";  // numeric address (GigE Vision) or, with allow_discovery, a serial or name
  bool allow_discovery = false;
  PixelFormat format = PixelFormat::mono8;
  int width = 0, height = 0;  // 0: the sensor's full size
  double exposure_us = 2000.0;
  double gain = 0.0;
  int retries = 3;  // incomplete or lost frames tried again this many times
};

class AravisCamera : public Camera {
 public:
  explicit AravisCamera(AravisCameraConfig config);
  ~AravisCamera() override;
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  Result<void> open() override;
  Result<void> set_exposure_us(double exposure_us) override;
  Result<void> set_gain(double gain) override;
  Result<Frame> grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override { return info_; }

  int incomplete_frames() const { return incomplete_; }  // frames dropped and retried since open

 private:
  void close();
  Result<Frame> grab_once(std::chrono::milliseconds timeout);

  AravisCameraConfig config_;
  CameraInfo info_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  int incomplete_ = 0;
};

}  // namespace handeye
