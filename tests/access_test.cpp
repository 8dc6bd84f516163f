// Who may command the robot and how much a client may take (DESIGN.md 12): the address lists and the
// token on their own, then the daemon binary on the simulated cell with a [daemon] section of the test's,
// over both PLC interfaces.

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <fstream>

#include "daemon/access.hpp"
#include "daemon/config.hpp"
#include "tests/support/daemon_fixture.hpp"
#include "tests/support/modbus_plc.hpp"

namespace handeye::testing {
namespace {

asio::ip::address ip(const char* text) {
  return asio::ip::make_address(text);
}

TEST(Network, HoldsItsAddressesAndNoOthers) {
  const auto net = parse_network("192.168.10.0/24");
  ASSERT_TRUE(net);
  EXPECT_TRUE(net->contains(ip("192.168.10.0")));
  EXPECT_TRUE(net->contains(ip("192.168.10.255")));
  EXPECT_FALSE(net->contains(ip("192.168.11.1")));
  EXPECT_FALSE(net->contains(ip("10.192.168.10")));
  // A dual-stack socket reports IPv4 peers IPv4-mapped.
  EXPECT_TRUE(net->contains(ip("::ffff:192.168.10.7")));
  EXPECT_FALSE(net->contains(ip("::ffff:192.168.12.7")));
  const auto host = parse_network("10.0.0.5");
  ASSERT_TRUE(host);
  EXPECT_TRUE(host->contains(ip("10.0.0.5")));
  EXPECT_FALSE(host->contains(ip("10.0.0.4")));
  const auto v6 = parse_network("fd00::/8");
  ASSERT_TRUE(v6);
  EXPECT_TRUE(v6->contains(ip("fd12:3456::1")));
  EXPECT_FALSE(v6->contains(ip("fe80::1")));
  EXPECT_FALSE(v6->contains(ip("127.0.0.1")));
  const auto any = parse_network("0.0.0.0/0");
  ASSERT_TRUE(any);
  EXPECT_TRUE(any->contains(ip("8.8.8.8")));
  EXPECT_FALSE(any->contains(ip("::1")));  // every IPv4 address, not every address
}

TEST(Network, RefusesWhatIsNotANumericAddressOrPrefix) {
  for (const char* bad :
       {"localhost", "10.0.0.0/33", "10.0.0.0/-1", "10.0.0.0/", "fd00::/129", "10.0.0.0/8x", ""})
    EXPECT_FALSE(parse_network(bad)) << bad;
}

TEST(AccessPolicy, ControlFollowsAllowUnlessItsOwnListIsGiven) {
  AccessPolicy p;
  EXPECT_TRUE(p.may_connect(ip("203.0.113.9")));  // no list: anyone who reaches the port
  p.allow = {*parse_network("192.168.0.0/24")};
  EXPECT_FALSE(p.may_connect(ip("203.0.113.9")));
  EXPECT_TRUE(p.may_control(ip("192.168.0.20")));
  p.control_allow = std::vector<Network>{*parse_network("192.168.0.10")};
  EXPECT_TRUE(p.may_control(ip("192.168.0.10")));
  EXPECT_FALSE(p.may_control(ip("192.168.0.20")));
}

TEST(AccessPolicy, ControlCommandsNeedTheRightsReadingOnesNever) {
  AccessPolicy p;
  p.token = "0123456789abcdef";
  Caller reader{.id = 1, .peer = "10.0.0.9:4000", .may_control = false};
  Caller controller{.id = 2, .peer = "10.0.0.10:4000", .may_control = true};
  const proto::Request laser = proto::Laser{.on = true}, abort = proto::CalibAbort{}, pose = proto::Pose{};
  EXPECT_FALSE(refusal(p, reader, pose));
  EXPECT_EQ(refusal(p, reader, laser)->code, proto::Code::forbidden);
  EXPECT_EQ(refusal(p, reader, abort)->code, proto::Code::forbidden);
  EXPECT_EQ(refusal(p, controller, laser)->code, proto::Code::unauthorized);
  controller.authenticated = true;
  EXPECT_FALSE(refusal(p, controller, laser));
  for (const char* command :
       {"CALIB START", "SENSOR START", "VERIFY START", "CALIB SOLVE", "CAPTURE", "LASER OFF"})
    EXPECT_TRUE(refusal(p, reader, *proto::parse_request(command))) << command;
  for (const char* command : {"PING", "STATUS", "POSE", "CALIB RESULT", "SENSOR RESULT", "VERIFY RESULT",
                              "RUNS", "HELP", "AUTH x", "QUIT"})
    EXPECT_FALSE(refusal(p, reader, *proto::parse_request(command))) << command;
}

TEST(AccessPolicy, TheTokenMatchesOnlyItself) {
  EXPECT_TRUE(token_matches("0123456789abcdef", "0123456789abcdef"));
  EXPECT_FALSE(token_matches("0123456789abcdef", "0123456789abcdeF"));
  EXPECT_FALSE(token_matches("0123456789abcdef", "0123456789abcde"));
  EXPECT_FALSE(token_matches("0123456789abcdef", "0123456789abcdef0"));
  EXPECT_FALSE(token_matches("0123456789abcdef", ""));
  EXPECT_FALSE(token_matches("", ""));  // no token configured is not a token of ""
}

// Admission (DESIGN.md 12): one host holds at most its share; when every place is taken, only a client that
// may control gets in, by closing the idle client with the oldest request, a reader first.
TEST(Admission, OneHostHoldsItsShareAndControlClosesTheOldestIdleReader) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const ClientLimits limits{.max_clients = 4, .max_clients_per_host = 2};
  std::vector<ClientView> clients = {
      {.id = 1, .host = ip("10.0.0.2"), .may_control = false, .idle = true, .last_request = t0 + 5s},
      {.id = 2, .host = ip("10.0.0.2"), .may_control = false, .idle = true, .last_request = t0 + 1s},
  };
  const Admission third = admit(limits, clients, ip("10.0.0.2"), true);
  EXPECT_FALSE(third.admitted);
  EXPECT_NE(third.refusal.find("too many clients from 10.0.0.2"), std::string::npos) << third.refusal;
  EXPECT_TRUE(admit(limits, clients, ip("10.0.0.3"), false).admitted);  // another host still gets in
  clients.push_back({.id = 3, .host = ip("10.0.0.3"), .may_control = true, .idle = true, .last_request = t0});
  clients.push_back(
      {.id = 4, .host = ip("10.0.0.4"), .may_control = false, .idle = false, .last_request = t0});
  // Full: a reader is refused; the PLC closes the oldest idle reader (2), not the older controller (3) nor
  // the busy one (4).
  EXPECT_FALSE(admit(limits, clients, ip("10.0.0.9"), false).admitted);
  const Admission plc = admit(limits, clients, ip("10.0.0.1"), true);
  ASSERT_TRUE(plc.admitted);
  EXPECT_EQ(plc.evict, 2u);
  clients.push_back(
      {.id = 5, .host = ip("10.0.0.5"), .may_control = false, .idle = true, .last_request = t0 + 500ms});
  clients.push_back(
      {.id = 6, .host = ip("10.0.0.2"), .may_control = false, .idle = true, .last_request = t0 + 7s});
  const ClientLimits six{.max_clients = 6, .max_clients_per_host = 3};
  // Readers 1, 2, 6 on 10.0.0.2 and 5 alone on 10.0.0.5: the crowded host gives its oldest, not the oldest.
  clients[1].idle = false;
  EXPECT_EQ(admit(six, clients, ip("10.0.0.1"), true).evict, 1u);
  for (ClientView& c : clients) c.idle = c.may_control;  // only the controller is idle: it is never closed
  EXPECT_FALSE(admit(six, clients, ip("10.0.0.1"), true).admitted);
}

TEST(LogThrottle, ABurstPerSourceThenOneLineSayingHowManyWereLeftOut) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  LogThrottle throttle(3, 10s);
  int logged = 0, suppressed = 0, reported = 0;
  for (int i = 0; i < 1000; ++i) logged += throttle.allow("10.0.0.5", t0 + i * 1ms, suppressed);
  EXPECT_EQ(logged, 3);
  EXPECT_TRUE(throttle.allow("10.0.0.6", t0 + 2s, suppressed));  // another source has its own burst
  EXPECT_TRUE(throttle.allow("10.0.0.5", t0 + 11s, reported));
  EXPECT_EQ(reported, 997);
}

TEST(Auth, TheTokenIsOneWordAsWritten) {
  const auto r = proto::parse_request("auth abc=+/X");
  ASSERT_TRUE(r);
  EXPECT_EQ(std::get<proto::Auth>(*r).token, "abc=+/X");
  EXPECT_FALSE(proto::parse_request("AUTH"));
  EXPECT_FALSE(proto::parse_request("AUTH one two"));
}

// The sections handeyed --sim --config reads ([daemon], [validate], [mqtt]), alone.
class DaemonSection : public ::testing::Test {
 protected:
  Result<void> apply(const std::string& toml) {
    const fs::path file =
        fs::temp_directory_path() / ("daemon_section_" + std::to_string(::getpid()) + ".toml");
    std::ofstream(file) << toml;
    auto ok = apply_sim_sections(file, config_);
    fs::remove(file);
    return ok;
  }
  DaemonConfig config_;
};

TEST_F(DaemonSection, ShipsListeningOnLoopbackOnly) {
  EXPECT_EQ(config_.listen, "127.0.0.1");
  std::ifstream shipped(kTestData + "/../../systemd/handeyed.toml");
  std::string text((std::istreambuf_iterator<char>(shipped)), {});
  EXPECT_NE(text.find("\nlisten = \"127.0.0.1\"\n"), std::string::npos);
}

TEST_F(DaemonSection, AHostNameIsAConfigErrorNotAStartFailure) {
  const auto ok = apply("[daemon]\nlisten = \"localhost\"\n");
  ASSERT_FALSE(ok);
  EXPECT_NE(ok.error().message.find(":2:"), std::string::npos) << ok.error().message;
  EXPECT_NE(ok.error().message.find("daemon.listen"), std::string::npos) << ok.error().message;
}

TEST_F(DaemonSection, ReadsTheListsTheTokenAndTheLimits) {
  ASSERT_TRUE(
      apply("[daemon]\nallow = [\"192.168.0.0/24\", \"::1\"]\ncontrol_allow = [\"192.168.0.10\"]\n"
            "token = \"abcdefghijkl=+/\"\nmax_clients = 4\nidle_timeout_s = 30\n"));
  EXPECT_EQ(config_.access.allow.size(), 2u);
  ASSERT_TRUE(config_.access.control_allow);
  EXPECT_TRUE(config_.access.may_control(ip("192.168.0.10")));
  EXPECT_FALSE(config_.access.may_control(ip("192.168.0.11")));
  EXPECT_EQ(config_.access.token, "abcdefghijkl=+/");
  EXPECT_EQ(config_.limits.max_clients, 4);
  EXPECT_EQ(config_.limits.idle_timeout, std::chrono::seconds(30));
}

// [validate] over the generated configuration: the limits given change, the others keep their values.
TEST_F(DaemonSection, ReadsTheValidationLimitsToo) {
  config_.run.limits.max_std_deg = 0.3;
  ASSERT_TRUE(apply("[validate]\nmax_std_mm = 2.5\nmax_K_mm = 1.0\nrobot_max_rms_px = 0.7\n"));
  EXPECT_EQ(config_.run.limits.max_std_mm, 2.5);
  EXPECT_EQ(config_.run.limits.max_K_mm, 1.0);
  EXPECT_EQ(config_.robot_calib.max_rms_px, 0.7);
  EXPECT_EQ(config_.run.limits.max_std_deg, 0.3);
  const auto ok = apply("[validate]\nmax_std_mm = -1\n[sensor]\nfile = \"x.yaml\"\n");
  ASSERT_FALSE(ok);
  EXPECT_NE(ok.error().message.find("validate.max_std_mm"), std::string::npos) << ok.error().message;
  EXPECT_NE(ok.error().message.find("only [daemon], [validate], [mqtt]"), std::string::npos)
      << ok.error().message;
  config_.chessboard.plan.poses = 8;
  EXPECT_FALSE(apply("[validate]\nsensor_min_views = 10\n"));
}

TEST_F(DaemonSection, AnIPv6ListenAddressNeedsTheModbusInterfaceOff) {
  EXPECT_TRUE(apply("[daemon]\nlisten = \"::\"\nmodbus_port = 0\n"));
}

TEST_F(DaemonSection, RefusesBadListsTokensAndOtherSections) {
  for (const char* bad : {"[daemon]\nallow = [\"10.0.0.0/40\"]\n", "[daemon]\nallow = \"10.0.0.1\"\n",
                          "[daemon]\ncontrol_allow = [1]\n", "[daemon]\ntoken = \"short\"\n",
                          "[daemon]\ntoken = \"has a space in it\"\n", "[daemon]\nmax_clients = 0\n",
                          "[daemon]\nidle_timeout_s = 0\n", "[robot]\nhost = \"10.0.0.1\"\n",
                          "[daemon]\nallow = []\n", "[daemon]\nlisten = \"::\"\n"})
    EXPECT_FALSE(apply(bad)) << bad;
}

class Access : public Daemon {
 protected:
  // handeyed --sim with `daemon` as the body of its [daemon] section.
  std::unique_ptr<ChildProcess> start(const std::string& daemon, std::vector<std::string> extra = {}) {
    const fs::path file = dir_ / "handeyed.toml";
    std::ofstream(file) << "[daemon]\n" << daemon;
    extra.insert(extra.end(), {"--config", file.string()});
    return start_sim_daemon({}, std::move(extra));
  }
  bool log_has(const std::string& text) {
    std::ifstream in(dir_ / "handeyed.log");
    return std::string((std::istreambuf_iterator<char>(in)), {}).find(text) != std::string::npos;
  }
};

TEST_F(Access, OutsideControlAllowAClientMayOnlyRead) {
  auto daemon = start("control_allow = [\"10.9.9.9\"]\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_TRUE(plc.ask("PING").ok);
  EXPECT_TRUE(plc.ask("STATUS").ok);
  const proto::Reply pose = plc.ask("POSE");
  EXPECT_TRUE(pose.ok) << pose.message;  // it failed once under ASan, unexplained: say why next time
  for (const char* command : {"LASER ON", "TEACH target=circle", "CAPTURE", "CALIB START", "CALIB ABORT",
                              "SENSOR START", "CALIB SOLVE"}) {
    const auto r = plc.ask(command);
    EXPECT_FALSE(r.ok) << command;
    EXPECT_EQ(r.code, proto::Code::forbidden) << command << ": " << r.message;
  }
  EXPECT_EQ(plc.get("STATUS", "state"), "idle");     // nothing started
  EXPECT_EQ(plc.get("TAUGHT", "circle"), "config");  // nothing taught, and a reader may ask
  EXPECT_FALSE(fs::exists(dir_ / "data" / "taught.json"));
  EXPECT_TRUE(log_has("may only read (daemon.control_allow)"));
}

TEST_F(Access, OutsideAllowAConnectionIsClosedAtOnceAndLogged) {
  auto daemon = start("allow = [\"10.0.0.0/8\"]\n");
  // The daemon is up when its log says it listens.
  for (int i = 0; i < 600 && !log_has("listening on"); ++i) std::this_thread::sleep_for(100ms);
  RawPlc raw(port_, 10);
  ASSERT_TRUE(raw.connected());
  raw.send("PING\n");
  EXPECT_EQ(raw.line(), "");
  EXPECT_TRUE(log_has("(not in daemon.allow)"));
}

TEST_F(Access, WithATokenControlWaitsForAuth) {
  auto daemon = start("token = \"cell-7-secret-token\"\nlog_level = \"debug\"\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  auto r = plc.ask("LASER ON");
  EXPECT_EQ(r.code, proto::Code::unauthorized) << r.message;
  EXPECT_TRUE(plc.ask("STATUS").ok);  // reading needs no token
  const auto before = std::chrono::steady_clock::now();
  r = plc.ask("AUTH cell-7-secret-tokeN");
  EXPECT_EQ(r.code, proto::Code::unauthorized);
  EXPECT_GE(std::chrono::steady_clock::now() - before, 900ms);  // a guess costs a second
  EXPECT_EQ(plc.ask("LASER ON").code, proto::Code::unauthorized);
  EXPECT_TRUE(plc.ask("AUTH cell-7-secret-token").ok);
  EXPECT_TRUE(plc.ask("LASER ON").ok);
  EXPECT_TRUE(plc.ask("LASER OFF").ok);
  // Per connection: a new one starts without.
  Plc other(port_);
  ASSERT_TRUE(other.connect());
  EXPECT_EQ(other.ask("LASER ON").code, proto::Code::unauthorized);
  EXPECT_FALSE(log_has("cell-7-secret-token"));  // never logged, not even at debug
}

TEST_F(Access, OverMaxClientsTheNextIsToldAndClosedAndIdleOnesAreClosed) {
  // Readers (outside control_allow): none of them can make room for another.
  auto daemon = start("max_clients = 2\nidle_timeout_s = 2\ncontrol_allow = [\"127.0.0.2\"]\n");
  Plc first(port_), second(port_);
  ASSERT_TRUE(first.connect());
  ASSERT_TRUE(second.connect());
  EXPECT_TRUE(first.ask("PING").ok);
  EXPECT_TRUE(second.ask("PING").ok);
  {
    RawPlc third(port_);
    EXPECT_TRUE(third.line().starts_with("ERR 503 too many clients (daemon.max_clients = 2)"));
    EXPECT_EQ(third.line(), "");
  }
  // Two seconds without a request: both are closed, and a PLC gets in.
  std::this_thread::sleep_for(3s);
  RawPlc again(port_);
  again.send("PING\n");
  EXPECT_EQ(again.line().substr(0, 7), "OK pong");
  EXPECT_FALSE(first.line().request("PING", 2s));
}

// A client that sends requests but never reads the replies is closed once the daemon's writes have
// waited idle_timeout: it must not hold its place for good.
TEST_F(Access, AClientThatDoesNotReadItsRepliesIsClosed) {
  auto daemon = start("idle_timeout_s = 2\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  const int small = 4096;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port_);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  // Requests until the daemon stops taking them: its replies fill both buffers, its write waits.
  std::string burst;
  for (int i = 0; i < 1000; ++i) burst += "HELP\n";
  for (int refused = 0; refused < 20;)
    if (::send(fd, burst.data(), burst.size(), MSG_NOSIGNAL | MSG_DONTWAIT) < 0) {
      ++refused;
      std::this_thread::sleep_for(20ms);
    }
  for (int i = 0; i < 100 && !log_has("not reading its replies"); ++i) std::this_thread::sleep_for(100ms);
  EXPECT_TRUE(log_has("not reading its replies for 2 s, closing"));
  ::close(fd);
}

// Clients cannot take the file handles a run needs: with a limit of 160 (the daemon's own sockets and
// files take some 60), 300 connections leave CAPTURE able to write its images.
TEST_F(Access, ConnectionsNeverTakeTheHandlesACaptureNeeds) {
  const fs::path file = dir_ / "handeyed.toml";
  std::ofstream(file) << "[daemon]\n";
  ChildProcess daemon({"/usr/bin/prlimit", "--nofile=160:160", kBin + "/handeyed", "--sim", "--data-dir",
                       (dir_ / "data").string(), "--port", std::to_string(port_), "--config", file.string()},
                      (dir_ / "handeyed.log").string());
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  std::vector<std::unique_ptr<RawPlc>> crowd;
  for (int i = 0; i < 300; ++i)  // three a host, so that max_clients, not the hosts' share, turns them away
    crowd.push_back(std::make_unique<RawPlc>(port_, 5, fmt::format("127.0.0.{}", 2 + i / 3).c_str()));
  std::this_thread::sleep_for(500ms);  // all accepted or turned away
  for (const char* id : {"a", "b", "c"}) {
    const auto r = plc.ask(std::string("CAPTURE id=") + id);
    EXPECT_TRUE(r.ok || r.code == proto::Code::rejected) << r.message;  // measured or not, but recorded
  }
  int images = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir_ / "data"))
    images += e.path().extension() == ".png";
  EXPECT_EQ(images, 6);  // laser on and off, each
  EXPECT_TRUE(log_has("daemon.max_clients"));
}

// A client may send its next request before the reply to the last (PROTOCOL.md): never refused for its
// own previous command.
TEST_F(Access, AClientsPipelinedCommandsAreServedInOrder) {
  auto daemon = start("");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  RawPlc raw(port_, 10);
  std::string burst;
  constexpr int kPairs = 200;
  for (int i = 0; i < kPairs; ++i) burst += "LASER ON\nLASER OFF\n";
  raw.send(burst);
  int refused = 0;
  for (int i = 0; i < kPairs; ++i) {
    refused += raw.line() != "OK laser=on\r\n";
    refused += raw.line() != "OK laser=off\r\n";
  }
  EXPECT_EQ(refused, 0);
  raw.send("CAPTURE id=a\nLASER OFF\nCAPTURE id=b\nLASER OFF\n");
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(raw.line().substr(0, 2), "OK");
    EXPECT_EQ(raw.line(), "OK laser=off\r\n");
  }
}

// Clients polling POSE as fast as they can do not keep another out of the devices.
TEST_F(Access, PollingNeverLocksControlOut) {
  auto daemon = start("");
  Plc control(port_);
  ASSERT_TRUE(control.connect());
  std::atomic<bool> done{false};
  std::atomic<int> polls{0};
  std::vector<std::thread> pollers;
  for (int i = 0; i < 4; ++i)
    pollers.emplace_back([&, i] {
      RawPlc raw(port_, 10, fmt::format("127.0.0.{}", 2 + i).c_str());
      while (!done) {
        raw.send("POSE\n");
        if (raw.line().substr(0, 7) == "OK pose") ++polls;
      }
    });
  // LASER commands until the pollers have polled 20 times meanwhile (however slow the machine makes
  // either), at least 20 of them; none may be refused.
  int refused = 0, commands = 0;
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while ((commands < 20 || polls < 20) && std::chrono::steady_clock::now() < deadline)
    refused += !control.ask(commands++ % 2 ? "LASER OFF" : "LASER ON").ok;
  const auto start = control.ask("CALIB START poses=6");
  done = true;
  for (auto& t : pollers) t.join();
  EXPECT_EQ(refused, 0) << "of " << commands;
  EXPECT_TRUE(start.ok) << start.message;
  EXPECT_GE(polls, 20) << "in 60 s of " << commands << " commands";
  EXPECT_TRUE(control.ask("CALIB ABORT").ok);
}

// With a token, Modbus (which cannot send AUTH) may read but not command: the write gets exception 1
// (illegal function), and takes nothing; outside control_allow likewise.
TEST_F(Access, ModbusCommandsFollowTheSameRules) {
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon = start("token = \"cell-7-secret-token\"\n", {"--modbus-port", std::to_string(modbus_port)});
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  EXPECT_EQ(registers.write(proto::modbus::kTarget, 1), EMBXILFUN);   // the sphere, for TEACH
  EXPECT_EQ(registers.write(proto::modbus::kCommand, 5), EMBXILFUN);  // LASER ON
  const auto r = registers.read();
  EXPECT_EQ(r[proto::modbus::kCommand], 0);  // not taken: the PLC's own command, if any, stays there
  EXPECT_EQ(r[proto::modbus::kTarget], 0);
  EXPECT_EQ(r[proto::modbus::kErrorCode], 0);
  EXPECT_EQ(r[proto::modbus::kState], 0);
}

TEST_F(Access, ModbusOutsideControlAllowMayOnlyRead) {
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon = start("control_allow = [\"10.9.9.9\"]\n", {"--modbus-port", std::to_string(modbus_port)});
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  EXPECT_EQ(registers.write(proto::modbus::kCommand, 4), EMBXILFUN);  // SENSOR START
  const auto r = registers.read();
  EXPECT_EQ(r[proto::modbus::kCommand], 0);
  EXPECT_EQ(r[proto::modbus::kState], 0);
  EXPECT_TRUE(log_has("command refused (not in daemon.control_allow)"));
}

// One host (127.0.0.2, say a PC that polls) holds at most max_clients_per_host; with every place taken by
// readers, the PLC still gets in to send CALIB ABORT, and the oldest idle reader makes room.
TEST_F(Access, NoHostCanKeepThePlcOut) {
  auto daemon = start("max_clients = 9\ncontrol_allow = [\"127.0.0.1\"]\n");
  Plc plc(port_);  // an idle controller: its place is the ninth
  ASSERT_TRUE(plc.connect());
  std::vector<std::unique_ptr<RawPlc>> readers;
  for (const char* host : {"127.0.0.2", "127.0.0.3"}) {
    for (int i = 0; i < 4; ++i) {
      readers.push_back(std::make_unique<RawPlc>(port_, 5, host));
      readers.back()->send("PING\n");
      ASSERT_EQ(readers.back()->line().substr(0, 7), "OK pong") << host << " " << i;
    }
    RawPlc fifth(port_, 5, host);
    EXPECT_TRUE(fifth.line().starts_with("ERR 503 too many clients from " + std::string(host))) << host;
    EXPECT_TRUE(fifth.closed());
  }
  RawPlc another_reader(port_, 5, "127.0.0.4");
  EXPECT_EQ(another_reader.line().substr(0, 24), "ERR 503 too many clients");
  RawPlc control(port_, 5);
  control.send("CALIB ABORT\n");
  EXPECT_EQ(control.line(), "OK state=idle\r\n");
  EXPECT_EQ(readers.front()->line(), "ERR 503 closed: too many clients\r\n");  // the oldest request
  EXPECT_TRUE(readers.front()->closed());
  readers[1]->send("PING\n");
  EXPECT_EQ(readers[1]->line().substr(0, 7), "OK pong");  // the others stay
}

// The idle clock runs from the last complete request: bytes that end no request (one a second, say) do not
// keep a place longer than silence does.
TEST_F(Access, TricklingHoldsAPlaceNoLongerThanSilence) {
  auto daemon = start("idle_timeout_s = 2\n");  // request_timeout_s (10 s) is not reached in 8 s
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  RawPlc trickle(port_, 1);
  trickle.send("PING\n");
  ASSERT_EQ(trickle.line().substr(0, 7), "OK pong");
  const auto start = std::chrono::steady_clock::now();
  bool closed = false;
  while (!closed && std::chrono::steady_clock::now() - start < 8s) {
    closed = !trickle.try_send("S") || trickle.closed();  // a byte a second, never a line end
  }
  EXPECT_TRUE(closed) << "still open after 8 s of trickling";
  EXPECT_TRUE(log_has("no request for 2 s, closing"));
}

// A request begun must end within request_timeout, however long idle_timeout is.
TEST_F(Access, ARequestBegunMustEndInTime) {
  auto daemon = start("idle_timeout_s = 600\nrequest_timeout_s = 1\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  RawPlc slow(port_, 5);
  slow.send("STAT");
  EXPECT_TRUE(slow.closed());
  EXPECT_TRUE(log_has("a request not completed for 1 s, closing"));
}

// A Siemens TSEND of a STRING[254] variable: two header bytes (maximum and actual length), then the whole
// stored string, of which the rest is whatever the variable held before.
TEST_F(Access, S7StringFramingReadsWhatATsendOfAStringSends) {
  auto daemon = start("framing = \"s7_string\"\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  plc.line().close();
  RawPlc s7(port_);
  const auto s7_string = [](std::string_view text, std::string_view old) {
    std::string bytes = {char(254), char(text.size())};
    bytes += text;
    bytes += old;
    bytes.resize(2 + 254, 'x');
    return bytes;
  };
  s7.send(s7_string("PING", "STATUS and older text"));
  EXPECT_EQ(s7.line().substr(0, 8), "OK pong ");
  const std::string status = s7_string("#4 STATUS", "");
  s7.send(status.substr(0, 100));  // split across segments
  s7.send(status.substr(100));
  EXPECT_EQ(s7.line().substr(0, 15), "#4 OK state=idl");
  s7.send(std::string{char(10), char(20)});  // actual over maximum: not an S7 STRING
  EXPECT_EQ(s7.line().substr(0, 7), "ERR 400");
  EXPECT_TRUE(s7.closed());
}

// Function 4 serves the same map as function 3; a request whose body comes a second after its header
// (a retransmission) is answered, and a client that trickles its frame holds up no other.
TEST_F(Access, ModbusServesBothFunctionsAndWaitsForASlowBodyWithoutStallingOthers) {
  namespace mb = proto::modbus;
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon = start("", {"--modbus-port", std::to_string(modbus_port)});
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  EXPECT_EQ(registers.read(true), registers.read());
  // Read holding registers 0..19, transaction 7: the header now, the body 1.2 s later.
  const std::string header = {0, 7, 0, 0, 0, 6, 1}, body = {3, 0, 0, 0, mb::kRegisterCount};
  RawPlc slow(modbus_port, 5);
  slow.send(header);
  const auto start = std::chrono::steady_clock::now();
  int reads = 0;
  while (std::chrono::steady_clock::now() - start < 1200ms) {
    registers.read();  // each answered at once (a 2 s response timeout) while the slow frame waits
    ++reads;
  }
  EXPECT_GT(reads, 5);
  slow.send(body);
  char reply[64];
  const ssize_t n = ::recv(slow.fd(), reply, sizeof reply, MSG_WAITALL);
  ASSERT_EQ(n, 9 + 2 * mb::kRegisterCount);
  EXPECT_EQ(reply[1], 7);  // its transaction
  EXPECT_EQ(reply[7], 3);  // function 3, no exception
}

// Modbus too: one host holds at most max_clients_per_host (4).
TEST_F(Access, ModbusHoldsAtMostTheHostsShare) {
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon = start("", {"--modbus-port", std::to_string(modbus_port)});
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  RawPlc second(modbus_port, 5), third(modbus_port, 5), fourth(modbus_port, 5), fifth(modbus_port, 5);
  EXPECT_TRUE(fifth.closed());
  RawPlc other_host(modbus_port, 2, "127.0.0.2");
  EXPECT_FALSE(other_host.closed());  // still open when the receive times out
  registers.read();
}

}  // namespace
}  // namespace handeye::testing
