#include "calib/sphere.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>

namespace handeye {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

// The circle through three points, or nullopt when they are (nearly) on a line.
std::optional<std::pair<Eigen::Vector2d, double>> circumcircle(const Eigen::Vector2d& a,
                                                               const Eigen::Vector2d& b,
                                                               const Eigen::Vector2d& c) {
  const Eigen::Vector2d ab = b - a, ac = c - a;
  const double det = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  if (std::abs(det) < 1e-9 * ab.squaredNorm() * ac.norm()) return std::nullopt;
  const Eigen::Vector2d o(ac.y() * ab.squaredNorm() - ab.y() * ac.squaredNorm(),
                          ab.x() * ac.squaredNorm() - ac.x() * ab.squaredNorm());
  const Eigen::Vector2d centre = a + o / det;
  return std::pair{centre, (a - centre).norm()};
}

std::vector<Eigen::Vector2d> inliers_of(const std::vector<Eigen::Vector2d>& points, const Eigen::Vector2d& c,
                                        double r, double tolerance) {
  std::vector<Eigen::Vector2d> in;
  for (const Eigen::Vector2d& p : points)
    if (std::abs((p - c).norm() - r) < tolerance) in.push_back(p);
  return in;
}

// Gauss-Newton on the geometric distances |p - c| - r; converges in a few steps from a RANSAC start.
void refine_circle(const std::vector<Eigen::Vector2d>& points, Eigen::Vector2d& c, double& r) {
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::MatrixXd J(points.size(), 3);
    Eigen::VectorXd e(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector2d d = points[i] - c;
      const double n = std::max(d.norm(), 1e-12);
      J.row(static_cast<Eigen::Index>(i)) << -d.x() / n, -d.y() / n, -1.0;
      e(static_cast<Eigen::Index>(i)) = n - r;
    }
    const Eigen::Vector3d step = J.colPivHouseholderQr().solve(-e);
    c += step.head<2>();
    r += step.z();
    if (step.norm() < 1e-10) break;
  }
}

// 360 degrees less the largest angular gap between the points around c (0 without points).
double arc_span_deg(const std::vector<Eigen::Vector2d>& points, const Eigen::Vector2d& c) {
  if (points.empty()) return 0.0;
  std::vector<double> a;
  for (const Eigen::Vector2d& p : points) a.push_back(std::atan2(p.y() - c.y(), p.x() - c.x()));
  std::sort(a.begin(), a.end());
  double gap = a.front() + 2.0 * std::numbers::pi - a.back();
  for (size_t i = 1; i < a.size(); ++i) gap = std::max(gap, a[i] - a[i - 1]);
  return 360.0 - gap * kDeg;
}

}  // namespace

std::optional<PlaneCircle> fit_plane_circle(const std::vector<Eigen::Vector2d>& points, double max_radius,
                                            double tolerance) {
  if (points.size() < 3) return std::nullopt;
  // Seeded: the same capture always gives the same centre.
  std::mt19937 rng(1);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  size_t best = 0;
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  double r = 0.0;
  for (int trial = 0; trial < 300; ++trial) {
    const auto circle = circumcircle(points[pick(rng)], points[pick(rng)], points[pick(rng)]);
    if (!circle || circle->second > max_radius) continue;
    const size_t count = inliers_of(points, circle->first, circle->second, tolerance).size();
    if (count > best) std::tie(best, c, r) = std::tuple{count, circle->first, circle->second};
  }
  if (best < 3) return std::nullopt;
  // Gauss-Newton runs off on nearly collinear points (a flat stretch: the radius grows without bound);
  // a refinement that leaves the sphere's size or its inliers is not taken.
  std::vector<Eigen::Vector2d> in = inliers_of(points, c, r, tolerance);
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Vector2d c1 = c;
    double r1 = r;
    refine_circle(in, c1, r1);
    if (!c1.allFinite() || !std::isfinite(r1) || !(r1 <= 1.05 * max_radius)) break;
    std::vector<Eigen::Vector2d> in1 = inliers_of(points, c1, r1, tolerance);
    if (in1.size() < 3) break;
    std::tie(c, r, in) = std::tuple{c1, r1, std::move(in1)};  // it may gain the points near the cut-off
  }
  PlaneCircle fit{c, r, 0.0, arc_span_deg(in, c), static_cast<int>(in.size()), {}};
  for (const Eigen::Vector2d& p : in) fit.rms += std::pow((p - c).norm() - r, 2);
  fit.rms = std::sqrt(fit.rms / static_cast<double>(in.size()));
  fit.points = std::move(in);
  return fit;
}

SpherePipeline::SpherePipeline(const SensorModel& sensor, const SphereSpec& sphere,
                               const CaptureOptions& options)
    : sphere_(sphere), options_(options), profiler_(sensor, options.stripe) {}

// The centre of the largest bright region of the laser-off image (the sphere against a dark ground).
std::optional<Eigen::Vector2d> SpherePipeline::silhouette_centre(const cv::Mat& laser_off) const {
  cv::Mat off8, bright;
  laser_off.convertTo(off8, CV_8U, laser_off.depth() == CV_8U ? 1.0 : 1.0 / 257.0);
  cv::threshold(off8, bright, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bright, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  const auto largest = std::max_element(contours.begin(), contours.end(), [](const auto& a, const auto& b) {
    return cv::contourArea(a) < cv::contourArea(b);
  });
  if (largest == contours.end() || cv::contourArea(*largest) < 1e-3 * static_cast<double>(off8.total()))
    return std::nullopt;
  const cv::Moments mo = cv::moments(*largest);
  return Eigen::Vector2d(mo.m10 / mo.m00, mo.m01 / mo.m00);
}

std::optional<PlaneCircle> SpherePipeline::fit_arc(const cv::Mat& laser_on) const {
  std::vector<Eigen::Vector2d> xz;
  for (const Eigen::Vector3d& p : profiler_.points(profiler_.pixels(laser_on))) xz.emplace_back(p.x(), p.z());
  // Points within 0.15 mm of the circle count: ten times the stripe's noise, a tenth of a lost arc's gap.
  return fit_plane_circle(xz, sphere_.radius_mm(), 0.15);
}

CaptureMeasurement SpherePipeline::measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const {
  CaptureMeasurement m;
  for (const cv::Mat* img : {&laser_on, &laser_off})
    if (auto ok = profiler_.check_image(*img); !ok) return m.reject(Rejection::bad_image, ok.error().message);
  const double R = sphere_.radius_mm();

  const auto arc = fit_arc(laser_on);
  m.stripe_points = arc ? arc->inliers : 0;
  if (!arc || arc->inliers < options_.min_stripe_points)
    return m.reject(Rejection::few_stripe_points,
                    fmt::format("the laser stripe was found at only {} points on the sphere (need {})",
                                m.stripe_points, options_.min_stripe_points));
  m.arc_radius_mm = arc->radius;
  m.arc_rms_mm = arc->rms;
  m.arc_deg = arc->arc_deg;
  if (arc->arc_deg < options_.min_arc_deg)
    return m.reject(Rejection::short_arc, fmt::format("the stripe's arc spans {:.0f} deg (need {:.0f})",
                                                      arc->arc_deg, options_.min_arc_deg));
  if (arc->rms > options_.max_arc_rms_mm || !(arc->radius < R))
    return m.reject(Rejection::poor_arc_fit,
                    fmt::format("the arc fits a circle of {:.3f} mm (sphere {:.3f} mm) to {:.4f} mm RMS "
                                "(limit {:.4f})",
                                arc->radius, R, arc->rms, options_.max_arc_rms_mm));

  const auto silhouette = silhouette_centre(laser_off);
  if (!silhouette) return m.reject(Rejection::no_sphere, "no sphere found in the laser-off image");
  const double h = std::sqrt(R * R - arc->radius * arc->radius);
  const SensorModel& sensor = profiler_.sensor();
  double nearest = std::numeric_limits<double>::infinity();
  for (double side : {-1.0, 1.0}) {
    const Eigen::Vector3d c(arc->centre.x(), side * h, arc->centre.y());
    const auto px = sensor.project(sensor.T_camera_laser * c);
    if (px && (*px - *silhouette).norm() < nearest) {
      nearest = (*px - *silhouette).norm();
      m.p_sensor = c;
      m.centre_px = *px;
    }
  }
  if (!std::isfinite(nearest))
    return m.reject(Rejection::behind_camera, "the sphere's centre is behind the camera");
  // A centre on the camera's side of the plane: the cut lies behind the sphere's bulge, seen at grazing
  // angles, and its arc gives centres 0.2 to 1 mm off (rendered poses).
  if (m.p_sensor.y() * sensor.T_camera_laser.inverse().translation().y() > 0.0)
    return m.reject(Rejection::hidden_arc,
                    "the sphere's centre is on the camera's side of the laser plane: the "
                    "arc is seen past the sphere's edge (move the plane past the centre)");
  return m;
}

}  // namespace handeye
