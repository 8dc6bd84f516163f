#pragma once
// What a robot controller reports of its flange at one instant (DESIGN.md 13): the pose its NOMINAL
// kinematic model computes from the joint encoders, and those joint angles where the controller reports
// them. A robot model maps the joints to a flange pose of its own; the pose is the controller's.

#include <optional>

#include "core/epson_pose.hpp"
#include "core/joints.hpp"

namespace handeye {

struct FlangeReading {
  EpsonPose pose;  // T_base_flange as the controller reports it (Tool 0)
  // Degrees, J1..J6, of the same instant as `pose`; none from a controller (an older pose server) that
  // does not report them.
  std::optional<Joints> joints = std::nullopt;
};

}  // namespace handeye
