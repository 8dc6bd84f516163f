#pragma once
// GigE Vision and USB3 Vision cameras through Aravis (arv_camera_* feature API): one frame per grab,
// exposed after the grab began (software trigger, a hardware line, or free run), incomplete frames retried
// within the grab's timeout, the device reopened after it went away (cable pulled), with a backoff between
// attempts.
//
// Cameras differ in what they have. Gain is set only when configured, and a camera without it is told so
// by set_gain() (the caller warns); a camera without exposure control likewise by set_exposure_us(). A
// value outside the camera's own range is an error naming the range (cameras clamp it, or take it, without
// a word). The image is sensor.yaml's: binning and ROI offset as configured, and a camera that cannot
// deliver that size at that offset is an error at open.
//
// Control: a GigE Vision camera takes commands from one application, the holder of its control channel
// privilege (CCP). Open checks that no other application holds it, before Aravis' own take-over would wait
// out GVCP timeouts, and fails at once with an unavailable error that says so. After release_when_idle
// without a grab the driver lets go of the camera (a vendor viewer may then look at it) and takes it again,
// configured afresh, at the next grab.
//
// GVCP (Aravis 0.8.26) gives up on a command after about 2.5 s and cannot be told otherwise: a grab that
// finds the camera gone takes that long, whatever its timeout, and so does a reopen attempt while it is
// still gone. The backoff keeps the grabs in between quick.
//
// Network safety: open GigE Vision cameras by numeric address. Any other id (a serial, a name) makes
// Aravis discover devices, which broadcasts on every interface: allowed only when the config says so.

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

#include "drivers/camera.hpp"

typedef struct _ArvCamera ArvCamera;
typedef struct _ArvStream ArvStream;
typedef struct _ArvBuffer ArvBuffer;

namespace handeye {

struct AravisCameraConfig {
  std::string id = "127.0.0.1";  // numeric address (GigE Vision) or, with allow_discovery, a serial or name
  bool allow_discovery = false;
  CameraSettings settings;
  bool gain_configured = false;  // camera.gain is in the configuration; otherwise the camera keeps its own
  // "software" (a trigger command for each grab), "free-run", or the input line of a hardware trigger as
  // the camera names it ("Line1"). Free run and hardware lines take the first frame whose exposure began
  // after the grab did: its first packet came at least an exposure and a frame period (a frame's readout
  // takes no longer, 1/AcquisitionFrameRate) after the grab began.
  std::string trigger = "software";
  int offset_x = 0, offset_y = 0;              // the image's top left corner on the (binned) sensor, px
  int binning = 1;                             // horizontal and vertical
  std::chrono::seconds release_when_idle{30};  // without a grab; 0: keep control of the camera
  int retries = 3;  // incomplete frames tried again this many times, within grab()'s timeout
  std::chrono::milliseconds reopen_backoff{500};  // after a failed (re)open; doubles up to 8 times this
};

struct AravisFloatFeature;  // exposure or gain, in aravis_camera.cpp

struct AravisCameraStats {
  int incomplete = 0;  // frames that came with packets missing (buffer status not success), retried
  int timeouts = 0;    // grabs that got no frame at all within their timeout (the frame was lost)
  int lost = 0;        // times the camera stopped answering (cable pulled, camera restarted)
  int reopens = 0;     // successful opens after the first
  int releases = 0;    // times control was let go of after release_when_idle without a grab
  int stale = 0;       // frames dropped as exposed before their grab began (free run, hardware line)
};

class AravisCamera : public Camera {
 public:
  explicit AravisCamera(AravisCameraConfig config);
  ~AravisCamera() override;
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  Result<void> open() override;
  // Both apply now, or when the camera is next taken; set_gain() leaves the camera's gain alone unless
  // config.gain_configured. An error when the camera has no such feature: the camera works without it.
  Result<void> set_exposure_us(double exposure_us) override;
  Result<void> set_gain(double gain) override;
  Result<Frame> grab(std::chrono::milliseconds timeout) override;
  CameraInfo info() const override;

  AravisCameraStats stats() const;  // since construction

 private:
  enum class Applied { set, absent };

  Result<void> take();  // open(), holding mutex_
  void close();
  // The camera stopped answering: keep the connection aside, a clean close would wait out GVCP timeouts.
  void abandon();
  void release_abandoned();
  Result<void> reopen();
  Result<void> open_device();
  Result<void> check_control() const;
  Result<void> configure();
  Result<void> set_region();
  Result<void> check_region() const;
  Result<std::string> trigger_source() const;
  Result<void> set_trigger();
  Result<Applied> apply(const AravisFloatFeature& feature, double value);
  void drain();
  ArvBuffer* next_frame(std::chrono::steady_clock::time_point deadline,
                        std::chrono::system_clock::time_point begun);
  void back_off();  // no reopen attempt before next_open_
  void release_when_idle(std::stop_token stop);

  AravisCameraConfig config_;
  CameraInfo info_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  ArvCamera* abandoned_camera_ = nullptr;
  ArvStream* abandoned_stream_ = nullptr;
  bool opened_ = false;  // once, ever: later opens are reopens
  std::chrono::steady_clock::time_point next_open_{};
  std::chrono::milliseconds backoff_{0};
  std::chrono::nanoseconds frame_period_{0};  // free run and hardware lines: 1/AcquisitionFrameRate
  AravisCameraStats stats_;
  mutable std::mutex mutex_;  // the caller's thread and the idle release
  std::condition_variable_any used_;
  std::chrono::steady_clock::time_point last_use_{};
  std::jthread idle_;  // lets go of the camera after release_when_idle without a grab
};

}  // namespace handeye
