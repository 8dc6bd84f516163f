# The command-line programs. Their libraries: core/, calib/, io/, drivers/, sim/, proto/, report/.

# handeye: the offline tool (solve, sensor-calib, verify, render, sim).
add_executable(handeye handeye/main.cpp handeye/solve_command.cpp handeye/render_command.cpp handeye/sensor_calib_command.cpp handeye/robot_calib_command.cpp
                       handeye/verify_command.cpp handeye/sim_command.cpp)
# handeye measure: the sawtooth gauge (DESIGN.md 10).
target_sources(handeye PRIVATE handeye/measure_command.cpp)
# handeye report: the tables and the HTML page with its plots (report/).
target_sources(handeye PRIVATE handeye/report_command.cpp)
target_link_libraries(handeye PRIVATE handeye_calib handeye_io handeye_sim handeye_report CLI11::CLI11 handeye_warnings)
# One translation unit: each file that includes CLI11 (2.1, header-only) compiles its code anew (9 s of
# the 50 s of the four files at -O2, twice that under the sanitizers).
set_target_properties(handeye PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)

# handeyectl: the PLC protocol from a shell.
add_executable(handeyectl handeyectl/main.cpp)
target_link_libraries(handeyectl PRIVATE handeye_proto handeye_drivers handeye_io CLI11::CLI11 handeye_warnings)
