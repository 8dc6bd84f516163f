#pragma once
// GigE Vision and USB3 Vision cameras through Aravis (arv_camera_* feature API): software trigger, one
// frame per grab, incomplete frames retried within the grab's timeout, the device reopened after it went
// away (cable pulled), with a backoff between attempts.
//
// GVCP (Aravis 0.8.26) gives up on a command after about 2.5 s and cannot be told otherwise: a grab that
// finds the camera gone takes that long, whatever its timeout, and so does a reopen attempt while it is
// still gone. The backoff keeps the grabs in between quick.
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
  CameraSettings settings;
  int retries = 3;  // incomplete frames tried again this many times, within grab()'s timeout
  std::chrono::milliseconds reopen_backoff{500};  // after a failed (re)open; doubles up to 8 times this
};

struct AravisCameraStats {
  int incomplete = 0;  // frames that came with packets missing (buffer status not success), retried
  int timeouts = 0;    // grabs that got no frame at all within their timeout (the frame was lost)
  int lost = 0;        // times the camera stopped answering (cable pulled, camera restarted)
  int reopens = 0;     // successful opens after the first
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

  AravisCameraStats stats() const { return stats_; }  // since construction

 private:
  void close();
  // The camera stopped answering: keep the connection aside, a clean close would wait out GVCP timeouts.
  void abandon();
  void release_abandoned();
  Result<void> reopen();
  Result<void> open_device();
  void back_off();  // no reopen attempt before next_open_

  AravisCameraConfig config_;
  CameraInfo info_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  ArvCamera* abandoned_camera_ = nullptr;
  ArvStream* abandoned_stream_ = nullptr;
  bool opened_ = false;  // once, ever: later opens are reopens
  std::chrono::steady_clock::time_point next_open_{};
  std::chrono::milliseconds backoff_{0};
  AravisCameraStats stats_;
};

}  // namespace handeye
