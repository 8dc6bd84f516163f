#pragma once
// A simulated Epson RC+ controller that speaks both channels of the real one byte for byte.
//  - Remote Ethernet, as the RC+ User's Guide ("Remote Control", Remote Ethernet) documents it: the whole
//    command set with each command's input acceptance conditions (Auto mode, Ready, no error, no e-stop,
//    safeguard closed), names matched without case and echoed as sent, #Cmd,... and !Cmd,code replies
//    (10-21, 98, 99), the terminator a controller setting, one client at a time, a client silent longer
//    than the Remote Ethernet timeout closed (and the program it started stopped), a closed session still
//    held briefly (a new client refused meanwhile), motor power and program start that take their time.
//  - The pause, as the RC+ reference describes it: the safeguard opening during a move pauses the program
//    (Paused=1, Running=0, Ready=0, motors off, the move stopped short of its target); closing the
//    safeguard leaves it paused until $Continue (the move goes on) or $Stop (the move is abandoned); in
//    between $Start and $SetMotorsOn are refused with error 20, and the paused program answers nothing.
//  - The pose server of drivers/epson/handeye_server.prg (POSE, GO) with the program's semantics: its port
//    is open only while the program runs, it serves one client at a time, it accepts again shortly after
//    its client goes (the program's CloseNet/OpenNet/WaitNet), it answers each request exactly once, and it
//    refuses a GO that is not six numbers as the program's character check does.
// It keeps the robot's pose, moves it at a set speed, and injects the faults the driver must survive.
// Runs its own thread; every public member is thread-safe. Listens on 127.0.0.1 only.

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "core/epson_pose.hpp"
#include "sim/sim_arm.hpp"

namespace handeye {

struct EpsonSimOptions {
  std::string password;
  std::uint16_t remote_port = 0;  // 0: any free port (see remote_port())
  std::uint16_t server_port = 0;
  std::string terminator = "\r\n";  // Remote Ethernet's terminator (a controller setting: CR, LF or CR LF)
  int program = 0;                  // the function number $Start starts the pose server with
  double speed_mm_s = 500.0;        // moves take distance / speed (the slower of translation and rotation)
  double speed_deg_s = 180.0;
  // The arm (DESIGN.md 13): the controller's nominal model, and the true one that puts the flange where
  // it is (the nominal one: an arm without kinematic error).
  RobotModel nominal = default_arm_model();
  RobotModel truth = nominal;
  double pose_noise_mm = 0.0;  // repeatability: where the flange settles about the true pose, per axis
  double pose_noise_deg = 0.0;
  std::uint64_t seed = 1;
  EpsonPose start{0.0, 400.0, 500.0, 0.0, 0.0, 180.0};  // also the Home position
  // The controller's Remote Ethernet timeout: a client silent this long is closed and the program it
  // started is stopped (RC+ default 60 s; 0: never).
  std::chrono::milliseconds remote_timeout{60000};
  // How long $SetMotorsOn (brakes released, servos on) and $Start (the program loaded and started) take
  // before they are answered; real controllers take seconds.
  std::chrono::milliseconds motors_on_time{1000};
  std::chrono::milliseconds start_time{300};
  bool teach_mode = false;  // the pendant's mode switch: Teach takes no remote commands (default Auto)
  // Every reply on either channel this much late (a loaded controller; set_reply_delay() changes it).
  std::chrono::milliseconds reply_delay{0};
  // The program's gap between its client leaving and WaitNet listening again.
  std::chrono::milliseconds server_reopen{100};
  // How long Remote Ethernet still holds a session after its client closed it (the controller has not yet
  // seen the close): a new client in that time is closed at once, as a second client always is.
  std::chrono::milliseconds session_hold{50};
  // Global variables of the project that $GetVariable / $SetVariable reach (name -> value).
  std::map<std::string, std::string> variables;
  // Called with where the flange stands each time the robot arrives (a GO or Home), before GO is
  // answered: what depends on the pose (the camera's view) is in place when the client learns the move
  // is done.
  std::function<void(const Eigen::Isometry3d& T_base_flange)> on_arrival;
};

class EpsonSim {
 public:
  explicit EpsonSim(EpsonSimOptions options);
  ~EpsonSim();
  EpsonSim(const EpsonSim&) = delete;
  EpsonSim& operator=(const EpsonSim&) = delete;

  std::uint16_t remote_port() const;
  std::uint16_t server_port() const;

  EpsonPose pose() const;            // the pose it reports (the last one commanded)
  Eigen::Isometry3d flange() const;  // where the flange stands (the truth: kinematic error, repeatability)
  Joints joints() const;             // the arm's joints, as it reports them
  int moves() const;                 // GO commands completed
  int remote_timeouts() const;       // Remote Ethernet clients closed for silence
  int server_clients() const;        // pose-server connections accepted so far
  int remote_refusals() const;       // Remote Ethernet clients closed at once: a session was held
  // For tests, without guessing how long the simulator's thread takes: true once the pose server has
  // accepted `count` connections in all / is listening for a client, false if `timeout` passes first.
  bool wait_server_clients(int count, std::chrono::milliseconds timeout) const;
  bool wait_server_listening(std::chrono::milliseconds timeout) const;

  // Faults and the operator's hand.
  void set_estop(bool on);        // e-stop: motion refused, status shows it
  void set_safeguard(bool open);  // the safety door; open during a move: paused
  // The safeguard opens halfway through the next GO's move (pausing the program) and closes `open_for`
  // later (0: it stays open until set_safeguard(false)).
  void open_safeguard_during_next_move(std::chrono::milliseconds open_for);
  void set_teach_mode(bool teach);                        // the pendant's mode switch (default Auto)
  void set_error(int code);                               // a controller error (cleared by $Reset)
  void set_reply_delay(std::chrono::milliseconds delay);  // every reply that much late
  void refuse_login(int code);                            // every $Login answers !Login,code (0: stop)
  void drop_connections();                                // close every open connection, now
  void fail_next_move(std::string message);               // the next GO answers ERR

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
