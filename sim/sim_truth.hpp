#pragma once
// The simulator's truth on disk ("handeye-truth/1": T_flange_sensor as in the result format, the same X as
// an Epson tool, the target centre in the base frame, the robot's noise). Reading X back from it and
// comparing a result with it need no simulator: io/dataset_io read_truth, calib/verify truth_comparison.

#include <Eigen/Geometry>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "core/error.hpp"
#include "sim/sim_world.hpp"

namespace handeye {

nlohmann::json truth_json(const SimWorld& world);

}  // namespace handeye
