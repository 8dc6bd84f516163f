#include "sim/sim_world.hpp"

#include <cmath>
#include <limits>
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
      Eigen::AngleAxisd(6.0 * std::numbers::pi / 180.0, Eigen::Vector3d(0.3, -0.2, 0.9).normalized())
          .toRotationMatrix();
  w.T_flange_sensor.translation() = Eigen::Vector3d(15.4, -30.7, 330.2);

  w.T_base_target = Eigen::Isometry3d::Identity();
  w.T_base_target.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  w.T_base_target.translation() = Eigen::Vector3d(-7.0, 361.0, 89.5);

  w.T_base_board = Eigen::Isometry3d::Identity();
  w.T_base_board.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  w.T_base_board.translation() = Eigen::Vector3d(190.0, 330.0, 89.5);

  w.T_base_board_2 = Eigen::Isometry3d::Identity();
  w.T_base_board_2.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  w.T_base_board_2.translation() = Eigen::Vector3d(-180.0, 510.0, 89.5);
  w.T_base_sphere = Eigen::Isometry3d(Eigen::Translation3d(-210.0, 350.0, 105.0));
  w.T_base_gauge = Eigen::Isometry3d::Identity();
  w.T_base_gauge.linear() = Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  w.T_base_gauge.translation() = Eigen::Vector3d(-20.0, 600.0, 95.0);
  return w;
}

SensorModel nominal_sensor(const SimWorld& world) {
  SensorModel s = world.sensor;
  s.camera_matrix(0, 0) = s.camera_matrix(1, 1) = 1.01 * world.sensor.camera_matrix(0, 0);
  s.camera_matrix(0, 2) = (s.image_width - 1) / 2.0;
  s.camera_matrix(1, 2) = (s.image_height - 1) / 2.0;
  s.distortion = {0.0, 0.0, 0.0, 0.0, 0.0};
  const Eigen::Isometry3d off = Eigen::Translation3d(0.0, 0.3, 0.0) *
                                Eigen::AngleAxisd(0.5 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX());
  s.T_camera_laser = world.sensor.T_camera_laser * off;
  return s;
}

namespace {

// The distance of a point (camera frame) from the optical axis, or infinity behind the camera.
double off_axis(const Eigen::Vector3d& p) {
  return p.z() > 0.0 ? p.head<2>().norm() : std::numeric_limits<double>::infinity();
}

}  // namespace

cv::Mat render_view(const SimWorld& w, const SceneRenderer& renderer, const Eigen::Isometry3d& T_base_flange,
                    bool laser_on, std::uint64_t noise_seed) {
  // Grouped as render_capture() does: the circle views are those of the captures, to the last bit.
  auto in_camera = [&](const Eigen::Isometry3d& T_base_x) {
    return Eigen::Isometry3d(w.sensor.T_camera_laser *
                             ((T_base_flange * w.T_flange_sensor).inverse() * T_base_x));
  };
  const Eigen::Isometry3d targets[] = {in_camera(w.T_base_target), in_camera(w.T_base_board),
                                       in_camera(w.T_base_sphere), in_camera(w.T_base_gauge),
                                       in_camera(w.T_base_board_2)};
  int nearest = 0;
  for (int k = 1; k < 5; ++k)
    if (off_axis(targets[k].translation()) < off_axis(targets[nearest].translation())) nearest = k;
  switch (nearest) {
    case 1:
    case 4:
      return renderer.render(targets[nearest], w.chessboard, w.light, laser_on, noise_seed);
    case 2:
      return renderer.render(targets[2], w.sphere, w.light, laser_on, noise_seed);
    case 3:
      return renderer.render(targets[3], w.gauge, w.light, laser_on, noise_seed);
    default:
      return renderer.render(targets[0], w.target, w.light, laser_on, noise_seed);
  }
}

SimCapture render_capture(const SimWorld& w, const SceneRenderer& renderer,
                          const Eigen::Isometry3d& T_base_flange, std::uint64_t noise_seed, int depth) {
  const Eigen::Isometry3d T_sensor_target = (T_base_flange * w.T_flange_sensor).inverse() * w.T_base_target;
  const Eigen::Isometry3d T_camera_target = w.sensor.T_camera_laser * T_sensor_target;
  SimCapture c;
  c.laser_on = renderer.render(T_camera_target, w.target, w.light, true, noise_seed, depth);
  c.laser_off = renderer.render(T_camera_target, w.target, w.light, false, noise_seed + 1, depth);
  c.p_sensor = T_sensor_target.translation();
  c.centre_px = w.sensor.project(T_camera_target.translation()).value_or(Eigen::Vector2d::Constant(NAN));
  return c;
}

Eigen::Isometry3d reported_pose(const Eigen::Isometry3d& T_true, double noise_mm, double noise_deg,
                                std::mt19937_64& rng) {
  std::normal_distribution<double> mm(0.0, noise_mm), rad(0.0, noise_deg * std::numbers::pi / 180.0);
  const Eigen::Vector3d dt(mm(rng), mm(rng), mm(rng)), dr(rad(rng), rad(rng), rad(rng));
  Eigen::Isometry3d T = T_true;
  if (dr.norm() > 0)
    T.linear() = T.linear() * Eigen::AngleAxisd(dr.norm(), dr.normalized()).toRotationMatrix();
  T.translation() += dt;
  return T;
}

}  // namespace handeye
