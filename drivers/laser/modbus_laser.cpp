#include "drivers/laser/modbus_laser.hpp"

#include <fmt/format.h>
#include <modbus.h>

#include <cerrno>

namespace handeye {
namespace {

// libmodbus says what went wrong in errno: its own codes (from MODBUS_ENOBASE) for an exception the device
// answered with or a reply it garbled, the system's for the link.
ErrorKind modbus_error_kind(int error) {
  if (error == ETIMEDOUT) return ErrorKind::timeout;
  if (error >= MODBUS_ENOBASE) return ErrorKind::device;
  if (error == EINVAL) return ErrorKind::invalid;  // the configuration: unit id, serial settings
  return ErrorKind::unavailable;                   // refused, reset, no such serial port, port busy
}

}  // namespace

ModbusLaser::ModbusLaser(ModbusLaserConfig config) : config_(std::move(config)) {
  name_ = config_.transport == ModbusLaserConfig::Transport::tcp
              ? fmt::format("Modbus TCP {}:{} unit {}", config_.host, config_.port, config_.unit_id)
              : fmt::format("Modbus RTU {} unit {}", config_.device, config_.unit_id);
}

ModbusLaser::~ModbusLaser() {
  if (ctx_) {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
}

std::unexpected<Error> ModbusLaser::failed(std::string_view what) {
  const int error = errno;
  const std::string reason = modbus_strerror(error);
  if (ctx_) {
    modbus_close(ctx_);
    modbus_free(ctx_);
    ctx_ = nullptr;
  }
  return fail(modbus_error_kind(error), fmt::format("laser ({}): {}: {}", name_, what, reason));
}

Result<void> ModbusLaser::ensure_connected() {
  if (ctx_) return {};
  ctx_ = config_.transport == ModbusLaserConfig::Transport::tcp
             ? modbus_new_tcp(config_.host.c_str(), config_.port)
             : modbus_new_rtu(config_.device.c_str(), config_.baud, 'N', 8, 1);
  if (!ctx_) return failed("cannot create the Modbus context");
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(config_.timeout).count();
  modbus_set_response_timeout(ctx_, static_cast<uint32_t>(us / 1000000), static_cast<uint32_t>(us % 1000000));
  if (modbus_set_slave(ctx_, config_.unit_id) != 0) return failed("bad unit id");
  if (modbus_connect(ctx_) != 0) return failed("cannot connect");
  // A serial port keeps what arrived while nobody read it: the late reply to a request that timed out
  // would be taken for the answer to the next one.
  if (config_.transport == ModbusLaserConfig::Transport::rtu) modbus_flush(ctx_);
  return {};
}

// A gateway closes a connection that was idle for a while (60 s is common), and the first request after
// that finds it reset. Both requests are idempotent (a switch to a state, a read): on a connection that
// was open before, a lost link is tried once more on a new one before it is reported.
template <typename Op>
auto ModbusLaser::with_reconnect(Op op) -> decltype(op()) {
  const bool reused = ctx_ != nullptr;
  auto r = op();
  if (!r && reused && r.error().kind == ErrorKind::unavailable) r = op();
  return r;
}

Result<void> ModbusLaser::set(bool on) {
  return with_reconnect([&]() -> Result<void> {
    if (auto ok = ensure_connected(); !ok) return ok;
    const int rc =
        config_.kind == ModbusLaserConfig::Register::coil
            ? modbus_write_bit(ctx_, config_.address, on ? 1 : 0)
            : modbus_write_register(ctx_, config_.address, on ? config_.on_value : config_.off_value);
    if (rc != 1) return failed(fmt::format("switching {} (address {})", on ? "on" : "off", config_.address));
    return {};
  });
}

Result<bool> ModbusLaser::state() {
  return with_reconnect([&]() -> Result<bool> {
    if (auto ok = ensure_connected(); !ok) return std::unexpected(ok.error());
    if (config_.kind == ModbusLaserConfig::Register::coil) {
      uint8_t bit = 0;
      if (modbus_read_bits(ctx_, config_.address, 1, &bit) != 1)
        return failed(fmt::format("reading coil {}", config_.address));
      return bit != 0;
    }
    uint16_t value = 0;
    if (modbus_read_registers(ctx_, config_.address, 1, &value) != 1)
      return failed(fmt::format("reading register {}", config_.address));
    return value == config_.on_value;
  });
}

}  // namespace handeye
