#pragma once
// The default simulated world: the sensor, the target and where they are. The simulators, the demo and
// the tests use it; its truth (X, the target pose) is what results are checked against.

#include <Eigen/Geometry>

#include "calib/scene_render.hpp"
#include "calib/sensor_model.hpp"
#include "calib/target.hpp"

namespace handeye {

struct SimWorld {
  SensorModel sensor;
  TargetSpec target;
  Illumination light;
  Eigen::Isometry3d T_flange_sensor;  // the true X
  Eigen::Isometry3d T_base_target;    // the target on the table, plate normal up
  double robot_noise_mm = 0.02;       // repeatability of the reported flange pose, per axis
  double robot_noise_deg = 0.005;
};

// 1280x1024 camera (f = 1250 px, mild barrel distortion) 56 mm beside the laser plane, looking at the
// middle of the measuring range (z_L = 80 mm) 35 degrees off the plane; X about 330 mm below the flange.
SimWorld default_sim_world();

}  // namespace handeye
