// A simulated cell does not share its ports: the probes of sim/sim_ports see a GVCP port held by a running
// fake camera or by a socket bound with SO_REUSEADDR, and a TCP listener; a second `handeyed --sim` or
// `handeye sim` beside a running cell exits with a message naming the port.
// Run in a network namespace of their own (tests/CMakeLists.txt), these ports are the test's alone.

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "sim/camera_sim.hpp"
#include "sim/sim_config.hpp"
#include "sim/sim_ports.hpp"
#include "tests/support/daemon_fixture.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

// A socket bound to 127.0.0.1:port for the test's duration; port 0 picks a free one (see port()).
class HeldPort {
 public:
  HeldPort(int type, std::uint16_t port, bool reuse) : fd_(::socket(AF_INET, type, 0)) {
    const int on = 1;
    if (reuse) {
      ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
      ::setsockopt(fd_, SOL_SOCKET, SO_REUSEPORT, &on, sizeof on);
    }
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(port);
    bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
             (type != SOCK_STREAM || ::listen(fd_, 1) == 0);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~HeldPort() { ::close(fd_); }
  HeldPort(const HeldPort&) = delete;
  HeldPort& operator=(const HeldPort&) = delete;

  bool bound() const { return bound_; }
  std::uint16_t port() const { return port_; }

 private:
  int fd_;
  bool bound_ = false;
  std::uint16_t port_ = 0;
};

SimDevicesOptions free_port_options() {
  SimDevicesOptions o = default_sim_options();
  o.robot.remote_port = o.robot.server_port = o.laser_port = 0;
  return o;
}

TEST(SimPorts, FreePortsPass) {
  auto ok = check_sim_ports(default_sim_options(), {{"PLC", "127.0.0.1", 5020}});
  EXPECT_TRUE(ok) << ok.error().message;
}

// Held with SO_REUSEADDR, the port would take a second such socket without an error; the probe is refused.
TEST(SimPorts, AGvcpPortBoundWithReuseIsTaken) {
  HeldPort first(SOCK_DGRAM, kGvcpPort, true);
  ASSERT_TRUE(first.bound());
  HeldPort second(SOCK_DGRAM, kGvcpPort, true);
  EXPECT_TRUE(second.bound()) << "SO_REUSEADDR no longer shares a UDP port: the probe may be moot";

  EXPECT_FALSE(udp_port_free("127.0.0.1", kGvcpPort));
  auto ok = check_sim_ports(free_port_options());
  ASSERT_FALSE(ok);
  EXPECT_EQ(ok.error().kind, ErrorKind::refused);
  EXPECT_NE(ok.error().message.find("simulated camera (GigE Vision GVCP): UDP 127.0.0.1:3956 is in use"),
            std::string::npos)
      << ok.error().message;
}

TEST(SimPorts, ARunningSimulatedCameraHoldsItsPort) {
  auto camera = CameraSim::start("127.0.0.1", "HE-SIM-0001");
  ASSERT_TRUE(camera) << camera.error().message;
  EXPECT_FALSE(udp_port_free("127.0.0.1", kGvcpPort));
  auto second = CameraSim::start("127.0.0.1", "HE-SIM-0002");
  ASSERT_FALSE(second);
  EXPECT_NE(second.error().message.find("UDP 127.0.0.1:3956"), std::string::npos) << second.error().message;
  camera->reset();
  EXPECT_TRUE(udp_port_free("127.0.0.1", kGvcpPort));
}

TEST(SimPorts, ATakenTcpPortIsNamed) {
  HeldPort listener(SOCK_STREAM, 0, true);
  ASSERT_TRUE(listener.bound());
  SimDevicesOptions o = free_port_options();
  o.laser_port = listener.port();
  auto ok = check_sim_ports(o);
  ASSERT_FALSE(ok);
  EXPECT_EQ(
      ok.error().message,
      fmt::format("laser (Modbus TCP): TCP 127.0.0.1:{} is in use by another program", listener.port()));

  auto plc = check_sim_ports(free_port_options(), {{"PLC", "127.0.0.1", listener.port()}});
  ASSERT_FALSE(plc);
  EXPECT_NE(plc.error().message.find(fmt::format("PLC: TCP 127.0.0.1:{}", listener.port())),
            std::string::npos);
}

// The daemon's fixture: a directory of its own, a free PLC port (port_), handeyed --sim as a process.
class SecondCell : public testing::Daemon {
 protected:
  // Waits for the program to exit: its exit code (-1 if it did not) and what it wrote to `log`.
  static std::pair<int, std::string> finish(testing::ChildProcess& program, const fs::path& log) {
    EXPECT_TRUE(program.started());
    const auto status = program.wait(60s);
    EXPECT_TRUE(status) << "still running";
    std::ifstream in(log);
    std::string text((std::istreambuf_iterator<char>(in)), {});
    return {status && WIFEXITED(*status) ? WEXITSTATUS(*status) : -1, text};
  }
  std::pair<int, std::string> handeye_sim() {
    testing::ChildProcess sim({testing::kBin + "/handeye", "sim"}, (dir_ / "sim.log").string());
    return finish(sim, dir_ / "sim.log");
  }
};

TEST_F(SecondCell, RefusesToStartBesideARunningOne) {
  auto first = SimDevices::start(free_port_options());
  ASSERT_TRUE(first) << first.error().message;

  auto daemon = start_sim_daemon();
  auto [daemon_exit, daemon_err] = finish(*daemon, dir_ / "handeyed.log");
  EXPECT_EQ(daemon_exit, 1);
  EXPECT_NE(daemon_err.find("handeyed: cannot start:"), std::string::npos) << daemon_err;
  EXPECT_NE(daemon_err.find("UDP 127.0.0.1:3956 is in use"), std::string::npos) << daemon_err;

  auto [sim_exit, sim_err] = handeye_sim();
  EXPECT_EQ(sim_exit, 1);
  EXPECT_NE(
      sim_err.find("handeye sim: error: simulated camera (GigE Vision GVCP): UDP 127.0.0.1:3956 is in use"),
      std::string::npos)
      << sim_err;
}

TEST_F(SecondCell, ATakenTcpPortIsNamedToo) {
  HeldPort plc(SOCK_STREAM, port_, true);
  ASSERT_TRUE(plc.bound());
  auto daemon = start_sim_daemon();
  auto [daemon_exit, daemon_err] = finish(*daemon, dir_ / "handeyed.log");
  EXPECT_EQ(daemon_exit, 1);
  EXPECT_NE(daemon_err.find(fmt::format("PLC: TCP 127.0.0.1:{} is in use", port_)), std::string::npos)
      << daemon_err;

  HeldPort robot(SOCK_STREAM, default_sim_options().robot.remote_port, true);
  ASSERT_TRUE(robot.bound());
  auto [sim_exit, sim_err] = handeye_sim();
  EXPECT_EQ(sim_exit, 1);
  EXPECT_NE(sim_err.find("robot (Remote Ethernet): TCP 127.0.0.1:5000 is in use"), std::string::npos)
      << sim_err;
}

}  // namespace
}  // namespace handeye
