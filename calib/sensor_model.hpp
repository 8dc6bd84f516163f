#pragma once
// The line structured-light sensor: a pinhole camera with Brown distortion (k1 k2 p1 p2 k3) and the laser
// plane y_L = 0 of the sensor frame L, placed by T_camera_laser (maps L points into the camera frame C).
//
// sensor.yaml (OpenCV FileStorage YAML) keys: image_width, image_height, camera_matrix (3x3),
// distortion_coefficients (1x5), T_camera_laser (4x4). Parsed from text here; the file is the caller's.

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.hpp"

namespace handeye {

struct SensorModel {
  int image_width = 0;
  int image_height = 0;
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();  // fx 0 cx; 0 fy cy; 0 0 1 (px)
  std::array<double, 5> distortion{};                           // k1 k2 p1 p2 k3
  Eigen::Isometry3d T_camera_laser = Eigen::Isometry3d::Identity();

  static Result<SensorModel> parse_yaml(const std::string& text, std::string_view source);
  std::string to_yaml() const;

  // Distorted pixels to undistorted normalised image coordinates (x/z, y/z in the camera frame).
  std::vector<Eigen::Vector2d> normalize(const std::vector<Eigen::Vector2d>& pixels) const;
  // Undistorted normalised coordinates back to distorted pixels.
  std::vector<Eigen::Vector2d> distort(const std::vector<Eigen::Vector2d>& normalized) const;

  // A camera-frame point to its pixel (with distortion); nullopt behind the camera.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_camera) const;

  // The point where the ray through a normalised coordinate meets a plane n . p = d (camera frame);
  // nullopt when the ray is parallel to the plane or the point lies behind the camera.
  // Inline: the renderer calls it for every sample of every pixel.
  static std::optional<Eigen::Vector3d> intersect(const Eigen::Vector2d& normalized, const Eigen::Vector3d& n,
                                                  double d) {
    const Eigen::Vector3d ray(normalized.x(), normalized.y(), 1.0);
    const double denom = n.dot(ray);
    if (std::abs(denom) < 1e-12) return std::nullopt;
    const double s = d / denom;
    if (s <= 0) return std::nullopt;
    return s * ray;
  }

  // The laser plane in the camera frame, as (n, d) with n . p = d.
  std::pair<Eigen::Vector3d, double> laser_plane_camera() const;

  // A distorted pixel to the point (x_L, 0, z_L) of the laser plane it sees, sensor frame; and back.
  std::optional<Eigen::Vector3d> laser_point(const Eigen::Vector2d& pixel) const;
  std::optional<Eigen::Vector2d> pixel_of(const Eigen::Vector3d& p_laser) const;
};

// A camera-frame point to its distorted pixel (Brown, as OpenCV) for any scalar, Ceres' Jets included: the
// reprojection residuals of the sensor calibration and of the robot calibration.
template <typename T>
void project_brown(const SensorModel& sensor, const T* p_camera, T* pixel) {
  const T x = p_camera[0] / p_camera[2], y = p_camera[1] / p_camera[2];
  const auto& k = sensor.distortion;
  const T r2 = x * x + y * y;
  const T radial = T(1) + r2 * (T(k[0]) + r2 * (T(k[1]) + r2 * T(k[4])));
  const T xd = x * radial + T(2 * k[2]) * x * y + T(k[3]) * (r2 + T(2) * x * x);
  const T yd = y * radial + T(k[2]) * (r2 + T(2) * y * y) + T(2 * k[3]) * x * y;
  const Eigen::Matrix3d& K = sensor.camera_matrix;
  pixel[0] = T(K(0, 0)) * xd + T(K(0, 1)) * yd + T(K(0, 2));
  pixel[1] = T(K(1, 1)) * yd + T(K(1, 2));
}

}  // namespace handeye
