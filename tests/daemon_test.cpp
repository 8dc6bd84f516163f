// handeyed's service plumbing, light enough for the sanitizer build: what a confused or hostile client
// sends, and systemd's notify protocol through a socket the test owns.

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <unistd.h>

#include <csignal>
#include <set>

#include "tests/support/daemon_fixture.hpp"
#include "tests/support/modbus_plc.hpp"

namespace handeye::testing {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

TEST_F(Daemon, HostileLinesGetErrAndTheSessionGoesOn) {
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply too_long = plc.ask(std::string(3000, 'A'));
  EXPECT_EQ(too_long.code, proto::Code::too_long);
  EXPECT_TRUE(plc.ask("PING").ok);
  EXPECT_EQ(plc.ask(std::string("PI\x01NG", 5)).code, proto::Code::bad_request);
  EXPECT_EQ(plc.ask("FROB").code, proto::Code::not_found);
  EXPECT_EQ(plc.ask("CALIB START poses=3").code, proto::Code::bad_request);
  EXPECT_EQ(plc.ask("CALIB RESULT").code, proto::Code::not_found);
  EXPECT_EQ(plc.get("ping", "version"), "0.1.0");
  const proto::Reply bye = plc.ask("QUIT");
  EXPECT_TRUE(bye.fields.has_word("bye"));
  EXPECT_FALSE(plc.line().request("PING", 2s));  // the daemon closed this connection
}

TEST_F(Daemon, ARobotFarFromTheTaughtPoseDoesNotStartARun) {
  auto daemon = start_sim_daemon_in(
      "[robot]\nstart = [600.0, -200.0, 700.0, 0.0, 0.0, 180.0]\n[noise]\nrobot_mm = 0.0\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply refused = plc.ask("CALIB START");
  EXPECT_EQ(refused.code, proto::Code::busy);
  EXPECT_NE(refused.message.find("from target.taught_pose"), std::string::npos) << refused.message;
  const proto::Reply s = plc.ask("STATUS");
  EXPECT_EQ(s.get("state").value_or(""), "idle");
  EXPECT_EQ(s.get("run").value_or(""), "-");  // no run was made
  EXPECT_NE(s.get("error").value_or("").find("taught_pose"), std::string::npos);
  EXPECT_EQ(plc.get("RUNS", "runs"), "");
  EXPECT_TRUE(plc.ask("CALIB ABORT").ok);     // nothing to stop: said so, not an error
  const proto::Reply pose = plc.ask("POSE");  // where it was: it did not move
  EXPECT_EQ(pose.get("pose").value_or("").substr(0, 8), "600.000,");
}

// handeyectl as a user runs it: human and JSON output, exit status 0 / 1 / 2.
std::pair<int, std::string> handeyectl(std::uint16_t port, const std::string& args) {
  const CommandRun run =
      run_command(kBin + "/handeyectl --port " + std::to_string(port) + " " + args + " 2>&1");
  return {run.exit_code, run.output};
}

TEST_F(Daemon, HandeyectlSpeaksTheProtocol) {
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  auto [code, out] = handeyectl(port_, "status");
  EXPECT_EQ(code, 0) << out;
  EXPECT_NE(out.find("state: idle\n"), std::string::npos) << out;
  std::tie(code, out) = handeyectl(port_, "--json ping");
  EXPECT_EQ(code, 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out, nullptr, false);
  EXPECT_EQ(j.value("ok", false), true) << out;
  EXPECT_EQ(j.value("version", ""), "0.1.0") << out;
  std::tie(code, out) = handeyectl(port_, "calib result");  // nothing accepted yet: ERR 404
  EXPECT_EQ(code, 1) << out;
  EXPECT_NE(out.find("error 404"), std::string::npos) << out;
  std::tie(code, out) = handeyectl(port_, "send \"CALIB START poses=2\"");
  EXPECT_EQ(code, 1) << out;
  EXPECT_NE(out.find("poses"), std::string::npos) << out;
  std::tie(code, out) = handeyectl(port_, "teach sawtooth");
  EXPECT_EQ(code, 0) << out;
  EXPECT_NE(out.find("target: sawtooth\nsource: file\npose: "), std::string::npos) << out;
  std::tie(code, out) = handeyectl(port_, "taught");
  EXPECT_EQ(code, 0) << out;
  EXPECT_NE(out.find("circle: config\nsphere: config\nsawtooth: file\n"), std::string::npos) << out;
  std::tie(code, out) = handeyectl(port_, "--json taught sawtooth");
  EXPECT_EQ(nlohmann::json::parse(out, nullptr, false).value("source", ""), "file") << out;
  std::tie(code, out) = handeyectl(port_, "teach cube");  // refused before anything is sent
  EXPECT_NE(code, 0) << out;
  EXPECT_EQ(plc.get("TAUGHT", "circle"), "config");
  daemon.reset();  // gone: unreachable is exit status 2
  std::tie(code, out) = handeyectl(port_, "ping");
  EXPECT_EQ(code, 2) << out;
}

// A datagram socket standing in for systemd's notify socket.
class NotifySocket {
 public:
  explicit NotifySocket(const fs::path& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    timeval tv{0, 200000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~NotifySocket() { ::close(fd_); }
  // Messages until one contains `what`, within the timeout.
  bool wait_for(const std::string& what, std::chrono::seconds within) {
    const auto deadline = std::chrono::steady_clock::now() + within;
    char buf[4096];
    while (std::chrono::steady_clock::now() < deadline) {
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n > 0 && std::string(buf, n).find(what) != std::string::npos) return true;
    }
    return false;
  }

 private:
  fs::path path_;
  int fd_ = -1;
};

TEST_F(Daemon, TellsSystemdReadyWatchdogAndStopping) {
  NotifySocket notify(dir_ / "notify.sock");
  auto daemon =
      start_sim_daemon({"NOTIFY_SOCKET=" + (dir_ / "notify.sock").string(), "WATCHDOG_USEC=400000"});
  EXPECT_TRUE(notify.wait_for("READY=1", 60s));
  EXPECT_TRUE(notify.wait_for("WATCHDOG=1", 2s));
  EXPECT_TRUE(notify.wait_for("WATCHDOG=1", 2s));  // and again: it keeps them coming
  daemon->signal(SIGTERM);
  EXPECT_TRUE(notify.wait_for("STOPPING=1", 10s));
  const auto status = daemon->wait(30s);
  ASSERT_TRUE(status);
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0);
}

// A Modbus gateway that closes idle connections: the first LASER after it is answered OK, not 503.
TEST_F(Daemon, TheLaserGatewaysIdleCloseIsNotAnError) {
  auto daemon = start_sim_daemon_in("[laser]\nidle_close_s = 0.5\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  ASSERT_TRUE(plc.ask("LASER ON").ok);
  std::this_thread::sleep_for(1500ms);
  const proto::Reply off = plc.ask("LASER OFF");
  EXPECT_TRUE(off.ok) << off.message;
}

// The controller's failures reach the PLC with the code of their kind: a controller too slow to answer
// (2.5 s against robot.timeout_ms 2000) is 504, a controller in Teach mode is 503 (not ready). Each is
// logged with its code, a few times per period however often the PLC asks.
TEST_F(Daemon, TheControllersFailuresKeepTheirCodes) {
  const struct {
    std::string world;
    proto::Code code;
    std::string said;
  } cases[] = {{"[robot]\nreply_delay_s = 2.5\n", proto::Code::timeout, "timed out"},
               {"[robot]\nmode = \"teach\"\n", proto::Code::unavailable, "AUTO"}};
  for (const auto& c : cases) {
    auto daemon = start_sim_daemon_in(c.world);
    Plc plc(port_);
    ASSERT_TRUE(plc.connect());
    const proto::Reply pose = plc.ask("POSE");
    EXPECT_EQ(pose.code, c.code) << c.world << pose.message;
    EXPECT_NE(pose.message.find(c.said), std::string::npos) << pose.message;
    if (c.code == proto::Code::unavailable) {
      for (int i = 0; i < 20; ++i) EXPECT_EQ(plc.ask("POSE").code, c.code);
    }
    daemon.reset();
    std::ifstream log(dir_ / "handeyed.log");
    int logged = 0;
    for (std::string line; std::getline(log, line);)
      logged += line.find(fmt::format("POSE: ERR {} ", static_cast<int>(c.code))) != std::string::npos;
    EXPECT_GE(logged, 1) << c.world;
    EXPECT_LE(logged, 5) << c.world;
  }
}

// What PLCs send (DESIGN.md section 11): NUL padding, CR only, tags; every reply within 254 bytes.
TEST_F(Daemon, NulPaddedCrOnlyAndTaggedRequestsAreAnswered) {
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  RawPlc raw(port_);
  ASSERT_TRUE(raw.connected());
  raw.send("PING" + std::string(28, '\0'));  // a TSEND of fixed length
  EXPECT_TRUE(raw.line().starts_with("OK pong"));
  raw.send("PING" + std::string(28, '\0'));  // and the next one too (it got ERR 400 byte 0x00)
  EXPECT_TRUE(raw.line().starts_with("OK pong"));
  raw.send("STATUS\r");  // Rockwell
  EXPECT_TRUE(raw.line().starts_with("OK state=idle"));
  raw.send("#42 PING\r\n#7 FROB\n#x PING\n");
  EXPECT_TRUE(raw.line().starts_with("#42 OK pong"));
  EXPECT_TRUE(raw.line().starts_with("#7 ERR 404"));
  EXPECT_TRUE(raw.line().starts_with("ERR 400 a tag is"));
  // An unknown run to resume: 404, and STATUS says why, in a reply that fits a PLC STRING.
  raw.send("#123456789 CALIB START resume=" + std::string(64, 'r') + "\n");
  const std::string refused = raw.line();
  EXPECT_TRUE(refused.starts_with("#123456789 ERR 404")) << refused;
  EXPECT_LE(refused.size(), proto::kMaxReplyBytes);
  raw.send("#123456789 STATUS\n");
  const std::string status = raw.line();
  EXPECT_LE(status.size(), proto::kMaxReplyBytes) << status;
  EXPECT_NE(status.find("error=\"no run"), std::string::npos) << status;
}

// RUNS pages: with thirty runs of long ids on disk (the daemon's form, YYYYMMDD-HHMMSS-N, with a large N),
// each page fits, and the pages list them all.
TEST_F(Daemon, RunsArePagedAndEveryPageFits) {
  std::set<std::string> ids;
  for (int i = 0; i < 30; ++i) {
    const std::string id = fmt::format("20250101-000000-{}", 100000000 + i);
    fs::create_directories(dir_ / "data" / "runs" / id);
    std::ofstream(dir_ / "data" / "runs" / id / "run.json") << nlohmann::json{
        {"format", "handeyed-run/1"},
        {"id", id},
        {"kind", "auto"},
        {"state", "failed"},
        {"plan", nlohmann::json::array()}}.dump();
    std::ofstream(dir_ / "data" / "runs" / id / "dataset.json") << nlohmann::json{
        {"format", "handeye-dataset/1"},
        {"robot", {{"convention", "epson-xyzuvw"}}},
        {"sensor", "sensor.yaml"},
        {"target", {{"kind", "circle"}, {"diameter_mm", 35.0}, {"guide_lines", 9}}},
        {"captures", nlohmann::json::array()}}.dump();
    ids.insert(id);
  }
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  std::set<std::string> listed;
  std::string next = "0";
  for (int pages = 0; next != "-" && pages < 40; ++pages) {
    auto text = plc.line().request("RUNS from=" + next, 10s);
    ASSERT_TRUE(text);
    EXPECT_LE(text->size(), proto::kMaxReplyBody);
    const auto reply = proto::parse_reply(*text);
    ASSERT_TRUE(reply && reply->ok) << *text;
    EXPECT_EQ(reply->get("total").value_or(""), "30");
    const std::string runs(reply->get("runs").value_or(""));
    for (size_t at = 0; at < runs.size();) {
      const size_t comma = std::min(runs.find(',', at), runs.size());
      const std::string item = runs.substr(at, comma - at);
      EXPECT_TRUE(item.ends_with(":failed")) << item;
      listed.insert(item.substr(0, item.find(':')));
      at = comma + 1;
    }
    next = std::string(reply->get("next").value_or("-"));
  }
  EXPECT_EQ(listed, ids);
}

// The Modbus interface without a run: read-only registers refuse writes, commands are answered through
// the same service (register 0 back to 0 once answered, the code in register 4), a command this daemon
// lacks is 404.
TEST_F(Daemon, ModbusRegistersTakeCommandsAndRefuseWrites) {
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon = start_sim_daemon({}, {"--modbus-port", std::to_string(modbus_port)});
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  const auto idle = registers.read();
  EXPECT_EQ(idle[proto::modbus::kState], 0);
  EXPECT_EQ(idle[proto::modbus::kResultCounter], 0);
  EXPECT_EQ(idle[proto::modbus::kErrorCode], 0);
  EXPECT_EQ(registers.write(proto::modbus::kState, 3), EMBXILADD);  // state is the daemon's
  EXPECT_EQ(registers.write(proto::modbus::kK + 1, 7), EMBXILADD);
  // Each command: written, answered (register 0 back to 0), its code in register 4.
  EXPECT_EQ(registers.command(5), 0);    // LASER ON
  EXPECT_EQ(registers.command(3), 404);  // VERIFY START: no result to verify yet
  EXPECT_EQ(registers.command(6), 0);    // LASER OFF: OK clears the error
  auto r = registers.read();
  EXPECT_EQ(r[proto::modbus::kErrorCode], 0);
  EXPECT_EQ(registers.command(99), 400);  // not in the map
  r = registers.read();
  EXPECT_EQ(r[proto::modbus::kErrorCode], 400);
  EXPECT_EQ(registers.command(4), 0);  // SENSOR START: answered once the run has started
  r = registers.read();
  EXPECT_EQ(r[proto::modbus::kState], 1);
  EXPECT_EQ(r[proto::modbus::kProgressTotal], 20);
  EXPECT_NE(plc.get("RUNS", "runs").find(":running"), std::string::npos);
  EXPECT_EQ(registers.command(2), 0);  // CALIB ABORT stops it
  EXPECT_EQ(registers.read()[proto::modbus::kState], 5);
}

}  // namespace
}  // namespace handeye::testing
