#include "daemon/config.hpp"

#include <sys/resource.h>
#include <sys/stat.h>

#include <fmt/format.h>

#include <asio/ip/address.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "io/config_file.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"

namespace handeye {
namespace {

using std::chrono::milliseconds;

constexpr double kBig = 1e6;

std::uint16_t port(ConfigFile& f, std::string_view key, std::uint16_t fallback) {
  return static_cast<std::uint16_t>(f.integer(key, fallback, 1, 65535));
}

milliseconds ms(ConfigFile& f, std::string_view key, milliseconds fallback, int max_ms) {
  return milliseconds(f.integer(key, static_cast<int>(fallback.count()), 0, max_ms));
}

// An address list of daemon.allow / daemon.control_allow: numeric addresses and networks.
std::optional<std::vector<Network>> networks(ConfigFile& f, std::string_view key) {
  const auto texts = f.strings(key, "a list of addresses or networks [\"10.0.0.5\", \"10.0.0.0/24\"]");
  if (!texts) return std::nullopt;
  if (texts->empty()) f.reject(key, "empty: it would let nobody in (leave the key out to let anyone)");
  std::vector<Network> list;
  for (const std::string& text : *texts) {
    if (auto n = parse_network(text))
      list.push_back(*n);
    else
      f.reject(key, n.error().message);
  }
  return list;
}

// AUTH's token is one protocol word: no spaces or quotes, and long enough not to be guessed.
void read_token(ConfigFile& f, AccessPolicy& access) {
  access.token = f.string("daemon.token", "");
  const bool word = std::ranges::all_of(
      access.token, [](char c) { return c > ' ' && c < 127 && c != '"' && c != '\\' && c != '\''; });
  if (f.has("daemon.token") && (access.token.size() < 12 || access.token.size() > 256 || !word))
    f.reject("daemon.token", "expected 12..256 printable ASCII characters without spaces or quotes");
}

// The interfaces that take clients: the line protocol's, and Modbus and HTTP when on (HTTP holds twice
// max_clients: as many waiting for a worker as served, http_server.hpp).
int interfaces(const DaemonConfig& c) {
  return 1 + (c.modbus_port ? 1 : 0) + (c.http_port ? 2 : 0);
}

// The clients of the interfaces must leave a run the handles it needs, under the hard limit this process
// has (the unit's LimitNOFILE when the service checks, the shell's under handeyed --check-config).
void check_file_limit(ConfigFile& f, const DaemonConfig& c) {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_max == RLIM_INFINITY) return;
  const std::uintmax_t needed = file_handles_needed(c);
  if (needed > limit.rlim_max)
    f.reject("daemon.max_clients",
             fmt::format("{} clients on {} interface(s) and a run need {} file handles, but this process may "
                         "open only {} (LimitNOFILE): lower daemon.max_clients or raise the limit",
                         c.limits.max_clients, interfaces(c), needed, limit.rlim_max));
}

// The [daemon] section: where the PLC interfaces listen, who may use them, how much a client may take.
void read_daemon(ConfigFile& f, DaemonConfig& c) {
  c.listen = f.string("daemon.listen", c.listen);
  asio::error_code ec;
  asio::ip::make_address(c.listen, ec);
  if (ec)
    f.reject("daemon.listen",
             fmt::format("expected a numeric address (127.0.0.1, 0.0.0.0, ::), got \"{}\"", c.listen));
  c.port = port(f, "daemon.port", c.port);
  c.modbus_port = static_cast<std::uint16_t>(f.integer("daemon.modbus_port", c.modbus_port, 0, 65535));
  c.http_port = static_cast<std::uint16_t>(f.integer("daemon.http_port", c.http_port, 0, 65535));
  if (!ec && c.modbus_port != 0 && !asio::ip::make_address(c.listen, ec).is_v4())
    f.reject("daemon.listen",
             "the Modbus interface (daemon.modbus_port) listens on IPv4 only: an IPv4 "
             "address, or daemon.modbus_port = 0");
  c.line_end = *proto::parse_line_end(f.choice("daemon.line_end", "any", {"any", "lf", "cr"}));
  c.data_dir = f.string("daemon.data_dir", c.data_dir.string());
  c.log_level = f.choice("daemon.log_level", c.log_level, {"trace", "debug", "info", "warn", "error"});
  if (auto allow = networks(f, "daemon.allow")) c.access.allow = *allow;
  c.access.control_allow = networks(f, "daemon.control_allow");
  read_token(f, c.access);
  c.framing = *proto::parse_framing(f.choice("daemon.framing", "lines", {"lines", "s7_string"}));
  c.limits.max_clients = f.integer("daemon.max_clients", c.limits.max_clients, 1, 1000);
  c.limits.max_clients_per_host =
      f.integer("daemon.max_clients_per_host", c.limits.max_clients_per_host, 1, c.limits.max_clients);
  c.limits.idle_timeout = std::chrono::seconds(
      f.integer("daemon.idle_timeout_s", static_cast<int>(c.limits.idle_timeout.count()), 1, 86400));
  c.limits.request_timeout = std::chrono::seconds(
      f.integer("daemon.request_timeout_s", static_cast<int>(c.limits.request_timeout.count()), 1, 3600));
  check_file_limit(f, c);
  c.keep_runs = f.integer("daemon.keep_runs", c.keep_runs, 1, 1000000);
  c.max_data_mb = f.integer("daemon.max_data_mb", c.max_data_mb, 1, 100000000);
}

// The camera settings every camera driver takes; the driver's own keys are the registry's.
void read_camera(ConfigFile& f, DaemonConfig& c) {
  CameraSettings& cam = c.camera;
  const std::string format = f.choice("camera.pixel_format", "mono8", {"mono8", "mono16"});
  cam.format = format == "mono16" ? PixelFormat::mono16 : PixelFormat::mono8;
  cam.exposure_us = f.number("camera.exposure_us", cam.exposure_us, 1.0, 1e7);
  cam.gain = f.number("camera.gain", cam.gain, 0.0, 1000.0);
  cam.width = c.sensor.image_width;
  cam.height = c.sensor.image_height;
}

// A file a key names, relative to the configuration's directory.
std::filesystem::path beside(ConfigFile& f, std::string_view key) {
  return std::filesystem::path(f.source()).parent_path() / f.string(key, "");
}

void read_sensor(ConfigFile& f, DaemonConfig& c) {
  if (!f.has("sensor.file")) {
    f.reject("sensor.file",
             "missing: the sensor model (sensor.yaml: camera matrix, distortion, laser plane)");
    return;
  }
  const std::filesystem::path path = beside(f, "sensor.file");
  auto text = read_text_file(path);
  auto sensor = text ? SensorModel::parse_yaml(*text, path.string()) : std::unexpected(text.error());
  if (!sensor) return f.reject("sensor.file", sensor.error().message);
  c.sensor = *sensor;
}

// robot.model: the controller's nominal kinematic model (DESIGN.md 13), optional. Every run records it;
// with the joints it puts the robot's kinematic error into X's uncertainty.
void read_robot_section_model(ConfigFile& f, DaemonConfig& c) {
  if (!f.has("robot.model")) return;
  auto model = read_robot_model(beside(f, "robot.model"));
  if (!model) return f.reject("robot.model", model.error().message);
  c.robot_model = *model;
}

void read_run(ConfigFile& f, DaemonConfig& c) {
  c.target.diameter_mm = f.number("target.diameter_mm", c.target.diameter_mm, 1.0, 1000.0);
  c.target.guide_lines = f.integer("target.guide_lines", c.target.guide_lines, 0, 90);
  c.target.guide_line_width_mm =
      f.number("target.guide_line_width_mm", c.target.guide_line_width_mm, 0.0, 10.0);
  c.target.plate_size_mm = f.number("target.plate_size_mm", c.target.plate_size_mm, 1.0, 10000.0);
  RunConfig& r = c.run;
  if (auto p = f.pose("target.taught_pose"))
    r.taught_pose = *p;
  else
    f.reject("target.taught_pose",
             "missing: the flange pose with the laser line along guide line 0 across the centre");
  r.target_pose = f.pose("target.pose");
  if (auto p = f.pose("plan.nominal_tool"))
    r.nominal_X = p->to_isometry();
  else
    f.reject("plan.nominal_tool",
             "missing: X (flange to sensor) from the mounting drawing, as an Epson tool");
  PosePlanOptions& p = r.plan;
  p.poses = f.integer("plan.poses", p.poses, 6, 500);
  p.x_half_range_mm = f.number("plan.x_half_range_mm", p.x_half_range_mm, 0.0, kBig);
  p.z_min_mm = f.number("plan.z_min_mm", p.z_min_mm, 0.0, kBig);
  p.z_max_mm = f.number("plan.z_max_mm", p.z_max_mm, 0.0, kBig);
  p.max_tilt_deg = f.number("plan.max_tilt_deg", p.max_tilt_deg, 0.0, 60.0);
  p.guide_offset_deg = f.number("plan.guide_offset_deg", p.guide_offset_deg, 0.0, 90.0);
  if (auto ok = p.validate(); !ok) f.reject("plan", ok.error().message);
  r.settle = ms(f, "plan.settle_ms", r.settle, 60000);
  r.move_timeout = ms(f, "plan.move_timeout_ms", r.move_timeout, 600000);
  r.grab_timeout = ms(f, "camera.timeout_ms", r.grab_timeout, 60000);
  r.nudges = f.integer("plan.nudges", r.nudges, 0, 10);
  r.max_approach_mm = f.number("plan.max_approach_mm", r.max_approach_mm, 0.0, kBig);
  r.max_flange_mm = f.number("plan.max_flange_mm", r.max_flange_mm, 0.0, kBig);
  r.max_tilt_change_deg = f.number("plan.max_tilt_change_deg", r.max_tilt_change_deg, 0.0, 180.0);
  r.capture.max_miss_mm = f.number("capture.max_miss_mm", r.capture.max_miss_mm, 0.0, 100.0);
  r.capture.stripe.sigma_px = f.number("capture.stripe_sigma_px", r.capture.stripe.sigma_px, 0.3, 20.0);
  r.capture.stripe.min_contrast = f.number("capture.min_contrast", r.capture.stripe.min_contrast, 0.0, 255.0);
  r.verify_poses = f.integer("verify.poses", r.verify_poses, 6, 500);
}

// A target's taught pose and pose (keys suffixed `suffix`: a second board's "_2"); a pose without the
// taught pose is refused (a run starts from it).
void read_placement(ConfigFile& f, std::string_view section, std::optional<EpsonPose>& taught,
                    std::optional<EpsonPose>& pose, std::string_view suffix = "") {
  taught = f.pose(fmt::format("{}.taught_pose{}", section, suffix));
  pose = f.pose(fmt::format("{}.pose{}", section, suffix));
  if (pose && !taught)
    f.reject(fmt::format("{}.pose{}", section, suffix),
             fmt::format("needs {}.taught_pose{} too (where its runs start from)", section, suffix));
}

void read_chessboard(ConfigFile& f, DaemonConfig& c) {
  ChessboardConfig& b = c.chessboard;
  if (auto n = f.numbers("chessboard.inner_corners", 2, "[cols, rows]: the inner corners of the board")) {
    const auto whole = [](double v) { return v >= 0.0 && v <= 1000.0 && v == std::floor(v); };
    if (whole((*n)[0]) && whole((*n)[1])) {
      b.board.cols = static_cast<int>((*n)[0]);
      b.board.rows = static_cast<int>((*n)[1]);
    } else {
      f.reject("chessboard.inner_corners", "expected two whole numbers [cols, rows]");
    }
  }
  b.board.square_mm = f.number("chessboard.square_mm", b.board.square_mm, 0.1, 1000.0);
  b.board.margin_mm = f.number("chessboard.margin_mm", b.board.margin_mm, 0.0, 1000.0);
  if (auto ok = b.board.validate(); !ok)
    f.reject(f.has("chessboard.inner_corners") ? "chessboard.inner_corners" : "chessboard",
             ok.error().message);
  read_placement(f, "chessboard", b.taught_pose, b.pose);
  read_placement(f, "chessboard", b.taught_pose_2, b.pose_2, "_2");
  if (b.taught_pose_2 && !b.taught_pose)
    f.reject("chessboard.taught_pose_2", "needs chessboard.taught_pose too (the first board)");
  BoardPlanOptions& p = b.plan;
  p.poses = f.integer("chessboard.poses", p.poses, 6, 500);
  p.x_half_range_mm = f.number("chessboard.x_half_range_mm", p.x_half_range_mm, 0.0, kBig);
  p.y_half_range_mm = f.number("chessboard.y_half_range_mm", p.y_half_range_mm, 0.0, kBig);
  p.max_tilt_deg = f.number("chessboard.max_tilt_deg", p.max_tilt_deg, 0.0, 60.0);
  p.z_min_mm = c.run.plan.z_min_mm;
  p.z_max_mm = c.run.plan.z_max_mm;
  if (auto ok = p.validate(); !ok) f.reject("chessboard", ok.error().message);
  b.calib.stripe = c.run.capture.stripe;
  b.calib.robot_noise_mm = f.number("robot.repeatability_mm", b.calib.robot_noise_mm, 1e-4, 10.0);
  b.calib.robot_noise_deg = f.number("robot.repeatability_deg", b.calib.robot_noise_deg, 1e-5, 10.0);
}

// The robot run's views (ROBOT START, DESIGN.md 13).
void read_robot_calib(ConfigFile& f, DaemonConfig& c) {
  c.robot_calib.poses = f.integer("robot.poses", c.robot_calib.poses, 10, 1000);
}

void read_sphere(ConfigFile& f, DaemonConfig& c) {
  SphereConfig& s = c.sphere;
  s.sphere.diameter_mm = f.number("sphere.diameter_mm", s.sphere.diameter_mm, 1.0, 1000.0);
  read_placement(f, "sphere", s.taught_pose, s.pose);
  s.min_ratio = f.number("sphere.min_ratio", s.min_ratio, 0.1, 0.99);
  s.max_ratio = f.number("sphere.max_ratio", s.max_ratio, 0.1, 0.99);
  if (s.max_ratio < s.min_ratio) f.reject("sphere.max_ratio", "must be >= sphere.min_ratio");
}

void read_sawtooth(ConfigFile& f, DaemonConfig& c) {
  GaugeConfig& g = c.sawtooth;
  g.gauge.pitch_mm = f.number("sawtooth.pitch_mm", g.gauge.pitch_mm, 1.0, 1000.0);
  g.gauge.crests = f.integer("sawtooth.crests", g.gauge.crests, 2, 100);
  g.gauge.height_mm = f.number("sawtooth.height_mm", g.gauge.height_mm, 0.1, 1000.0);
  g.gauge.width_mm = f.number("sawtooth.width_mm", g.gauge.width_mm, 1.0, 10000.0);
  read_placement(f, "sawtooth", g.taught_pose, g.pose);
  GaugePlanOptions& p = g.plan;
  p.rounds = f.integer("sawtooth.rounds", p.rounds, 1, 100);
  p.max_turn_deg = f.number("sawtooth.max_turn_deg", p.max_turn_deg, 0.0, 45.0);
  p.max_tilt_deg = f.number("sawtooth.max_tilt_deg", p.max_tilt_deg, 0.0, 30.0);
  p.z_min_mm = f.number("sawtooth.z_min_mm", p.z_min_mm, 0.0, kBig);
  p.z_max_mm = f.number("sawtooth.z_max_mm", p.z_max_mm, 0.0, kBig);
  if (auto ok = p.validate(); !ok) f.reject("sawtooth", ok.error().message);
}

// [validate]: what each kind of run's result must meet to be accepted. The sensor run's views must be able
// to meet its limit: `culprit` is the key refused when they cannot (the one the file at hand sets).
void read_validate(ConfigFile& f, DaemonConfig& c, std::string_view culprit) {
  ValidationLimits& v = c.run.limits;
  v.min_used = f.integer("validate.min_used", v.min_used, 3, 500);
  v.max_K_mm = f.number("validate.max_K_mm", v.max_K_mm, 0.0, kBig);
  v.max_std_mm = f.number("validate.max_std_mm", v.max_std_mm, 0.0, kBig);
  v.max_std_deg = f.number("validate.max_std_deg", v.max_std_deg, 0.0, 180.0);
  SensorLimits& s = c.chessboard.limits;
  s.min_used = f.integer("validate.sensor_min_views", s.min_used, 6, 500);
  s.max_rms_px = f.number("validate.sensor_max_rms_px", s.max_rms_px, 0.0, 100.0);
  s.max_plane_rms_mm = f.number("validate.sensor_max_plane_rms_mm", s.max_plane_rms_mm, 0.0, 100.0);
  if (c.chessboard.plan.poses < s.min_used)
    f.reject(culprit, fmt::format("{} views (chessboard.poses) can never make validate.sensor_min_views = {}",
                                  c.chessboard.plan.poses, s.min_used));
  c.chessboard.calib.min_views = std::min(c.chessboard.calib.min_views, s.min_used);
  c.robot_calib.max_rms_px = f.number("validate.robot_max_rms_px", c.robot_calib.max_rms_px, 0.0, 100.0);
  c.sawtooth.max_spacing_error_mm =
      f.number("validate.max_spacing_error_mm", c.sawtooth.max_spacing_error_mm, 0.0, kBig);
}

// A name in topics: a cell's, a prefix's levels. MQTT's wildcards and NUL would make it another filter,
// and spaces or control characters a topic nobody can type.
bool topic_text(std::string_view text, bool levels) {
  return !text.empty() && text.size() <= 128 &&
         std::ranges::all_of(
             text,
             [&](char c) { return c > ' ' && c < 127 && c != '+' && c != '#' && (levels || c != '/'); }) &&
         text.front() != '/' && text.back() != '/';
}

// The password in plain text, so only its owner may read the file (mode 0600, as ssh wants of a key).
void read_password(ConfigFile& f, MqttConfig& m) {
  if (!f.has("mqtt.password_file")) return;
  const std::filesystem::path path = beside(f, "mqtt.password_file");
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    return f.reject("mqtt.password_file",
                    fmt::format("cannot read {}: {}", path.string(), std::strerror(errno)));
  if ((st.st_mode & 077) != 0)
    return f.reject("mqtt.password_file",
                    fmt::format("{} may be read by others (mode {:04o}): expected mode 0600 (chmod 600 it)",
                                path.string(), st.st_mode & 07777));
  auto text = read_text_file(path);
  if (!text) return f.reject("mqtt.password_file", text.error().message);
  m.password = text->substr(0, text->find_first_of("\r\n"));
  if (m.password.empty()) f.reject("mqtt.password_file", fmt::format("{} holds no password", path.string()));
  if (m.username.empty())
    f.reject("mqtt.password_file", "needs mqtt.username too (MQTT sends a password with one)");
}

// [mqtt] (DESIGN.md 15): the plant's broker; every other key only matters once host is set.
void read_mqtt(ConfigFile& f, DaemonConfig& c) {
  MqttConfig& m = c.mqtt;
  m.host = f.string("mqtt.host", m.host);
  m.port = port(f, "mqtt.port", m.port);
  m.cell = f.string("mqtt.cell", m.cell);
  if (f.has("mqtt.cell") && !topic_text(m.cell, false))
    f.reject("mqtt.cell", fmt::format("expected a name of 1..128 printable characters without spaces, '/', "
                                      "'+' or '#', got \"{}\"",
                                      m.cell));
  m.topic_prefix = f.string("mqtt.topic_prefix", m.topic_prefix);
  if (f.has("mqtt.topic_prefix") && !topic_text(m.topic_prefix, true))
    f.reject("mqtt.topic_prefix", fmt::format("expected topic levels without spaces, '+', '#' or a '/' at "
                                              "either end, got \"{}\"",
                                              m.topic_prefix));
  m.username = f.string("mqtt.username", m.username);
  read_password(f, m);
  if (f.has("mqtt.ca_file")) {
    m.ca_file = beside(f, "mqtt.ca_file");
    if (auto ca = read_text_file(m.ca_file); !ca) f.reject("mqtt.ca_file", ca.error().message);
  }
  m.qos = f.integer("mqtt.qos", m.qos, 0, 2);
  if (!m.host.empty() && m.cell.empty())
    f.reject("mqtt.host", "needs mqtt.cell too (the cell's name: its client id and topics handeyed/<cell>)");
}

// The sections handeyed --sim takes from --config FILE (DESIGN.md 15), each with its reader.
struct SimSection {
  std::string_view name;
  void (*read)(ConfigFile&, DaemonConfig&);
};
constexpr SimSection kSimSections[] = {
    {"daemon", read_daemon},
    {"validate", [](ConfigFile& f, DaemonConfig& c) { read_validate(f, c, "validate.sensor_min_views"); }},
    {"mqtt", read_mqtt},
};

}  // namespace

std::uintmax_t file_handles_needed(const DaemonConfig& c) {
  constexpr std::uintmax_t kRunNeeds = 64;  // images, the run's files, the device sockets, the log
  return static_cast<std::uintmax_t>(c.limits.max_clients) * interfaces(c) + kRunNeeds;
}

Result<DaemonConfig> load_daemon_config(const std::filesystem::path& file) {
  auto f = ConfigFile::load(file);
  if (!f) return std::unexpected(f.error());
  DaemonConfig c;
  c.source = file.string();
  read_daemon(*f, c);
  read_sensor(*f, c);
  read_robot_section_model(*f, c);
  read_camera(*f, c);
  c.devices = read_devices(*f, c.camera);
  read_run(*f, c);
  read_chessboard(*f, c);
  read_robot_calib(*f, c);
  read_sphere(*f, c);
  read_sawtooth(*f, c);
  read_validate(*f, c, "chessboard.poses");
  read_mqtt(*f, c);
  if (auto ok = f->finish(); !ok) return std::unexpected(ok.error());
  return c;
}

Result<void> apply_sim_sections(const std::filesystem::path& file, DaemonConfig& config) {
  auto f = ConfigFile::load(file);
  if (!f) return std::unexpected(f.error());
  std::vector<std::string> names;
  for (const SimSection& section : kSimSections) {
    section.read(*f, config);
    names.push_back(fmt::format("[{}]", section.name));
  }
  if (auto ok = f->finish(); !ok)
    return fail(ErrorKind::invalid, fmt::format("{}\n(with --sim only {} are read from it)",
                                                ok.error().message, fmt::join(names, ", ")));
  return {};
}

std::string_view to_string(TaughtTarget target) {
  return proto::kTaughtTargets[static_cast<size_t>(target)];
}

std::optional<TaughtTarget> parse_taught_target(std::string_view name) {
  for (const TaughtTarget t : kEveryTaughtTarget)
    if (to_string(t) == name) return t;
  return std::nullopt;
}

TaughtTarget taught_target(TargetKind kind) {
  switch (kind) {
    case TargetKind::sphere:
      return TaughtTarget::sphere;
    case TargetKind::sawtooth:
      return TaughtTarget::sawtooth;
    case TargetKind::chessboard:
      return TaughtTarget::chessboard;
    case TargetKind::circle:
      break;
  }
  return TaughtTarget::circle;
}

ConfiguredPlace configured_place(const DaemonConfig& c, TaughtTarget target) {
  switch (target) {
    case TaughtTarget::sphere:
      return {c.sphere.taught_pose, "sphere.taught_pose", c.sphere.pose};
    case TaughtTarget::sawtooth:
      return {c.sawtooth.taught_pose, "sawtooth.taught_pose", c.sawtooth.pose};
    case TaughtTarget::chessboard:
      return {c.chessboard.taught_pose, "chessboard.taught_pose", c.chessboard.pose};
    case TaughtTarget::chessboard_2:
      return {c.chessboard.taught_pose_2, "chessboard.taught_pose_2", c.chessboard.pose_2};
    case TaughtTarget::circle:
      break;
  }
  return {c.run.taught_pose, "target.taught_pose", c.run.target_pose};
}

// The sensor over the target's centre at the middle of the range.
Eigen::Isometry3d placement(const std::optional<EpsonPose>& pose, const EpsonPose& taught,
                            const RunConfig& run) {
  return target_placement(pose, taught, run.nominal_X, 0.5 * (run.plan.z_min_mm + run.plan.z_max_mm));
}

}  // namespace handeye
