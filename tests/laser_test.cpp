// The Modbus laser driver (real libmodbus client) against the simulated laser's real libmodbus server on
// 127.0.0.1; the GPIO driver's failure on a machine without the chip.

#include <gtest/gtest.h>

#include <thread>

#include "drivers/laser/gpio_laser.hpp"
#include "drivers/laser/modbus_laser.hpp"
#include "drivers/sim/laser_sim.hpp"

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

TEST(ModbusLaser, SwitchesTheCoil) {
  LaserSim sim;
  ModbusLaser laser(tcp_config(sim));
  ASSERT_TRUE(laser.set(true));
  EXPECT_TRUE(sim.is_on());
  EXPECT_EQ(laser.state().value_or(false), true);
  ASSERT_TRUE(laser.set(false));
  EXPECT_FALSE(sim.is_on());
  EXPECT_EQ(laser.state().value_or(true), false);
  EXPECT_EQ(laser.settle_time(), 30ms);
}

TEST(ModbusLaser, HoldingRegisterWithItsOwnValues) {
  LaserSim sim(0, 3, 0x55);
  ModbusLaserConfig c = tcp_config(sim, 3);
  c.kind = ModbusLaserConfig::Register::holding;
  c.on_value = 0x55;
  ModbusLaser laser(c);
  ASSERT_TRUE(laser.set(true));
  EXPECT_TRUE(sim.is_on());
  ASSERT_TRUE(laser.set(false));
  EXPECT_FALSE(sim.is_on());
}

TEST(ModbusLaser, TimeoutThenReconnectAnswersTheRightRequest) {
  LaserSim sim;
  ModbusLaser laser(tcp_config(sim));
  ASSERT_TRUE(laser.set(false));
  sim.set_reply_delay(400ms);
  auto r = laser.set(true);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("switching on"), std::string::npos) << r.error().message;
  sim.set_reply_delay(0ms);
  std::this_thread::sleep_for(500ms);
  // A fresh connection: the late reply to the first request cannot be taken for this one's.
  auto s = laser.state();
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_TRUE(*s);  // the delayed write did land
}

TEST(ModbusLaser, DroppedConnectionIsAnErrorThenRecovers) {
  LaserSim sim;
  ModbusLaser laser(tcp_config(sim));
  ASSERT_TRUE(laser.set(true));
  sim.drop_next_request();
  EXPECT_FALSE(laser.set(false));
  ASSERT_TRUE(laser.set(false));
  EXPECT_FALSE(sim.is_on());
}

TEST(ModbusLaser, NoServerNamesTheAddress) {
  ModbusLaserConfig c;
  c.port = 1;
  ModbusLaser laser(c);
  auto r = laser.set(true);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("Modbus TCP 127.0.0.1:1 unit 1"), std::string::npos) << r.error().message;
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
  EXPECT_FALSE(laser.set(true));
}

}  // namespace
}  // namespace handeye
