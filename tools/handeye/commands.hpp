#pragma once
// Each subcommand of `handeye` registers itself on the app; main() only collects them.

#include <CLI/CLI.hpp>

#include <functional>
#include <string_view>

namespace handeye::cli {

// A command's body run at its edge: whatever escapes it (std::bad_alloc, an exception from OpenCV or the
// JSON library on a file no check foresaw) is printed as "handeye <command>: error: ..." and gives exit
// code 1, never an abort. Expected failures are Result values, reported by the body itself.
int run_guarded(std::string_view command, const std::function<int()>& body);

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

// Adds `handeye robot-calib`.
void add_robot_calib_command(CLI::App& app, int* exit_code);

// Adds `handeye report`.
void add_report_command(CLI::App& app, int* exit_code);

}  // namespace handeye::cli
