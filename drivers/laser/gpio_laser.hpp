#pragma once
// The laser switched by a GPIO line (libgpiod 1.6): chip by name, path or number, line by name or offset,
// optionally active-low.

#include <chrono>
#include <string>

#include "drivers/laser.hpp"

struct gpiod_chip;
struct gpiod_line;

namespace handeye {

struct GpioLaserConfig {
  std::string chip = "gpiochip0";  // name, /dev path, or number
  std::string line = "0";          // line name, or offset
  bool active_low = false;
  std::chrono::milliseconds settle{30};
};

class GpioLaser : public Laser {
 public:
  // Does not touch the hardware; open() does.
  explicit GpioLaser(GpioLaserConfig config);
  ~GpioLaser() override;
  GpioLaser(const GpioLaser&) = delete;
  GpioLaser& operator=(const GpioLaser&) = delete;

  // Requests the line as an output, off. Fails with a message naming chip and line.
  Result<void> open();
  Result<void> set(bool on) override;
  Result<bool> state() override;
  std::chrono::milliseconds settle_time() const override { return config_.settle; }

 private:
  GpioLaserConfig config_;
  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
};

}  // namespace handeye
