#pragma once
// The drivers handeyed has: one table per device class (robot, laser, camera). A new driver is one row:
// the name `driver = "..."` gives it in its section, and the function that reads that driver's own keys
// and returns how to make it. The daemon makes the devices when it starts, unconnected (the run engine
// connects on first use, so the daemon starts, and says what is wrong, even when a device is off).

#include <functional>
#include <memory>
#include <string>

#include "core/error.hpp"
#include "daemon/run_engine.hpp"
#include "drivers/camera.hpp"

namespace handeye {

class ConfigFile;

template <typename Device>
struct DeviceChoice {
  std::string driver;  // the row's name
  std::string where;   // the device, for people: "192.168.0.1:5000", "/dev/video0"
  std::function<Result<std::unique_ptr<Device>>()> make;
};

struct DeviceChoices {
  DeviceChoice<Robot> robot;
  DeviceChoice<Laser> laser;
  DeviceChoice<Camera> camera;
};

// Reads [robot], [laser] and [camera]: each section's `driver` picks its row; the shared camera settings
// (the size comes from the sensor model) go to whichever camera driver it is. Problems are recorded in f.
DeviceChoices read_devices(ConfigFile& f, const CameraSettings& camera);

Result<Devices> make_devices(const DeviceChoices& choices);

}  // namespace handeye
