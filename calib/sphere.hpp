#pragma once
// One capture of the standard sphere (the paper's baseline, DESIGN.md 10) to its centre in the sensor
// frame. The laser plane cuts the sphere in a circle of radius r; the camera sees an arc of it (the part
// the laser lights and the sphere does not hide). The arc is fitted with a circle on the laser plane,
// and the centre lies sqrt(R^2 - r^2) off the plane, on the side the laser-off image shows: of the two
// candidates, the one whose image is nearer the centre of the sphere's silhouette.
//
// The offset's sensitivity to r is r / sqrt(R^2 - r^2): 0.75 at r/R = 0.6, 2.3 at 0.92, unbounded at 1.
// Arcs with r/R in 0.6 to 0.92 give the best centres (paper, ref. [14]); the plan keeps them there.

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "calib/capture.hpp"
#include "calib/laser_profile.hpp"
#include "calib/target.hpp"

namespace handeye {

// A circle in the laser plane: centre (x_L, z_L), radius, and how well its points fit it.
struct PlaneCircle {
  Eigen::Vector2d centre;
  double radius = 0.0;
  double rms = 0.0;      // RMS distance of the inliers from the circle
  double arc_deg = 0.0;  // the angle the inliers span (360 less the largest gap between them)
  int inliers = 0;
  std::vector<Eigen::Vector2d> points;  // the inliers
};

// RANSAC over three-point circles no larger than max_radius (points within `tolerance` count), then a
// geometric least-squares fit to the inliers; nullopt with fewer than three points or no circle.
std::optional<PlaneCircle> fit_plane_circle(const std::vector<Eigen::Vector2d>& points, double max_radius,
                                            double tolerance);

class SpherePipeline final : public FixedPointPipeline {
 public:
  // Uses options.stripe, min_stripe_points (the fewest arc points), min_arc_deg and max_arc_rms_mm.
  SpherePipeline(const SensorModel& sensor, const SphereSpec& sphere, const CaptureOptions& options);
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  // The stripe's arc: its points on the laser plane (x_L, z_L) fitted with a circle, as measure() fits it;
  // nullopt when they admit none. laser_on must be a valid image (LaserProfiler::check_image).
  std::optional<PlaneCircle> fit_arc(const cv::Mat& laser_on) const;

 private:
  std::optional<Eigen::Vector2d> silhouette_centre(const cv::Mat& laser_off) const;

  SphereSpec sphere_;
  CaptureOptions options_;
  LaserProfiler profiler_;
};

}  // namespace handeye
