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

// A Modbus exception is a reply the device (or the gateway) sent: the link works.
bool is_exception(int error) {
  return error >= EMBXILFUN && error <= EMBXGTAR;
}

}  // namespace

ModbusLaser::ModbusLaser(ModbusLaserConfig config) : config_(std::move(config)) {
  name_ = config_.transport == ModbusLaserConfig::Transport::tcp
              ? fmt::format("Modbus TCP {}:{} unit {}", config_.host, config_.port, config_.unit_id)
              : fmt::format("Modbus RTU {} unit {}", config_.device, config_.unit_id);
}

ModbusLaser::~ModbusLaser() {
  drop();
}

void ModbusLaser::drop() {
  if (!ctx_) return;
  modbus_close(ctx_);
  modbus_free(ctx_);
  ctx_ = nullptr;
}

Error ModbusLaser::error(int error, std::string_view what) const {
  return {modbus_error_kind(error), fmt::format("laser ({}): {}: {}", name_, what, modbus_strerror(error))};
}

std::unexpected<Error> ModbusLaser::failed(std::string_view what) {
  const int e = errno;
  if (!is_exception(e)) drop();
  return std::unexpected(error(e, what));
}

void ModbusLaser::set_response_timeout(std::chrono::milliseconds timeout) {
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(timeout).count();
  modbus_set_response_timeout(ctx_, static_cast<uint32_t>(us / 1000000), static_cast<uint32_t>(us % 1000000));
}

Result<void> ModbusLaser::ensure_connected() {
  if (ctx_) return {};
  ctx_ = config_.transport == ModbusLaserConfig::Transport::tcp
             ? modbus_new_tcp(config_.host.c_str(), config_.port)
             : modbus_new_rtu(config_.device.c_str(), config_.baud, 'N', 8, 1);
  if (!ctx_) return failed("cannot create the Modbus context");
  set_response_timeout(config_.timeout);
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
  auto r = with_reconnect([&] { return write(on); });
  if (!r && r.error().kind == ErrorKind::timeout && ctx_) return confirm(on, r.error());
  return r;
}

Result<void> ModbusLaser::write(bool on) {
  if (auto ok = ensure_connected(); !ok) return ok;
  const int rc =
      config_.kind == ModbusLaserConfig::Register::coil
          ? modbus_write_bit(ctx_, config_.address, on ? 1 : 0)
          : modbus_write_register(ctx_, config_.address, on ? config_.on_value : config_.off_value);
  if (rc == 1) return {};
  const bool late = errno == ETIMEDOUT;  // read before anything else can set errno
  const std::string what = fmt::format("switching {} (address {})", on ? "on" : "off", config_.address);
  return late ? std::unexpected(error(ETIMEDOUT, what)) : failed(what);  // late: the link kept for confirm()
}

Result<void> ModbusLaser::confirm(bool on, const Error& timed_out) {
  set_response_timeout(config_.timeout * kLateReplyFactor);
  uint8_t late[MODBUS_MAX_ADU_LENGTH];
  if (modbus_receive_confirmation(ctx_, late) < 0) {  // not even late: the link is lost
    drop();
    return std::unexpected(timed_out);
  }
  auto now = read_state();
  if (ctx_) set_response_timeout(config_.timeout);
  if (now && *now == on) return {};
  return fail(timed_out.kind, fmt::format("{}; read back: {}", timed_out.message,
                                          now ? (*now ? "on" : "off") : now.error().message));
}

Result<bool> ModbusLaser::state() {
  return with_reconnect([&] { return read_state(); });
}

Result<bool> ModbusLaser::read_state() {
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
}

}  // namespace handeye
