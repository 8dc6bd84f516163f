find_package(GTest REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
# The camera tests play another application on the fake camera (reading what the driver set, holding its
# control) with Aravis itself.
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
include(GoogleTest)

set(HANDEYE_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
configure_file(support/test_paths.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/test_paths.cpp @ONLY)

# Synthetic scenes with known truth, shared by the tests and the benchmarks; where the tests find things.
add_library(handeye_test_support support/synthetic.cpp support/process.cpp support/board_scene.cpp
                                 ${CMAKE_CURRENT_BINARY_DIR}/test_paths.cpp)
target_link_libraries(handeye_test_support PUBLIC handeye_calib handeye_sim PRIVATE handeye_warnings)

# Tests that bind loopback ports (NETNS below) run each in a network namespace of its own
# (support/netns.sh): their own 127.0.0.1, every port free whatever else runs on the machine (another
# simulated cell, another build's tests), so they run side by side and need no lock. Where namespaces
# cannot be made (unshare -n needs root), they run in the machine's namespace and take their LOCK in turn.
option(HANDEYE_TEST_NETNS "Run the tests that bind ports in network namespaces of their own where possible" ON)
set(HANDEYE_NETNS_WRAPPER ${CMAKE_CURRENT_SOURCE_DIR}/support/netns.sh)
set(HANDEYE_NETNS OFF)
if(HANDEYE_TEST_NETNS)
  execute_process(COMMAND sh ${HANDEYE_NETNS_WRAPPER} --check RESULT_VARIABLE netns_check)
  if(netns_check EQUAL 0)
    set(HANDEYE_NETNS ON)
  endif()
endif()
if(HANDEYE_NETNS)
  message(STATUS "Tests that bind ports: each in a network namespace of its own")
else()
  message(STATUS "Tests that bind ports: in the machine's network namespace, one simulated camera at a time")
endif()

# handeye_test(name [NETNS] [LOCK resource] [LABEL label] [COST seconds] [LIBS lib...]): tests/name.cpp as a
# GoogleTest program, each test a CTest test. NETNS: it binds loopback ports; LOCK: what it takes in turn
# with others where it cannot have a namespace of its own. COST: roughly how long its longest tests take:
# CTest starts the costly ones first (a fresh clone has no timings of its own, and a long test started
# last keeps the other job idle).
function(handeye_test name)
  cmake_parse_arguments(T "NETNS" "LOCK;LABEL;COST" "LIBS" ${ARGN})
  if(T_LABEL STREQUAL "slow" AND NOT HANDEYE_SLOW_TESTS)
    return()
  endif()
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE handeye_test_support handeye_calib GTest::gtest_main handeye_warnings ${T_LIBS})
  # Only the properties given: an empty value would vanish from the list and shift the pairs after it.
  set(properties "")
  if(T_LABEL)
    list(APPEND properties LABELS ${T_LABEL})
  endif()
  if(T_COST)
    list(APPEND properties COST ${T_COST})
  endif()
  if(T_NETNS AND HANDEYE_NETNS)
    # gtest_discover_tests runs the listing and each test through the emulator.
    set_target_properties(${name} PROPERTIES CROSSCOMPILING_EMULATOR "sh;${HANDEYE_NETNS_WRAPPER}")
  elseif(T_LOCK)
    list(APPEND properties RESOURCE_LOCK ${T_LOCK})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${properties})
  # The programs a test runs as processes are built before it.
  foreach(program handeye handeyed handeyectl)
    if(TARGET ${program})
      add_dependencies(${name} ${program})
    endif()
  endforeach()
endfunction()

handeye_test(epson_pose_test)
handeye_test(points_csv_test)
handeye_test(solve_test)
handeye_test(stripe_test)
handeye_test(capture_test COST 20)
handeye_test(sphere_test COST 20)
handeye_test(geometry_test)
handeye_test(sim_arm_test LIBS handeye_sim)
handeye_test(kinematic_error_test LIBS handeye_sim)
handeye_test(robot_calib_test LIBS handeye_sim)
# The sawtooth gauge: crests of traced profiles, the gauge measurement, PLY; handeye measure on a rendered
# gauge (20 views: 15 s).
handeye_test(sawtooth_test COST 15)
# The sensor calibration on rendered chessboard views.
handeye_test(sensor_calib_test COST 20)
handeye_test(epson_test NETNS LIBS handeye_drivers handeye_sim)
handeye_test(laser_test NETNS LIBS handeye_drivers handeye_sim)
# One GigE Vision fake camera per interface address, and loopback has only 127.0.0.1 (Aravis binds to an
# interface's address): in the machine's namespace, every test with a simulated camera takes 127.0.0.1's
# GVCP port in turn.
handeye_test(camera_test NETNS LIBS handeye_drivers handeye_sim PkgConfig::ARAVIS LOCK gvcp_127_0_0_1)
handeye_test(camera_fault_test NETNS LIBS handeye_drivers handeye_sim PkgConfig::ARAVIS LOCK gvcp_127_0_0_1)
handeye_test(sim_test NETNS LIBS handeye_drivers handeye_sim LOCK gvcp_127_0_0_1 COST 10)
# A second simulated cell refuses to start (handeyed --sim, handeye sim) rather than share the ports.
handeye_test(sim_ports_test NETNS LIBS handeye_drivers handeye_proto handeye_sim LOCK gvcp_127_0_0_1)
# handeyed as a process against the simulated cell (its camera on 127.0.0.1 too). Whole runs
# (daemon_run_test) render dozens of views: up to a minute here (a sensor run, then a hand-eye run), two
# and a half under the sanitizers.
handeye_test(daemon_test NETNS LIBS PkgConfig::MODBUS handeye_drivers handeye_proto handeye_io handeye_sim
             LOCK gvcp_127_0_0_1 COST 10)
# TEACH and TAUGHT on the line protocol and Modbus, taught.json, and the runs after a TEACH.
handeye_test(teach_test NETNS LIBS PkgConfig::MODBUS handeye_drivers handeye_proto handeye_io handeye_sim
             LOCK gvcp_127_0_0_1 COST 10)
# Access control and client limits (DESIGN.md 12): the daemon binary with a [daemon] section of the test's.
handeye_test(access_test NETNS LIBS PkgConfig::MODBUS handeye_daemon handeye_drivers handeye_proto handeye_sim
             LOCK gvcp_127_0_0_1 COST 10)
# The operator console's HTTP API (DESIGN.md 14): the daemon binary with --http-port, curl as the client,
# prometheus_client's parser on /metrics; one test makes a short run (half a minute).
handeye_test(http_test NETNS LIBS PkgConfig::MODBUS handeye_daemon handeye_drivers handeye_proto handeye_sim
             LOCK gvcp_127_0_0_1 COST 30)
# The console page as a person uses it: headless Chromium over the DevTools protocol (support/cdp.hpp).
handeye_test(console_test NETNS LIBS PkgConfig::MODBUS handeye_daemon handeye_drivers handeye_proto handeye_sim
             LOCK gvcp_127_0_0_1 COST 60)
target_sources(console_test PRIVATE support/cdp.cpp)
# MQTT to the plant's broker (DESIGN.md 15): the [mqtt] reader, the messages and the outbox, then the daemon
# binary against Debian's mosquitto broker (plain, and TLS with passwords), mosquitto_sub as the reader;
# five short runs (under two minutes; one test a minute).
handeye_test(mqtt_test NETNS LIBS handeye_daemon handeye_drivers handeye_proto handeye_sim
             LOCK gvcp_127_0_0_1 COST 60)
# handeyed starting on a data directory of runs it cannot read.
handeye_test(daemon_start_test NETNS LIBS handeye_drivers handeye_proto handeye_io handeye_sim
             LOCK gvcp_127_0_0_1)
# Clients sending every command while the daemon is SIGKILLed and restarted: no acknowledged capture lost
# (HANDEYE_SOAK_S long, 20 s by default).
handeye_test(soak_test NETNS LIBS handeye_drivers handeye_proto handeye_sim LOCK gvcp_127_0_0_1 COST 25)
# Recorded sessions (tests/replay/): PLCs against handeyed --sim, Remote Ethernet against the Epson driver.
handeye_test(replay_test NETNS LIBS handeye_drivers handeye_proto handeye_sim LOCK gvcp_127_0_0_1)
handeye_test(run_policy_test)
handeye_test(run_store_test LIBS handeye_daemon)
# The run engine and the calibrator in-process against a fake cell that renders the simulated world.
handeye_test(run_engine_test LIBS handeye_daemon handeye_sim COST 10)
# The live image (DESIGN.md 14): its overlays on rendered frames against the world's truth, and the live
# view's grabs on the fake cell through the service's worker.
handeye_test(overlay_test LIBS handeye_daemon COST 10)
handeye_test(live_view_test LIBS handeye_daemon handeye_sim COST 15)
handeye_test(daemon_run_test NETNS LIBS PkgConfig::MODBUS handeye_drivers handeye_proto handeye_io handeye_sim
             LOCK gvcp_127_0_0_1 COST 70)
# The V4L2 driver against an in-memory fake device behind its system-call seam.
handeye_test(v4l2_test LIBS handeye_drivers)
# Renders and solves whole datasets: 25 s here, a minute under the sanitizers.
handeye_test(dataset_cli_test COST 50)
handeye_test(cli_test)
# handeye report on hand-written run directories; its HTML rendered by headless Chromium.
handeye_test(report_test COST 10)
handeye_test(proto_test LIBS handeye_proto)
# The TOML reader under the configuration: located errors, non-finite numbers.
handeye_test(config_file_test LIBS handeye_io)

if(HANDEYE_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(solve_bench bench/solve_bench.cpp)
  target_link_libraries(solve_bench PRIVATE handeye_test_support handeye_calib benchmark::benchmark handeye_warnings)
  # A short run keeps the benchmark building and working; the figures come from a full run (see docs/USAGE.md "Benchmarks").
  add_test(NAME solve_bench_smoke COMMAND solve_bench --benchmark_min_time=0.01)
  add_executable(stripe_bench bench/stripe_bench.cpp)
  target_link_libraries(stripe_bench PRIVATE handeye_calib benchmark::benchmark handeye_warnings)
  target_compile_options(stripe_bench PRIVATE -O3)
  add_test(NAME stripe_bench_smoke COMMAND stripe_bench --no-accuracy --benchmark_min_time=0.01)
  # A table, not Google Benchmark: one calibration is seconds, and its figures are errors against the truth.
  add_executable(sensor_calib_bench bench/sensor_calib_bench.cpp)
  target_link_libraries(sensor_calib_bench PRIVATE handeye_test_support handeye_calib handeye_warnings)
endif()

# The proof of the isolation above, on one program with a simulated camera (tools/isolation_check.sh does
# it with the whole suite beside a cell in the machine's namespace).
add_test(NAME netns_isolation
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/support/isolation_test.sh ${HANDEYE_NETNS_WRAPPER}
                 $<TARGET_FILE:handeyed> $<TARGET_FILE:camera_test> AravisCamera.GrabsTheFrameTheFakeCameraServes
                 ${CMAKE_CURRENT_BINARY_DIR}/netns-isolation)
set_tests_properties(netns_isolation PROPERTIES SKIP_RETURN_CODE 77 COST 10)
