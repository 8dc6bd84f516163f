// handeye sim [--world FILE]: every simulated device of one world, on loopback, until SIGINT or SIGTERM.
// Prints where each device listens, then "ready"; clients use their real drivers. With --write-config it
// also writes a handeyed configuration for this cell.

#include <fmt/format.h>

#include <csignal>
#include <cstdio>

#include "io/files.hpp"
#include "sim/sim_config.hpp"
#include "sim/sim_ports.hpp"
#include "sim/sim_truth.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

struct SimArgs {
  std::string world;
  std::string truth;
  std::string config_dir;
  std::uint16_t plc_port = 5020;
  std::string data_dir = "/tmp/handeyed-sim";
};

// Blocks SIGINT and SIGTERM in every thread (the simulators' threads inherit the mask) and returns the set
// to wait on.
sigset_t block_stop_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  return set;
}

int run(const SimArgs& args) {
  const sigset_t stop = block_stop_signals();
  auto options = load_sim_options(args.world);
  if (!options) {
    fmt::print(stderr, "handeye sim: error: {}\n", options.error().message);
    return 1;
  }
  if (!args.truth.empty()) {
    if (auto ok = write_file_atomic(args.truth, truth_json(options->world).dump(2) + "\n"); !ok) {
      fmt::print(stderr, "handeye sim: error: {}\n", ok.error().message);
      return 1;
    }
  }
  if (auto free = check_sim_ports(*options); !free) {  // rather than share them with another cell
    fmt::print(stderr, "handeye sim: error: {}\n", free.error().message);
    return 1;
  }
  auto sim = SimDevices::start(*options);
  if (!sim) {
    fmt::print(stderr, "handeye sim: error: {}\n", sim.error().message);
    return 1;
  }
  if (!args.config_dir.empty()) {
    auto written = write_daemon_config(**sim, args.config_dir, args.plc_port, args.data_dir);
    if (!written) {
      fmt::print(stderr, "handeye sim: error: {}\n", written.error().message);
      return 1;
    }
    fmt::print("config {}\n", written->string());
  }
  fmt::print("{}ready\n", sim_endpoints(**sim));
  std::fflush(stdout);
  int signal = 0;
  sigwait(&stop, &signal);
  fmt::print(stderr, "handeye sim: stopped by signal {} after {} moves\n", signal, (*sim)->robot().moves());
  return 0;
}

}  // namespace

void add_sim_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<SimArgs>();
  CLI::App* sub = app.add_subcommand(
      "sim", "Run the simulated robot controller, laser and camera of one world until stopped");
  sub->add_option("--world", args->world, "World file (TOML); default: the built-in world")
      ->check(CLI::ExistingFile);
  sub->add_option("--truth", args->truth, "Write the world's truth (handeye-truth/1 JSON) to this file");
  sub->add_option("--write-config", args->config_dir,
                  "Write handeyed.toml and sensor.yaml for this cell into this directory");
  sub->add_option("--plc-port", args->plc_port, "The PLC port written into handeyed.toml")
      ->capture_default_str();
  sub->add_option("--data-dir", args->data_dir, "The data directory written into handeyed.toml")
      ->capture_default_str();
  sub->callback([args, exit_code] { *exit_code = run_guarded("sim", [&] { return run(*args); }); });
}

}  // namespace handeye::cli
