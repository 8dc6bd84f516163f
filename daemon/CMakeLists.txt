# handeyed: the service. It wires the pure parts (calib/, proto/) to the drivers: configuration, the run
# store, the calibrator (device worker), the PLC server, the Modbus and HTTP interfaces, the MQTT publisher
# and systemd notification.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
find_package(spdlog REQUIRED)
# The operator console's HTTP server (Debian's libcivetweb-dev; its CMake package also wants the civetweb
# program, which handeyed does not need).
# The plant's MQTT broker (Debian's libmosquitto-dev).
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
find_path(CIVETWEB_INCLUDE_DIR civetweb.h REQUIRED)
find_library(CIVETWEB_LIBRARY civetweb REQUIRED)

# The console page, built in: its text as a raw string (a change to the page reconfigures).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS web/index.html)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html CONSOLE_PAGE)
configure_file(web/console_page.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/console_page.cpp @ONLY)

add_library(handeye_daemon access.cpp config.cpp taught_poses.cpp run_store.cpp run_engine.cpp evaluation.cpp overlay.cpp live_view.cpp calibrator.cpp devices.cpp service.cpp server.cpp
            notify.cpp modbus_server.cpp http_api.cpp http_server.cpp run_downloads.cpp metrics.cpp
            mqtt_messages.cpp mqtt_publisher.cpp
            ${CMAKE_CURRENT_BINARY_DIR}/console_page.cpp)
target_include_directories(handeye_daemon PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${CIVETWEB_INCLUDE_DIR})
target_compile_definitions(handeye_daemon PRIVATE HANDEYE_VERSION="${PROJECT_VERSION}")
target_link_libraries(handeye_daemon PUBLIC handeye_calib handeye_drivers handeye_proto handeye_io handeye_report spdlog::spdlog
                      PRIVATE PkgConfig::SYSTEMD PkgConfig::MODBUS PkgConfig::MOSQUITTO ${CIVETWEB_LIBRARY} handeye_warnings)

add_executable(handeyed main.cpp)
# The simulated cell (--sim) is linked into the daemon's program only, never into its library.
target_link_libraries(handeyed PRIVATE handeye_daemon handeye_sim CLI11::CLI11 handeye_warnings)
