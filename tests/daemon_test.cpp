// handeyed as a process, over its PLC port, as a PLC uses it: a whole automatic calibration against
// `handeye sim` (two processes) checked against the simulator's truth; SIGKILL in the middle of a run,
// restart, resume; systemd's notify protocol through a socket the test owns; and what a confused or
// hostile client sends.

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <thread>

#include "calib/epson_pose.hpp"
#include "drivers/net/line_client.hpp"
#include "proto/protocol.hpp"
#include "tests/support/process.hpp"
#include "tools/common/sim_truth.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using testing::ChildProcess;

const std::string kBin = HANDEYE_BIN_DIR;

// A PLC: one connection, one request at a time.
class Plc {
 public:
  explicit Plc(std::uint16_t port) : line_("127.0.0.1", port) {}

  // Connects, retrying while the daemon starts.
  bool connect(std::chrono::seconds within = 60s) {
    const auto deadline = std::chrono::steady_clock::now() + within;
    while (std::chrono::steady_clock::now() < deadline) {
      if (line_.connect(1s)) return true;
      std::this_thread::sleep_for(100ms);
    }
    return false;
  }
  proto::Reply ask(const std::string& request, std::chrono::seconds timeout = 60s) {
    auto text = line_.request(request, timeout);
    EXPECT_TRUE(text) << request << ": " << (text ? "" : text.error().message);
    if (!text) return {};
    auto reply = proto::parse_reply(*text);
    EXPECT_TRUE(reply) << *text;
    return reply ? *reply : proto::Reply{};
  }
  std::string get(const std::string& request, const std::string& key) {
    return std::string(ask(request).get(key).value_or(""));
  }
  // Polls STATUS until the state is none of running, solving; returns the last STATUS.
  proto::Reply wait_run(std::chrono::seconds within = 300s) {
    const auto deadline = std::chrono::steady_clock::now() + within;
    proto::Reply s;
    do {
      s = ask("STATUS");
      const auto state = s.get("state").value_or("");
      if (state != "running" && state != "solving") return s;
      std::this_thread::sleep_for(200ms);
    } while (std::chrono::steady_clock::now() < deadline);
    ADD_FAILURE() << "the run did not end";
    return s;
  }
  LineClient& line() { return line_; }

 private:
  LineClient line_;
};

class Daemon : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("handeyed_" + std::to_string(::getpid()) +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    port_ = static_cast<std::uint16_t>(testing::free_tcp_port());
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  std::unique_ptr<ChildProcess> start_sim_daemon(std::vector<std::string> env = {}) {
    return std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/handeyed", "--sim", "--data-dir", (dir_ / "data").string(),
                                 "--port", std::to_string(port_)},
        (dir_ / "handeyed.log").string(), std::move(env));
  }

  // The tool of a CALIB RESULT against the truth file: (translation mm, rotation deg).
  std::pair<double, double> error_against_truth(const proto::Reply& result, const fs::path& truth_file) {
    auto X_true = read_truth(truth_file);
    EXPECT_TRUE(X_true);
    double t[6] = {};
    const std::string tool(result.get("tool").value_or(""));
    EXPECT_EQ(std::sscanf(tool.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &t[0], &t[1], &t[2], &t[3], &t[4], &t[5]),
              6)
        << tool;
    const Eigen::Isometry3d X = EpsonPose{t[0], t[1], t[2], t[3], t[4], t[5]}.to_isometry();
    const double rot =
        Eigen::AngleAxisd(X.linear() * X_true->linear().transpose()).angle() * 180.0 / std::numbers::pi;
    return {(X.translation() - X_true->translation()).norm(), rot};
  }

  nlohmann::json read_json(const fs::path& file) {
    std::ifstream in(file);
    return nlohmann::json::parse(in, nullptr, false);
  }

  fs::path dir_;
  std::uint16_t port_ = 0;
};

TEST_F(Daemon, CalibratesTheSimulatedCellOfHandeyeSim) {
  const fs::path world = dir_ / "world.toml";
  std::ofstream(world) << "[robot]\nremote_port = 0\nserver_port = 0\nspeed_mm_s = 2000\n[laser]\nport = 0\n";
  ChildProcess sim({kBin + "/handeye", "sim", "--world", world.string(), "--truth",
                    (dir_ / "truth.json").string(), "--write-config", (dir_ / "etc").string(), "--plc-port",
                    std::to_string(port_), "--data-dir", (dir_ / "data").string()});
  ASSERT_TRUE(sim.read_until("ready", 60s)) << "handeye sim did not start";
  ChildProcess daemon({kBin + "/handeyed", "--config", (dir_ / "etc" / "handeyed.toml").string()},
                      (dir_ / "handeyed.log").string());
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_EQ(plc.get("STATUS", "state"), "idle");
  const proto::Reply started = plc.ask("CALIB START poses=14");
  ASSERT_TRUE(started.ok) << started.message;
  const std::string run(started.get("run").value_or(""));
  EXPECT_EQ(started.get("poses").value_or(""), "14");
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  EXPECT_EQ(end.get("progress").value_or(""), "14/14");
  const proto::Reply result = plc.ask("CALIB RESULT");
  ASSERT_TRUE(result.ok) << result.message;
  EXPECT_EQ(result.get("run").value_or(""), run);
  EXPECT_LT(std::stod(std::string(result.get("K").value_or("9"))), 0.15);
  const auto [mm, deg] = error_against_truth(result, dir_ / "truth.json");
  EXPECT_LT(mm, 0.2);
  EXPECT_LT(deg, 0.2);

  // The run is a dataset that `handeye solve` reproduces exactly.
  const fs::path run_dir = dir_ / "data" / "runs" / run;
  const nlohmann::json daemon_result = read_json(run_dir / "result.json");
  ASSERT_EQ(daemon_result.value("format", ""), "handeye-result/1");
  ASSERT_EQ(std::system((kBin + "/handeye solve " + run_dir.string() + " --quiet --json " +
                         (dir_ / "again.json").string())
                            .c_str()),
            0);
  const nlohmann::json again = read_json(dir_ / "again.json");
  EXPECT_EQ(again["tool_xyzuvw"], daemon_result["tool_xyzuvw"]);
  EXPECT_EQ(again["K_mm"], daemon_result["K_mm"]);
  daemon.signal(SIGTERM);
  ASSERT_TRUE(daemon.wait(30s));
}

TEST_F(Daemon, SurvivesSigkillMidRunAndResumesWithEveryAcknowledgedCapture) {
  auto daemon = start_sim_daemon();
  std::string run;
  int acknowledged = 0;
  {
    Plc plc(port_);
    ASSERT_TRUE(plc.connect());
    const proto::Reply started = plc.ask("CALIB START poses=12");
    ASSERT_TRUE(started.ok) << started.message;
    run = std::string(started.get("run").value_or(""));
    while (acknowledged < 5) {
      std::this_thread::sleep_for(100ms);
      const proto::Reply s = plc.ask("STATUS");
      ASSERT_EQ(s.get("state").value_or(""), "running");
      acknowledged = std::stoi(std::string(s.get("captures").value_or("0")));
    }
  }
  daemon->signal(SIGKILL);
  ASSERT_TRUE(daemon->wait(10s));
  const fs::path run_dir = dir_ / "data" / "runs" / run;
  const nlohmann::json before = read_json(run_dir / "dataset.json");
  ASSERT_GE(before["captures"].size(), static_cast<size_t>(acknowledged));

  daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_NE(plc.get("RUNS", "runs").find(run + ":interrupted"), std::string::npos);
  const proto::Reply resumed = plc.ask("CALIB START resume=" + run);
  ASSERT_TRUE(resumed.ok) << resumed.message;
  EXPECT_EQ(resumed.get("run").value_or(""), run);
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  const nlohmann::json after = read_json(run_dir / "dataset.json");
  ASSERT_EQ(after["captures"].size(), 12u);
  for (const auto& c :
       before["captures"]) {  // every capture on disk before the kill is still there, unchanged
    const auto same =
        std::ranges::find_if(after["captures"], [&](const auto& a) { return a["id"] == c["id"]; });
    ASSERT_NE(same, after["captures"].end()) << c["id"];
    EXPECT_EQ((*same)["pose"], c["pose"]);
  }
  const auto [mm, deg] = error_against_truth(plc.ask("CALIB RESULT"), dir_ / "data" / "sim-truth.json");
  EXPECT_LT(mm, 0.25);
  EXPECT_LT(deg, 0.25);
}

TEST_F(Daemon, RefusesControlWhileBusyAndAbortsOnRequest) {
  auto daemon = start_sim_daemon();
  Plc plc(port_), other(port_);
  ASSERT_TRUE(plc.connect());
  ASSERT_TRUE(other.connect());
  ASSERT_TRUE(plc.ask("CALIB START poses=30").ok);
  for (const char* control : {"LASER ON", "CAPTURE", "CALIB START", "CALIB SOLVE"}) {
    const proto::Reply r = other.ask(control);
    EXPECT_FALSE(r.ok) << control;
    EXPECT_EQ(r.code, proto::Code::busy) << control;
  }
  const proto::Reply pose = other.ask("POSE");
  EXPECT_TRUE(pose.ok) << pose.message;
  EXPECT_TRUE(other.ask("PING").ok);
  const proto::Reply aborted = other.ask("CALIB ABORT");
  ASSERT_TRUE(aborted.ok) << aborted.message;
  EXPECT_EQ(aborted.get("state").value_or(""), "aborted");
  EXPECT_EQ(plc.get("STATUS", "state"), "aborted");
  EXPECT_NE(plc.get("RUNS", "runs").find(":aborted"), std::string::npos);
}

TEST_F(Daemon, ManualCapturesThenSolve) {
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply c = plc.ask("CAPTURE");
  ASSERT_TRUE(c.ok) << c.message;
  EXPECT_EQ(c.get("id").value_or(""), "0001");
  EXPECT_EQ(c.get("aligned").value_or(""), "yes");
  EXPECT_EQ(plc.get("STATUS", "captures"), "1");
  // One pose cannot determine X: the solve says so instead of answering.
  const proto::Reply solved = plc.ask("CALIB SOLVE");
  EXPECT_FALSE(solved.ok);
  EXPECT_EQ(solved.code, proto::Code::rejected);
}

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

}  // namespace
}  // namespace handeye
