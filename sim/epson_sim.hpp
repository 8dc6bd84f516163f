#pragma once
// A simulated Epson RC+ controller that speaks both channels of the real one byte for byte: Remote
// Ethernet ($Login, $GetStatus, $Reset, $SetMotorsOn, $SetMotorsOff, $Start, $Stop, $Execute; CRLF;
// one client) and the pose server of drivers/epson/handeye_server.prg (POSE, GO). It keeps the robot's
// pose, moves it at a set speed, and injects the faults the driver must survive. Runs its own thread;
// every public member is thread-safe. Listens on 127.0.0.1 only.

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "calib/epson_pose.hpp"

namespace handeye {

struct EpsonSimOptions {
  std::string password;
  std::uint16_t remote_port = 0;  // 0: any free port (see remote_port())
  std::uint16_t server_port = 0;
  double speed_mm_s = 500.0;  // moves take distance / speed (the slower of translation and rotation)
  double speed_deg_s = 180.0;
  double pose_noise_mm = 0.0;  // noise of reported poses (repeatability), per axis
  double pose_noise_deg = 0.0;
  std::uint64_t seed = 1;
  EpsonPose start{0.0, 400.0, 500.0, 0.0, 0.0, 180.0};
  // The controller's Remote Ethernet timeout: a client silent this long is closed and the program it
  // started is stopped (RC+ default 60 s; 0: never).
  std::chrono::milliseconds remote_timeout{60000};
  // Called with the exact pose each time the robot arrives (a GO or set_pose()), before GO is answered:
  // what depends on the pose (the camera's view) is in place when the client learns the move is done.
  std::function<void(const EpsonPose&)> on_arrival;
};

class EpsonSim {
 public:
  explicit EpsonSim(EpsonSimOptions options);
  ~EpsonSim();
  EpsonSim(const EpsonSim&) = delete;
  EpsonSim& operator=(const EpsonSim&) = delete;

  std::uint16_t remote_port() const;
  std::uint16_t server_port() const;

  EpsonPose pose() const;  // where the flange is (exact; what it reports carries the noise)
  void set_pose(const EpsonPose& pose);
  int moves() const;            // GO commands completed
  int remote_timeouts() const;  // Remote Ethernet clients closed for silence

  // Faults.
  void set_estop(bool on);                                // e-stop: motion refused, status shows it
  void set_error(int code);                               // a controller error (cleared by $Reset)
  void set_reply_delay(std::chrono::milliseconds delay);  // every reply that much late
  void drop_connections();                                // close every open connection now
  void fail_next_move(std::string message);               // the next GO answers ERR

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
