#pragma once
// Verification of a hand-eye result on captures it was not made from (DESIGN.md 10, the paper's Table 3):
// each capture's fixed point mapped into the base frame with the given X, their mean, their scatter K
// (eq. 16) and the largest deviation from the mean. A calibration's own residual does not verify it; new
// poses of the same fixed point do, and with the simulator's truth the mean is checked too.

#include <Eigen/Geometry>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "calib/observation.hpp"
#include "core/error.hpp"

namespace handeye {

inline constexpr std::string_view kVerifyFormat = "handeye-verify/1";

struct VerifyReport {
  struct Point {
    std::string id;
    Eigen::Vector3d base;    // T_base_flange * X * p_sensor, mm
    Eigen::Vector3d sensor;  // p_sensor: where it lay in the measuring range
  };
  std::vector<Point> points;
  Eigen::Vector3d mean_base = Eigen::Vector3d::Zero();
  double K_mm = 0.0;              // eq. 16: sqrt(sum |P_i - mean|^2 / (n - 1))
  double max_deviation_mm = 0.0;  // the largest |P_i - mean|
};

// Errors (invalid): fewer than two observations, or observations of more than one fixed point.
Result<VerifyReport> verify(const std::vector<Observation>& observations, const Eigen::Isometry3d& X);

// {"format": "handeye-verify/1", "points_base": [{"id", "point", "point_sensor"}], "mean_base", "K_mm",
// "max_deviation_mm"}.
nlohmann::json verify_json(const VerifyReport& report);

// X (T_flange_sensor, 4x4) of a result or truth document (handeye-result/1, handeye-truth/1), or of a
// sensor report's hand_eye object; `source` names it in the error.
Result<Eigen::Isometry3d> parse_T_flange_sensor(std::string_view text, std::string_view source);
Result<Eigen::Isometry3d> T_flange_sensor_of(const nlohmann::json& doc, std::string_view source);

// "true tool ..., error: translation ... mm, rotation ... deg" of X against X_true (a simulator's truth).
std::string truth_comparison(const Eigen::Isometry3d& X_true, const Eigen::Isometry3d& X);

}  // namespace handeye
