#pragma once
// Synthetic hand-eye scenes with known truth, built independently of the solver: choose X, the fixed
// points and where each should appear in the laser plane, then place the flange so that it does.

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "calib/observation.hpp"

namespace handeye::testing {

struct SceneOptions {
  int captures = 18;
  int targets = 1;
  double x_half_range_mm = 20.0;  // fixed point x_L drawn from [-h, h]
  double z_min_mm = 55.0;         // and z_L from [z_min, z_max]
  double z_max_mm = 105.0;
  double tilt_deg = 25.0;       // sensor axis tilted from the target normal by up to this
  double spin_deg = 180.0;      // and turned about the normal by up to +- this
  double robot_noise_mm = 0.0;  // noise of the reported flange pose (per axis)
  double robot_noise_deg = 0.0;
  double sensor_noise_mm = 0.0;  // noise of the measured point (per axis)
  bool sensor_noise_3d = false;  // false: x_L and z_L only (y_L stays 0); true: isotropic in 3-D
  std::uint64_t geometry_seed = 1;
  std::uint64_t noise_seed = 2;
};

struct Scene {
  Eigen::Isometry3d T_flange_sensor;
  std::vector<Eigen::Vector3d> fixed_points_base;
  std::vector<Observation> observations;  // ids "0001".., poses as reported, points as measured
};

// A fixed, realistic X: that of the default simulated world (~330 mm below the flange, turned 6 deg).
Eigen::Isometry3d reference_T_flange_sensor();

Scene make_scene(const SceneOptions& options);

// The rotation vector phi with R_a = Exp(phi) R_b (flange-frame difference, rad).
Eigen::Vector3d rotation_difference(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);

}  // namespace handeye::testing
