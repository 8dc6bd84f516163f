#pragma once
// The written forms of a solve: the result JSON of DESIGN.md section 5 ("handeye-result/1"), a ROS-style
// YAML (translation + quaternion), and the SPEL+ TLSet line that installs X as an Epson tool.

#include <array>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "calib/solve.hpp"
#include "core/error.hpp"

namespace handeye {

inline constexpr std::string_view kResultFormat = "handeye-result/1";

// Values that were not estimated (NaN) are written as null.
nlohmann::json result_json(const SolveReport& report);

// A result document as the daemon keeps the active one: read once (at start, and when a result is
// accepted), so that the interfaces that show it (CALIB RESULT, the Modbus registers, retention, the
// verification) never parse it again.
struct ResultSummary {
  std::string run;  // the daemon's run that made it; empty when the document names none
  double K_mm = 0.0, rms_mm = 0.0;
  std::array<double, 6> tool_xyzuvw{};                             // X, Y, Z (mm), U, V, W (deg)
  std::array<double, 3> std_translation_mm{}, std_rotation_deg{};  // NaN where not estimated (null)
  int used = 0, recorded = 0;                                      // captures used, of those recorded
  std::optional<std::array<double, 2>> vs_sensor;                  // hand_eye_check: mm, deg
  std::string method;                                              // the solve's (ml, linear, paper)
  nlohmann::json document;                                         // the handeye-result/1 itself

  EpsonPose tool() const;  // tool_xyzuvw
};
// Fails (invalid) naming `source` and the field when `document` lacks what the summary needs.
Result<ResultSummary> read_result_summary(nlohmann::json document, std::string_view source);
// hand_eye_check's translation_mm and rotation_deg (how far X is from a sensor run's AX = XB estimate),
// when the document has it.
std::optional<std::array<double, 2>> hand_eye_check_of(const nlohmann::json& document);

// ROS-style (tf2 / easy_handeye) YAML of X (rigid, as a solve of `method` gave it): parent flange, child
// sensor, translation in metres, rotation as a quaternion with named elements.
std::string ros_yaml(std::string_view method, const Eigen::Isometry3d& X,
                     std::string_view parent_frame = "flange", std::string_view child_frame = "sensor");

// "TLSet 1, XY(x, y, z, u, v, w)" for the given tool number (1..15).
std::string tlset_line(const EpsonPose& tool, int tool_number);

}  // namespace handeye
