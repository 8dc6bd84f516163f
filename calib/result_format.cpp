#include "calib/result_format.hpp"

#include <fmt/format.h>

#include <cmath>

namespace handeye {
namespace {

nlohmann::json vec(const Eigen::Vector3d& v) {
  return {v.x(), v.y(), v.z()};
}

nlohmann::json observability_json(const Observability& o) {
  return {{"singular_values", std::vector<double>(o.singular_values.data(),
                                                  o.singular_values.data() + o.singular_values.size())},
          {"condition_number", o.condition_number},
          {"lever_arm_mm", o.lever_arm_mm},
          {"point_sensor_min", vec(o.p_sensor_min)},
          {"point_sensor_max", vec(o.p_sensor_max)},
          {"rotation_spread_deg", vec(o.rotation_spread_deg)}};
}

}  // namespace

std::optional<std::array<double, 2>> hand_eye_check_of(const nlohmann::json& document) {
  const auto c = document.find("hand_eye_check");
  if (c == document.end() || !c->is_object()) return std::nullopt;
  const auto t = c->find("translation_mm"), r = c->find("rotation_deg");
  if (t == c->end() || r == c->end() || !t->is_number() || !r->is_number()) return std::nullopt;
  return std::array{t->get<double>(), r->get<double>()};
}

Result<ResultSummary> read_result_summary(nlohmann::json document, std::string_view source) {
  const auto bad = [&](std::string_view field, std::string_view expected) {
    return fail(ErrorKind::invalid, fmt::format("{}: field '{}' must be {}", source, field, expected));
  };
  if (!document.is_object()) return fail(ErrorKind::invalid, fmt::format("{}: not a JSON object", source));
  const auto number = [&](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : std::nan(""); };
  const auto numbers = [&](const nlohmann::json& a, auto& out, bool nulls) {
    if (!a.is_array() || a.size() != out.size()) return false;
    for (size_t i = 0; i < out.size(); ++i) {
      if (!a[i].is_number() && !(nulls && a[i].is_null())) return false;
      out[i] = number(a[i]);
    }
    return true;
  };
  ResultSummary s;
  if (const auto run = document.find("run"); run != document.end() && run->is_string())
    s.run = run->get<std::string>();
  const auto field = [&](const char* key) -> const nlohmann::json& {
    static const nlohmann::json none;
    const auto it = document.find(key);
    return it == document.end() ? none : *it;
  };
  if (!field("K_mm").is_number()) return bad("K_mm", "a number");
  if (!field("rms_mm").is_number()) return bad("rms_mm", "a number");
  s.K_mm = field("K_mm").get<double>();
  s.rms_mm = field("rms_mm").get<double>();
  if (!numbers(field("tool_xyzuvw"), s.tool_xyzuvw, false)) return bad("tool_xyzuvw", "six numbers");
  const nlohmann::json& std_dev = field("std");
  if (!std_dev.is_object() ||
      !numbers(std_dev.value("translation_mm", nlohmann::json()), s.std_translation_mm, true) ||
      !numbers(std_dev.value("rotation_deg", nlohmann::json()), s.std_rotation_deg, true))
    return bad("std", "{\"translation_mm\": [3 numbers], \"rotation_deg\": [3 numbers]}");
  if (!field("captures").is_array()) return bad("captures", "an array");
  for (const auto& c : field("captures")) s.used += c.is_object() && c.value("used", false) ? 1 : 0;
  s.recorded =
      field("captures_recorded").is_number_integer() ? field("captures_recorded").get<int>() : s.used;
  s.vs_sensor = hand_eye_check_of(document);
  if (const auto method = document.find("method"); method != document.end() && method->is_string())
    s.method = method->get<std::string>();
  s.document = std::move(document);
  return s;
}

EpsonPose ResultSummary::tool() const {
  const auto& t = tool_xyzuvw;
  return {t[0], t[1], t[2], t[3], t[4], t[5]};
}

nlohmann::json result_json(const SolveReport& r) {
  nlohmann::json j;
  j["format"] = kResultFormat;
  j["method"] = to_string(r.method);
  nlohmann::json T = nlohmann::json::array();
  for (int row = 0; row < 4; ++row)
    T.push_back({r.T_flange_sensor(row, 0), r.T_flange_sensor(row, 1), r.T_flange_sensor(row, 2),
                 r.T_flange_sensor(row, 3)});
  j["T_flange_sensor"] = T;
  const EpsonPose& t = r.tool;
  j["tool_xyzuvw"] = {t.x_mm, t.y_mm, t.z_mm, t.u_deg, t.v_deg, t.w_deg};
  const Eigen::Quaterniond q = r.quaternion();
  j["quaternion_xyzw"] = {q.x(), q.y(), q.z(), q.w()};
  j["fixed_points_base"] = nlohmann::json::array();
  for (const Eigen::Vector3d& p : r.fixed_points_base) j["fixed_points_base"].push_back(vec(p));
  j["K_mm"] = r.K_mm;
  j["rms_mm"] = r.rms_mm;
  j["std"] = {{"translation_mm", vec(r.std_translation_mm)}, {"rotation_deg", vec(r.std_rotation_deg)}};
  j["captures"] = nlohmann::json::array();
  for (const CaptureResidual& c : r.captures)
    j["captures"].push_back({{"id", c.id},
                             {"used", c.used},
                             {"point_sensor", vec(c.p_sensor)},
                             {"residual_mm", vec(c.residual_mm)},
                             {"target", c.target},
                             {"outlier", c.outlier}});
  j["warnings"] = r.warnings;
  if (r.kinematic)  // what the residuals show of the robot's kinematic error (DESIGN.md 13)
    j["kinematic_error"] = {{"scale", r.kinematic->scale},
                            {"residual_rms_mm", r.kinematic->kinematic_rms_mm},
                            {"noise_residual_rms_mm", r.kinematic->noise_rms_mm},
                            {"std_translation_norm_mm", r.kinematic->kinematic_std_mm},
                            {"noise_std_translation_norm_mm", r.kinematic->noise_std_mm}};
  // Extras beyond the contract.
  j["orthonormality_error"] = r.orthonormality_error;
  j["termination"] = r.termination;
  j["outlier_threshold_mm"] = r.outlier_threshold_mm;
  j["loss_scale_mm"] = r.loss_scale_mm;
  j["observability"] = observability_json(r.observability);
  return j;
}

std::string ros_yaml(std::string_view method, const Eigen::Isometry3d& X, std::string_view parent_frame,
                     std::string_view child_frame) {
  const Eigen::Vector3d t = X.translation() / 1000.0;
  const Eigen::Quaterniond q(X.linear());
  return fmt::format(
      "# hand-eye result ({}), T_{}_{}: maps {} points into the {} frame\n"
      "parent_frame: {}\nchild_frame: {}\n"
      "transformation:\n"
      "  translation:  # metres\n    x: {:.9f}\n    y: {:.9f}\n    z: {:.9f}\n"
      "  rotation:  # unit quaternion, elements named\n    x: {:.9f}\n    y: {:.9f}\n    z: {:.9f}\n    w: "
      "{:.9f}\n",
      method, parent_frame, child_frame, child_frame, parent_frame, parent_frame, child_frame, t.x(), t.y(),
      t.z(), q.x(), q.y(), q.z(), q.w());
}

std::string tlset_line(const EpsonPose& t, int tool_number) {
  return fmt::format("TLSet {}, XY({:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f})", tool_number, t.x_mm,
                     t.y_mm, t.z_mm, t.u_deg, t.v_deg, t.w_deg);
}

}  // namespace handeye
