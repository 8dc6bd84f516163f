find_package(tomlplusplus REQUIRED)

# Shared by the CLIs and the daemon: crash-safe files, dataset directories, TOML configuration, the
# simulator's truth.
add_library(handeye_files common/files.cpp common/dataset_io.cpp common/config_file.cpp common/sim_truth.cpp)
target_include_directories(handeye_files PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_files PUBLIC handeye_calib fmt::fmt ${OpenCV_LIBS} PRIVATE tomlplusplus::tomlplusplus handeye_warnings)

# The simulated world's configuration, for `handeye sim` and `handeyed --sim`.
add_library(handeye_sim common/sim_config.cpp)
target_link_libraries(handeye_sim PUBLIC handeye_drivers handeye_files PRIVATE handeye_warnings)

# handeye: the offline tool (solve, render, sim).
add_executable(handeye handeye/main.cpp handeye/solve_command.cpp handeye/render_command.cpp handeye/sim_command.cpp)
target_link_libraries(handeye PRIVATE handeye_calib handeye_files handeye_sim CLI11::CLI11 handeye_warnings)

# handeyectl: the PLC protocol from a shell.
add_executable(handeyectl handeyectl/main.cpp)
target_link_libraries(handeyectl PRIVATE handeye_proto handeye_drivers handeye_files CLI11::CLI11 handeye_warnings)
