#include "daemon/devices.hpp"

#include <fmt/format.h>

#include <chrono>
#include <ranges>
#include <string_view>
#include <vector>

#include "drivers/camera/aravis_camera.hpp"
#include "drivers/camera/v4l2_camera.hpp"
#include "drivers/epson/epson_robot.hpp"
#include "drivers/laser/gpio_laser.hpp"
#include "drivers/laser/modbus_laser.hpp"
#include "io/config_file.hpp"

namespace handeye {
namespace {

using std::chrono::milliseconds;

template <typename Device>
struct DriverRow {
  std::string_view driver;
  // Reads the driver's own keys of its section.
  DeviceChoice<Device> (*read)(ConfigFile& f, const CameraSettings& camera);
};

std::uint16_t port(ConfigFile& f, std::string_view key, std::uint16_t fallback) {
  return static_cast<std::uint16_t>(f.integer(key, fallback, 1, 65535));
}

milliseconds ms(ConfigFile& f, std::string_view key, milliseconds fallback, int max_ms) {
  return milliseconds(f.integer(key, static_cast<int>(fallback.count()), 0, max_ms));
}

// A row's choice: the driver's configuration, captured by the function that makes it.
template <typename Device, typename Driver, typename Config>
DeviceChoice<Device> choice(std::string_view driver, std::string where, Config config) {
  return {std::string(driver), std::move(where),
          [config]() -> Result<std::unique_ptr<Device>> { return std::make_unique<Driver>(config); }};
}

DeviceChoice<Robot> read_epson(ConfigFile& f, const CameraSettings&) {
  EpsonConfig r;
  r.host = f.string("robot.host", r.host);
  r.remote_port = port(f, "robot.remote_port", r.remote_port);
  r.server_port = port(f, "robot.server_port", r.server_port);
  r.password = f.string("robot.password", r.password);
  r.program = f.integer("robot.program", r.program, 0, 63);
  r.terminator = f.terminator("robot.terminator", r.terminator);
  r.timeout = ms(f, "robot.timeout_ms", r.timeout, 600000);
  r.start_timeout = f.seconds("robot.start_timeout_s", r.start_timeout, 600.0);
  r.keepalive = f.seconds("robot.keepalive_s", r.keepalive, 3600.0);
  return choice<Robot, EpsonRobot>("epson", fmt::format("{}:{}", r.host, r.remote_port), r);
}

milliseconds laser_settle(ConfigFile& f) {
  return ms(f, "laser.settle_ms", milliseconds(30), 10000);
}

DeviceChoice<Laser> read_modbus(ConfigFile& f, const CameraSettings&) {
  ModbusLaserConfig m;
  const std::string transport = f.choice("laser.transport", "tcp", {"tcp", "rtu"});
  m.transport = transport == "rtu" ? ModbusLaserConfig::Transport::rtu : ModbusLaserConfig::Transport::tcp;
  m.host = f.string("laser.host", m.host);
  m.port = port(f, "laser.port", m.port);
  m.device = f.string("laser.device", m.device);
  m.baud = f.integer("laser.baud", m.baud, 1200, 4000000);
  m.unit_id = f.integer("laser.unit_id", m.unit_id, 0, 247);
  const std::string kind = f.choice("laser.register", "coil", {"coil", "holding"});
  m.kind = kind == "holding" ? ModbusLaserConfig::Register::holding : ModbusLaserConfig::Register::coil;
  m.address = f.integer("laser.address", m.address, 0, 65535);
  m.on_value = static_cast<std::uint16_t>(f.integer("laser.on_value", m.on_value, 0, 65535));
  m.off_value = static_cast<std::uint16_t>(f.integer("laser.off_value", m.off_value, 0, 65535));
  m.timeout = ms(f, "laser.timeout_ms", m.timeout, 60000);
  m.settle = laser_settle(f);
  const bool rtu = m.transport == ModbusLaserConfig::Transport::rtu;
  if (rtu && m.device.empty())
    f.reject("laser.device", "Modbus RTU needs the serial device (e.g. \"/dev/ttyUSB0\")");
  return choice<Laser, ModbusLaser>("modbus", rtu ? m.device : fmt::format("{}:{}", m.host, m.port), m);
}

// A GPIO line that is not there now will not appear later: it fails when the daemon starts.
DeviceChoice<Laser> read_gpio(ConfigFile& f, const CameraSettings&) {
  GpioLaserConfig g;
  g.chip = f.string("laser.chip", g.chip);
  g.line = f.string("laser.line", g.line);
  g.active_low = f.boolean("laser.active_low", g.active_low);
  g.settle = laser_settle(f);
  return {"gpio", fmt::format("{} line {}", g.chip, g.line), [g]() -> Result<std::unique_ptr<Laser>> {
            auto laser = std::make_unique<GpioLaser>(g);
            if (auto ok = laser->open(); !ok) return std::unexpected(ok.error());
            return laser;
          }};
}

DeviceChoice<Camera> read_aravis(ConfigFile& f, const CameraSettings& settings) {
  AravisCameraConfig c;
  c.settings = settings;
  c.id = f.string("camera.id", c.id);
  c.allow_discovery = f.boolean("camera.allow_discovery", c.allow_discovery);
  c.retries = f.integer("camera.retries", c.retries, 0, 100);
  c.gain_configured = f.has("camera.gain");
  c.trigger = f.string("camera.trigger", c.trigger);
  if (c.trigger.empty())
    f.reject("camera.trigger", "\"software\", \"free-run\" or an input line (\"Line1\")");
  c.offset_x = f.integer("camera.offset_x", c.offset_x, 0, 65535);
  c.offset_y = f.integer("camera.offset_y", c.offset_y, 0, 65535);
  c.binning = f.integer("camera.binning", c.binning, 1, 16);
  c.release_when_idle = std::chrono::seconds(
      f.integer("camera.release_when_idle_s", static_cast<int>(c.release_when_idle.count()), 0, 86400));
  return choice<Camera, AravisCamera>("aravis", c.id, c);
}

DeviceChoice<Camera> read_v4l2(ConfigFile& f, const CameraSettings& settings) {
  V4l2CameraConfig c;
  c.settings = settings;
  c.device = f.string("camera.device", c.device);
  return choice<Camera, V4l2Camera>("v4l2", c.device, c);
}

constexpr DriverRow<Robot> kRobots[] = {{"epson", read_epson}};
constexpr DriverRow<Laser> kLasers[] = {{"modbus", read_modbus}, {"gpio", read_gpio}};
constexpr DriverRow<Camera> kCameras[] = {{"aravis", read_aravis}, {"v4l2", read_v4l2}};

template <typename Device, size_t N>
DeviceChoice<Device> read_section(ConfigFile& f, std::string_view section, const DriverRow<Device> (&rows)[N],
                                  const CameraSettings& camera) {
  std::vector<std::string> names;
  for (const auto& row : rows) names.emplace_back(row.driver);
  const std::string driver = f.choice(fmt::format("{}.driver", section), names.front(), names);
  // Every row reads its keys: a file may keep another driver's settings while it is not the one in use,
  // and their values are checked all the same. An unknown name is recorded in f; the first row stands in.
  DeviceChoice<Device> chosen = rows[0].read(f, camera);
  for (const auto& row : rows | std::views::drop(1))
    if (auto c = row.read(f, camera); row.driver == driver) chosen = std::move(c);
  return chosen;
}

}  // namespace

DeviceChoices read_devices(ConfigFile& f, const CameraSettings& camera) {
  return {read_section(f, "robot", kRobots, camera), read_section(f, "laser", kLasers, camera),
          read_section(f, "camera", kCameras, camera)};
}

Result<Devices> make_devices(const DeviceChoices& choices) {
  auto robot = choices.robot.make();
  if (!robot) return std::unexpected(robot.error());
  auto laser = choices.laser.make();
  if (!laser) return std::unexpected(laser.error());
  auto camera = choices.camera.make();
  if (!camera) return std::unexpected(camera.error());
  return Devices{std::move(*robot), std::move(*laser), std::move(*camera)};
}

}  // namespace handeye
