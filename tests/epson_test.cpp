// The Epson driver (the production client) against the simulated controller on 127.0.0.1, with faults, and
// the kind of each fault's error (what the daemon's reply code follows).

#include <gtest/gtest.h>

#include <asio.hpp>
#include <future>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "drivers/epson/epson_robot.hpp"
#include "sim/epson_sim.hpp"
#include "tests/support/scripted_peer.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;

EpsonSimOptions sim_options(double speed_mm_s = 500.0, std::string password = "") {
  EpsonSimOptions o;
  o.speed_mm_s = speed_mm_s;
  o.speed_deg_s = 1000.0;
  o.password = std::move(password);
  o.motors_on_time = o.start_time = 0ms;  // see SlowMotorsOnAndStartAreWaitedFor
  return o;
}

EpsonConfig config_for(const EpsonSim& sim, std::string password = "") {
  EpsonConfig c;
  c.remote_port = sim.remote_port();
  c.server_port = sim.server_port();
  c.password = std::move(password);
  c.timeout = 500ms;
  c.server_accept_timeout = 500ms;
  return c;
}

// A Remote Ethernet client that sends lines as written and returns the replies as they come.
class RemoteClient {
 public:
  explicit RemoteClient(const EpsonSim& sim, std::string terminator = "\r\n")
      : line_("127.0.0.1", sim.remote_port(), std::move(terminator)) {
    EXPECT_TRUE(line_.connect(1s));
  }
  std::string ask(const std::string& request) {
    auto reply = line_.request(request, 2s);
    return reply ? *reply : "(" + reply.error().message + ")";
  }

 private:
  LineClient line_;
};

// Asks $GetStatus until the reply is `expected` or 2 s pass, and returns the last reply: the simulator's
// thread changes the state when it gets to it, not when the test asks.
std::string status_becomes(RemoteClient& c, const std::string& expected) {
  const auto deadline = std::chrono::steady_clock::now() + 2s;
  std::string got = c.ask("$GetStatus");
  while (got != expected && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(5ms);
    got = c.ask("$GetStatus");
  }
  return got;
}

// A client of the simulated pose server, with the program started (motors on) over Remote Ethernet.
struct PoseServerClient {
  explicit PoseServerClient(EpsonSim& sim) : remote(sim), server("127.0.0.1", sim.server_port()) {
    EXPECT_EQ(remote.ask("$Login,"), "#Login,0");
    EXPECT_EQ(remote.ask("$SetMotorsOn,1"), "#SetMotorsOn,0");
    EXPECT_EQ(remote.ask("$Start,0"), "#Start,0");
    EXPECT_TRUE(sim.wait_server_listening(2s));
    EXPECT_TRUE(server.connect(1s));
  }
  std::string ask(const std::string& request, std::chrono::milliseconds timeout = 2s) {
    auto reply = server.request(request, timeout);
    return reply ? *reply : "(" + reply.error().message + ")";
  }
  RemoteClient remote;
  LineClient server;
};

// The simulated controller answers as the RC+ Remote Ethernet reference says (the expected lines are
// written from the reference, not from the simulator): names without case and echoed as sent, the
// argument counts, quotes for $Execute, the I/O replies in hex, the acceptance conditions (Ready for
// $Start, Auto for every command that controls), and the eleven status flags.
TEST(EpsonSim, RemoteEthernetFollowsTheReference) {
  EpsonSimOptions o = sim_options(500.0, "pw");
  o.variables = {{"gCount", "7"}};
  EpsonSim sim(o);
  RemoteClient c(sim);
  EXPECT_EQ(c.ask("$GetStatus"), "!GetStatus,11");  // no login yet
  EXPECT_EQ(c.ask("$Login,nope"), "!Login,13");
  EXPECT_EQ(c.ask("$login,pw"), "#login,0");
  EXPECT_EQ(c.ask("GetStatus"), "!GetStatus,10");  // no $
  EXPECT_EQ(c.ask("$Frobnicate"), "!Frobnicate,11");
  EXPECT_EQ(c.ask("$GETSTATUS"), "#GETSTATUS,00100000001,0000");  // Auto, Ready
  EXPECT_EQ(c.ask("$SetMotorsOn"), "!SetMotorsOn,12");            // the robot number is required
  EXPECT_EQ(c.ask("$SetMotorsOn,7"), "!SetMotorsOn,15");          // one robot here
  EXPECT_EQ(c.ask("$SetMotorsOn,1"), "#SetMotorsOn,0");
  EXPECT_EQ(c.ask("$Execute,Motor On"), "!Execute,12");  // the command goes in double quotes
  EXPECT_EQ(c.ask("$Execute,\"Speed 20, 20\""), "#Execute,0");
  EXPECT_EQ(c.ask("$SetIOByte,1,&HA5"), "#SetIOByte,0");
  EXPECT_EQ(c.ask("$GetIOByte,1"), "#GetIOByte,A5");
  EXPECT_EQ(c.ask("$GetIO,8"), "#GetIO,1");  // bit 0 of port 1
  EXPECT_EQ(c.ask("$GetIO,9"), "#GetIO,0");
  EXPECT_EQ(c.ask("$GetMemIOWord,0"), "#GetMemIOWord,0000");
  EXPECT_EQ(c.ask("$GetVariable,gcount,Integer"), "#GetVariable,7");
  EXPECT_EQ(c.ask("$GetVariable,gNone,Integer"), "!GetVariable,15");
  EXPECT_EQ(c.ask("$GetCurRobot"), "#GetCurRobot,1");
  EXPECT_EQ(c.ask("$Start,5"), "!Start,15");  // no such function
  EXPECT_EQ(c.ask("$Start,0"), "#Start,0");
  EXPECT_EQ(c.ask("$Start,0"), "!Start,20");                      // a task runs: not Ready
  EXPECT_EQ(c.ask("$GetStatus"), "#GetStatus,00100000010,0000");  // Auto, Running
  EXPECT_EQ(c.ask("$Logout"), "!Logout,20");                      // not while a task runs
  sim.set_teach_mode(true);
  EXPECT_EQ(c.ask("$Stop"), "!Stop,20");                          // Auto needed
  EXPECT_EQ(c.ask("$GetStatus"), "#GetStatus,01000000010,0000");  // Teach, Running
  sim.set_teach_mode(false);
  EXPECT_EQ(c.ask("$Stop"), "#Stop,0");
  sim.set_safeguard(true);
  EXPECT_EQ(c.ask("$Start,0"), "!Start,20");
  EXPECT_EQ(c.ask("$GetStatus"), "#GetStatus,00100100001,0000");  // Auto, Safeguard, Ready
  EXPECT_EQ(c.ask("$Logout"), "#Logout,0");
  EXPECT_EQ(c.ask("$GetStatus"), "!GetStatus,11");
}

// The pause as the RC+ reference describes it: the safeguard opening during a move pauses the program
// (motors off, the arm stopped); closing it leaves the program paused, Running and Ready off, and motor
// power and $Start refused, until $Continue (the move goes on to its target and GO is answered) or $Stop
// (the move is abandoned; the program and its port are gone).
TEST(EpsonSim, ASafeguardOpenDuringAMovePausesTheProgramUntilContinueOrStop) {
  EpsonSim sim(sim_options(100.0));
  PoseServerClient c(sim);
  const EpsonPose start = sim.pose();
  sim.open_safeguard_during_next_move(0ms);  // opens halfway through the 500 ms move, stays open
  auto go = std::async(std::launch::async, [&] { return c.ask("GO 0 400 450 0 0 180", 5s); });
  EXPECT_EQ(status_becomes(c.remote, "#GetStatus,00100100100,0000"), "#GetStatus,00100100100,0000");
  EXPECT_EQ(c.remote.ask("$Continue"), "!Continue,20");  // not with the safeguard open
  sim.set_safeguard(false);
  EXPECT_EQ(c.remote.ask("$GetStatus"), "#GetStatus,00100000100,0000");  // Auto, Paused: not Ready
  EXPECT_EQ(c.remote.ask("$SetMotorsOn,1"), "!SetMotorsOn,20");
  EXPECT_EQ(c.remote.ask("$Start,0"), "!Start,20");
  EXPECT_EQ(sim.moves(), 0);
  EXPECT_EQ(sim.pose().z_mm, start.z_mm);
  EXPECT_EQ(c.remote.ask("$Continue"), "#Continue,0");
  EXPECT_EQ(go.get(), "OK");
  EXPECT_EQ(sim.moves(), 1);
  EXPECT_EQ(sim.pose().z_mm, 450.0);
  EXPECT_EQ(c.remote.ask("$GetStatus"), "#GetStatus,00100000010,0000");  // Running again
  sim.open_safeguard_during_next_move(50ms);                             // closes again soon after
  go = std::async(std::launch::async, [&] { return c.ask("GO 0 400 500 0 0 180", 5s); });
  EXPECT_EQ(status_becomes(c.remote, "#GetStatus,00100000100,0000"), "#GetStatus,00100000100,0000");
  EXPECT_EQ(c.remote.ask("$Stop"), "#Stop,0");
  EXPECT_NE(go.get().find("failed"), std::string::npos);  // the program went: no reply, the port closed
  EXPECT_EQ(sim.moves(), 1);
  EXPECT_EQ(sim.pose().z_mm, 450.0);
  EXPECT_EQ(c.remote.ask("$GetStatus"), "#GetStatus,00100000001,0000");  // Ready
}

// The program checks GO before it moves (SPEL's Val() reads a malformed number as 0, which would send
// the arm towards coordinate 0): six fields, each an optional '-', digits and at most one '.'. The
// simulated program refuses the same lines with the same reply, and the arm stays where it is.
TEST(EpsonSim, AGarbledGoGetsErrAndDoesNotMove) {
  EpsonSim sim(sim_options());
  PoseServerClient c(sim);
  const EpsonPose start = sim.pose();
  for (const std::string go :
       {"GO 1 2 x 4 5 6", "GO 1 2 3", "GO", "GO 0 400 450 0 0 180 7", "GO 0 400 450 0 0 nan",
        "GO 0 400 450 0 0 inf", "GO 0 400 4.5e2 0 0 180", "GO 0 400 450 0 0 18x", "GO 0 400 450 0 0 -",
        "GO 0 400 450.0.0 0 0 180", "GO 0 --400 450 0 0 180", "GO 0 +400 450 0 0 180",
        "GO 0  400 450 0 0 180", "GO 0x1 400 450 0 0 180"}) {
    EXPECT_EQ(c.ask(go), "ERR 12 GO needs six numbers") << go;
  }
  EXPECT_EQ(sim.moves(), 0);
  EXPECT_EQ(sim.pose().x_mm, start.x_mm);
  EXPECT_EQ(sim.pose().z_mm, start.z_mm);
  EXPECT_EQ(c.ask("go -.5 400 450. 0 0 180"), "OK");  // what the program does take: names without case
  EXPECT_EQ(sim.moves(), 1);
  EXPECT_EQ(sim.pose().x_mm, -0.5);
}

// POSE as the program answers it: the six coordinates, then the six joint angles, 4 decimals each.
TEST(EpsonSim, ThePoseServerAnswersPoseWithTheJoints) {
  EpsonSim sim(sim_options());
  PoseServerClient c(sim);
  const std::string reply = c.ask("POSE");
  std::istringstream words(reply);
  std::string word;
  words >> word;
  EXPECT_EQ(word, "POSE");
  int numbers = 0;
  for (; words >> word; ++numbers) {
    const auto dot = word.find('.');
    EXPECT_TRUE(dot != std::string::npos && word.size() - dot - 1 == 4) << word << " in " << reply;
  }
  EXPECT_EQ(numbers, 12) << reply;
  const auto reading = parse_pose_reply(reply);
  ASSERT_TRUE(reading) << reply;
  EXPECT_NEAR(reading->pose.z_mm, sim.pose().z_mm, 1e-4);
  ASSERT_TRUE(reading->joints);
  for (int j = 0; j < 6; ++j) EXPECT_NEAR((*reading->joints)[j], sim.joints()[j], 1e-4) << "joint " << j + 1;
}

// The terminator is a controller setting: the driver set to the same one works with each, and a driver
// set to another one fails clearly instead of hanging (a controller waiting for CR LF never sees LF end a
// line: the request times out).
TEST(Epson, TerminatorIsASettingOfBothSides) {
  for (const std::string t : {"\r\n", "\r", "\n"}) {
    EpsonSimOptions o = sim_options();
    o.terminator = t;
    EpsonSim sim(o);
    EpsonConfig c = config_for(sim);
    c.terminator = t;
    EpsonRobot robot(c);
    auto r = robot.connect();
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_TRUE(robot.flange_pose());
  }
  EpsonSim sim(sim_options());
  EpsonConfig c = config_for(sim);
  c.terminator = "\n";
  auto r = EpsonRobot(c).connect();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::timeout) << r.error().message;
}

// Motor power and program start take seconds on a controller; the driver waits start_timeout for them,
// not the 500 ms of every other request.
TEST(Epson, SlowMotorsOnAndStartAreWaitedFor) {
  EpsonSimOptions o = sim_options();
  o.motors_on_time = 1200ms;
  o.start_time = 700ms;
  EpsonSim sim(o);
  EpsonConfig c = config_for(sim);
  auto r = EpsonRobot(c).connect();
  ASSERT_TRUE(r) << r.error().message;
  c.start_timeout = 600ms;  // less than motor power takes
  r = EpsonRobot(c).connect();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::timeout) << r.error().message;
  EXPECT_NE(r.error().message.find("SetMotorsOn"), std::string::npos) << r.error().message;
}

TEST(Epson, TeachModeAndARefusedLoginAreNamed) {
  EpsonSim sim(sim_options());
  sim.set_teach_mode(true);
  auto r = EpsonRobot(config_for(sim)).connect();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("not in AUTO mode"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);
  sim.set_teach_mode(false);
  sim.refuse_login(98);
  r = EpsonRobot(config_for(sim)).connect();  // also while the controller still holds the last session
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("error 98 (login refused"), std::string::npos) << r.error().message;
}

// The program serves one client: a second connection is not served while the driver holds it. When the
// driver's connection drops, the program listens again after a short gap, and the driver's next request
// waits for it rather than failing on the first refused connect.
TEST(Epson, ThePoseServerServesOneClientAndAcceptsAgain) {
  EpsonSim sim(sim_options());
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  // connect() returns once the kernel has completed the handshake, before the program's WaitNet (the
  // simulator's thread) has taken the connection.
  ASSERT_TRUE(sim.wait_server_clients(1, 2s));
  // The kernel may complete a second handshake before the program stops listening; it is never served.
  LineClient other("127.0.0.1", sim.server_port());
  const bool served = other.connect(300ms) && other.request("POSE", 500ms);
  EXPECT_FALSE(served) << "a second client was served";
  EXPECT_EQ(sim.server_clients(), 1);
  for (int drop = 0; drop < 3; ++drop) {
    sim.drop_connections();  // closed on return: the next request is within the program's 100 ms gap
    auto pose = robot.flange_pose();
    ASSERT_TRUE(pose) << pose.error().message;
  }
  EXPECT_EQ(sim.server_clients(), 4);
}

// The pose server's port stays the controller's while its program does not run (an unexplained CI failure:
// the daemon took the port the sim had let go of, and its robot asked the daemon itself for the pose): no
// other socket on the host can bind it, a client is refused, and once the program runs it is served, also
// again after the client went.
TEST(EpsonSim, ThePoseServersPortIsHeldWhileTheProgramDoesNotRun) {
  EpsonSim sim(sim_options());
  asio::io_context io;
  asio::ip::tcp::acceptor other(io);
  const asio::ip::tcp::endpoint at(asio::ip::make_address("127.0.0.1"), sim.server_port());
  other.open(at.protocol());
  other.set_option(asio::ip::tcp::acceptor::reuse_address(true));
  asio::error_code ec;
  other.bind(at, ec);
  EXPECT_EQ(ec, asio::error::address_in_use) << ec.message();
  LineClient early("127.0.0.1", sim.server_port());
  EXPECT_FALSE(early.connect(300ms)) << "the port listens before the program runs";
  PoseServerClient c(sim);
  EXPECT_EQ(c.ask("POSE").substr(0, 5), "POSE ");
}

// A safeguard opened during a move pauses the program; the GO is never answered (it times out). While
// the safeguard is open the driver cannot recover and says so, naming the pause; once it is closed, the
// next connect stops the paused program and starts it again (it does not finish the interrupted move),
// and the robot moves again.
TEST(Epson, AProgramPausedByTheSafeguardIsStoppedAndStartedAgain) {
  EpsonSim sim(sim_options(100.0));
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  const EpsonPose start = sim.pose();
  const EpsonPose target{0, 400, 450, 0, 0, 180};  // 50 mm at 100 mm/s: 500 ms
  sim.open_safeguard_during_next_move(0ms);
  auto moved = robot.move_to(target, 1s);
  ASSERT_FALSE(moved);
  EXPECT_EQ(moved.error().kind, ErrorKind::timeout) << moved.error().message;
  auto r = robot.connect();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);
  EXPECT_NE(r.error().message.find("safeguard open, and its program is paused: close the safeguard"),
            std::string::npos)
      << r.error().message;
  sim.set_safeguard(false);
  r = robot.connect();
  ASSERT_TRUE(r) << r.error().message;
  auto st = robot.status();
  ASSERT_TRUE(st) << st.error().message;
  EXPECT_TRUE(st->running);
  EXPECT_EQ(sim.moves(), 0);  // stopped, not continued: the interrupted move was not finished
  EXPECT_EQ(sim.pose().z_mm, start.z_mm);
  moved = robot.move_to(target, 2s);
  ASSERT_TRUE(moved) << moved.error().message;
  EXPECT_EQ(sim.pose().z_mm, 450.0);
}

// A controller that still holds the session this side has just closed refuses the next login (connect()
// closes and logs in again at once): the driver tries again shortly, a few times within its timeout.
TEST(Epson, ALoginRefusedWhileTheControllerHoldsTheOldSessionIsTriedAgain) {
  EpsonSimOptions o = sim_options();
  o.session_hold = 150ms;
  EpsonSim sim(o);
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  auto r = robot.connect();
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_GE(sim.remote_refusals(), 1);
  EXPECT_TRUE(robot.flange_pose());
}

// Another client holds the one session: the driver gives up after a few tries, within its timeout.
TEST(Epson, ALoginRefusedForLongGivesUpWithinTheTimeout) {
  EpsonSim sim(sim_options());
  RemoteClient other(sim);
  EXPECT_EQ(other.ask("$GetStatus"), "!GetStatus,11");  // the simulator has taken it as its client
  const auto t0 = std::chrono::steady_clock::now();
  auto r = EpsonRobot(config_for(sim)).connect();
  const auto took = std::chrono::steady_clock::now() - t0;
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable) << r.error().message;
  EXPECT_EQ(sim.remote_refusals(), 5);
  EXPECT_GE(took, 300ms);  // pauses of 20, 40, 80 and 160 ms
  EXPECT_LE(took, 600ms);  // the 500 ms timeout, and some slack
}

TEST(EpsonStatus, ParsesTenAndElevenFlags) {
  auto s = parse_epson_status("00100000001,0000");  // RC+ 7: Test first; Auto and Ready
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->ready);
  EXPECT_TRUE(s->automatic);
  EXPECT_FALSE(parse_epson_status("01000000001,0000")->automatic);  // Teach
  EXPECT_FALSE(s->estop);
  s = parse_epson_status("0100111010,0517");  // RC+ 5: Teach first; Auto, Safeguard, EStop, Error, Running
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->safeguard && s->estop && s->error && s->running);
  EXPECT_FALSE(s->ready);
  EXPECT_EQ(s->code, 517);
  EXPECT_FALSE(s->paused);
  s = parse_epson_status("00100000100,0000");  // Auto, Paused: neither running nor ready
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->paused && s->automatic);
  EXPECT_FALSE(s->running || s->ready || s->error);
  EXPECT_FALSE(parse_epson_status("0010000000x,0000"));
  EXPECT_FALSE(parse_epson_status("00100000001"));
  EXPECT_FALSE(parse_epson_status("001,0000"));
}

// The pose server's POSE reply (drivers/epson/handeye_server.prg): the pose, then the six joint angles
// of the same instant; the six numbers of a program older than the joints are a pose without joints.
// Every other count, and a number that is not finite, is no reply.
TEST(EpsonPoseReply, TwelveNumbersCarryTheJointsAndSixNone) {
  auto r = parse_pose_reply(
      "POSE 12.5000 380.2500 470.0000 10.0000 -5.0000 175.0000 95.1200 -12.3400 30.0000 0.5000 -72.0001 "
      "180.0000");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->pose.y_mm, 380.25);
  EXPECT_EQ(r->pose.w_deg, 175.0);
  ASSERT_TRUE(r->joints);
  EXPECT_EQ(*r->joints, (Joints{95.12, -12.34, 30.0, 0.5, -72.0001, 180.0}));
  r = parse_pose_reply("POSE -32.2530 367.4530 506.0160 89.6210 2.3820 171.8040");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->pose.x_mm, -32.253);
  EXPECT_FALSE(r->joints);
  for (const char* bad :
       {"POSE 1 2 3 4 5 6 7", "POSE 1 2 3 4 5 6 7 8 9 10 11 12 13", "POSE 1 2 3 4 5", "POSE",
        "POSE 1 2 3 4 5 6 7 8 9 10 11 nan", "POSE 1 2 3 4 5 6 7 8 9 10 11 -inf", "POSE nan 2 3 4 5 6",
        "POSE 1 2 3 4 5 6 7 8 9 10 11 1x", "POSE 1 2 3 4 5 6 7 8 9 10 11 +1", "pose 1 2 3 4 5 6",
        "OK 1 2 3 4 5 6", "ERR 12 unknown request"})
    EXPECT_FALSE(parse_pose_reply(bad)) << bad;
}

// The driver against a pose server that answers POSE as scripted (the simulator answers Remote Ethernet):
// twelve numbers give the joints, six a pose without them, and a reply of seven or thirteen numbers or
// with a NaN is an error that names the reply.
TEST(Epson, ReadsTheJointsOfThePoseAndRefusesABadReply) {
  using Step = testing::ScriptedPeer::Step;
  const std::vector<std::string> replies = {
      "POSE 1.0000 400.0000 500.0000 0.0000 0.0000 180.0000 90.0000 -10.0000 20.0000 0.0000 -80.0000 90.0000",
      "POSE 1.0000 400.0000 500.0000 0.0000 0.0000 180.0000",
      "POSE 1.0000 400.0000 500.0000 0.0000 0.0000 180.0000 90.0000",
      "POSE 1.0000 400.0000 500.0000 0.0000 0.0000 180.0000 90.0000 -10.0000 20.0000 0.0000 -80.0000 90.0000 "
      "1",
      "POSE 1.0000 400.0000 500.0000 0.0000 0.0000 180.0000 90.0000 -10.0000 nan 0.0000 -80.0000 90.0000"};
  std::vector<Step> script = {{Step::accept, {}}};
  for (const std::string& reply : replies) {
    script.push_back({Step::expect, "POSE\r\n"});
    script.push_back({Step::send, reply + "\r\n"});
  }
  testing::ScriptedPeer pose_server(script);
  EpsonSim sim(sim_options());
  EpsonConfig c = config_for(sim);
  c.server_port = pose_server.port();
  EpsonRobot robot(c);
  ASSERT_TRUE(robot.connect());
  auto reading = robot.flange_pose();
  ASSERT_TRUE(reading) << reading.error().message;
  EXPECT_EQ(reading->pose.y_mm, 400.0);
  ASSERT_TRUE(reading->joints);
  EXPECT_EQ(*reading->joints, (Joints{90.0, -10.0, 20.0, 0.0, -80.0, 90.0}));
  reading = robot.flange_pose();
  ASSERT_TRUE(reading) << reading.error().message;
  EXPECT_EQ(reading->pose.w_deg, 180.0);
  EXPECT_FALSE(reading->joints);
  for (size_t i = 2; i < replies.size(); ++i) {
    reading = robot.flange_pose();
    ASSERT_FALSE(reading) << replies[i];
    EXPECT_EQ(reading.error().kind, ErrorKind::device);
    EXPECT_NE(reading.error().message.find("bad POSE reply '" + replies[i] + "'"), std::string::npos)
        << reading.error().message;
  }
}

// A controller whose Remote Ethernet timeout is 600 ms, and a run that talks only to the pose server for
// 2 s: without keep-alive the controller closes Remote Ethernet and stops the program (the pose server
// goes); with it every pose is read.
TEST(Epson, KeepAliveHoldsRemoteEthernetOpenWhileOnlyThePoseServerIsAsked) {
  for (const auto keepalive : {0ms, 200ms}) {
    EpsonSimOptions o = sim_options();
    o.remote_timeout = 600ms;
    EpsonSim sim(o);
    EpsonConfig c = config_for(sim);
    c.keepalive = keepalive;
    c.server_accept_timeout = 150ms;  // a stopped program does not listen again: fail soon
    EpsonRobot robot(c);
    ASSERT_TRUE(robot.connect());
    int read = 0;
    for (int i = 0; i < 20; ++i, std::this_thread::sleep_for(100ms)) read += robot.flange_pose() ? 1 : 0;
    if (keepalive.count() == 0) {
      EXPECT_EQ(sim.remote_timeouts(), 1);
      EXPECT_LT(read, 20) << "the program was stopped with Remote Ethernet";
    } else {
      EXPECT_EQ(sim.remote_timeouts(), 0);
      EXPECT_EQ(read, 20);
    }
  }
}

// Idle: nothing asked at all; keep_alive(), as the daemon calls it, is what keeps the channel.
TEST(Epson, KeepAliveWhileIdleSendsGetStatusWhenDue) {
  EpsonSimOptions o = sim_options();
  o.remote_timeout = 600ms;
  EpsonSim sim(o);
  EpsonConfig c = config_for(sim);
  c.keepalive = 200ms;
  EpsonRobot robot(c);
  ASSERT_TRUE(robot.connect());
  for (int i = 0; i < 15; ++i, std::this_thread::sleep_for(100ms)) ASSERT_TRUE(robot.keep_alive());
  EXPECT_EQ(sim.remote_timeouts(), 0);
  EXPECT_TRUE(robot.flange_pose());
}

TEST(Epson, ConnectsReadsThePoseAndMoves) {
  EpsonSim sim(sim_options(2000.0, "pw"));
  EpsonRobot robot(config_for(sim, "pw"));
  ASSERT_TRUE(robot.connect());
  auto st = robot.status();
  ASSERT_TRUE(st) << st.error().message;
  EXPECT_TRUE(st->running);
  EXPECT_TRUE(st->motors_on);
  auto pose = robot.flange_pose();
  ASSERT_TRUE(pose) << pose.error().message;
  EXPECT_NEAR(pose->pose.y_mm, 400.0, 1e-3);
  EXPECT_TRUE(pose->joints);  // the simulated program reports them, as the real one does
  const EpsonPose target{12.5, 380.25, 470.0, 10.0, -5.0, 175.0};
  auto moved = robot.move_to(target, 5s);
  ASSERT_TRUE(moved) << moved.error().message;
  EXPECT_EQ(sim.moves(), 1);
  EXPECT_NEAR(sim.pose().x_mm, 12.5, 1e-9);
  pose = robot.flange_pose();
  ASSERT_TRUE(pose);
  EXPECT_NEAR(pose->pose.z_mm, 470.0, 1e-3);
  EXPECT_NEAR(pose->pose.w_deg, 175.0, 1e-3);
  ASSERT_TRUE(robot.stop());
  st = robot.status();
  ASSERT_TRUE(st);
  EXPECT_FALSE(st->running);
}

TEST(Epson, WrongPasswordIsNamed) {
  EpsonSim sim(sim_options(500.0, "secret"));
  EpsonRobot robot(config_for(sim, "guess"));
  auto r = robot.connect();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("error 13 (Login password is wrong)"), std::string::npos)
      << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::device);  // the controller answered, with an error code
}

TEST(Epson, EmergencyStopRefusesConnectAndMotion) {
  EpsonSim sim(sim_options());
  {
    EpsonRobot robot(config_for(sim));
    ASSERT_TRUE(robot.connect());
    sim.set_estop(true);
    auto moved = robot.move_to({0, 400, 480, 0, 0, 180}, 2s);
    ASSERT_FALSE(moved);
    EXPECT_NE(moved.error().message.find("emergency stop"), std::string::npos) << moved.error().message;
    EXPECT_EQ(moved.error().kind, ErrorKind::device);  // the pose server's ERR reply
  }  // Remote Ethernet takes one client: the first one leaves (and is held a moment: the login is retried)
  EpsonRobot again(config_for(sim));
  auto r = again.connect();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("emergency stop"), std::string::npos);
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);  // $GetStatus shows it: not ready, nothing refused yet
}

TEST(Epson, ControllerErrorIsResetOnConnect) {
  EpsonSim sim(sim_options());
  sim.set_error(4103);
  EpsonRobot robot(config_for(sim));
  auto r = robot.connect();
  ASSERT_TRUE(r) << r.error().message;
  auto st = robot.status();
  ASSERT_TRUE(st);
  EXPECT_FALSE(st->error);
}

TEST(Epson, SlowReplyTimesOutThenRecovers) {
  EpsonSim sim(sim_options());
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  sim.set_reply_delay(800ms);  // beyond the 500 ms timeout
  auto pose = robot.flange_pose();
  ASSERT_FALSE(pose);
  EXPECT_NE(pose.error().message.find("timed out after 500 ms"), std::string::npos) << pose.error().message;
  EXPECT_EQ(pose.error().kind, ErrorKind::timeout);
  sim.set_reply_delay(0ms);
  // The late reply goes to the closed connection, not the next request; then the program listens again.
  ASSERT_TRUE(sim.wait_server_listening(2s));
  pose = robot.flange_pose();
  ASSERT_TRUE(pose) << pose.error().message;
  EXPECT_NEAR(pose->pose.z_mm, 500.0, 1e-3);
}

TEST(Epson, DroppedConnectionsAreReopened) {
  EpsonSim sim(sim_options());
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  sim.drop_connections();  // the controller holds the dropped session a moment: the login is retried
  auto pose = robot.flange_pose();
  ASSERT_TRUE(pose) << pose.error().message;
  auto st = robot.status();
  ASSERT_TRUE(st) << st.error().message;
}

TEST(Epson, MoveErrorCarriesTheControllersReason) {
  EpsonSim sim(sim_options());
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  sim.fail_next_move("target out of range");
  auto moved = robot.move_to({0, 900, 480, 0, 0, 180}, 2s);
  ASSERT_FALSE(moved);
  EXPECT_NE(moved.error().message.find("GO failed: 4003"), std::string::npos);
  EXPECT_EQ(moved.error().kind, ErrorKind::device);
  EXPECT_NE(moved.error().message.find("target out of range"), std::string::npos) << moved.error().message;
  EXPECT_TRUE(robot.move_to({0, 410, 480, 0, 0, 180}, 2s));  // the next one goes
}

TEST(Epson, MoveTakesTimeAndTimesOut) {
  EpsonSim sim(sim_options(100.0));
  EpsonRobot robot(config_for(sim));
  ASSERT_TRUE(robot.connect());
  auto moved = robot.move_to({0, 400, 450, 0, 0, 180}, 100ms);  // 50 mm at 100 mm/s: 500 ms
  ASSERT_FALSE(moved);
  EXPECT_NE(moved.error().message.find("timed out"), std::string::npos);
  EXPECT_EQ(moved.error().kind, ErrorKind::timeout);
}

// The controller goes away under a connected client: the request fails, and so does the reconnect.
TEST(Epson, ControllerGoneIsUnavailable) {
  auto sim = std::make_unique<EpsonSim>(sim_options());
  EpsonRobot robot(config_for(*sim));
  ASSERT_TRUE(robot.connect());
  sim.reset();
  auto pose = robot.flange_pose();
  ASSERT_FALSE(pose);
  EXPECT_EQ(pose.error().kind, ErrorKind::unavailable) << pose.error().message;
  auto st = robot.status();
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().kind, ErrorKind::unavailable) << st.error().message;
}

TEST(Epson, NoControllerIsAClearError) {
  EpsonConfig c;
  c.remote_port = 1;  // nothing listens there
  c.timeout = 300ms;
  EpsonRobot robot(c);
  auto r = robot.connect();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("127.0.0.1:1"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);  // connection refused
  c.host = "controller.local";
  auto named = EpsonRobot(c).connect();
  ASSERT_FALSE(named);
  EXPECT_NE(named.error().message.find("not a numeric IP address"), std::string::npos);
  EXPECT_EQ(named.error().kind, ErrorKind::invalid);  // the configuration
}

}  // namespace
}  // namespace handeye
