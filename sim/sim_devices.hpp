#pragma once
// Every simulated device of one world, wired together as the physical cell is: the controller moves the
// flange; on arrival the camera's view at that pose is rendered (laser on and off) before the move is
// acknowledged; the camera shows the on or off view according to the simulated laser's coil at each
// exposure. Clients reach the devices only over their real protocols on loopback.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "calib/dataset.hpp"
#include "core/error.hpp"
#include "sim/camera_sim.hpp"
#include "sim/epson_sim.hpp"
#include "sim/laser_sim.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_world.hpp"

namespace handeye {

struct SimDevicesOptions {
  SimWorld world = default_sim_world();
  EpsonSimOptions robot;           // ports, speed, password (the noise comes from the world)
  std::optional<EpsonPose> start;  // where the flange starts; default: start_pose()
  std::uint16_t laser_port = 0;    // Modbus TCP; 0: any free port
  int laser_coil = 0;
  int laser_unit_id = 1;                              // the unit behind the simulated gateway
  std::chrono::milliseconds laser_idle_close{60000};  // the gateway closes idle connections (0: never)
  std::string camera_address = "127.0.0.1";           // GVCP on UDP 3956 of this loopback address
  std::string camera_serial = "HE-SIM-0001";
  std::uint64_t seed = 1;  // of the image noise and of the poses the controller reports
  // The sensor.yaml write_daemon_config gives the daemon: the nominal one (a new sensor, as handeyed
  // --sim starts), or the true one (a sensor calibrated before, for runs that test something else).
  bool true_sensor_given = false;
};

class SimDevices {
 public:
  static Result<std::unique_ptr<SimDevices>> start(SimDevicesOptions options);
  ~SimDevices();
  SimDevices(const SimDevices&) = delete;
  SimDevices& operator=(const SimDevices&) = delete;

  const SimWorld& world() const { return options_.world; }
  const SimDevicesOptions& options() const { return options_; }
  EpsonSim& robot() { return *robot_; }
  LaserSim& laser() { return *laser_; }
  CameraSim& camera() { return *camera_; }
  int renders() const { return renders_; }  // views rendered (one per arrival)

  // The flange pose with the sensor over a target's origin at mid-range (z_L = 80 mm), the line along its
  // x: what an operator teaches (handeyed's target.taught_pose: the line along guide line 0 across the
  // circle's centre; chessboard.taught_pose: along the board's columns; sphere.taught_pose: through the
  // sphere's centre; sawtooth.taught_pose: across the crests over the gauge's middle).
  static EpsonPose taught_pose(const SimWorld& world, TargetKind target = TargetKind::circle);
  // chessboard.taught_pose_2: the same over the cell's second chessboard (the robot run's).
  static EpsonPose board_2_taught_pose(const SimWorld& world);
  // Where the simulated robot starts: the same, with the line between guide lines 0 and 20 deg, so that a
  // capture there works (a line along a guide line lies on black ink).
  static EpsonPose start_pose(const SimWorld& world);

 private:
  explicit SimDevices(SimDevicesOptions options);
  void render_view(const Eigen::Isometry3d& T_base_flange);

  SimDevicesOptions options_;
  SceneRenderer renderer_;
  std::unique_ptr<CameraSim> camera_;
  std::unique_ptr<LaserSim> laser_;
  std::unique_ptr<EpsonSim> robot_;
  std::atomic<int> renders_{0};
};

}  // namespace handeye
