#include "calib/verify.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <numbers>

#include "core/epson_pose.hpp"

#include "calib/solve.hpp"

namespace handeye {

Result<VerifyReport> verify(const std::vector<Observation>& observations, const Eigen::Isometry3d& X) {
  if (observations.size() < 2)
    return fail(ErrorKind::invalid, fmt::format("a verification needs at least two usable captures, got {}",
                                                observations.size()));
  for (const Observation& o : observations)
    if (o.target != observations.front().target)
      return fail(ErrorKind::invalid, "a verification measures one fixed point; the captures name several");
  VerifyReport r;
  for (const Observation& o : observations) {
    r.points.push_back({o.id, o.pose.to_isometry() * X * o.p_sensor, o.p_sensor});
    r.mean_base += r.points.back().base;
  }
  r.mean_base /= static_cast<double>(r.points.size());
  for (const VerifyReport::Point& p : r.points)
    r.max_deviation_mm = std::max(r.max_deviation_mm, (p.base - r.mean_base).norm());
  r.K_mm = repeatability_K(observations, X.matrix());
  return r;
}

nlohmann::json verify_json(const VerifyReport& r) {
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  nlohmann::json points = nlohmann::json::array();
  for (const VerifyReport::Point& p : r.points)
    points.push_back({{"id", p.id}, {"point", vec(p.base)}, {"point_sensor", vec(p.sensor)}});
  return {{"format", kVerifyFormat},
          {"points_base", points},
          {"mean_base", vec(r.mean_base)},
          {"K_mm", r.K_mm},
          {"max_deviation_mm", r.max_deviation_mm}};
}

Result<Eigen::Isometry3d> parse_T_flange_sensor(std::string_view text, std::string_view source) {
  return T_flange_sensor_of(nlohmann::json::parse(text, nullptr, false), source);
}

Result<Eigen::Isometry3d> T_flange_sensor_of(const nlohmann::json& doc, std::string_view source) {
  const nlohmann::json* T =
      doc.is_object() && doc.contains("T_flange_sensor") ? &doc["T_flange_sensor"] : nullptr;
  if (!T || !T->is_array() || T->size() != 4)
    return fail(ErrorKind::invalid,
                fmt::format("{}: expected a result or truth document with T_flange_sensor (4x4)", source));
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const nlohmann::json& v = (*T)[r].is_array() && (*T)[r].size() == 4 ? (*T)[r][c] : nlohmann::json();
      if (!v.is_number())
        return fail(ErrorKind::invalid,
                    fmt::format("{}: T_flange_sensor[{}][{}]: expected a number", source, r, c));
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
