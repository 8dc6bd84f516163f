add_library(handeye_files common/files.cpp common/dataset_io.cpp)
target_include_directories(handeye_files PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_files PUBLIC handeye_calib fmt::fmt ${OpenCV_LIBS} PRIVATE handeye_warnings)

# handeye: the offline tool (solve now; render, sim and report as the image pipeline and drivers land).
add_executable(handeye handeye/main.cpp handeye/solve_command.cpp handeye/render_command.cpp)
target_link_libraries(handeye PRIVATE handeye_calib handeye_files CLI11::CLI11 handeye_warnings)
