#include "sim/sim_config.hpp"

#include <fmt/format.h>

#include <numbers>

#include "io/config_file.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"

namespace handeye {
namespace {

constexpr double kBig = 1e6;  // bounds of poses' coordinates (mm)

std::uint16_t port(ConfigFile& file, std::string_view key, std::uint16_t fallback) {
  return static_cast<std::uint16_t>(file.integer(key, fallback, 0, 65535));
}

Result<void> read_sensor(ConfigFile& file, const std::filesystem::path& world_file, SimWorld& world) {
  if (!file.has("sensor.file")) return {};  // the built-in sensor
  const std::filesystem::path path = world_file.parent_path() / file.string("sensor.file", "");
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  auto sensor = SensorModel::parse_yaml(*text, path.string());
  if (!sensor) return std::unexpected(sensor.error());
  world.sensor = *sensor;
  return {};
}

void read_truth(ConfigFile& file, SimWorld& world) {
  if (auto p = file.pose("truth.tool")) world.T_flange_sensor = p->to_isometry();
  if (auto p = file.pose("truth.target")) world.T_base_target = p->to_isometry();
  if (auto p = file.pose("truth.board")) world.T_base_board = p->to_isometry();
  if (auto p = file.pose("truth.board_2")) world.T_base_board_2 = p->to_isometry();
  if (auto p = file.pose("truth.sphere")) world.T_base_sphere = p->to_isometry();
  if (auto p = file.pose("truth.gauge")) world.T_base_gauge = p->to_isometry();
  world.robot_noise_mm = file.number("noise.robot_mm", world.robot_noise_mm, 0.0, 10.0);
  world.robot_noise_deg = file.number("noise.robot_deg", world.robot_noise_deg, 0.0, 10.0);
  world.light.noise = file.number("noise.image", world.light.noise, 0.0, 100.0);
}

// The arm: its nominal model (robot.kinematics, relative to the world file; the built-in arm without it)
// and the size of its kinematic errors (DESIGN.md 13).
Result<void> read_arm(ConfigFile& file, const std::filesystem::path& world_file, SimWorld& world) {
  if (file.has("robot.kinematics")) {
    auto model = read_robot_model(world_file.parent_path() / file.string("robot.kinematics", ""));
    if (!model) return fail(model.error(), fmt::format("{}: robot.kinematics: ", world_file.string()));
    world.robot = *model;
  }
  ArmErrors errors;
  errors.theta_deg = file.number("robot_errors.theta_deg", errors.theta_deg, 0.0, 1.0);
  errors.length_mm = file.number("robot_errors.length_mm", errors.length_mm, 0.0, 10.0);
  errors.alpha_deg = file.number("robot_errors.alpha_deg", errors.alpha_deg, 0.0, 1.0);
  errors.seed = static_cast<std::uint64_t>(
      file.integer("robot_errors.seed", static_cast<int>(errors.seed), 0, 1 << 30));
  errors.ideal = file.boolean("robot_errors.ideal", false);
  world.robot_true = erring_model(world.robot, errors);
  return {};
}

}  // namespace

SimDevicesOptions default_sim_options() {
  SimDevicesOptions o;
  o.robot.remote_port = 5000;
  o.robot.server_port = 2001;
  o.laser_port = 1502;
  // The arm at full speed, as a cell runs its calibration (an Epson C4's joints turn at 450 to 720 deg/s).
  o.robot.speed_mm_s = 2000.0;
  o.robot.speed_deg_s = 720.0;
  return o;
}

Result<SimDevicesOptions> load_sim_options(const std::filesystem::path& world_file) {
  SimDevicesOptions o = default_sim_options();
  if (world_file.empty()) return o;
  auto file = ConfigFile::load(world_file);
  if (!file) return std::unexpected(file.error());
  if (auto ok = read_sensor(*file, world_file, o.world); !ok) return std::unexpected(ok.error());
  read_truth(*file, o.world);
  if (auto ok = read_arm(*file, world_file, o.world); !ok) return std::unexpected(ok.error());
  o.seed = static_cast<std::uint64_t>(file->integer("noise.seed", 1, 0, 1 << 30));
  o.true_sensor_given = file->choice("sensor.given", "nominal", {"nominal", "true"}) == "true";
  o.robot.remote_port = port(*file, "robot.remote_port", o.robot.remote_port);
  o.robot.server_port = port(*file, "robot.server_port", o.robot.server_port);
  o.robot.password = file->string("robot.password", "");
  o.robot.speed_mm_s = file->number("robot.speed_mm_s", o.robot.speed_mm_s, 1.0, kBig);
  o.robot.speed_deg_s = file->number("robot.speed_deg_s", o.robot.speed_deg_s, 1.0, kBig);
  o.robot.terminator = file->terminator("robot.terminator", o.robot.terminator);
  o.robot.remote_timeout = file->seconds("robot.remote_timeout_s", o.robot.remote_timeout, 86400.0);
  o.robot.motors_on_time = file->seconds("robot.motors_on_s", o.robot.motors_on_time, 60.0);
  o.robot.start_time = file->seconds("robot.start_s", o.robot.start_time, 60.0);
  o.robot.teach_mode = file->choice("robot.mode", "auto", {"auto", "teach"}) == "teach";
  o.robot.reply_delay = file->seconds("robot.reply_delay_s", o.robot.reply_delay, 600.0);
  if (auto p = file->pose("robot.start")) o.start = *p;
  o.laser_port = port(*file, "laser.port", o.laser_port);
  o.laser_coil = file->integer("laser.coil", 0, 0, 65535);
  o.laser_unit_id = file->integer("laser.unit_id", o.laser_unit_id, 0, 247);
  o.laser_idle_close = file->seconds("laser.idle_close_s", o.laser_idle_close, 86400.0);
  o.camera_address = file->string("camera.address", o.camera_address);
  o.camera_serial = file->string("camera.serial", o.camera_serial);
  if (!o.camera_address.starts_with("127."))
    file->reject("camera.address", "the simulated camera serves loopback only (127.x.x.x)");
  if (auto ok = file->finish(); !ok) return std::unexpected(ok.error());
  return o;
}

std::string sim_endpoints(SimDevices& sim) {
  return fmt::format(
      "robot.remote 127.0.0.1:{}\nrobot.server 127.0.0.1:{}\nlaser.modbus 127.0.0.1:{}\ncamera.gige "
      "{}:3956\n",
      sim.robot().remote_port(), sim.robot().server_port(), sim.laser().port(), sim.camera().address());
}

namespace {

// The keep-alive an integrator sets for a controller with this Remote Ethernet timeout: a third of it,
// at most the default 20 s (0: the controller never times out, the default stands).
double keepalive_for(std::chrono::milliseconds remote_timeout) {
  const double timeout_s = remote_timeout.count() / 1000.0;
  return timeout_s > 0 ? std::min(20.0, timeout_s / 3.0) : 20.0;
}

// The daemon names the controller's model, except for an arm without kinematic error (robot_errors.ideal,
// the tests' device): configured as before the model existed, its figures stay the repeatability's alone.
std::string model_key(const SimWorld& world) {
  const bool ideal = robot_model_json(world.robot) == robot_model_json(world.robot_true);
  return ideal ? "" : "\nmodel = \"robot.json\"";
}

}  // namespace

Eigen::Isometry3d nominal_tool(const SimWorld& world) {
  const Eigen::Isometry3d error =
      Eigen::Translation3d(0.8, -0.6, 1.2) *
      Eigen::AngleAxisd(0.4 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitZ()) *
      Eigen::AngleAxisd(0.3 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX());
  return world.T_flange_sensor * error;
}

Result<std::filesystem::path> write_daemon_config(SimDevices& sim, const std::filesystem::path& dir,
                                                  std::uint16_t plc_port,
                                                  const std::filesystem::path& data_dir) {
  auto pose = [](const EpsonPose& p) {
    return fmt::format("[{:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}]", p.x_mm, p.y_mm, p.z_mm, p.u_deg,
                       p.v_deg, p.w_deg);
  };
  const SimDevicesOptions& o = sim.options();
  const std::string toml = fmt::format(
      R"(# handeyed for the simulated cell of `handeye sim` (generated).
[daemon]
listen = "127.0.0.1"
port = {}
data_dir = "{}"

[robot]
host = "127.0.0.1"{}
remote_port = {}
server_port = {}
password = "{}"
terminator = "{}"
keepalive_s = {}
repeatability_mm = {}
repeatability_deg = {}

[laser]
driver = "modbus"
host = "127.0.0.1"
port = {}
address = {}
unit_id = {}
settle_ms = 20

[camera]
id = "{}"

[sensor]
file = "sensor.yaml"

[target]
diameter_mm = {}
guide_lines = {}
taught_pose = {}

[chessboard]
inner_corners = [{}, {}]
square_mm = {}
margin_mm = {}
taught_pose = {}
taught_pose_2 = {}

[sphere]
diameter_mm = {}
taught_pose = {}

[sawtooth]
pitch_mm = {}
crests = {}
height_mm = {}
width_mm = {}
taught_pose = {}

[plan]
nominal_tool = {}
settle_ms = 20
# The simulated cell's four targets lie up to 450 mm apart and nobody stands in it: a run on one may
# start where a run on another ended (a real cell keeps 250 mm, and its operator jogs between them).
max_approach_mm = 800
)",
      plc_port, data_dir.string(), model_key(o.world), sim.robot().remote_port(), sim.robot().server_port(),
      o.robot.password, terminator_name(o.robot.terminator), keepalive_for(o.robot.remote_timeout),
      std::max(o.world.robot_noise_mm, 1e-4), std::max(o.world.robot_noise_deg, 1e-5), sim.laser().port(),
      o.laser_coil, o.laser_unit_id, o.camera_address, o.world.target.diameter_mm, o.world.target.guide_lines,
      pose(SimDevices::taught_pose(o.world)), o.world.chessboard.cols, o.world.chessboard.rows,
      o.world.chessboard.square_mm, o.world.chessboard.margin_mm,
      pose(SimDevices::taught_pose(o.world, TargetKind::chessboard)),
      pose(SimDevices::board_2_taught_pose(o.world)), o.world.sphere.diameter_mm,
      pose(SimDevices::taught_pose(o.world, TargetKind::sphere)), o.world.gauge.pitch_mm,
      o.world.gauge.crests, o.world.gauge.height_mm, o.world.gauge.width_mm,
      pose(SimDevices::taught_pose(o.world, TargetKind::sawtooth)),
      pose(EpsonPose::from_isometry(nominal_tool(o.world))));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(ErrorKind::io, fmt::format("{}: {}", dir.string(), ec.message()));
  const SensorModel& sensor = o.true_sensor_given ? o.world.sensor : nominal_sensor(o.world);
  if (auto ok = write_file_atomic(dir / "sensor.yaml", sensor.to_yaml()); !ok)
    return std::unexpected(ok.error());
  // The controller's nominal model, as an integrator copies it from the robot's documentation.
  if (!model_key(o.world).empty())
    if (auto ok = write_file_atomic(dir / "robot.json", robot_model_json(o.world.robot).dump(2) + "\n"); !ok)
      return std::unexpected(ok.error());
  if (auto ok = write_file_atomic(dir / "handeyed.toml", toml); !ok) return std::unexpected(ok.error());
  return dir / "handeyed.toml";
}

}  // namespace handeye
