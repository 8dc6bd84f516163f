cmake_minimum_required(VERSION 3.25)
project(handeyed VERSION 0.1.0 LANGUAGES CXX)

# handeyed: hand-eye calibration for robot-mounted line structured-light sensors.
# Layout, dependencies one way: core/ (Error, numbers, the Epson pose) <- calib/ (pure math and vision) <- io/
# (files, datasets, configuration), sim/ (simulated cell); core/ <- drivers/ (devices), proto/ (PLC
# protocol); all <- daemon/, tools/ (CLIs); systemd/; tests/.

set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

# ccache where the machine has it: a rebuild of unchanged sources (another build tree, a clean clone) is a
# cache hit. CCACHE_BASEDIR and CCACHE_NOHASHDIR make hits independent of where the tree is checked out
# (with -g, ccache would otherwise hash the build directory); the debug info then names sources relative
# to the tree.
find_program(HANDEYE_CCACHE ccache)
if(HANDEYE_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${PROJECT_SOURCE_DIR} CCACHE_NOHASHDIR=1
                                  ${HANDEYE_CCACHE})
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
include(GNUInstallDirs)

option(HANDEYE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HANDEYE_WERROR "Treat warnings as errors" ON)
# The tests and benchmarks (GoogleTest, Google Benchmark): off for the product alone (tools/setup.sh without
# --test), which then needs neither.
option(HANDEYE_TESTS "Build the tests and benchmarks" ON)
option(HANDEYE_BENCHMARKS "Build the Google Benchmark programs" ON)
# Label slow is for a test too slow to run under the sanitizers (the asan preset skips it). None is, at
# present: the whole rendered runs take about a minute there, and every test runs in both builds.
option(HANDEYE_SLOW_TESTS "Build the tests labelled slow (too slow for the sanitizers)" ON)
# libFuzzer fuzzers of the parsers (tests/fuzz, target fuzzers, CTest label fuzz); clang only: the fuzz preset.
option(HANDEYE_FUZZ "Build the libFuzzer fuzzers of the parsers (clang; cmake --preset fuzz)" OFF)

# Project-wide warnings apply to our own targets only (not to third-party headers, which are SYSTEM).
add_library(handeye_warnings INTERFACE)
target_compile_options(handeye_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(HANDEYE_WERROR)
  target_compile_options(handeye_warnings INTERFACE -Werror)
endif()

if(HANDEYE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)

enable_testing()

add_subdirectory(core)
add_subdirectory(calib)
add_subdirectory(io)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(proto)
add_subdirectory(report)
add_subdirectory(tools)
add_subdirectory(daemon)
add_subdirectory(systemd)
if(HANDEYE_TESTS)
  add_subdirectory(tests)
endif()
if(HANDEYE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# cmake --install: the programs, the Epson controller's program and its instructions (the service's unit,
# user and configuration: systemd/).
install(TARGETS handeyed handeye handeyectl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES drivers/epson/handeye_server.prg drivers/epson/INSTALL.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/handeyed/epson)

# cmake --build build --target package: the Debian package a sensor PC is set up from (docs/INSTALL.md
# "Installing on a sensor PC"), what cmake --install installs, under /usr (and the configuration in
# /etc/handeyed) whatever prefix this tree was configured for: the unit's paths follow (systemd/).
# packaging/: the configuration is a conffile, shipped 0640 (stage.cmake) and given the service's
# group by postinst, which also creates the user; prerm stops and disables the service.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME handeyed)
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "hand-eye calibration service for a robot-mounted laser line sensor")
set(CPACK_PACKAGE_CONTACT "handeyed maintainers <handeyed@localhost>"
    CACHE STRING "The Debian package's Maintainer field")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_STRIP_FILES ON)
set(CPACK_PRE_BUILD_SCRIPTS ${PROJECT_SOURCE_DIR}/packaging/stage.cmake)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${PROJECT_SOURCE_DIR}/packaging/conffiles ${PROJECT_SOURCE_DIR}/packaging/postinst
                                       ${PROJECT_SOURCE_DIR}/packaging/prerm ${PROJECT_SOURCE_DIR}/packaging/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
# systemd: the unit, systemd-sysusers in postinst. The libraries the programs link: dpkg-shlibdeps
# (package dpkg-dev; stage.cmake refuses to make a package without it).
set(CPACK_DEBIAN_PACKAGE_DEPENDS systemd)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
include(CPack)
