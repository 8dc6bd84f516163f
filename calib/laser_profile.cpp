#include "calib/laser_profile.hpp"

#include <fmt/format.h>

#include <cmath>

namespace handeye {

LaserProfiler::LaserProfiler(const SensorModel& sensor, const StripeOptions& options)
    : sensor_(sensor), stripe_(options) {
  // Which way the laser line runs in the image: the image of a stretch of x_L in the middle of the range.
  const Eigen::Vector3d a = sensor.T_camera_laser * Eigen::Vector3d(-10, 0, 80);
  const Eigen::Vector3d b = sensor.T_camera_laser * Eigen::Vector3d(10, 0, 80);
  const Eigen::Vector2d d = b.head<2>() / b.z() - a.head<2>() / a.z();
  vertical_ = std::abs(d.y()) > std::abs(d.x());
}

std::vector<Eigen::Vector2d> LaserProfiler::pixels(const cv::Mat& laser_on) const {
  const cv::Mat on = vertical_ ? cv::Mat(laser_on.t()) : laser_on;
  const StripeProfile profile = stripe_.extract(on);
  std::vector<Eigen::Vector2d> px;
  px.reserve(profile.found);
  for (size_t c = 0; c < profile.row.size(); ++c) {
    if (std::isnan(profile.row[c])) continue;
    const Eigen::Vector2d p(static_cast<double>(c), profile.row[c]);
    px.push_back(vertical_ ? Eigen::Vector2d(p.y(), p.x()) : p);
  }
  return px;
}

std::vector<Eigen::Vector3d> LaserProfiler::points(const std::vector<Eigen::Vector2d>& pixels) const {
  const auto [n, d] = sensor_.laser_plane_camera();
  const Eigen::Isometry3d T_laser_camera = sensor_.T_camera_laser.inverse();
  std::vector<Eigen::Vector3d> out;
  out.reserve(pixels.size());
  for (const Eigen::Vector2d& q : sensor_.normalize(pixels)) {
    if (const auto p = SensorModel::intersect(q, n, d)) {
      Eigen::Vector3d p_laser = T_laser_camera * *p;
      p_laser.y() = 0.0;  // on the plane by construction; rounding only
      out.push_back(p_laser);
    }
  }
  return out;
}

Result<void> LaserProfiler::check_image(const cv::Mat& img) const {
  if (img.empty() || img.channels() != 1 || (img.depth() != CV_8U && img.depth() != CV_16U) ||
      img.cols != sensor_.image_width || img.rows != sensor_.image_height)
    return fail(ErrorKind::invalid,
                fmt::format("images must be single-channel 8- or 16-bit, {}x{} as in the sensor model",
                            sensor_.image_width, sensor_.image_height));
  return {};
}

}  // namespace handeye
