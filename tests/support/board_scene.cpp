#include "tests/support/board_scene.hpp"

#include <cmath>
#include <random>

#include "calib/pose_plan.hpp"
#include "sim/scene_render.hpp"

namespace handeye::testing {

ChessboardSpec test_board() {
  return default_sim_world().chessboard;
}

std::vector<SensorView> render_board_views(const SimWorld& world, const ChessboardSpec& board, int views,
                                           std::uint64_t seed) {
  BoardPlanOptions plan_options;
  plan_options.poses = views;
  const auto plan =
      plan_board_poses(world.T_base_board, world.T_flange_sensor, board, plan_options, world.sensor);
  const SceneRenderer renderer(world.sensor);
  std::mt19937_64 rng(seed);
  std::vector<SensorView> out;
  for (size_t k = 0; k < plan.size(); ++k) {
    const Eigen::Isometry3d F = plan[k].flange.to_isometry();
    const Eigen::Isometry3d T_camera_board =
        world.sensor.T_camera_laser * world.T_flange_sensor.inverse() * F.inverse() * world.T_base_board;
    SensorView v;
    v.id = std::to_string(k + 1);
    v.laser_on = renderer.render(T_camera_board, board, world.light, true, seed * 1000 + 2 * k);
    v.laser_off = renderer.render(T_camera_board, board, world.light, false, seed * 1000 + 2 * k + 1);
    v.pose = EpsonPose::from_isometry(reported_pose(F, world.robot_noise_mm, world.robot_noise_deg, rng));
    out.push_back(std::move(v));
  }
  return out;
}

double triangulation_rms_mm(const SensorModel& truth, const SensorModel& estimate) {
  double sum = 0.0;
  int n = 0;
  for (double z = 55.0; z <= 105.0; z += 5.0) {
    for (double x = -20.0; x <= 20.0; x += 4.0) {
      const Eigen::Vector3d p_true = truth.T_camera_laser * Eigen::Vector3d(x, 0.0, z);
      const auto pixel = truth.project(p_true);
      if (!pixel) continue;
      const auto p_laser = estimate.laser_point(*pixel);
      if (!p_laser) continue;
      sum += (estimate.T_camera_laser * *p_laser - p_true).squaredNorm();
      ++n;
    }
  }
  return n ? std::sqrt(sum / n) : INFINITY;
}

}  // namespace handeye::testing
