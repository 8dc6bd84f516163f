#pragma once
// The world file of `handeye sim` and `handeyed --sim` (TOML): the truth (X, the target's pose), the
// sensor, the noise, the ports and addresses of the simulated devices. Every key is optional; the
// defaults are the built-in world (sim/sim_world.hpp) on the devices' usual ports.
//
//   [truth]  tool = [X, Y, Z, U, V, W]      the true X as an Epson tool (mm, deg)
//            target = [X, Y, Z, U, V, W]    T_base_target (origin at the circle centre, z the plate normal)
//            board = [X, Y, Z, U, V, W]     T_base_board, the chessboard (DESIGN.md 9)
//            sphere = [X, Y, Z, U, V, W]    T_base_sphere, the sphere's centre (DESIGN.md 10)
//            gauge = [X, Y, Z, U, V, W]     T_base_gauge, the sawtooth gauge (frame W, calib/target.hpp)
//   [sensor] file = "sensor.yaml"           camera model and laser plane (relative to the world file)
//            given = "nominal" | "true"     the daemon's sensor.yaml: a new sensor's, or the true one
//   [noise]  robot_mm, robot_deg, image (grey levels), seed
//   [robot]  remote_port = 5000, server_port = 2001, password, speed_mm_s, speed_deg_s, start = [...]
//   [laser]  port = 1502, coil = 0
//   [camera] address = "127.0.0.1", serial

#include <filesystem>
#include <string>

#include "core/error.hpp"
#include "sim/sim_devices.hpp"

namespace handeye {

// The built-in world on the usual ports (Remote Ethernet 5000, pose server 2001, Modbus 1502).
SimDevicesOptions default_sim_options();

// An empty path gives default_sim_options().
Result<SimDevicesOptions> load_sim_options(const std::filesystem::path& world_file);

// Where each simulated device listens, one "name address:port" line each (what `handeye sim` prints).
std::string sim_endpoints(SimDevices& sim);

// X as the mounting drawing would give it: the true X off by about 1.6 mm and 0.5 deg, as a real one is.
Eigen::Isometry3d nominal_tool(const SimWorld& world);

// A handeyed configuration for this simulated cell (handeyed.toml and its sensor.yaml in dir): the devices'
// endpoints, the taught poses of the circle target, the chessboard, the sphere and the gauge, the nominal X
// and sensor (or the true sensor, as options.true_sensor_given says); PLC on 127.0.0.1:plc_port, data in
// data_dir.
Result<std::filesystem::path> write_daemon_config(SimDevices& sim, const std::filesystem::path& dir,
                                                  std::uint16_t plc_port,
                                                  const std::filesystem::path& data_dir);

}  // namespace handeye
