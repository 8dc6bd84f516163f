#pragma once
// The written forms of a solve: the result JSON of DESIGN.md section 5 ("handeye-result/1"), a ROS-style
// YAML (translation + quaternion), and the SPEL+ TLSet line that installs X as an Epson tool.

#include <nlohmann/json.hpp>
#include <string>

#include "calib/solve.hpp"

namespace handeye {

inline constexpr std::string_view kResultFormat = "handeye-result/1";

// Values that were not estimated (NaN) are written as null.
nlohmann::json result_json(const SolveReport& report);

// ROS-style (tf2 / easy_handeye) YAML of X: parent flange, child sensor, translation in metres,
// rotation as a quaternion with named elements.
std::string ros_yaml(const SolveReport& report, std::string_view parent_frame = "flange",
                     std::string_view child_frame = "sensor");

// "TLSet 1, XY(x, y, z, u, v, w)" for the given tool number (1..15).
std::string tlset_line(const SolveReport& report, int tool_number);

}  // namespace handeye
