#include "daemon/overlay.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/conic.hpp"
#include "calib/laser_profile.hpp"

namespace handeye {
namespace {

// Marks are sized for a 1280-pixel-wide frame and scale with the frame, so that they look the same on
// the operator's screen whatever the camera.
struct Pen {
  double scale = 1.0;
  int px(double at_1280) const { return std::max(1, static_cast<int>(std::lround(at_1280 * scale))); }
};

constexpr int kShift = 4;  // sub-pixel drawing: coordinates in 1/16 px
cv::Point fixed(const Eigen::Vector2d& p) {
  return {static_cast<int>(std::lround(p.x() * (1 << kShift))),
          static_cast<int>(std::lround(p.y() * (1 << kShift)))};
}

void dots(cv::Mat& canvas, const std::vector<Eigen::Vector2d>& points, const cv::Scalar& colour,
          const Pen& pen) {
  for (const Eigen::Vector2d& p : points)
    cv::circle(canvas, fixed(p), pen.px(1) << kShift, colour, cv::FILLED, cv::LINE_8, kShift);
}

// A curve through `points`, broken where a point is missing (behind the camera).
void curve(cv::Mat& canvas, const std::vector<std::optional<Eigen::Vector2d>>& points, bool closed,
           const cv::Scalar& colour, const Pen& pen) {
  const size_t n = points.size();
  for (size_t i = 0; i + (closed ? 0 : 1) < n; ++i) {
    const auto& a = points[i];
    const auto& b = points[(i + 1) % n];
    if (a && b) cv::line(canvas, fixed(*a), fixed(*b), colour, pen.px(2), cv::LINE_AA, kShift);
  }
}

void rings(cv::Mat& canvas, const std::vector<Eigen::Vector2d>& points, const Pen& pen) {
  for (const Eigen::Vector2d& p : points)
    cv::circle(canvas, fixed(p), pen.px(7) << kShift, overlay_colour::feature, pen.px(2), cv::LINE_AA,
               kShift);
}

// The measured point: a dot where it is, a cross around it, and a label beside it.
void point_mark(cv::Mat& canvas, const Eigen::Vector2d& p, const std::string& label, const Pen& pen) {
  if (!p.allFinite()) return;
  const int arm = pen.px(14), gap = pen.px(5);
  for (const Eigen::Vector2d& d : {Eigen::Vector2d(1, 0), Eigen::Vector2d(0, 1)})
    for (const double side : {-1.0, 1.0})
      cv::line(canvas, fixed(p + side * gap * d), fixed(p + side * arm * d), overlay_colour::point, pen.px(2),
               cv::LINE_AA, kShift);
  cv::circle(canvas, fixed(p), pen.px(3) << kShift, overlay_colour::point, cv::FILLED, cv::LINE_AA, kShift);
  if (!label.empty())
    cv::putText(canvas, label, {static_cast<int>(p.x()) + arm, static_cast<int>(p.y()) - arm},
                cv::FONT_HERSHEY_SIMPLEX, 0.6 * pen.scale, overlay_colour::point, pen.px(2), cv::LINE_AA);
}

// Laser-plane points (x_L, z_L) to pixels.
std::optional<Eigen::Vector2d> pixel_of(const SensorModel& sensor, const Eigen::Vector2d& xz) {
  return sensor.pixel_of(Eigen::Vector3d(xz.x(), 0.0, xz.y()));
}
std::vector<Eigen::Vector2d> pixels_of(const SensorModel& sensor, const std::vector<Eigen::Vector2d>& xz) {
  std::vector<Eigen::Vector2d> px;
  for (const Eigen::Vector2d& p : xz)
    if (const auto q = pixel_of(sensor, p)) px.push_back(*q);
  return px;
}

void draw_circle_target(cv::Mat& canvas, const SensorModel& sensor, const CaptureMeasurement& c,
                        const Pen& pen) {
  std::vector<std::optional<Eigen::Vector2d>> ellipse;
  for (const Eigen::Vector2d& p : sensor.distort(ellipse_points(c.conic, 180))) ellipse.emplace_back(p);
  curve(canvas, ellipse, true, overlay_colour::fit, pen);
  if (c.ellipse_centre_px.allFinite())
    cv::drawMarker(canvas,
                   {static_cast<int>(std::lround(c.ellipse_centre_px.x())),
                    static_cast<int>(std::lround(c.ellipse_centre_px.y()))},
                   overlay_colour::fit, cv::MARKER_CROSS, pen.px(16), pen.px(2));
  point_mark(canvas, c.centre_px, std::isfinite(c.miss_mm) ? fmt::format("{:.2f} mm", c.miss_mm) : "", pen);
}

void draw_sphere(cv::Mat& canvas, const SensorModel& sensor, const FrameMeasurement& m, const Pen& pen) {
  if (m.arc) {
    std::vector<std::optional<Eigen::Vector2d>> circle;
    for (int k = 0; k < 180; ++k) {
      const double t = 2.0 * std::numbers::pi * k / 180;
      circle.push_back(
          pixel_of(sensor, m.arc->centre + m.arc->radius * Eigen::Vector2d(std::cos(t), std::sin(t))));
    }
    curve(canvas, circle, true, overlay_colour::fit, pen);
    dots(canvas, pixels_of(sensor, m.arc->points), overlay_colour::used, pen);
  }
  if (m.capture) point_mark(canvas, m.capture->centre_px, "", pen);
}

// Each flank's line between the ends of its points, the crests, and the crest at x_L = 0.
void draw_gauge(cv::Mat& canvas, const SensorModel& sensor, const CrestMeasurement& c, const Pen& pen) {
  for (const Flank& f : c.flanks) {
    const auto on_line = [&](int i) {
      return pixel_of(sensor, f.point + (c.profile[i] - f.point).dot(f.direction) * f.direction);
    };
    curve(canvas, {on_line(f.first), on_line(f.last)}, false, overlay_colour::fit, pen);
  }
  std::vector<Eigen::Vector2d> crests;
  for (const Crest& k : c.crests) crests.push_back(k.point);
  rings(canvas, pixels_of(sensor, crests), pen);
  if (c.accepted())
    if (const auto p = pixel_of(sensor, {c.p_sensor.x(), c.p_sensor.z()})) point_mark(canvas, *p, "", pen);
}

// White lines on a black band across the top.
void draw_caption(cv::Mat& canvas, const std::vector<std::string>& lines, const Pen& pen) {
  const double font = 0.7 * pen.scale;
  const int thickness = pen.px(2), pad = pen.px(8);
  int baseline = 0;
  const int height =
      cv::getTextSize("Ag", cv::FONT_HERSHEY_SIMPLEX, font, thickness, &baseline).height + baseline;
  const int band = static_cast<int>(lines.size()) * (height + pad) + pad;
  cv::rectangle(canvas, cv::Rect(0, 0, canvas.cols, std::min(band, canvas.rows)), cv::Scalar(0, 0, 0),
                cv::FILLED);
  for (size_t i = 0; i < lines.size(); ++i)
    cv::putText(canvas, lines[i], {pad, pad + static_cast<int>(i + 1) * (height + pad) - pad - baseline},
                cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255), thickness, cv::LINE_AA);
}

// The stripe's centres that continue it: each with a neighbour in the next column (row) within 2.5 px. A
// column's strongest ridge in noise, with the laser off, stands alone and would sprinkle the picture.
std::vector<Eigen::Vector2d> continuous(const std::vector<Eigen::Vector2d>& centres) {
  constexpr double kStep = 2.5;
  std::vector<Eigen::Vector2d> kept;
  for (size_t i = 0; i < centres.size(); ++i) {
    const bool before = i > 0 && (centres[i] - centres[i - 1]).norm() < kStep;
    const bool after = i + 1 < centres.size() && (centres[i + 1] - centres[i]).norm() < kStep;
    if (before || after) kept.push_back(centres[i]);
  }
  return kept;
}

std::string circle_findings(const CaptureMeasurement& c) {
  // A miss the limit rejects is in the reason already.
  std::string miss = std::isfinite(c.miss_mm) && c.rejection != Rejection::miss
                         ? fmt::format("miss {:.2f} mm", c.miss_mm)
                         : "";
  if (c.accepted()) return miss;
  return miss.empty() ? c.reason : fmt::format("{}; {}", miss, c.reason);
}

}  // namespace

FrameMeasurement measure_frame(const OverlaySetup& setup, TargetKind target, const cv::Mat& laser_on,
                               const cv::Mat& laser_off, const std::optional<CaptureMeasurement>& measured) {
  FrameMeasurement m;
  m.target = target;
  const LaserProfiler profiler(setup.sensor, setup.capture.stripe);
  for (const cv::Mat* image : {&laser_on, &laser_off})
    if (auto ok = profiler.check_image(*image); !ok) {
      m.problem = ok.error().message;
      return m;
    }
  m.stripe_px = continuous(profiler.pixels(laser_on));
  switch (target) {
    case TargetKind::circle:
      m.capture =
          measured ? *measured
                   : CapturePipeline(setup.sensor, setup.circle, setup.capture).measure(laser_on, laser_off);
      break;
    case TargetKind::sphere: {
      const SpherePipeline sphere(setup.sensor, setup.sphere, setup.capture);
      m.capture = measured ? *measured : sphere.measure(laser_on, laser_off);
      m.arc = sphere.fit_arc(laser_on);
      break;
    }
    case TargetKind::chessboard:
      m.board = detect_chessboard(laser_off, setup.board);
      break;
    case TargetKind::sawtooth:
      m.crests = SawtoothPipeline(setup.sensor, setup.gauge, setup.sawtooth).measure(laser_on);
      break;
  }
  return m;
}

std::string findings(const FrameMeasurement& m) {
  if (!m.problem.empty()) return m.problem;
  switch (m.target) {
    case TargetKind::circle:
      return m.capture ? circle_findings(*m.capture) : "";
    case TargetKind::sphere:
      if (!m.capture) return "";
      return m.capture->accepted()
                 ? fmt::format("arc {:.0f} deg, r {:.2f} mm", m.capture->arc_deg, m.capture->arc_radius_mm)
                 : m.capture->reason;
    case TargetKind::chessboard:
      if (!m.board) return "";
      return m.board->found() ? fmt::format("{} corners", m.board->corners.size()) : m.board->reason;
    case TargetKind::sawtooth:
      if (!m.crests) return "";
      return m.crests->accepted()
                 ? fmt::format("{} crests, x_L = {:.2f} mm", m.crests->crests.size(), m.crests->p_sensor.x())
                 : m.crests->reason;
  }
  return "";
}

cv::Mat display_8bit(const cv::Mat& image) {
  if (image.depth() == CV_8U) return image;
  cv::Mat out;
  image.convertTo(out, CV_8U, 1.0 / 257.0);
  return out;
}

std::string render_overlay(const cv::Mat& image, const SensorModel& sensor, const FrameMeasurement& m,
                           const std::vector<std::string>& caption, int quality) {
  const cv::Mat grey = image.empty()
                           ? cv::Mat(sensor.image_height, sensor.image_width, CV_8UC1, cv::Scalar(32))
                           : display_8bit(image);
  cv::Mat canvas;
  cv::cvtColor(grey, canvas, cv::COLOR_GRAY2BGR);
  const Pen pen{canvas.cols / 1280.0};
  dots(canvas, m.stripe_px, overlay_colour::stripe, pen);
  if (m.target == TargetKind::circle && m.capture) draw_circle_target(canvas, sensor, *m.capture, pen);
  if (m.target == TargetKind::sphere) draw_sphere(canvas, sensor, m, pen);
  if (m.board) rings(canvas, m.board->corners, pen);
  if (m.crests) draw_gauge(canvas, sensor, *m.crests, pen);
  draw_caption(canvas, caption, pen);
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", canvas, jpeg, {cv::IMWRITE_JPEG_QUALITY, std::clamp(quality, 0, 100)});
  return {jpeg.begin(), jpeg.end()};
}

}  // namespace handeye
