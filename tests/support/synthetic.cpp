#include "tests/support/synthetic.hpp"

#include "sim/sim_world.hpp"

#include <fmt/format.h>

#include <numbers>
#include <random>

namespace handeye::testing {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

Eigen::Matrix3d rot(const Eigen::Vector3d& axis, double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
}

Eigen::Vector3d normal3(std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

}  // namespace

Eigen::Isometry3d reference_T_flange_sensor() {
  return default_sim_world().T_flange_sensor;
}

Eigen::Vector3d rotation_difference(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  const Eigen::AngleAxisd d(R_a * R_b.transpose());
  return d.angle() * d.axis();
}

Scene make_scene(const SceneOptions& o) {
  std::mt19937_64 geo(o.geometry_seed), noise(o.noise_seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * unit(geo); };

  Scene s;
  s.T_flange_sensor = reference_T_flange_sensor();
  for (int k = 0; k < o.targets; ++k)
    s.fixed_points_base.emplace_back(-7.0 + 60.0 * k, 361.0 - 25.0 * k, 89.5);

  for (int i = 0; i < o.captures; ++i) {
    const int target = i % o.targets;
    // The sensor looks down (z_L = -z_B) onto the plate, turned about the normal and tilted.
    const double tilt_dir = uniform(0.0, 2.0 * std::numbers::pi);
    const Eigen::Matrix3d R_base_sensor =
        rot(Eigen::Vector3d::UnitZ(), uniform(-o.spin_deg, o.spin_deg) * kRad) *
        rot(Eigen::Vector3d(std::cos(tilt_dir), std::sin(tilt_dir), 0.0), uniform(0.0, o.tilt_deg) * kRad) *
        rot(Eigen::Vector3d::UnitX(), std::numbers::pi);
    const Eigen::Vector3d p_sensor(uniform(-o.x_half_range_mm, o.x_half_range_mm), 0.0,
                                   uniform(o.z_min_mm, o.z_max_mm));
    Eigen::Isometry3d T_base_sensor = Eigen::Isometry3d::Identity();
    T_base_sensor.linear() = R_base_sensor;
    T_base_sensor.translation() = s.fixed_points_base[target] - R_base_sensor * p_sensor;
    const Eigen::Isometry3d T_base_flange = T_base_sensor * s.T_flange_sensor.inverse();

    // What the robot reports and what the sensor measures.
    const Eigen::Isometry3d reported =
        reported_pose(T_base_flange, o.robot_noise_mm, o.robot_noise_deg, noise);
    Eigen::Vector3d measured = p_sensor + normal3(noise, o.sensor_noise_mm);
    if (!o.sensor_noise_3d) measured.y() = 0.0;

    s.observations.push_back(
        Observation{fmt::format("{:04d}", i + 1), EpsonPose::from_isometry(reported), measured, target});
  }
  return s;
}

}  // namespace handeye::testing
