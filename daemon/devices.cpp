#include "daemon/devices.hpp"

#include "drivers/camera/v4l2_camera.hpp"

namespace handeye {

Result<Devices> make_devices(const DaemonConfig& c) {
  Devices d;
  d.robot = std::make_unique<EpsonRobot>(c.robot);
  if (c.camera_driver == "v4l2") {
    V4l2CameraConfig v;
    v.device = c.v4l2_device;
    v.width = c.camera.width;
    v.height = c.camera.height;
    d.camera = std::make_unique<V4l2Camera>(v);
  } else {
    d.camera = std::make_unique<AravisCamera>(c.camera);
  }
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
