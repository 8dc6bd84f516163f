#pragma once
// The simulated camera: an in-process GigE Vision fake camera (Aravis) on 127.0.0.1 that serves the frame
// it was last given, through the real GigE Vision stream path. The daemon reaches it with its real Aravis
// driver. Frames are rendered beforehand and handed over with set_frame() or set_frames(): the fake
// camera's fill callback runs under its control lock, so it only copies.

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "core/error.hpp"

namespace handeye {

inline constexpr std::uint16_t kGvcpPort = 3956;  // GigE Vision control (GVCP), UDP

class CameraSim {
 public:
  // GVCP listens on UDP 3956 of the address: one fake camera per address (127.0.0.1, 127.0.0.2, ...). Fails
  // when something else holds that port (see sim/sim_ports.hpp), rather than share it.
  // `genicam`: a GenICam XML file to describe the camera with instead of Aravis' own (its features must
  // be the fake camera's registers; tests/data has cameras without gain or software trigger).
  static Result<std::unique_ptr<CameraSim>> start(const std::string& address, const std::string& serial,
                                                  const std::string& genicam = {});
  ~CameraSim();
  CameraSim(const CameraSim&) = delete;
  CameraSim& operator=(const CameraSim&) = delete;

  void set_frame(const cv::Mat& mono8);  // the next frames served; thread-safe
  // The scene with the laser on and off; each exposure shows the one laser_is_on() picks at that moment,
  // as a real camera sees the line the instant it is switched. Thread-safe.
  void set_frames(const cv::Mat& laser_on, const cv::Mat& laser_off);
  void set_laser(std::function<bool()> laser_is_on);
  // Fault: the next n frames lose their data packets on the way (sent as one datagram too large for UDP),
  // so only their leader and trailer arrive and the receiver's stream reports them incomplete. 0 cancels.
  void fail_next_frames(int n);
  // A pulse on the camera's hardware trigger input: with the trigger on (TriggerMode On, a trigger source
  // of register value 1), the fake camera exposes one frame at its next frame tick (25 Hz).
  void pulse_line();
  const std::string& address() const { return address_; }

 private:
  struct Impl;
  explicit CameraSim(std::unique_ptr<Impl> impl, std::string address);
  std::unique_ptr<Impl> impl_;
  std::string address_;
};

}  // namespace handeye
