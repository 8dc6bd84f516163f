# The command-line programs. Their libraries: calib/, io/, drivers/, sim/, proto/.

# handeye: the offline tool (solve, render, sim).
add_executable(handeye handeye/main.cpp handeye/solve_command.cpp handeye/render_command.cpp handeye/sim_command.cpp)
target_link_libraries(handeye PRIVATE handeye_calib handeye_io handeye_sim CLI11::CLI11 handeye_warnings)

# handeyectl: the PLC protocol from a shell.
add_executable(handeyectl handeyectl/main.cpp)
target_link_libraries(handeyectl PRIVATE handeye_proto handeye_drivers handeye_io handeye_sim CLI11::CLI11 handeye_warnings)
