# sim: the simulated cell. The world (truth X, target, sensor, noise), the renderer of what the camera sees,
# and simulators that speak the devices' real wire protocols on loopback (Epson RC+, Modbus, GigE Vision),
# wired into one cell; its world file and truth file.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)

add_library(handeye_sim
  scene_render.cpp
  sim_world.cpp
  sim_arm.cpp
  epson_sim.cpp
  laser_sim.cpp
  camera_sim.cpp
  sim_devices.cpp
  sim_config.cpp
  sim_truth.cpp
  sim_ports.cpp
)
target_include_directories(handeye_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(handeye_sim PRIVATE ASIO_STANDALONE ASIO_NO_DEPRECATED ASIO_DISABLE_STD_ALIGNED_ALLOC)
target_link_libraries(handeye_sim PUBLIC handeye_calib handeye_io fmt::fmt Threads::Threads
                      PRIVATE PkgConfig::MODBUS PkgConfig::ARAVIS handeye_warnings)

# The renderer draws every pixel of every simulated view, supersampled at edges: under the sanitizers it
# was most of the tests' time (18 captures rendered in 31 s there, 5 s in the default build). There it is
# built at -O2 without the sanitizers' instrumentation (7 s): it is the simulator's pixel loop, over
# buffers it sizes itself, and its images are checked against the truth in both builds. The code under
# test (calib/, io/, drivers/, daemon/, proto/, the simulators of the devices) keeps every check.
if(HANDEYE_SANITIZE)
  set_source_files_properties(scene_render.cpp PROPERTIES COMPILE_OPTIONS "-O2;-fno-sanitize=undefined,address")
endif()
