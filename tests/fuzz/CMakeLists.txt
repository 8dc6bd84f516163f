# libFuzzer fuzzers of the parsers that read what comes from outside (HANDEYE_FUZZ; `cmake --preset fuzz`):
# the PLC line protocol, the Epson controller's replies, the points CSV, dataset.json, sensor.yaml and the
# TOML configuration. Each is tests/fuzz/<name>_fuzz.cpp with a seed corpus of real files in corpus/<name>/,
# and a CTest test (label fuzz) that runs it for HANDEYE_FUZZ_SECONDS over that corpus. A crash or leak it
# finds fails the test and leaves the input in the build tree's fuzz/artifacts/; the input then becomes a
# regression test of the ordinary suite.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "HANDEYE_FUZZ needs clang with libFuzzer: cmake --preset fuzz")
endif()
set(HANDEYE_FUZZ_SECONDS 10 CACHE STRING "How long the CTest test of each fuzzer runs (-max_total_time, s)")
math(EXPR fuzz_timeout "${HANDEYE_FUZZ_SECONDS} + 120")  # a stuck fuzzer, not a slow start, hits it
find_package(tomlplusplus REQUIRED)

# The parsers only, compiled anew for the fuzzers (coverage and sanitizers on them): not the whole
# libraries, whose solver, vision, drivers and simulators no fuzzer calls and which would triple the build.
set(src ${PROJECT_SOURCE_DIR})
add_library(handeye_fuzz_parsers STATIC
  ${src}/calib/chessboard.cpp ${src}/calib/dataset.cpp ${src}/calib/robot_model.cpp ${src}/core/epson_pose.cpp ${src}/calib/points_csv.cpp
  ${src}/calib/sensor_model.cpp ${src}/io/config_file.cpp ${src}/io/files.cpp
  ${src}/drivers/epson/epson_robot.cpp ${src}/drivers/net/line_client.cpp)
target_include_directories(handeye_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(handeye_fuzz_parsers PUBLIC ASIO_STANDALONE ASIO_NO_DEPRECATED ASIO_DISABLE_STD_ALIGNED_ALLOC)
target_link_libraries(handeye_fuzz_parsers
  PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json ${OpenCV_LIBS} handeye_proto
  PRIVATE tomlplusplus::tomlplusplus handeye_warnings)

add_custom_target(fuzzers)
set(artifacts ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
file(MAKE_DIRECTORY ${artifacts})
foreach(name proto epson points_csv dataset sensor_yaml config)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_link_libraries(${name}_fuzz PRIVATE handeye_fuzz_parsers handeye_warnings)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers ${name}_fuzz)
  # New inputs go to the build tree's corpus (the first directory); the seeds in the source tree are read.
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name})
  file(MAKE_DIRECTORY ${work})
  add_test(NAME fuzz_${name}
           COMMAND ${name}_fuzz -max_total_time=${HANDEYE_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048
                   -print_final_stats=1 -artifact_prefix=${artifacts}/${name}- ${work}
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT ${fuzz_timeout} COST ${HANDEYE_FUZZ_SECONDS})
endforeach()
