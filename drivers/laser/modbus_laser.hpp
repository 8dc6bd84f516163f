#pragma once
// The laser switched by a Modbus coil or holding register, over TCP or RTU (libmodbus).

#include <chrono>
#include <cstdint>
#include <string>

#include "drivers/laser.hpp"

struct _modbus;  // libmodbus' context

namespace handeye {

struct ModbusLaserConfig {
  enum class Transport { tcp, rtu };
  enum class Register { coil, holding };
  Transport transport = Transport::tcp;
  std::string host = "127.0.0.1";  // TCP: numeric address
  std::uint16_t port = 502;
  std::string device;  // RTU: serial device, e.g. /dev/ttyUSB0 (a pty works: see LaserSim)
  int baud = 19200;
  int unit_id = 1;
  Register kind = Register::coil;
  int address = 0;
  std::uint16_t on_value = 1;  // holding register values for on and off
  std::uint16_t off_value = 0;
  std::chrono::milliseconds timeout{500};
  std::chrono::milliseconds settle{30};
};

class ModbusLaser : public Laser {
 public:
  explicit ModbusLaser(ModbusLaserConfig config);
  ~ModbusLaser() override;
  ModbusLaser(const ModbusLaser&) = delete;
  ModbusLaser& operator=(const ModbusLaser&) = delete;

  Result<void> set(bool on) override;
  Result<bool> state() override;
  std::chrono::milliseconds settle_time() const override { return config_.settle; }

 private:
  Result<void> ensure_connected();
  template <typename Op>
  auto with_reconnect(Op op) -> decltype(op());
  // After a failure the context is dropped: a reply that comes late would answer the next request (RTU
  // also flushes the port when it reopens it).
  std::unexpected<Error> failed(std::string_view what);

  ModbusLaserConfig config_;
  std::string name_;
  _modbus* ctx_ = nullptr;
};

}  // namespace handeye
