#include "sim/sim_truth.hpp"

#include <fmt/format.h>

#include <numbers>

#include "calib/epson_pose.hpp"
#include "io/files.hpp"

namespace handeye {
namespace {

nlohmann::json matrix_json(const Eigen::Matrix4d& T) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return rows;
}

}  // namespace

nlohmann::json truth_json(const SimWorld& world) {
  const Eigen::Vector3d q = world.T_base_target.translation();
  const EpsonPose tool = EpsonPose::from_isometry(world.T_flange_sensor);
  return {{"format", "handeye-truth/1"},
          {"T_flange_sensor", matrix_json(world.T_flange_sensor.matrix())},
          {"tool_xyzuvw", {tool.x_mm, tool.y_mm, tool.z_mm, tool.u_deg, tool.v_deg, tool.w_deg}},
          {"fixed_points_base", {{q.x(), q.y(), q.z()}}},
          {"robot_noise_mm", world.robot_noise_mm},
          {"robot_noise_deg", world.robot_noise_deg}};
}

Result<Eigen::Isometry3d> read_truth(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  const nlohmann::json truth = nlohmann::json::parse(*text, nullptr, false);
  const nlohmann::json* T =
      truth.is_object() && truth.contains("T_flange_sensor") ? &truth["T_flange_sensor"] : nullptr;
  if (!T || !T->is_array() || T->size() != 4)
    return fail(
        ErrorKind::invalid,
        fmt::format("{}: expected a handeye-truth/1 document with T_flange_sensor (4x4)", path.string()));
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const nlohmann::json& v = (*T)[r].is_array() && (*T)[r].size() == 4 ? (*T)[r][c] : nlohmann::json();
      if (!v.is_number())
        return fail(ErrorKind::invalid,
                    fmt::format("{}: T_flange_sensor[{}][{}]: expected a number", path.string(), r, c));
      M(r, c) = v.get<double>();
    }
  return Eigen::Isometry3d(M);
}

std::string truth_comparison(const Eigen::Isometry3d& X_true, const Eigen::Isometry3d& X) {
  const double rot =
      Eigen::AngleAxisd(X.linear() * X_true.linear().transpose()).angle() * 180.0 / std::numbers::pi;
  const Eigen::Vector3d dt = X.translation() - X_true.translation();
  const EpsonPose tool = EpsonPose::from_isometry(X_true);
  return fmt::format(
      "  true tool: {:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}\n"
      "  error: translation {:.4f} mm ({:+.4f}, {:+.4f}, {:+.4f}), rotation {:.4f} deg\n",
      tool.x_mm, tool.y_mm, tool.z_mm, tool.u_deg, tool.v_deg, tool.w_deg, dt.norm(), dt.x(), dt.y(), dt.z(),
      rot);
}

}  // namespace handeye
