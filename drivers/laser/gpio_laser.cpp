#include "drivers/laser/gpio_laser.hpp"

#include <fmt/format.h>
#include <gpiod.h>

#include <cerrno>
#include <cstring>

#include "core/parse_number.hpp"

namespace handeye {

GpioLaser::GpioLaser(GpioLaserConfig config) : config_(std::move(config)) {}

GpioLaser::~GpioLaser() {
  if (line_) gpiod_line_release(line_);
  if (chip_) gpiod_chip_close(chip_);
}

Result<void> GpioLaser::open() {
  chip_ = gpiod_chip_open_lookup(config_.chip.c_str());
  if (!chip_)
    return fail(
        ErrorKind::unavailable,
        fmt::format("laser GPIO: chip '{}' not found ({}); check the chip name and that this machine has "
                    "a GPIO subsystem (ls /dev/gpiochip*)",
                    config_.chip, std::strerror(errno)));
  const std::optional<unsigned> offset = parse_number<unsigned>(config_.line);  // else the line's name
  line_ = offset ? gpiod_chip_get_line(chip_, *offset) : gpiod_chip_find_line(chip_, config_.line.c_str());
  if (!line_)
    return fail(ErrorKind::unavailable,
                fmt::format("laser GPIO: line '{}' not found on chip '{}'", config_.line, config_.chip));
  const int flags = config_.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  if (gpiod_line_request_output_flags(line_, "handeyed-laser", flags, 0) != 0) {
    line_ = nullptr;
    return fail(ErrorKind::unavailable,
                fmt::format("laser GPIO: cannot request line '{}' of chip '{}' as output: {}", config_.line,
                            config_.chip, std::strerror(errno)));
  }
  return {};
}

Result<void> GpioLaser::set(bool on) {
  if (!line_) return fail(ErrorKind::unavailable, "laser GPIO: not open");
  if (gpiod_line_set_value(line_, on ? 1 : 0) != 0)
    return fail(ErrorKind::device,
                fmt::format("laser GPIO: cannot set line '{}': {}", config_.line, std::strerror(errno)));
  return {};
}

Result<bool> GpioLaser::state() {
  if (!line_) return fail(ErrorKind::unavailable, "laser GPIO: not open");
  const int v = gpiod_line_get_value(line_);
  if (v < 0)
    return fail(ErrorKind::device,
                fmt::format("laser GPIO: cannot read line '{}': {}", config_.line, std::strerror(errno)));
  return v == 1;
}

}  // namespace handeye
