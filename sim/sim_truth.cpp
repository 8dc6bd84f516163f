#include "sim/sim_truth.hpp"

#include <fmt/format.h>

#include <numbers>

#include "calib/verify.hpp"
#include "core/epson_pose.hpp"

namespace handeye {
namespace {

template <int N>
nlohmann::json matrix_json(const Eigen::Matrix<double, N, N>& T) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < N; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < N; ++c) row.push_back(T(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace

nlohmann::json truth_json(const SimWorld& world) {
  const Eigen::Vector3d q = world.T_base_target.translation();
  const EpsonPose tool = EpsonPose::from_isometry(world.T_flange_sensor);
  const SensorModel& s = world.sensor;
  const nlohmann::json sensor = {{"camera_matrix", matrix_json<3>(s.camera_matrix)},
                                 {"distortion_coefficients", s.distortion},
                                 {"T_camera_laser", matrix_json<4>(s.T_camera_laser.matrix())}};
  return {{"format", "handeye-truth/1"},
          {"sensor", sensor},
          {"T_flange_sensor", matrix_json<4>(world.T_flange_sensor.matrix())},
          {"tool_xyzuvw", {tool.x_mm, tool.y_mm, tool.z_mm, tool.u_deg, tool.v_deg, tool.w_deg}},
          {"fixed_points_base", {{q.x(), q.y(), q.z()}}},
          {"T_base_target", matrix_json<4>(world.T_base_target.matrix())},
          {"T_base_board", matrix_json<4>(world.T_base_board.matrix())},
          {"T_base_board_2", matrix_json<4>(world.T_base_board_2.matrix())},
          {"T_base_sphere", matrix_json<4>(world.T_base_sphere.matrix())},
          {"T_base_gauge", matrix_json<4>(world.T_base_gauge.matrix())},
          {"robot", robot_model_json(world.robot_true)},
          {"robot_nominal", robot_model_json(world.robot)},
          {"robot_noise_mm", world.robot_noise_mm},
          {"robot_noise_deg", world.robot_noise_deg}};
}

}  // namespace handeye
