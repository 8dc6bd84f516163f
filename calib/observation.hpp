#pragma once
// One capture as the hand-eye solver sees it: where the flange was, and where the sensor saw the fixed point.

#include <Eigen/Core>
#include <optional>
#include <string>

#include "core/epson_pose.hpp"
#include "core/joints.hpp"

namespace handeye {

struct Observation {
  std::string id;                  // capture id, unique within a data set ("0001", or Table 2's "1")
  EpsonPose pose;                  // T_base_flange read from the controller (Tool 0)
  Eigen::Vector3d p_sensor;        // the fixed point in the sensor frame L, mm; y is 0 for a point on the
                                   // laser plane and is kept when the image pipeline measures it
  int target = 0;                  // which fixed point (0..m-1): several targets or circles may be used
  std::optional<Joints> joints{};  // the arm's joints as the controller reported them with `pose`
};

}  // namespace handeye
