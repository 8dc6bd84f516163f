#include "daemon/devices.hpp"

namespace handeye {

Result<Devices> make_devices(const DaemonConfig& c) {
  Devices d;
  d.robot = std::make_unique<EpsonRobot>(c.robot);
  d.camera = std::make_unique<AravisCamera>(c.camera);
  if (c.laser_driver == "gpio") {
    auto gpio = std::make_unique<GpioLaser>(c.gpio);
    if (auto ok = gpio->open(); !ok) return std::unexpected(ok.error());  // a missing line never comes back
    d.laser = std::move(gpio);
  } else {
    d.laser = std::make_unique<ModbusLaser>(c.modbus);
  }
  return d;
}

}  // namespace handeye
