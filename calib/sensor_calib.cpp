#include "calib/sensor_calib.hpp"

#include "calib/pose_prior.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>

#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <random>

namespace handeye {

Result<void> SensorCalibOptions::validate() const {
  if (auto ok = stripe.validate(); !ok) return ok;
  if (!(max_view_rms_px > 0.0)) return fail(ErrorKind::invalid, "sensor max_view_rms_px must be > 0");
  if (!(plane_inlier_mm > 0.0)) return fail(ErrorKind::invalid, "sensor plane_inlier_mm must be > 0");
  if (min_views < 3) return fail(ErrorKind::invalid, "sensor min_views must be >= 3");
  if (min_stripe_points < 3) return fail(ErrorKind::invalid, "sensor min_stripe_points must be >= 3");
  if (!(board_inset >= 0.0)) return fail(ErrorKind::invalid, "sensor board_inset must be >= 0");
  return {};
}

Eigen::Isometry3d laser_frame(const Eigen::Vector3d& n_in, double d) {
  const Eigen::Vector3d n = n_in.normalized();
  const Eigen::Vector3d z = (Eigen::Vector3d::UnitZ() - n.z() * n).normalized();
  Eigen::Vector3d y = n;
  if (y.cross(z).x() < 0.0) y = -y;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << y.cross(z), y, z;
  T.translation() = d / n_in.norm() * n;
  return T;
}

namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

// One view as the camera calibration saw it.
struct BoardView {
  size_t index;                          // into the views
  std::vector<Eigen::Vector2d> corners;  // detected, in ChessboardSpec::corners() order
  Eigen::Isometry3d T_camera_board = Eigen::Isometry3d::Identity();
};

// A rotation matrix and a translation (CV_64F) as an isometry.
Eigen::Isometry3d isometry_of(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = t.at<double>(r);
  }
  return T;
}

Eigen::Isometry3d isometry(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  return isometry_of(R, tvec);
}

struct CameraFit {
  cv::Mat K, dist, std_intrinsics, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  double rms = 0.0;
};

CameraFit fit_camera(const std::vector<BoardView>& views, const ChessboardSpec& board, cv::Size size) {
  std::vector<cv::Point3f> object;
  for (const Eigen::Vector3d& p : board.corners())
    object.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), 0.0f);
  std::vector<std::vector<cv::Point3f>> objects(views.size(), object);
  std::vector<std::vector<cv::Point2f>> images;
  for (const BoardView& v : views) {
    std::vector<cv::Point2f> pts;
    for (const Eigen::Vector2d& c : v.corners)
      pts.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()));
    images.push_back(std::move(pts));
  }
  CameraFit f;
  cv::Mat std_extrinsics;
  f.rms = cv::calibrateCamera(objects, images, size, f.K, f.dist, f.rvecs, f.tvecs, f.std_intrinsics,
                              std_extrinsics, f.per_view, 0,
                              cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  return f;
}

SensorModel model_of(const CameraFit& f, cv::Size size) {
  SensorModel s;
  s.image_width = size.width;
  s.image_height = size.height;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) s.camera_matrix(r, c) = f.K.at<double>(r, c);
  for (int k = 0; k < 5; ++k) s.distortion[k] = f.dist.at<double>(k);
  return s;
}

// Camera calibration, leaving out views whose reprojection RMS is an outlier; fills the reports.
Result<CameraFit> calibrate_camera(std::vector<BoardView>& used, std::vector<SensorViewReport>& reports,
                                   const ChessboardSpec& board, cv::Size size, const SensorCalibOptions& o) {
  for (int round = 0;; ++round) {
    if (static_cast<int>(used.size()) < o.min_views) {
      std::string why;
      for (const SensorViewReport& r : reports)
        if (!r.used) why += fmt::format("\n  {}: {}", r.id, r.reason);
      return fail(ErrorKind::invalid, fmt::format("{} usable chessboard views, {} needed; left out:{}",
                                                  used.size(), o.min_views, why.empty() ? " none" : why));
    }
    CameraFit f = fit_camera(used, board, size);
    std::vector<double> rms;
    for (int k = 0; k < f.per_view.rows; ++k) rms.push_back(f.per_view.at<double>(k));
    std::vector<double> sorted = rms;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(o.max_view_rms_px, 3.0 * sorted[sorted.size() / 2]);
    std::vector<BoardView> kept;
    for (size_t k = 0; k < used.size(); ++k) {
      used[k].T_camera_board = isometry(f.rvecs[k], f.tvecs[k]);
      SensorViewReport& r = reports[used[k].index];
      r.reprojection_rms_px = rms[k];
      if (rms[k] > limit && round < 3) {
        r.used = false;
        r.reason = fmt::format("reprojection RMS {:.3f} px, over {:.3f} px (3x the median, at least {:.3f})",
                               rms[k], limit, o.max_view_rms_px);
      } else {
        kept.push_back(used[k]);
      }
    }
    if (kept.size() == used.size()) return f;
    used = std::move(kept);
  }
}

// Points of the laser plane in the camera frame: each view's stripe (laser-on minus laser-off) on the
// board, intersected with the board's plane.
std::vector<Eigen::Vector3d> stripe_points(const SensorView& view, const BoardView& board_view,
                                           const ChessboardSpec& board, const SensorModel& sensor,
                                           const StripeExtractor& extractor, double inset) {
  cv::Mat diff;
  cv::subtract(view.laser_on, view.laser_off, diff);  // saturates at 0: the squares cancel
  const StripeProfile profile = extractor.extract(diff);
  std::vector<Eigen::Vector2d> pixels;
  for (size_t u = 0; u < profile.row.size(); ++u)
    if (std::isfinite(profile.row[u])) pixels.emplace_back(static_cast<double>(u), profile.row[u]);
  const Eigen::Isometry3d& T = board_view.T_camera_board;
  const Eigen::Vector3d n = T.linear().col(2);
  const double d = n.dot(T.translation());
  const double hx = ((board.cols - 1) / 2.0 - inset) * board.square_mm;
  const double hy = ((board.rows - 1) / 2.0 - inset) * board.square_mm;
  std::vector<Eigen::Vector3d> points;
  const Eigen::Isometry3d T_board_camera = T.inverse();
  const std::vector<Eigen::Vector2d> rays = sensor.normalize(pixels);
  for (const Eigen::Vector2d& ray : rays) {
    const auto p = SensorModel::intersect(ray, n, d);
    if (!p) continue;
    const Eigen::Vector3d g = T_board_camera * *p;
    if (std::abs(g.x()) <= hx && std::abs(g.y()) <= hy) points.push_back(*p);
  }
  return points;
}

struct Plane {
  Eigen::Vector3d n;  // unit; n . p = d with d >= 0
  double d = 0.0;
  double distance(const Eigen::Vector3d& p) const { return std::abs(n.dot(p) - d); }
};

Plane least_squares_plane(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - mean) * (p - mean).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(scatter, Eigen::ComputeFullU);
  Plane plane{svd.matrixU().col(2), 0.0};
  plane.d = plane.n.dot(mean);
  if (plane.d < 0.0) plane = {-plane.n, -plane.d};
  return plane;
}

std::vector<Eigen::Vector3d> inliers(const std::vector<Eigen::Vector3d>& points, const Plane& plane,
                                     double threshold) {
  std::vector<Eigen::Vector3d> in;
  for (const auto& p : points)
    if (plane.distance(p) <= threshold) in.push_back(p);
  return in;
}

// RANSAC over triples (a fixed seed: the same data give the same plane), then least squares on the
// inliers, twice.
Plane robust_plane(const std::vector<Eigen::Vector3d>& points, double threshold) {
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  Plane best{Eigen::Vector3d::UnitY(), 0.0};
  size_t best_count = 0;
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d a = points[pick(rng)], b = points[pick(rng)], c = points[pick(rng)];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    Plane candidate{n.normalized(), n.normalized().dot(a)};
    const auto count = static_cast<size_t>(std::ranges::count_if(
        points, [&](const Eigen::Vector3d& p) { return candidate.distance(p) <= threshold; }));
    if (count > best_count) std::tie(best, best_count) = std::make_pair(candidate, count);
  }
  for (int k = 0; k < 2; ++k) best = least_squares_plane(inliers(points, best, threshold));
  return best;
}

// --- hand-eye -------------------------------------------------------------------------------------------

// The reprojection of one corner through its view's flange pose: p_C = X^-1 F^-1 B p_G, with
// X = (Exp(phi_x) R_x0, t_x), B = (Exp(phi_b) R_b0, t_b) and the view's true flange pose
// F = (R_F Exp(d_r), t_F + d_t) (the reported pose corrected by the view's own d), projected with the
// calibrated camera (Brown, as OpenCV), in units of the corners' noise.
class CornerCost {
 public:
  CornerCost(const Eigen::Vector3d& p_board, const Eigen::Vector2d& pixel, const Eigen::Isometry3d& F,
             const Eigen::Matrix3d& R_x0, const Eigen::Matrix3d& R_b0, const SensorModel& sensor,
             double sigma_px)
      : p_(p_board), pixel_(pixel), F_(F), R_x0_(R_x0), R_b0_(R_b0), sensor_(sensor), sigma_px_(sigma_px) {}

  template <typename T>
  bool operator()(const T* phi_x, const T* t_x, const T* phi_b, const T* t_b, const T* d, T* residual) const {
    using V = Eigen::Matrix<T, 3, 1>;
    const V p0 = (R_b0_ * p_).template cast<T>();
    V p_base;
    ceres::AngleAxisRotatePoint(phi_b, p0.data(), p_base.data());
    for (int i = 0; i < 3; ++i) p_base[i] += t_b[i] - T(F_.translation()(i)) - d[3 + i];
    const V rotated_back = F_.linear().transpose().template cast<T>() * p_base;
    const T minus_dr[3] = {-d[0], -d[1], -d[2]};
    V p_flange;
    ceres::AngleAxisRotatePoint(minus_dr, rotated_back.data(), p_flange.data());
    const V shifted = p_flange - V(t_x[0], t_x[1], t_x[2]);
    const T minus_phi[3] = {-phi_x[0], -phi_x[1], -phi_x[2]};
    V q;
    ceres::AngleAxisRotatePoint(minus_phi, shifted.data(), q.data());
    const V p_cam = R_x0_.transpose().template cast<T>() * q;
    T pixel[2];
    project_brown(sensor_, p_cam.data(), pixel);
    residual[0] = (pixel[0] - T(pixel_.x())) / T(sigma_px_);
    residual[1] = (pixel[1] - T(pixel_.y())) / T(sigma_px_);
    return true;
  }

 private:
  Eigen::Vector3d p_;
  Eigen::Vector2d pixel_;
  Eigen::Isometry3d F_;
  Eigen::Matrix3d R_x0_, R_b0_;
  const SensorModel& sensor_;
  double sigma_px_;
};

struct Refined {
  Eigen::Isometry3d X, B;
  Eigen::Matrix<double, 6, 6> covariance;  // of X: t (mm), then the rotation vector (rad), flange axes
  double rms_px = 0.0, cost = 0.0;
};

Eigen::Matrix3d rotated(const double* phi, const Eigen::Matrix3d& R0) {
  const Eigen::Vector3d v(phi[0], phi[1], phi[2]);
  if (v.norm() == 0.0) return R0;
  return Eigen::AngleAxisd(v.norm(), v.normalized()).toRotationMatrix() * R0;
}

// Maximum likelihood X and B from the corners (noise sigma_px) and the flange poses (the robot's
// repeatability): a bundle adjustment over X, B and a correction of every view's reported pose.
Refined refine_hand_eye(const std::vector<BoardView>& views, const std::vector<SensorView>& input,
                        const ChessboardSpec& board, const SensorModel& sensor, const Eigen::Isometry3d& X0,
                        const SensorCalibOptions& o, double sigma_px) {
  const Eigen::Isometry3d F0 = input[views[0].index].pose->to_isometry();
  const Eigen::Isometry3d B0 = F0 * X0 * views[0].T_camera_board;
  double phi_x[3] = {0, 0, 0}, phi_b[3] = {0, 0, 0};
  double t_x[3] = {X0.translation().x(), X0.translation().y(), X0.translation().z()};
  double t_b[3] = {B0.translation().x(), B0.translation().y(), B0.translation().z()};
  std::vector<std::array<double, 6>> corrections(views.size(), std::array<double, 6>{});
  ceres::Problem problem;
  const std::vector<Eigen::Vector3d> object = board.corners();
  const PosePrior prior{std::max(o.robot_noise_deg, 1e-4) * std::numbers::pi / 180.0,
                        std::max(o.robot_noise_mm, 1e-4)};
  std::vector<ceres::ResidualBlockId> corner_blocks;
  for (size_t k = 0; k < views.size(); ++k) {
    const BoardView& v = views[k];
    const Eigen::Isometry3d F = input[v.index].pose->to_isometry();
    double* d = corrections[k].data();
    for (size_t c = 0; c < object.size(); ++c)
      corner_blocks.push_back(problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<CornerCost, 2, 3, 3, 3, 3, 6>(
              new CornerCost(object[c], v.corners[c], F, X0.linear(), B0.linear(), sensor, sigma_px)),
          nullptr, phi_x, t_x, phi_b, t_b, d));
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PosePrior, 6, 6>(new PosePrior(prior)), nullptr,
                             d);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;  // the views' corrections are independent blocks
  options.max_num_iterations = 100;
  options.function_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  Refined r;
  r.X = Eigen::Isometry3d::Identity();
  r.X.linear() = rotated(phi_x, X0.linear());
  r.X.translation() = Eigen::Vector3d(t_x[0], t_x[1], t_x[2]);
  r.B = Eigen::Isometry3d::Identity();
  r.B.linear() = rotated(phi_b, B0.linear());
  r.B.translation() = Eigen::Vector3d(t_b[0], t_b[1], t_b[2]);
  r.cost = summary.final_cost;
  // The corners' own RMS in pixels (the poses' priors left out).
  ceres::Problem::EvaluateOptions corners_only;
  corners_only.residual_blocks = corner_blocks;
  double corner_cost = 0.0;
  problem.Evaluate(corners_only, &corner_cost, nullptr, nullptr, nullptr);
  r.rms_px = std::sqrt(2.0 * corner_cost / static_cast<double>(std::max<size_t>(1, corner_blocks.size()))) *
             sigma_px;
  // The residuals are in units of their noise: the covariance is Ceres' own (the inverse of J^T J).
  r.covariance.setConstant(std::numeric_limits<double>::quiet_NaN());
  ceres::Covariance covariance({});
  const std::vector<std::pair<const double*, const double*>> blocks = {
      {t_x, t_x}, {t_x, phi_x}, {phi_x, phi_x}};
  if (covariance.Compute(blocks, &problem)) {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> tt, tr, rr;
    covariance.GetCovarianceBlock(t_x, t_x, tt.data());
    covariance.GetCovarianceBlock(t_x, phi_x, tr.data());
    covariance.GetCovarianceBlock(phi_x, phi_x, rr.data());
    r.covariance << tt, tr, tr.transpose(), rr;
  }
  return r;
}

std::optional<HandEyeEstimate> hand_eye(const std::vector<BoardView>& used,
                                        const std::vector<SensorView>& input, const ChessboardSpec& board,
                                        const SensorModel& sensor, const SensorCalibOptions& o,
                                        double sigma_px) {
  std::vector<BoardView> posed;
  for (const BoardView& v : used)
    if (input[v.index].pose) posed.push_back(v);
  if (posed.size() < 3) return std::nullopt;
  std::vector<cv::Mat> R_flange, t_flange, R_board, t_board;
  auto mat3 = [](const Eigen::Matrix3d& m) {
    cv::Mat out(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out.at<double>(r, c) = m(r, c);
    return out;
  };
  auto vec3 = [](const Eigen::Vector3d& v) {
    return cv::Mat((cv::Mat_<double>(3, 1) << v.x(), v.y(), v.z()));
  };
  for (const BoardView& v : posed) {
    const Eigen::Isometry3d F = input[v.index].pose->to_isometry();
    R_flange.push_back(mat3(F.linear()));
    t_flange.push_back(vec3(F.translation()));
    R_board.push_back(mat3(v.T_camera_board.linear()));
    t_board.push_back(vec3(v.T_camera_board.translation()));
  }
  const std::vector<std::pair<std::string, cv::HandEyeCalibrationMethod>> methods = {
      {"tsai", cv::CALIB_HAND_EYE_TSAI},
      {"park", cv::CALIB_HAND_EYE_PARK},
      {"horaud", cv::CALIB_HAND_EYE_HORAUD},
      {"andreff", cv::CALIB_HAND_EYE_ANDREFF},
      {"daniilidis", cv::CALIB_HAND_EYE_DANIILIDIS}};
  HandEyeEstimate e;
  std::optional<Refined> best;
  std::vector<Eigen::Isometry3d> starts;
  for (const auto& [name, method] : methods) {
    cv::Mat R, t;
    cv::calibrateHandEye(R_flange, t_flange, R_board, t_board, R, t, method);
    const Eigen::Isometry3d X = isometry_of(R, t);
    e.methods[name] = X * sensor.T_camera_laser;
    if (!std::isfinite(X.matrix().sum())) continue;
    // Starts within 1 mm and 0.5 deg of one already refined end in the same minimum (Park, Horaud and
    // Andreff mostly agree to a few micrometres): refined once.
    const bool seen = std::ranges::any_of(starts, [&](const Eigen::Isometry3d& S) {
      return (S.translation() - X.translation()).norm() < 1.0 &&
             Eigen::AngleAxisd(S.linear() * X.linear().transpose()).angle() * kDeg < 0.5;
    });
    if (seen) continue;
    starts.push_back(X);
    Refined r = refine_hand_eye(posed, input, board, sensor, X, o, sigma_px);
    if (!best || r.cost < best->cost) {
      best = r;
      e.method = name;
    }
  }
  if (!best) return std::nullopt;
  e.T_flange_sensor = best->X * sensor.T_camera_laser;
  e.T_base_board = best->B;
  // The sensor origin is X's translation plus the rotated lever arm to the laser frame:
  // d t_s = d t_x - [R_x t_cl]_x d phi; the rotation's perturbation is X's.
  const Eigen::Vector3d arm = best->X.linear() * sensor.T_camera_laser.translation();
  Eigen::Matrix3d skew;
  skew << 0, -arm.z(), arm.y(), arm.z(), 0, -arm.x(), -arm.y(), arm.x(), 0;
  Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Identity();
  J.topRightCorner<3, 3>() = -skew;
  const Eigen::Matrix<double, 6, 6> cov = J * best->covariance * J.transpose();
  for (int i = 0; i < 6; ++i) e.std(i) = std::sqrt(cov(i, i)) * (i < 3 ? 1.0 : kDeg);
  e.reprojection_rms_px = best->rms_px;
  return e;
}

}  // namespace

Result<SensorCalibration> calibrate_sensor(const std::vector<SensorView>& views, const ChessboardSpec& board,
                                           const SensorCalibOptions& options) {
  if (auto ok = board.validate(); !ok) return std::unexpected(ok.error());
  if (auto ok = options.validate(); !ok) return std::unexpected(ok.error());
  if (views.empty()) return fail(ErrorKind::invalid, "no views");
  const cv::Size size = views[0].laser_off.size();
  SensorCalibration out;
  std::vector<BoardView> used;
  for (size_t k = 0; k < views.size(); ++k) {
    const SensorView& v = views[k];
    SensorViewReport& r = out.views.emplace_back();
    r.id = v.id;
    if (v.laser_off.size() != size || v.laser_on.size() != size || v.laser_on.type() != v.laser_off.type()) {
      return fail(ErrorKind::invalid,
                  fmt::format("view {}: images of {}x{} ({} and {}), the first view's are {}x{}", v.id,
                              v.laser_off.cols, v.laser_off.rows, cv::typeToString(v.laser_on.type()),
                              cv::typeToString(v.laser_off.type()), size.width, size.height));
    }
    ChessboardDetection d = detect_chessboard(v.laser_off, board);
    if (!d.found()) {
      r.reason = d.reason;
      continue;
    }
    r.used = true;
    used.push_back({k, std::move(d.corners)});
  }
  auto camera = calibrate_camera(used, out.views, board, size, options);
  if (!camera) return std::unexpected(camera.error());
  out.sensor = model_of(*camera, size);
  out.reprojection_rms_px = camera->rms;
  for (int i = 0; i < 4; ++i) out.std_intrinsics(i) = camera->std_intrinsics.at<double>(i);

  const StripeExtractor extractor(options.stripe);
  std::vector<Eigen::Vector3d> points;
  for (const BoardView& v : used) {
    const auto p = stripe_points(views[v.index], v, board, out.sensor, extractor, options.board_inset);
    out.views[v.index].stripe_points = static_cast<int>(p.size());
    if (static_cast<int>(p.size()) >= options.min_stripe_points)
      points.insert(points.end(), p.begin(), p.end());
  }
  if (points.size() < 100)
    return fail(
        ErrorKind::invalid,
        fmt::format("{} stripe points on the board over all views, 100 needed for the laser plane: is "
                    "the laser on in the laser_on images, and across the board?",
                    points.size()));
  const Plane plane = robust_plane(points, options.plane_inlier_mm);
  const std::vector<Eigen::Vector3d> in = inliers(points, plane, options.plane_inlier_mm);
  double sum = 0.0;
  for (const auto& p : in) sum += std::pow(plane.distance(p), 2);
  out.laser_plane_rms_mm = std::sqrt(sum / static_cast<double>(in.size()));
  out.laser_plane_points = static_cast<int>(in.size());
  out.sensor.T_camera_laser = laser_frame(plane.n, plane.d);
  // The corners' noise, from the camera calibration (its RMS over both coordinates).
  const double sigma_px = std::max(camera->rms / std::sqrt(2.0), 0.01);
  out.hand_eye = hand_eye(used, views, board, out.sensor, options, sigma_px);
  return out;
}

nlohmann::json sensor_report_json(const SensorCalibration& c) {
  auto pose = [](const Eigen::Isometry3d& T) {
    const EpsonPose p = EpsonPose::from_isometry(T);
    return nlohmann::json::array({p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg});
  };
  auto matrix = [](const Eigen::Isometry3d& T) {
    nlohmann::json rows = nlohmann::json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
    return rows;
  };
  nlohmann::json views = nlohmann::json::array();
  for (const SensorViewReport& v : c.views)
    views.push_back({{"id", v.id},
                     {"used", v.used},
                     {"reason", v.reason},
                     {"reprojection_rms_px", v.reprojection_rms_px},
                     {"stripe_points", v.stripe_points}});
  nlohmann::json j = {{"format", "handeye-sensor/1"},
                      {"reprojection_rms_px", c.reprojection_rms_px},
                      {"laser_plane_rms_mm", c.laser_plane_rms_mm},
                      {"laser_plane_points", c.laser_plane_points},
                      {"std",
                       {{"fx", c.std_intrinsics(0)},
                        {"fy", c.std_intrinsics(1)},
                        {"cx", c.std_intrinsics(2)},
                        {"cy", c.std_intrinsics(3)}}},
                      {"views", views}};
  if (c.hand_eye) {
    const HandEyeEstimate& h = *c.hand_eye;
    nlohmann::json methods = nlohmann::json::object();
    for (const auto& [name, T] : h.methods)
      methods[name] = {{"T_flange_sensor", matrix(T)}, {"tool_xyzuvw", pose(T)}};
    j["hand_eye"] = {{"method", h.method},
                     {"T_flange_sensor", matrix(h.T_flange_sensor)},
                     {"tool_xyzuvw", pose(h.T_flange_sensor)},
                     {"std_t_mm", {h.std(0), h.std(1), h.std(2)}},
                     {"std_r_deg", {h.std(3), h.std(4), h.std(5)}},
                     {"reprojection_rms_px", h.reprojection_rms_px},
                     {"methods", methods}};
  }
  return j;
}

}  // namespace handeye
