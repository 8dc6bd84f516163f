# drivers: one small interface per device class (robot.hpp, ...), real drivers, and simulators that speak
# the real wire protocols on loopback.
find_package(Threads REQUIRED)

add_library(handeye_drivers
  net/line_client.cpp
  epson/epson_robot.cpp
  sim/epson_sim.cpp
)
target_include_directories(handeye_drivers PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(handeye_drivers PUBLIC ASIO_STANDALONE ASIO_NO_DEPRECATED)
target_link_libraries(handeye_drivers PUBLIC handeye_calib fmt::fmt Threads::Threads PRIVATE handeye_warnings)
