#include "calib/capture.hpp"

#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "calib/conic.hpp"

namespace handeye {
namespace {

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

float bilinear(const cv::Mat& f32, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= f32.cols || y0 + 1 >= f32.rows)
    return std::numeric_limits<float>::quiet_NaN();
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = f32.ptr<float>(y0) + x0;
  const float* r1 = f32.ptr<float>(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// Dark where darker than half the local white level. The white level is the image's upper envelope over
// about its own height (a max filter on a 1/8 image), so a shadow or vignetting across the plate does not
// turn white into dark the way one global threshold would. The plate fills most of the view, so levels
// above the 90th percentile are clutter (a reflection, a lamp) and are clipped before the envelope.
cv::Mat dark_mask(const cv::Mat& gray8) {
  cv::Mat small, white;
  cv::resize(gray8, small, {}, 0.125, 0.125, cv::INTER_AREA);
  std::vector<uchar> levels(small.begin<uchar>(), small.end<uchar>());
  std::nth_element(levels.begin(), levels.begin() + levels.size() * 9 / 10, levels.end());
  small = cv::min(small, levels[levels.size() * 9 / 10]);
  const int k = std::max(3, small.rows | 1);
  cv::dilate(small, white, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
  cv::blur(white, white, {k, k});
  cv::resize(white, white, gray8.size(), 0, 0, cv::INTER_LINEAR);
  cv::Mat doubled, dark;
  gray8.convertTo(doubled, CV_16U, 2.0);
  white.convertTo(white, CV_16U);
  cv::compare(doubled, white, dark, cv::CMP_LT);
  return dark;
}

// Candidates for the circle: dark blobs, once an opening has cut the guide lines off (tried at growing
// sizes, as the lines' width in pixels is not known), that fill their fitted ellipse and keep clear of
// the image border.
std::vector<cv::RotatedRect> circle_candidates(const cv::Mat& gray8) {
  const cv::Mat dark = dark_mask(gray8);
  const double min_area = 1e-3 * static_cast<double>(gray8.total());
  std::vector<cv::RotatedRect> found;
  for (int size : {9, 17, 33, 65}) {
    cv::Mat opened;
    cv::morphologyEx(dark, opened, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, {size, size}));
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(opened, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    for (const auto& c : contours) {
      const double area = cv::contourArea(c);
      if (area < min_area || c.size() < 20) continue;
      const cv::Rect box = cv::boundingRect(c);
      if (box.x <= 1 || box.y <= 1 || box.br().x >= gray8.cols - 1 || box.br().y >= gray8.rows - 1) continue;
      const cv::RotatedRect e = cv::fitEllipse(c);
      const double ellipse_area = std::numbers::pi * e.size.width * e.size.height / 4.0;
      if (std::abs(area - ellipse_area) <= 0.03 * ellipse_area) found.push_back(e);  // else lines still on
    }
    if (!found.empty()) return found;
  }
  return found;
}

// The candidate the laser crosses most (the laser is aimed at the circle), the larger on a tie.
std::optional<cv::RotatedRect> choose_circle(const std::vector<cv::RotatedRect>& candidates,
                                             const std::vector<Eigen::Vector2d>& stripe_px) {
  std::optional<cv::RotatedRect> best;
  std::pair<int, double> best_score{-1, 0.0};
  for (const cv::RotatedRect& e : candidates) {
    const Eigen::Rotation2Dd R(-e.angle * std::numbers::pi / 180.0);
    const double a = e.size.width / 2.0, b = e.size.height / 2.0;
    int inside = 0;
    for (const Eigen::Vector2d& p : stripe_px) {
      const Eigen::Vector2d q = R * (p - Eigen::Vector2d(e.center.x, e.center.y));
      inside += (q.x() * q.x()) / (a * a) + (q.y() * q.y()) / (b * b) < 1.0;
    }
    const std::pair<int, double> score{inside, a * b};
    if (score > best_score) best = e, best_score = score;
  }
  return best;
}

// Sub-pixel edge points: along the outward normal of the blob's ellipse, the crossing of the level half
// way between the inside (black) and the outside (white) of that ray's own profile. A ray whose outside
// is not uniformly bright (it meets a guide line or the plate's edge) is left out.
std::vector<Eigen::Vector2d> edge_points(const cv::Mat& f32, const cv::RotatedRect& blob, int rays) {
  constexpr double kHalf = 10.0, kStep = 0.25;  // profile from -kHalf to +kHalf px about the blob's edge
  const int n = static_cast<int>(2 * kHalf / kStep) + 1;
  const double a = blob.size.width / 2.0, b = blob.size.height / 2.0,
               t = blob.angle * std::numbers::pi / 180.0;
  const Eigen::Vector2d centre(blob.center.x, blob.center.y);
  const Eigen::Matrix2d R = Eigen::Rotation2Dd(t).toRotationMatrix();
  struct Profile {
    Eigen::Vector2d origin, normal;
    std::vector<float> v;
  };
  std::vector<Profile> profiles;
  std::vector<double> contrasts;
  for (int k = 0; k < rays; ++k) {
    const double th = 2.0 * std::numbers::pi * k / rays;
    const Eigen::Vector2d local(a * std::cos(th), b * std::sin(th));
    const Eigen::Vector2d normal =
        (R * Eigen::Vector2d(local.x() / (a * a), local.y() / (b * b))).normalized();
    Profile p{centre + R * local, normal, std::vector<float>(n)};
    bool inside_image = true;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d q = p.origin + (-kHalf + i * kStep) * normal;
      p.v[i] = bilinear(f32, q.x(), q.y());
      inside_image &= !std::isnan(p.v[i]);
    }
    if (!inside_image) continue;
    contrasts.push_back(p.v[n - 1] - p.v[0]);
    profiles.push_back(std::move(p));
  }
  std::vector<Eigen::Vector2d> out;
  if (profiles.empty()) return out;
  const double contrast = median(contrasts);
  const int flat = static_cast<int>(3.0 / kStep);  // the outer 3 px of each side set its level
  for (const Profile& p : profiles) {
    double inside = 0.0, outside = 0.0;
    for (int i = 0; i < flat; ++i) inside += p.v[i], outside += p.v[n - 1 - i];
    inside /= flat;
    outside /= flat;
    if (outside - inside < 0.6 * contrast) continue;
    // The outside must stay bright out to the end: a guide line or clutter nearby spoils the edge.
    bool clean = true;
    for (int i = n / 2 + static_cast<int>(2.0 / kStep); i < n; ++i)
      clean &= std::abs(p.v[i] - outside) < 0.2 * contrast;
    if (!clean) continue;
    const double level = 0.5 * (inside + outside);
    for (int i = 1; i < n; ++i) {
      if (p.v[i - 1] < level && p.v[i] >= level) {
        const double s = -kHalf + kStep * (i - 1 + (level - p.v[i - 1]) / (p.v[i] - p.v[i - 1]));
        out.push_back(p.origin + s * p.normal);
        break;
      }
    }
  }
  return out;
}

struct ConicFit {
  Eigen::Matrix3d C;  // normalised image coordinates
  int used = 0;
  double rms_px = 0.0;
};

// Robust conic fit in undistorted normalised coordinates: refit without points beyond 3 robust sigma.
std::optional<ConicFit> fit_conic(const std::vector<Eigen::Vector2d>& normalised, double focal_px) {
  std::vector<Eigen::Vector2d> pts = normalised;
  std::optional<Eigen::Matrix3d> C;
  for (int round = 0; round < 4; ++round) {
    C = fit_ellipse(pts);
    if (!C) return std::nullopt;
    std::vector<double> d;
    for (const auto& p : pts) d.push_back(sampson_distance(*C, p));
    const double limit = std::max(3.0 * 1.4826 * median(d), 0.02 / focal_px);
    std::vector<Eigen::Vector2d> kept;
    for (size_t i = 0; i < pts.size(); ++i)
      if (d[i] <= limit) kept.push_back(pts[i]);
    if (kept.size() == pts.size()) break;
    pts = std::move(kept);
  }
  double sum = 0.0;
  for (const auto& p : pts) sum += std::pow(sampson_distance(*C, p) * focal_px, 2);
  return ConicFit{*C, static_cast<int>(pts.size()), std::sqrt(sum / static_cast<double>(pts.size()))};
}

struct StripeLine {
  Eigen::Vector3d point_laser;      // on the line, sensor frame
  Eigen::Vector3d direction_laser;  // unit, y = 0
  int points = 0;
};

// Robust total-least-squares line through the stripe points in the laser plane (x_L, z_L).
std::optional<StripeLine> fit_line(const std::vector<Eigen::Vector2d>& xz) {
  if (xz.size() < 2) return std::nullopt;
  std::vector<double> w(xz.size(), 1.0);
  Eigen::Vector2d mean, dir;
  for (int round = 0; round < 6; ++round) {
    double total = 0.0;
    mean.setZero();
    for (size_t i = 0; i < xz.size(); ++i) mean += w[i] * xz[i], total += w[i];
    mean /= total;
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    for (size_t i = 0; i < xz.size(); ++i) S += w[i] * (xz[i] - mean) * (xz[i] - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
    dir = eig.eigenvectors().col(1);
    const Eigen::Vector2d normal(-dir.y(), dir.x());
    std::vector<double> r;
    for (const auto& p : xz) r.push_back(std::abs(normal.dot(p - mean)));
    const double scale = std::max(2.5 * 1.4826 * median(r), 1e-4);  // Huber weights at 2.5 robust sigma
    for (size_t i = 0; i < xz.size(); ++i) w[i] = r[i] <= scale ? 1.0 : scale / r[i];
  }
  // Inliers by an absolute tolerance: stripe points on a plate lie on its line to a few micrometres, while
  // a scatter of noise ridges (no stripe) spreads over millimetres and must not pass for a line.
  constexpr double kInlierMm = 0.05;
  const Eigen::Vector2d normal(-dir.y(), dir.x());
  int inliers = 0;
  for (const auto& p : xz) inliers += std::abs(normal.dot(p - mean)) < kInlierMm;
  return StripeLine{Eigen::Vector3d(mean.x(), 0.0, mean.y()), Eigen::Vector3d(dir.x(), 0.0, dir.y()),
                    inliers};
}

// Of the conic's two circular sections, the plate's: the plane through the stripe line (point p0, direction
// d) must be perpendicular to the normal, and must cut the cone in a circle of the target's radius. The
// direction alone cannot tell them apart when both normals are perpendicular to the line (the camera
// beside the laser plane, the plate not tilted about Y_L: both sections then contain the line), so each
// candidate pays its misalignment (rad) plus its relative radius error.
Eigen::Vector3d plate_normal(const Eigen::Matrix3d& C, const std::vector<Eigen::Vector2d>& edge_n,
                             const Eigen::Vector3d& d, const Eigen::Vector3d& p0, double radius_mm) {
  Eigen::Vector3d best = Eigen::Vector3d::UnitZ();
  double best_cost = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& candidate : circle_plane_normals(C)) {
    const Eigen::Vector3d n = (candidate - candidate.dot(d) * d).normalized();
    const auto centre = SensorModel::intersect(pole(C, n), n, n.dot(p0));
    if (!centre) continue;
    std::vector<double> r;
    for (size_t i = 0; i < edge_n.size(); i += 8)
      if (const auto e = SensorModel::intersect(edge_n[i], n, n.dot(p0))) r.push_back((*e - *centre).norm());
    if (r.empty()) continue;
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    const double cost = std::abs(candidate.dot(d)) + std::abs(r[r.size() / 2] / radius_mm - 1.0);
    if (cost < best_cost) {
      best_cost = cost;
      best = n;
    }
  }
  return best;
}

}  // namespace

Result<void> CaptureOptions::validate() const {
  if (auto s = stripe.validate(); !s) return s;
  if (!(max_miss_mm > 0.0)) return fail(ErrorKind::invalid, "capture max_miss_mm must be > 0");
  if (!(max_edge_rms_px > 0.0)) return fail(ErrorKind::invalid, "capture max_edge_rms_px must be > 0");
  if (min_stripe_points < 2) return fail(ErrorKind::invalid, "capture min_stripe_points must be >= 2");
  if (edge_rays < 36) return fail(ErrorKind::invalid, "capture edge_rays must be >= 36");
  if (!(min_arc_deg > 0.0 && min_arc_deg < 360.0))
    return fail(ErrorKind::invalid, "capture min_arc_deg must be in (0, 360)");
  if (!(max_arc_rms_mm > 0.0)) return fail(ErrorKind::invalid, "capture max_arc_rms_mm must be > 0");
  return {};
}

CapturePipeline::CapturePipeline(const SensorModel& sensor, const TargetSpec& target,
                                 const CaptureOptions& options)
    : sensor_(sensor), target_(target), options_(options), profiler_(sensor, options.stripe) {}

CaptureMeasurement CapturePipeline::measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const {
  CaptureMeasurement m;
  for (const cv::Mat* img : {&laser_on, &laser_off})
    if (auto ok = profiler_.check_image(*img); !ok) return m.reject(Rejection::bad_image, ok.error().message);
  const double fx = sensor_.camera_matrix(0, 0);

  // 1. The stripe, in pixels.
  const std::vector<Eigen::Vector2d> stripe_px = profiler_.pixels(laser_on);

  // 2. The circle and its conic.
  cv::Mat off8, off32;
  laser_off.convertTo(off8, CV_8U, laser_off.depth() == CV_8U ? 1.0 : 1.0 / 257.0);
  laser_off.convertTo(off32, CV_32F);
  const auto blob = choose_circle(circle_candidates(off8), stripe_px);
  if (!blob) {
    return m.reject(Rejection::no_circle, "no circle found in the laser-off image");
  }
  const std::vector<Eigen::Vector2d> edge_n =
      sensor_.normalize(edge_points(off32, *blob, options_.edge_rays));
  const auto conic = fit_conic(edge_n, fx);
  if (!conic || conic->used < options_.edge_rays / 4) {
    return m.reject(Rejection::few_edge_points,
                    fmt::format("the circle's edge was found on only {} of {} rays", conic ? conic->used : 0,
                                options_.edge_rays));
  }
  m.edge_points = conic->used;
  m.edge_rms_px = conic->rms_px;
  m.conic = conic->C;
  const Eigen::Vector2d ellipse_centre = conic_centre(conic->C);
  m.ellipse_centre_px = sensor_.distort({ellipse_centre}).front();

  // The stripe on the plate: points on the laser plane, away from the circle's edge and near the circle.
  const auto [laser_n, laser_d] = sensor_.laser_plane_camera();
  const Eigen::Isometry3d T_laser_camera = sensor_.T_camera_laser.inverse();
  const double reach = 2.5 * std::max(blob->size.width, blob->size.height) / 2.0 / fx;  // normalised units
  std::vector<Eigen::Vector2d> xz;
  const std::vector<Eigen::Vector2d> stripe_n = sensor_.normalize(stripe_px);
  for (const Eigen::Vector2d& q : stripe_n) {
    if ((q - ellipse_centre).norm() > reach || sampson_distance(conic->C, q) * fx < 4.0) continue;
    const auto p = SensorModel::intersect(q, laser_n, laser_d);
    if (!p) continue;
    const Eigen::Vector3d p_laser = T_laser_camera * *p;
    xz.emplace_back(p_laser.x(), p_laser.z());
  }
  const auto line = fit_line(xz);
  m.stripe_points = line ? line->points : 0;
  if (!line || line->points < options_.min_stripe_points) {
    return m.reject(Rejection::few_stripe_points,
                    fmt::format("the laser stripe was found at only {} points on the plate (need {})",
                                m.stripe_points, options_.min_stripe_points));
  }

  // 3. The plate: its normal from the conic, made exactly perpendicular to the stripe line; the image of
  // the centre is the pole of the plate's vanishing line.
  const Eigen::Vector3d d_cam = sensor_.T_camera_laser.linear() * line->direction_laser;
  const Eigen::Vector3d p0_cam = sensor_.T_camera_laser * line->point_laser;
  const Eigen::Vector3d n = plate_normal(conic->C, edge_n, d_cam, p0_cam, target_.radius_mm());
  const Eigen::Vector2d centre = pole(conic->C, n);
  m.centre_px = sensor_.distort({centre}).front();

  // 4. The centre in 3-D, on the plate; and the naive answer for comparison.
  const auto p_cam = SensorModel::intersect(centre, n, n.dot(p0_cam));
  if (!p_cam) {
    return m.reject(Rejection::behind_camera,
                    "the centre's ray does not meet the plate in front of the camera");
  }
  m.p_sensor = T_laser_camera * *p_cam;
  if (const auto naive = SensorModel::intersect(ellipse_centre, laser_n, laser_d))
    m.ellipse_p_sensor = T_laser_camera * *naive;
  m.miss_mm = std::abs(m.p_sensor.y());
  const Eigen::Vector3d foot =
      line->point_laser + (m.p_sensor - line->point_laser).dot(line->direction_laser) * line->direction_laser;
  if (const auto foot_px = sensor_.project(sensor_.T_camera_laser * foot))
    m.miss_px = (*foot_px - m.centre_px).norm();

  if (m.edge_rms_px > options_.max_edge_rms_px)
    return m.reject(Rejection::poor_edge_fit,
                    fmt::format("the circle's edge fits its conic to {:.2f} px RMS (limit {:.2f})",
                                m.edge_rms_px, options_.max_edge_rms_px));
  if (m.miss_mm > options_.max_miss_mm)
    return m.reject(Rejection::miss,
                    fmt::format("the laser misses the centre by {:.2f} mm ({:.1f} px; limit {:.2f} mm)",
                                m.miss_mm, m.miss_px, options_.max_miss_mm));
  return m;
}

}  // namespace handeye
