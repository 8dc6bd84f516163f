#pragma once
// The robot, as the daemon needs it. A new robot driver implements every member:
//   connect()      reach the controller, bring it to a state that accepts motion (or say why not);
//   status()       what the controller reports: motors, e-stop, safeguard, error, ready;
//   flange_pose()  T_base_flange of Tool 0 (the flange), Epson convention, mm and degrees, with the six
//                  joint angles (degrees) of the same instant where the controller reports them (DESIGN.md
//                  13: robot calibration needs them; a driver that cannot read them leaves them out);
//   move_to()      a joint-interpolated move to a flange pose, returning when the robot is there;
//   stop()         stop motion now;
//   keep_alive()   whatever keeps an idle connection to the controller open (the daemon calls it about
//                  once a second while no command is in hand; a no-op when nothing is due).
// Every call has a timeout; a failure comes back as an Error with the controller's reason.

#include <chrono>
#include <string>

#include "core/epson_pose.hpp"
#include "core/error.hpp"
#include "core/flange_reading.hpp"

namespace handeye {

struct RobotStatus {
  bool ready = false;      // started, and no program running
  bool automatic = false;  // in the mode that takes remote commands (Epson: Auto, not Teach)
  bool running = false;    // a program (the pose server) is running
  bool motors_on = false;
  bool estop = false;
  bool safeguard = false;  // safety door open
  bool error = false;
  int code = 0;  // the controller's error or warning code, 0 when none
};

class Robot {
 public:
  virtual ~Robot() = default;
  virtual Result<void> connect() = 0;
  virtual Result<RobotStatus> status() = 0;
  virtual Result<FlangeReading> flange_pose() = 0;
  virtual Result<void> move_to(const EpsonPose& T_base_flange, std::chrono::milliseconds timeout) = 0;
  virtual Result<void> stop() = 0;
  virtual Result<void> keep_alive() = 0;
};

}  // namespace handeye
