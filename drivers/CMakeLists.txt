# drivers: one small interface per device class (robot.hpp, ...) and the real drivers behind them. Their
# simulators are in sim/.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)

add_library(handeye_drivers
  net/line_client.cpp
  epson/epson_robot.cpp
  laser/modbus_laser.cpp
  laser/gpio_laser.cpp
  camera/device_buffer.cpp
  camera/aravis_camera.cpp
  camera/v4l2_io.cpp
  camera/v4l2_camera.cpp
)
target_include_directories(handeye_drivers PUBLIC ${PROJECT_SOURCE_DIR})
# ASIO_DISABLE_STD_ALIGNED_ALLOC: Asio 1.22 then allocates and frees its handler memory with operator
# new/delete everywhere; with aligned_alloc its inline aligned_new/aligned_delete can disagree across
# translation units, which AddressSanitizer reports as alloc-dealloc-mismatch.
target_compile_definitions(handeye_drivers PUBLIC ASIO_STANDALONE ASIO_NO_DEPRECATED ASIO_DISABLE_STD_ALIGNED_ALLOC)
target_link_libraries(handeye_drivers PUBLIC handeye_core ${OpenCV_LIBS} fmt::fmt Threads::Threads PRIVATE PkgConfig::MODBUS PkgConfig::GPIOD PkgConfig::ARAVIS handeye_warnings)
