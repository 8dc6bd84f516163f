#pragma once
// Each subcommand of `handeye` registers itself on the app; main() only collects them.

#include <CLI/CLI.hpp>

namespace handeye::cli {

// Adds `handeye solve`. The subcommand's callback stores its exit code in *exit_code.
void add_solve_command(CLI::App& app, int* exit_code);

// Adds `handeye render`.
void add_render_command(CLI::App& app, int* exit_code);

// Adds `handeye sensor-calib`.
void add_sensor_calib_command(CLI::App& app, int* exit_code);

// Adds `handeye verify`.
void add_verify_command(CLI::App& app, int* exit_code);

// Adds `handeye measure`.
void add_measure_command(CLI::App& app, int* exit_code);

// Adds `handeye sim`.
void add_sim_command(CLI::App& app, int* exit_code);

// Adds `handeye report`.
void add_report_command(CLI::App& app, int* exit_code);

}  // namespace handeye::cli
