// The Modbus laser driver (real libmodbus client) against the simulated laser's real libmodbus server on
// 127.0.0.1 (TCP) and on a pseudo-terminal (RTU); the GPIO driver's failure on a machine without the chip.
// Each failure also has its kind, which the daemon's reply code follows.

#include <gtest/gtest.h>

#include <functional>
#include <thread>

#include "drivers/laser/gpio_laser.hpp"
#include "drivers/laser/modbus_laser.hpp"
#include "sim/laser_sim.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;

ModbusLaserConfig tcp_config(const LaserSim& sim, int address = 0) {
  ModbusLaserConfig c;
  c.port = sim.port();
  c.address = address;
  c.timeout = 200ms;
  return c;
}

// On, then off: the simulator's coil follows, and the driver reads it back.
void expect_switches(ModbusLaser& laser, const LaserSim& sim) {
  ASSERT_TRUE(laser.set(true));
  EXPECT_TRUE(sim.is_on());
  EXPECT_EQ(laser.state().value_or(false), true);
  ASSERT_TRUE(laser.set(false));
  EXPECT_FALSE(sim.is_on());
  EXPECT_EQ(laser.state().value_or(true), false);
}

// A request the simulator drops `drops` times in a row fails (TCP: closed twice, the driver having tried
// once more on a new connection, unavailable; RTU: no answer, timeout); the next one reconnects and lands.
void expect_recovers_from_a_drop(ModbusLaser& laser, LaserSim& sim, ErrorKind kind, int drops) {
  ASSERT_TRUE(laser.set(true));
  sim.drop_next_requests(drops);
  auto r = laser.set(false);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, kind) << r.error().message;
  EXPECT_TRUE(sim.is_on());
  ASSERT_TRUE(laser.set(false));
  EXPECT_FALSE(sim.is_on());
}

// True once `condition` holds, false if it does not within `timeout`: the simulator's thread gets to what
// it does when the machine lets it, not after a fixed time.
bool eventually(const std::function<bool()>& condition, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!condition()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

// A request that times out (200 ms) while the simulator answers at 400 ms: the late reply must not be
// taken for the next request's (TCP: a fresh connection; RTU: the port flushed).
void expect_late_reply_is_not_taken(ModbusLaser& laser, LaserSim& sim) {
  ASSERT_TRUE(laser.set(false));
  sim.set_reply_delay(400ms);
  auto r = laser.set(true);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("switching on"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::timeout);
  sim.set_reply_delay(0ms);
  // The late write lands; the simulator writes its reply under the lock is_on() takes, so once the coil
  // reads on, the late reply is on its way to the client: the next request meets it.
  ASSERT_TRUE(eventually([&] { return sim.is_on(); }, 3s));
  auto s = laser.state();
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_TRUE(*s);  // the delayed write did land
}

TEST(ModbusLaser, SwitchesTheCoil) {
  LaserSim sim;
  ModbusLaser laser(tcp_config(sim));
  expect_switches(laser, sim);
  EXPECT_EQ(laser.settle_time(), 30ms);
}

TEST(ModbusLaser, HoldingRegisterWithItsOwnValues) {
  LaserSim sim(0, 3, 0x55);
  ModbusLaserConfig c = tcp_config(sim, 3);
  c.kind = ModbusLaserConfig::Register::holding;
  c.on_value = 0x55;
  ModbusLaser laser(c);
  expect_switches(laser, sim);
}

TEST(ModbusLaser, TimeoutThenReconnectAnswersTheRightRequest) {
  LaserSim sim;
  ModbusLaser laser(tcp_config(sim));
  expect_late_reply_is_not_taken(laser, sim);
}

TEST(ModbusLaser, DroppedConnectionIsAnErrorThenRecovers) {
  LaserSim sim;
  ModbusLaser laser(tcp_config(sim));
  expect_recovers_from_a_drop(laser, sim, ErrorKind::unavailable, 2);
}

// A gateway that closes idle connections: the first switch after it is still done, on a new connection;
// and so is one whose connection is lost mid-request. Closed in order (FIN) or reset (RST) alike.
TEST(ModbusLaser, AnIdleCloseIsReconnectedTransparently) {
  for (const bool reset : {false, true}) {
    SCOPED_TRACE(reset ? "reset" : "closed");
    LaserSim sim;
    sim.set_idle_close(200ms);
    sim.set_reset_on_close(reset);
    ModbusLaser laser(tcp_config(sim));
    ASSERT_TRUE(laser.set(true));
    std::this_thread::sleep_for(500ms);  // the gateway has closed it
    auto off = laser.set(false);
    ASSERT_TRUE(off) << off.error().message;
    EXPECT_FALSE(sim.is_on());
    EXPECT_EQ(sim.connections(), 2);
    sim.drop_next_requests(1);  // a single lost link mid-use: the same
    auto on = laser.set(true);
    ASSERT_TRUE(on) << on.error().message;
    EXPECT_TRUE(sim.is_on());
    EXPECT_EQ(sim.connections(), 3);
    sim.drop_next_requests(1);  // a read: the same
    auto state = laser.state();
    ASSERT_TRUE(state) << state.error().message;
    EXPECT_TRUE(*state);
    EXPECT_EQ(sim.connections(), 4);
  }
}

// Several masters at once (the daemon and, say, a commissioning tool), as a gateway serves them.
TEST(ModbusLaser, TwoMastersAtOnce) {
  LaserSim sim;
  ModbusLaser a(tcp_config(sim)), b(tcp_config(sim));
  ASSERT_TRUE(a.set(true));
  ASSERT_TRUE(b.state().value_or(false));
  ASSERT_TRUE(b.set(false));
  EXPECT_EQ(a.state().value_or(true), false);
  EXPECT_EQ(sim.connections(), 2);
}

// A unit id that is not behind the gateway: its exception, named, not a silent success.
TEST(ModbusLaser, AnotherUnitIdGetsTheGatewaysException) {
  LaserSim sim;
  sim.set_unit_id(3);
  ModbusLaserConfig c = tcp_config(sim);
  c.unit_id = 1;
  ModbusLaser laser(c);
  auto r = laser.set(true);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::device);
  EXPECT_NE(r.error().message.find("unit 1"), std::string::npos) << r.error().message;
  EXPECT_FALSE(sim.is_on());
  c.unit_id = 3;
  ModbusLaser right(c);
  EXPECT_TRUE(right.set(true));
  EXPECT_TRUE(sim.is_on());
}

TEST(ModbusLaser, NoServerNamesTheAddress) {
  ModbusLaserConfig c;
  c.port = 1;
  ModbusLaser laser(c);
  auto r = laser.set(true);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("Modbus TCP 127.0.0.1:1 unit 1"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);  // connection refused
}

// A coil the simulator does not have: it answers with a Modbus exception (illegal data address).
TEST(ModbusLaser, ExceptionReplyIsTheDevicesError) {
  LaserSim sim(0, 0);
  ModbusLaser laser(tcp_config(sim, 5));
  auto r = laser.set(true);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("switching on (address 5)"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::device) << r.error().message;
  EXPECT_FALSE(sim.is_on());
}

ModbusLaserConfig rtu_config(const LaserSim& sim, int unit_id = 1) {
  ModbusLaserConfig c;
  c.transport = ModbusLaserConfig::Transport::rtu;
  c.device = sim.device();
  c.unit_id = unit_id;
  c.timeout = 200ms;
  return c;
}

TEST(ModbusLaserRtu, SwitchesTheCoilOverAPty) {
  LaserSim sim(LaserSim::RtuOverPty{.unit_id = 7});
  ASSERT_EQ(sim.device().rfind("/dev/pts/", 0), 0u) << sim.device();
  ModbusLaser laser(rtu_config(sim, 7));
  expect_switches(laser, sim);
  EXPECT_EQ(sim.requests(), 4);
}

TEST(ModbusLaserRtu, HoldingRegister) {
  LaserSim sim(LaserSim::RtuOverPty{.unit_id = 1}, 2, 0x0100);
  ModbusLaserConfig c = rtu_config(sim);
  c.kind = ModbusLaserConfig::Register::holding;
  c.address = 2;
  c.on_value = 0x0100;
  ModbusLaser laser(c);
  expect_switches(laser, sim);
}

TEST(ModbusLaserRtu, AnotherUnitIdTimesOutNamingTheDevice) {
  LaserSim sim(LaserSim::RtuOverPty{.unit_id = 3});
  ModbusLaser laser(rtu_config(sim, 4));
  const auto t0 = std::chrono::steady_clock::now();
  auto r = laser.set(true);
  const auto took = std::chrono::steady_clock::now() - t0;
  ASSERT_FALSE(r);
  EXPECT_FALSE(sim.is_on());
  EXPECT_EQ(sim.requests(), 0);
  const std::string expected = "Modbus RTU " + sim.device() + " unit 4";
  EXPECT_NE(r.error().message.find(expected), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("switching on"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("timed out"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::timeout);
  EXPECT_GE(took, 150ms);
  EXPECT_LT(took, 1500ms);
}

TEST(ModbusLaserRtu, LateReplyDoesNotAnswerTheNextRequest) {
  LaserSim sim(LaserSim::RtuOverPty{.unit_id = 1});
  ModbusLaser laser(rtu_config(sim));
  expect_late_reply_is_not_taken(laser, sim);
  ASSERT_TRUE(laser.set(false));
  EXPECT_FALSE(sim.is_on());
  EXPECT_EQ(laser.state().value_or(true), false);
}

TEST(ModbusLaserRtu, UnansweredRequestIsAnErrorThenRecovers) {
  LaserSim sim(LaserSim::RtuOverPty{.unit_id = 1});
  ModbusLaser laser(rtu_config(sim));
  expect_recovers_from_a_drop(laser, sim, ErrorKind::timeout, 1);
}

TEST(GpioLaser, MissingChipIsNamed) {
  GpioLaserConfig c;
  c.chip = "gpiochip-handeye-test";
  c.line = "laser";
  GpioLaser laser(c);
  auto r = laser.open();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("chip 'gpiochip-handeye-test' not found"), std::string::npos)
      << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);
  auto set = laser.set(true);
  ASSERT_FALSE(set);
  EXPECT_EQ(set.error().kind, ErrorKind::unavailable);
}

}  // namespace
}  // namespace handeye
