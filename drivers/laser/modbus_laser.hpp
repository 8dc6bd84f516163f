#pragma once
// The laser switched by a Modbus coil or holding register, over TCP or RTU (libmodbus). A switch that
// times out is read back before it is reported: a gateway slower than the timeout that carried it out
// reports success (after up to 1 + 2 * 4 timeouts), not a failure with the laser switched.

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
  Result<void> write(bool on);
  Result<bool> read_state();
  // A switch that timed out may still have been carried out by a gateway slower than the timeout: its
  // late reply is waited for, up to kLateReplyFactor timeouts, and the output read back with the same
  // patience. The outcome is the device's real state: success when it is `on`, else the timeout.
  Result<void> confirm(bool on, const Error& timed_out);
  static constexpr int kLateReplyFactor = 4;
  void set_response_timeout(std::chrono::milliseconds timeout);
  // After a failure of the link the context is dropped: a reply that comes late would answer the next
  // request (RTU also flushes the port when it reopens it). A Modbus exception is an answer on a link that
  // works: it is kept.
  std::unexpected<Error> failed(std::string_view what);
  Error error(int error, std::string_view what) const;  // libmodbus' errno `error`, naming the device
  void drop();

  ModbusLaserConfig config_;
  std::string name_;
  _modbus* ctx_ = nullptr;
};

}  // namespace handeye
