#pragma once
// Renders what the sensor's camera sees of a target: the laser-off image (the circle target's plate,
// circle and guide lines, the chessboard, the sphere or the sawtooth gauge, under ambient light) and the
// laser-on image (the same plus the laser stripe). Used by the tests, the simulated camera and
// `handeye render`.
//
// Geometry is exact: each sample is the intersection of a pixel ray (through the lens distortion) with
// the target's surface. Pixels that straddle an albedo edge are supersampled (anti-aliasing); the stripe is a
// Gaussian sheet of light across the laser plane, smooth at pixel scale, sampled at pixel centres.

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "calib/chessboard.hpp"
#include "calib/sensor_model.hpp"
#include "calib/target.hpp"

namespace handeye {

struct Illumination {
  double white = 0.9;             // albedo of the plate
  double black = 0.04;            // albedo of the circle and guide lines
  double background = 0.02;       // albedo beyond the plate
  double ambient = 60.0;          // levels (8-bit scale) of albedo 1 under ambient light
  double laser = 420.0;           // levels of albedo 1 at the stripe centre (clipped at full scale)
  double stripe_sigma_mm = 0.12;  // Gaussian sigma of the light sheet across the laser plane
  double noise = 1.5;             // Gaussian noise, levels (8-bit scale)
  // The laser's fan starts here, sensor frame L (on the laser plane): a solid target shadows the sheet
  // behind what it lights first.
  Eigen::Vector3d laser_origin_mm = Eigen::Vector3d::Zero();
};

class SceneRenderer {
 public:
  // Precomputes the ray of every pixel corner through the lens model (about a second for 1280x1024).
  explicit SceneRenderer(const SensorModel& sensor);

  // T_camera_target maps target points into the camera frame. depth 8 or 16 (16-bit: levels x 257).
  cv::Mat render(const Eigen::Isometry3d& T_camera_target, const TargetSpec& target,
                 const Illumination& light, bool laser_on, std::uint64_t noise_seed, int depth = 8) const;

  // The chessboard of the sensor calibration, with the same optics, light and noise.
  cv::Mat render(const Eigen::Isometry3d& T_camera_board, const ChessboardSpec& board,
                 const Illumination& light, bool laser_on, std::uint64_t noise_seed, int depth = 8) const;

  // Solid targets, Lambertian under a light at the camera (shading) and the laser's fan, which lights
  // only what it meets first and less at grazing incidence; the camera sees only the nearest surface.
  // Beyond the target is background, with no stripe (a black cloth, or out of the measuring range).
  cv::Mat render(const Eigen::Isometry3d& T_camera_sphere, const SphereSpec& sphere,
                 const Illumination& light, bool laser_on, std::uint64_t noise_seed, int depth = 8) const;
  cv::Mat render(const Eigen::Isometry3d& T_camera_gauge, const SawtoothSpec& gauge,
                 const Illumination& light, bool laser_on, std::uint64_t noise_seed, int depth = 8) const;

  const SensorModel& sensor() const { return sensor_; }

 private:
  template <typename Surface>
  cv::Mat render_solid(const Surface& surface, const Illumination& light, bool laser_on,
                       std::uint64_t noise_seed, int depth) const;

  template <typename Albedo>
  cv::Mat render_plane(const Eigen::Isometry3d& T_camera_target, const Albedo& albedo,
                       const Illumination& light, bool laser_on, std::uint64_t noise_seed, int depth) const;

  SensorModel sensor_;
  std::vector<Eigen::Vector2f> corner_rays_;  // normalised coordinates, (width + 1) x (height + 1)
};

}  // namespace handeye
