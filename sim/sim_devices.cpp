#include "sim/sim_devices.hpp"

#include <fmt/format.h>

#include <future>
#include <numbers>
#include <stdexcept>

#include "calib/pose_plan.hpp"

namespace handeye {

SimDevices::SimDevices(SimDevicesOptions options)
    : options_(std::move(options)), renderer_(options_.world.sensor) {}

SimDevices::~SimDevices() {
  robot_.reset();   // stops its thread first: no arrival may render into a camera that is gone
  camera_.reset();  // then the camera, whose exposures read the laser's coil
}

Result<std::unique_ptr<SimDevices>> SimDevices::start(SimDevicesOptions options) {
  std::unique_ptr<SimDevices> sim(new SimDevices(std::move(options)));
  const SimDevicesOptions& o = sim->options_;
  auto camera = CameraSim::start(o.camera_address, o.camera_serial);
  if (!camera) return std::unexpected(camera.error());
  sim->camera_ = std::move(*camera);
  try {
    sim->laser_ = std::make_unique<LaserSim>(o.laser_port, o.laser_coil);
    sim->laser_->set_unit_id(o.laser_unit_id);
    sim->laser_->set_idle_close(o.laser_idle_close);
    EpsonSimOptions robot = o.robot;
    robot.nominal = o.world.robot;
    robot.truth = o.world.robot_true;
    robot.pose_noise_mm = o.world.robot_noise_mm;
    robot.pose_noise_deg = o.world.robot_noise_deg;
    robot.seed = o.seed;
    robot.start = o.start.value_or(start_pose(o.world));
    robot.on_arrival = [s = sim.get()](const Eigen::Isometry3d& T) { s->render_view(T); };
    sim->robot_ = std::make_unique<EpsonSim>(std::move(robot));
  } catch (const std::exception& e) {  // a port in use, a start pose out of reach
    return fail(ErrorKind::unavailable, fmt::format("simulated devices: {}", e.what()));
  }
  sim->camera_->set_laser([laser = sim->laser_.get()] { return laser->is_on(); });
  sim->render_view(sim->robot_->flange());
  return sim;
}

// Runs on the controller's thread, before the move is acknowledged. The two views render side by side:
// a move's acknowledgement waits for both, and the daemon waits for it.
void SimDevices::render_view(const Eigen::Isometry3d& T) {
  const int n = renders_++;
  const std::uint64_t seed = options_.seed * 100003 + n;
  auto laser_off = std::async(std::launch::async, [&] {
    return handeye::render_view(options_.world, renderer_, T, false, seed + 1);
  });
  cv::Mat laser_on = handeye::render_view(options_.world, renderer_, T, true, seed);
  camera_->set_frames(laser_on, laser_off.get());
}

namespace {
EpsonPose taught_over(const SimWorld& world, const Eigen::Isometry3d& T_base_target) {
  return EpsonPose::from_isometry(
      pose_for(T_base_target, world.T_flange_sensor, {0.0, 0.0, 80.0}, 0.0, 0.0, 0.0));
}
}  // namespace

EpsonPose SimDevices::taught_pose(const SimWorld& world, TargetKind target) {
  return taught_over(world, target == TargetKind::chessboard ? world.T_base_board
                            : target == TargetKind::sphere   ? world.T_base_sphere
                            : target == TargetKind::sawtooth ? world.T_base_gauge
                                                             : world.T_base_target);
}

EpsonPose SimDevices::board_2_taught_pose(const SimWorld& world) {
  return taught_over(world, world.T_base_board_2);
}

EpsonPose SimDevices::start_pose(const SimWorld& world) {
  const double between_guide_lines = 10.0 * std::numbers::pi / 180.0;
  return EpsonPose::from_isometry(
      pose_for(world.T_base_target, world.T_flange_sensor, {0.0, 0.0, 80.0}, between_guide_lines, 0.0, 0.0));
}

}  // namespace handeye
