#pragma once
// Epson RC+ controllers over two TCP channels:
//  - Remote Ethernet (supervision; default port 5000): $Login, $GetStatus, $Reset, $SetMotorsOn, $Start,
//    $Stop. Replies #Cmd,... or !Cmd,code (command names without case); the terminator is a controller
//    setting; one client at a time (a new session is refused until the controller has seen the old one
//    close: the login is tried again shortly); $Start and motor power need Auto mode and Ready, which a
//    paused program (the safeguard opened during a move) is not: connect() stops it and starts it again.
//  - the pose server, drivers/epson/handeye_server.prg, a SPEL+ program started with $Start that serves
//    POSE (Tool 0 RealPos and the joint angles of that point) and GO (joint move) over its own port
//    (OpenNet #201 As Server).
// See drivers/epson/INSTALL.md for the controller set-up.

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "drivers/net/line_client.hpp"
#include "drivers/robot.hpp"

namespace handeye {

struct EpsonConfig {
  std::string host = "127.0.0.1";           // numeric address of the controller
  std::uint16_t remote_port = 5000;         // Remote Ethernet
  std::uint16_t server_port = 2001;         // the pose server's port (RC+ TCP/IP port #201)
  std::string password;                     // Remote Ethernet password, may be empty
  int program = 0;                          // $Start's program number (function main of the project)
  std::string terminator = "\r\n";          // Remote Ethernet's, as set on the controller (CR, LF, CR LF)
  std::chrono::milliseconds timeout{2000};  // every request on either channel but these two:
  // $SetMotorsOn and $Start take seconds on a controller (brakes, servos; loading the program): Epson's
  // own client allows 20 s.
  std::chrono::milliseconds start_timeout{20000};
  // $Start until the pose server accepts, and a lost pose-server connection until it accepts again (the
  // program listens again shortly after its client goes).
  std::chrono::milliseconds server_accept_timeout{5000};
  // $GetStatus on Remote Ethernet after this much silence (0: never): the controller closes a client
  // silent longer than its Remote Ethernet timeout (default 60 s) and may stop the program it started.
  std::chrono::milliseconds keepalive{20000};
};

// What $GetStatus tells beyond RobotStatus.
struct EpsonStatus : RobotStatus {
  // A task is paused ($Pause, or the safeguard opened during a move in Auto mode): neither running nor
  // ready, and it stays so after the safeguard closes, until $Continue or $Stop.
  bool paused = false;
};

// The message for a Remote Ethernet error code (EPSON RC+ User's Guide, "Remote Control").
std::string epson_remote_error(int code);

class EpsonRobot : public Robot {
 public:
  explicit EpsonRobot(EpsonConfig config);

  Result<void> connect() override;
  Result<RobotStatus> status() override;
  Result<FlangeReading> flange_pose() override;
  Result<void> move_to(const EpsonPose& T_base_flange, std::chrono::milliseconds timeout) override;
  Result<void> stop() override;
  Result<void> keep_alive() override;

 private:
  // One Remote Ethernet command: "$Cmd[,args]" -> the fields after "#Cmd," or the mapped error.
  Result<std::string> remote(std::string_view command, std::string_view args = {});
  Result<std::string> remote(std::string_view command, std::string_view args,
                             std::chrono::milliseconds timeout);
  // One pose-server request; reconnects once if the connection had dropped.
  Result<std::string> server(std::string_view line, std::chrono::milliseconds timeout);
  Result<void> start_server();
  Result<void> connect_server();  // retried until server_accept_timeout while the program is not listening
  Result<void> open_remote();     // connect and $Login, retried while the controller holds an old session
  Result<void> login(std::chrono::steady_clock::time_point deadline);  // one try
  Result<void> stop_program(bool paused);  // $Stop of a program left running or paused
  Result<EpsonStatus> epson_status();

  EpsonConfig config_;
  LineClient remote_;
  LineClient server_;
  bool motors_on_ = false;
  std::chrono::steady_clock::time_point last_remote_{};  // the last Remote Ethernet request
};

// Parses "#GetStatus,aaaaaaaaaaa,bbbb" fields (10 or 11 flags: [Test,] Teach, Auto, Warning, SError,
// Safeguard, EStop, Error, Paused, Running, Ready).
std::optional<EpsonStatus> parse_epson_status(std::string_view fields);

// Parses the pose server's reply to POSE: "POSE x y z u v w j1 j2 j3 j4 j5 j6" (mm, degrees; the joints
// of the same instant), or "POSE x y z u v w" from a program older than the joints (no joints). Every
// number finite; any other count is no reply.
std::optional<FlangeReading> parse_pose_reply(std::string_view reply);

}  // namespace handeye
