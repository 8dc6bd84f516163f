// handeye: the offline tool: solve, render, sensor-calib, sim.

#include <fmt/format.h>

#include <cstdio>
#include <exception>

#include "tools/handeye/commands.hpp"

int handeye::cli::run_guarded(std::string_view command, const std::function<int()>& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    fmt::print(stderr, "handeye {}: error: {}\n", command, e.what());
  } catch (...) {
    fmt::print(stderr, "handeye {}: error: an unknown exception\n", command);
  }
  return 1;
}

int main(int argc, char** argv) {
  CLI::App app{
      "handeye: hand-eye calibration of a robot-mounted line structured-light sensor (offline tool)"};
  app.require_subcommand(1);
  int exit_code = 0;
  handeye::cli::add_solve_command(app, &exit_code);
  handeye::cli::add_render_command(app, &exit_code);
  handeye::cli::add_sensor_calib_command(app, &exit_code);
  handeye::cli::add_robot_calib_command(app, &exit_code);
  handeye::cli::add_verify_command(app, &exit_code);
  handeye::cli::add_measure_command(app, &exit_code);
  handeye::cli::add_sim_command(app, &exit_code);
  handeye::cli::add_report_command(app, &exit_code);
  CLI11_PARSE(app, argc, argv);
  return exit_code;
}
