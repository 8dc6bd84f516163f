// handeyed: the calibration service. Reads its configuration, serves the PLC protocol, runs calibrations
// on the devices, and tells systemd how it is (Type=notify, watchdog). `--sim` runs the same service
// against the simulated cell (in-process devices on loopback) and writes that world's truth.

#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <asio/io_context.hpp>
#include <asio/ip/tcp.hpp>
#include <asio/signal_set.hpp>
#include <asio/steady_timer.hpp>

#include <sys/resource.h>

#include <cstdlib>
#include <functional>

#include "daemon/calibrator.hpp"
#include "daemon/config.hpp"
#include "daemon/devices.hpp"
#include "daemon/http_server.hpp"
#include "daemon/modbus_server.hpp"
#include "daemon/mqtt_publisher.hpp"
#include "daemon/notify.hpp"
#include "daemon/server.hpp"
#include "daemon/service.hpp"
#include "io/files.hpp"
#include "sim/sim_config.hpp"
#include "sim/sim_ports.hpp"
#include "sim/sim_truth.hpp"

namespace handeye {
namespace {

namespace fs = std::filesystem;

struct Args {
  std::string config = "/etc/handeyed/handeyed.toml";
  bool config_given = false;  // with --sim: its [daemon], [validate] and [mqtt] sections apply
  bool check_config = false;
  bool sim = false;
  std::string world;
  std::string data_dir;
  int port = -1;
  int modbus_port = -1;
  int http_port = -1;
  std::string listen;
  std::string log_level;
};

void setup_logging(const std::string& level) {
  auto logger = spdlog::stderr_color_mt("handeyed");
  // Under systemd the journal stamps time and unit itself.
  logger->set_pattern(std::getenv("JOURNAL_STREAM") ? "%l: %v" : "%Y-%m-%d %H:%M:%S.%e %l: %v");
  logger->set_level(spdlog::level::from_str(level));
  spdlog::set_default_logger(logger);
}

// The daemon's own ports, bound (not listening) while the simulated devices take free ports: a free port
// the kernel hands out may be the one the daemon was given and has not bound yet (a test's, found free
// a moment before), and the daemon's robot would then connect to the daemon itself. A port that cannot be
// held is left to the daemon's own bind to report.
std::vector<asio::ip::tcp::acceptor> hold_ports(asio::io_context& io, const std::string& listen,
                                                std::initializer_list<int> ports) {
  std::vector<asio::ip::tcp::acceptor> held;
  asio::error_code ec;
  const auto address = asio::ip::make_address(listen, ec);
  if (ec) return held;
  for (const int port : ports) {
    if (port <= 0) continue;
    asio::ip::tcp::acceptor a(io);
    const asio::ip::tcp::endpoint at(address, static_cast<std::uint16_t>(port));
    a.open(at.protocol(), ec);
    if (!ec) a.bind(at, ec);
    if (!ec) held.push_back(std::move(a));
  }
  return held;
}

// The simulated cell, its truth in data_dir/sim-truth.json, and a configuration for it (read back through
// the same loader as a real one).
Result<DaemonConfig> start_sim(const Args& args, std::unique_ptr<SimDevices>& sim) {
  auto options = load_sim_options(args.world);
  if (!options) return std::unexpected(options.error());
  options->robot.remote_port = options->robot.server_port = options->laser_port = 0;  // free ports
  const std::uint16_t port = args.port >= 0 ? static_cast<std::uint16_t>(args.port) : proto::kDefaultPort;
  // Another cell on this machine: refuse rather than share its camera (the PLC listens where the generated
  // configuration says, 127.0.0.1, unless --listen).
  const std::string listen = args.listen.empty() ? "127.0.0.1" : args.listen;
  if (auto free = check_sim_ports(*options, {{"PLC", listen, port}}); !free)
    return std::unexpected(free.error());
  // The ports of --config FILE's [daemon] section too (what is wrong in it is reported when it is applied).
  DaemonConfig section;
  section.modbus_port = section.http_port = 0;
  if (args.config_given) (void)apply_sim_sections(args.config, section);
  asio::io_context io;
  const auto held = hold_ports(
      io, listen, {port, args.modbus_port, args.http_port, section.modbus_port, section.http_port});
  auto started = SimDevices::start(*options);
  if (!started) return std::unexpected(started.error());
  sim = std::move(*started);
  const fs::path data_dir = args.data_dir.empty() ? fs::path("/tmp/handeyed-sim") : fs::path(args.data_dir);
  std::error_code ec;
  fs::create_directories(data_dir, ec);
  if (auto ok = write_file_atomic(data_dir / "sim-truth.json", truth_json(sim->world()).dump(2) + "\n"); !ok)
    return std::unexpected(ok.error());
  auto file = write_daemon_config(*sim, data_dir / "sim", port == 0 ? 1 : port, data_dir);
  if (!file) return std::unexpected(file.error());
  return load_daemon_config(*file);
}

Result<DaemonConfig> configure(const Args& args, std::unique_ptr<SimDevices>& sim) {
  auto config = args.sim ? start_sim(args, sim) : load_daemon_config(args.config);
  if (!config) return config;
  // The simulated cell serves HTTP only when asked (FILE of --config, or --http-port): two of them must not
  // contend for 8080.
  if (args.sim) config->http_port = 0;
  if (args.sim && args.config_given)
    if (auto ok = apply_sim_sections(args.config, *config); !ok) return std::unexpected(ok.error());
  if (args.http_port >= 0) config->http_port = static_cast<std::uint16_t>(args.http_port);
  if (!args.data_dir.empty()) config->data_dir = args.data_dir;
  if (args.port >= 0) config->port = static_cast<std::uint16_t>(args.port);
  // The simulated cell serves Modbus only when asked: two of them must not contend for 5021.
  if (args.modbus_port >= 0 || args.sim)
    config->modbus_port = static_cast<std::uint16_t>(std::max(args.modbus_port, 0));
  if (!args.listen.empty()) config->listen = args.listen;
  if (!args.log_level.empty()) config->log_level = args.log_level;
  return config;
}

// Sends WATCHDOG=1 from the io thread: it stops when the loop stops answering.
void keep_watchdog(asio::steady_timer& timer, std::chrono::microseconds interval) {
  notify::watchdog();
  timer.expires_after(interval);
  timer.async_wait([&timer, interval](const asio::error_code& ec) {
    if (!ec) keep_watchdog(timer, interval);
  });
}

// Keeps systemd's STATUS= text current.
void keep_status(asio::steady_timer& timer, const Service& service, std::string last = {}) {
  if (std::string now = service.status_line(); now != last) notify::status(last = now);
  timer.expires_after(std::chrono::seconds(1));
  timer.async_wait([&timer, &service, last](const asio::error_code& ec) {
    if (!ec) keep_status(timer, service, last);
  });
}

// The model of the last accepted sensor run replaces the configured sensor.yaml (DESIGN.md 9).
Result<void> use_active_sensor(const RunStore& store, DaemonConfig& config) {
  auto sensor = store.active_sensor();
  if (!sensor)
    return fail(ErrorKind::invalid,
                fmt::format("{} (remove it to use sensor.file again)", sensor.error().message));
  if (!*sensor) return {};
  const SensorModel& s = (*sensor)->model;
  if (s.image_width != config.sensor.image_width || s.image_height != config.sensor.image_height)
    return fail(ErrorKind::invalid,
                fmt::format("{}: images of {}x{}, but sensor.file's are {}x{}: a sensor run of another "
                            "camera (remove it to use sensor.file again)",
                            (store.data_dir() / "active-sensor.yaml").string(), s.image_width, s.image_height,
                            config.sensor.image_width, config.sensor.image_height));
  config.sensor = s;
  spdlog::info("sensor model: {} (accepted sensor run), not {}",
               (store.data_dir() / "active-sensor.yaml").string(), config.source);
  return {};
}

// File handles: the clients of both interfaces are capped, and the soft limit is raised to the hard one
// (the unit's LimitNOFILE), so that what a run opens (images, the run's files, device sockets) is always
// there. Short of that, the limit is too low for the configured clients and says so.
void raise_file_limit(const DaemonConfig& config) {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0) return;
  limit.rlim_cur = limit.rlim_max;
  if (::setrlimit(RLIMIT_NOFILE, &limit) != 0) ::getrlimit(RLIMIT_NOFILE, &limit);
  const rlim_t needed = file_handles_needed(config);
  if (limit.rlim_cur < needed)
    spdlog::warn("file handle limit {} is below the {} that {} clients and a run need: raise LimitNOFILE",
                 limit.rlim_cur, needed, config.limits.max_clients);
}

int serve(const DaemonConfig& config) {
  raise_file_limit(config);
  RunStore store(config.data_dir, {static_cast<size_t>(config.keep_runs),
                                   static_cast<std::uintmax_t>(config.max_data_mb) << 20});
  if (auto ok = store.open(); !ok) {
    spdlog::critical("{}", ok.error().message);
    return 1;
  }
  for (const RunRecord& r : store.list())
    if (r.state == RunState::interrupted)
      spdlog::warn("run {} was interrupted: {} resume={} continues it", r.id, resume_command(r.kind), r.id);
  DaemonConfig active = config;
  if (auto ok = use_active_sensor(store, active); !ok) {
    spdlog::critical("{}", ok.error().message);
    return 1;
  }
  auto devices = make_devices(config.devices);
  if (!devices) {
    spdlog::critical("{}", devices.error().message);
    return 1;
  }
  Calibrator calibrator(active, std::move(*devices), store);
  // Before the service, whose worker changes the calibrator, and stopped after it.
  std::unique_ptr<MqttReporter> mqtt;
  if (!config.mqtt.host.empty()) {
    auto started = MqttReporter::start(config.mqtt, calibrator, store);
    if (!started) {
      spdlog::critical("{}", started.error().message);
      return 1;
    }
    mqtt = std::move(*started);
    spdlog::info("MQTT to {}:{} under {}", config.mqtt.host, config.mqtt.port, config.mqtt.prefix());
  }
  asio::io_context io;
  Service service(io, calibrator, store, config.access);
  auto server = Server::start(io, service,
                              {config.listen, config.port, config.line_end, config.framing, config.limits});
  if (!server) {
    spdlog::critical("{}", server.error().message);
    return 1;
  }
  spdlog::info("listening on {}:{}, data in {}", config.listen, (*server)->port(), config.data_dir.string());
  std::unique_ptr<ModbusServer> modbus;
  if (config.modbus_port != 0) {
    auto started = ModbusServer::start({io, service, calibrator, store, calibrator.live()},
                                       {config.listen, config.modbus_port, config.limits});
    if (!started) {
      spdlog::critical("{}", started.error().message);
      return 1;
    }
    modbus = std::move(*started);
    spdlog::info("Modbus TCP on {}:{}", config.listen, modbus->port());
  }
  std::unique_ptr<HttpServer> http;
  if (config.http_port != 0) {
    auto started = HttpServer::start({io, service, calibrator, store, calibrator.live()},
                                     {config.listen, config.http_port, config.limits});
    if (!started) {
      spdlog::critical("{}", started.error().message);
      return 1;
    }
    http = std::move(*started);
    spdlog::info("HTTP on {}:{}", config.listen, http->port());
  }
  asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](const asio::error_code&, int signal) {
    spdlog::info("signal {}: stopping", signal);
    notify::stopping();
    (*server)->stop();
    service.shutdown();  // a run stops after the move in hand, resumable
    io.stop();
  });
  asio::steady_timer watchdog(io), status(io);
  if (auto interval = notify::watchdog_interval()) keep_watchdog(watchdog, *interval);
  notify::ready(service.status_line());
  keep_status(status, service);
  io.run();
  return 0;
}

}  // namespace
}  // namespace handeye

int main(int argc, char** argv) {
  using namespace handeye;
  CLI::App app{"handeyed: hand-eye calibration service for a robot-mounted line structured-light sensor"};
  Args args;
  app.add_option("--config", args.config,
                 "Configuration file (TOML); with --sim, its [daemon], [validate] and [mqtt] sections")
      ->capture_default_str();
  app.add_flag("--check-config", args.check_config, "Check the configuration, print what is wrong, and exit");
  app.add_flag("--sim", args.sim, "Run against the simulated cell (devices in-process on loopback)");
  app.add_option("--world", args.world, "With --sim: the world file (TOML) instead of the built-in world")
      ->check(CLI::ExistingFile);
  app.add_option("--data-dir", args.data_dir, "Where runs and results are kept (overrides daemon.data_dir)");
  app.add_option("--port", args.port, "PLC port (overrides daemon.port; 0: any free port)")
      ->check(CLI::Range(0, 65535));
  app.add_option(
         "--modbus-port", args.modbus_port,
         "Modbus TCP port for PLCs (overrides daemon.modbus_port; 0: off; with --sim off unless given)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--http-port", args.http_port,
                 "HTTP port of the operator's console and JSON API (overrides daemon.http_port; 0: off; with "
                 "--sim off unless given here or in FILE of --config)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--listen", args.listen, "PLC address to listen on (overrides daemon.listen)");
  app.add_option("--log-level", args.log_level, "trace, debug, info, warn or error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  CLI11_PARSE(app, argc, argv);
  args.config_given = app.count("--config") > 0;

  std::unique_ptr<SimDevices> sim;
  auto config = configure(args, sim);
  if (!config) {
    const bool in_use = config.error().kind == ErrorKind::refused;  // --sim: a port is taken
    std::fprintf(stderr, "handeyed: %s:\n%s\n", in_use ? "cannot start" : "configuration error",
                 config.error().message.c_str());
    return 1;
  }
  if (args.check_config) {
    const DeviceChoices& d = config->devices;
    std::printf("%s: OK (robot %s %s, camera %s %s, laser %s %s, %d poses, data in %s)\n",
                config->source.c_str(), d.robot.driver.c_str(), d.robot.where.c_str(),
                d.camera.driver.c_str(), d.camera.where.c_str(), d.laser.driver.c_str(),
                d.laser.where.c_str(), config->run.plan.poses, config->data_dir.string().c_str());
    return 0;
  }
  setup_logging(config->log_level);
  if (sim) spdlog::info("simulated cell: truth in {}", (config->data_dir / "sim-truth.json").string());
  return serve(*config);
}
