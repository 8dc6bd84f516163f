#pragma once
// The simulator's truth on disk ("handeye-truth/1": T_flange_sensor as in the result format, the same X as
// an Epson tool, the target centre in the base frame, the robot's noise) and a result compared with it.

#include <Eigen/Geometry>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "calib/error.hpp"
#include "sim/sim_world.hpp"

namespace handeye {

nlohmann::json truth_json(const SimWorld& world);

// The true X of a truth file.
Result<Eigen::Isometry3d> read_truth(const std::filesystem::path& path);

// "true tool ..., error: translation ... mm, rotation ... deg" of X against X_true.
std::string truth_comparison(const Eigen::Isometry3d& X_true, const Eigen::Isometry3d& X);

}  // namespace handeye
