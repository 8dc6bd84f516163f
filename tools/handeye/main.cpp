// handeye: the offline tool: solve, render, sensor-calib, sim.

#include "tools/handeye/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "handeye: hand-eye calibration of a robot-mounted line structured-light sensor (offline tool)"};
  app.require_subcommand(1);
  int exit_code = 0;
  handeye::cli::add_solve_command(app, &exit_code);
  handeye::cli::add_render_command(app, &exit_code);
  handeye::cli::add_sensor_calib_command(app, &exit_code);
  handeye::cli::add_verify_command(app, &exit_code);
  handeye::cli::add_measure_command(app, &exit_code);
  handeye::cli::add_sim_command(app, &exit_code);
  handeye::cli::add_report_command(app, &exit_code);
  CLI11_PARSE(app, argc, argv);
  return exit_code;
}
