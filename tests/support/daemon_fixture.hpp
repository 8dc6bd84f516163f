#pragma once
// handeyed as a process, over its PLC port, as a PLC uses it: a PLC client and a fixture that starts the
// daemon against the simulated cell in a directory of its own.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <thread>

#include "core/epson_pose.hpp"
#include "drivers/net/line_client.hpp"
#include "io/dataset_io.hpp"
#include "proto/protocol.hpp"
#include "sim/sim_truth.hpp"
#include "tests/support/process.hpp"
#include "tests/support/test_paths.hpp"

namespace handeye::testing {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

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

// A PLC socket that sends raw bytes and reads reply lines (CR LF), as a Siemens or Rockwell PLC does;
// `from` is its own address (another host on loopback: 127.0.0.2, ...).
class RawPlc {
 public:
  explicit RawPlc(std::uint16_t port, int timeout_s = 5, const char* from = "127.0.0.1")
      : fd_(::socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in self{};
    self.sin_family = AF_INET;
    ::inet_pton(AF_INET, from, &self.sin_addr);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&self), sizeof self);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    timeval tv{timeout_s, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~RawPlc() { ::close(fd_); }
  bool connected() const { return connected_; }
  int fd() const { return fd_; }
  void send(std::string_view bytes) {
    ASSERT_EQ(::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL), ssize_t(bytes.size()));
  }
  // Sends what it can: false once the daemon has closed the connection.
  bool try_send(std::string_view bytes) {
    return ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == ssize_t(bytes.size());
  }
  // Whether the daemon closes the connection (end of stream or reset) within the receive timeout; what
  // it sent before is read and dropped.
  bool closed() {
    buffer_.clear();
    char b[512];
    ssize_t n;
    while ((n = ::recv(fd_, b, sizeof b, 0)) > 0) continue;
    return n == 0 || errno == ECONNRESET;
  }
  // The next reply line with its CR LF; empty on timeout or when the daemon closed the connection.
  std::string line() {
    while (buffer_.find("\r\n") == std::string::npos) {
      char b[512];
      const ssize_t n = ::recv(fd_, b, sizeof b, 0);
      if (n <= 0) return {};
      buffer_.append(b, n);
    }
    const size_t end = buffer_.find("\r\n") + 2;
    std::string l = buffer_.substr(0, end);
    buffer_.erase(0, end);
    return l;
  }

 private:
  int fd_;
  bool connected_ = false;
  std::string buffer_;
};

class Daemon : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("handeyed_" + std::to_string(::getpid()) +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    port_ = static_cast<std::uint16_t>(free_tcp_port());
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  std::unique_ptr<ChildProcess> start_sim_daemon(std::vector<std::string> env = {},
                                                 std::vector<std::string> extra_args = {}) {
    std::vector<std::string> args{kBin + "/handeyed",       "--sim",  "--data-dir",
                                  (dir_ / "data").string(), "--port", std::to_string(port_)};
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    return std::make_unique<ChildProcess>(std::move(args), (dir_ / "handeyed.log").string(), std::move(env));
  }

  // The same, in a world of its own: `world` is the world file's TOML (handeye sim's format).
  std::unique_ptr<ChildProcess> start_sim_daemon_in(const std::string& world,
                                                    std::vector<std::string> extra_args = {}) {
    const fs::path file = dir_ / "world.toml";
    std::ofstream(file) << world;
    extra_args.insert(extra_args.end(), {"--world", file.string()});
    return start_sim_daemon({}, std::move(extra_args));
  }
  // The world of a cell whose sensor was calibrated before: the daemon gets the true sensor.yaml, not
  // the nominal one handeyed --sim starts from.
  static constexpr const char* kCalibratedSensor = "[sensor]\ngiven = \"true\"\n";
  // The arm that errs by its repeatability only (DESIGN.md 13), for the tests that check the daemon's
  // pipeline against the truth to what the sensor and the repeatability allow (0.2 mm): on the erring
  // arm X is some 0.45 mm off whatever the pipeline does, and that error is the subject of the tests that
  // use the erring arm (the uncertainty's, the robot calibration's).
  static constexpr const char* kIdealArm = "[robot_errors]\nideal = true\n";
  static inline const std::string kCalibratedSensorIdealArm = std::string(kCalibratedSensor) + kIdealArm;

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

}  // namespace handeye::testing
