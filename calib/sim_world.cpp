#include "calib/sim_world.hpp"

#include <numbers>

namespace handeye {

SimWorld default_sim_world() {
  SimWorld w;
  SensorModel& s = w.sensor;
  s.image_width = 1280;
  s.image_height = 1024;
  s.camera_matrix << 1250.0, 0.0, 641.3, 0.0, 1250.0, 509.8, 0.0, 0.0, 1.0;
  s.distortion = {-0.08, 0.05, 0.0004, -0.0003, 0.0};
  // Camera centre at (0, -56, 0) in L, optical axis through (0, 0, 80), image x along x_L.
  const Eigen::Vector3d centre(0.0, -56.0, 0.0);
  const Eigen::Vector3d z = (Eigen::Vector3d(0.0, 0.0, 80.0) - centre).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  Eigen::Isometry3d T_laser_camera = Eigen::Isometry3d::Identity();
  T_laser_camera.linear() << x, z.cross(x), z;
  T_laser_camera.translation() = centre;
  s.T_camera_laser = T_laser_camera.inverse();

  w.T_flange_sensor = Eigen::Isometry3d::Identity();
  w.T_flange_sensor.linear() =
      Eigen::AngleAxisd(6.0 * std::numbers::pi / 180.0, Eigen::Vector3d(0.3, -0.2, 0.9).normalized()).toRotationMatrix();
  w.T_flange_sensor.translation() = Eigen::Vector3d(15.4, -30.7, 330.2);

  w.T_base_target = Eigen::Isometry3d::Identity();
  w.T_base_target.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  w.T_base_target.translation() = Eigen::Vector3d(-7.0, 361.0, 89.5);
  return w;
}

}  // namespace handeye
