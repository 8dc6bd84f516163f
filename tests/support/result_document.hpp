#pragma once
// A handeye-result/1 document made by hand (DESIGN.md 5): what the active result's summary reads, for tests
// that accept a result without solving one (the truth's X, say).

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>

#include "core/epson_pose.hpp"

namespace handeye {

inline nlohmann::json result_document(const std::string& run,
                                      const Eigen::Isometry3d& X = Eigen::Isometry3d::Identity()) {
  nlohmann::json T = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) T.push_back({X(r, 0), X(r, 1), X(r, 2), X(r, 3)});
  const EpsonPose tool = EpsonPose::from_isometry(X);
  return {{"format", "handeye-result/1"},
          {"run", run},
          {"T_flange_sensor", T},
          {"tool_xyzuvw", {tool.x_mm, tool.y_mm, tool.z_mm, tool.u_deg, tool.v_deg, tool.w_deg}},
          {"K_mm", 0.05},
          {"rms_mm", 0.03},
          {"std", {{"translation_mm", {0.01, 0.02, nullptr}}, {"rotation_deg", {0.001, 0.002, 0.003}}}},
          {"captures", {{{"id", "0001"}, {"used", true}}, {{"id", "0002"}, {"used", false}}}},
          {"captures_recorded", 3}};
}

}  // namespace handeye
