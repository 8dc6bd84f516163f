// solve(): input checks, the chosen estimator, then the report every method shares (residuals, K,
// observability, covariance for ml, outliers, warnings).

#include "calib/solve.hpp"

#include <fmt/format.h>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <set>

#include "calib/kinematic_error.hpp"
#include "calib/solve_detail.hpp"

namespace handeye {
namespace {

using detail::Capture;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr double kChi3Median = 1.5382;  // median of the chi distribution with 3 dof
constexpr double kChi3P99 = 3.3682;     // its 99 % quantile, sqrt(11.345)
constexpr double kOutlierSigmas = 5.0;  // beyond the chi(3) 99.99 % quantile (4.4) with margin for sigma's
                                        // own scatter when estimated from a few captures
constexpr double kMinScaleMm = 1e-3;    // floor of data-derived scales: 1 um, below any sensor's resolution
constexpr double kPaperY = 0.0001;      // the y the paper substitutes for the laser-plane y = 0
constexpr int kMinCaptures = 4;

template <typename E>
using NameTable = std::array<std::pair<E, std::string_view>, 3>;
constexpr NameTable<SolveMethod> kMethodNames = {
    {{SolveMethod::ml, "ml"}, {SolveMethod::linear, "linear"}, {SolveMethod::paper, "paper"}}};
constexpr NameTable<LossKind> kLossNames = {
    {{LossKind::squared, "squared"}, {LossKind::huber, "huber"}, {LossKind::cauchy, "cauchy"}}};

template <typename E>
std::string_view name_of(const NameTable<E>& table, E value) {
  for (const auto& [v, name] : table)
    if (v == value) return name;
  return "?";
}

template <typename E>
std::optional<E> value_of(const NameTable<E>& table, std::string_view text) {
  for (const auto& [v, name] : table)
    if (name == text) return v;
  return std::nullopt;
}

// The captures in input order, which of them the solve uses, and how many targets there are.
struct Prepared {
  std::vector<Capture> all;
  std::vector<std::optional<Joints>> joints;  // as the observations give them
  std::vector<bool> used;
  int targets = 0;

  std::vector<Capture> used_captures() const {
    std::vector<Capture> out;
    for (size_t i = 0; i < all.size(); ++i)
      if (used[i]) out.push_back(all[i]);
    return out;
  }
};

bool finite(const Observation& o) {
  const EpsonPose& p = o.pose;
  return o.p_sensor.allFinite() &&
         Eigen::Vector<double, 6>(p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg).allFinite();
}

Result<Prepared> prepare(const std::vector<Observation>& observations, const SolveOptions& options) {
  Prepared prep;
  std::set<std::string> ids;
  int max_target = -1;
  for (const Observation& o : observations) {
    if (!ids.insert(o.id).second)
      return fail(ErrorKind::invalid, fmt::format("capture id '{}' appears twice", o.id));
    if (!finite(o))
      return fail(ErrorKind::invalid,
                  fmt::format("capture '{}' has a value that is not a finite number", o.id));
    if (o.target < 0)
      return fail(ErrorKind::invalid,
                  fmt::format("capture '{}' has target {} (targets count from 0)", o.id, o.target));
    max_target = std::max(max_target, o.target);
  }
  const std::set<std::string> excluded(options.exclude.begin(), options.exclude.end());
  for (const std::string& id : excluded)
    if (!ids.contains(id))
      return fail(ErrorKind::invalid, fmt::format("excluded capture id '{}' is not in the data", id));

  prep.targets = max_target + 1;
  std::vector<int> used_per_target(prep.targets, 0);
  for (const Observation& o : observations) {
    Capture c{o.pose.to_isometry(), o.p_sensor, o.target};
    if (options.method == SolveMethod::paper) c.p_sensor.y() = kPaperY;
    prep.all.push_back(c);
    prep.joints.push_back(o.joints);
    prep.used.push_back(!excluded.contains(o.id));
    if (prep.used.back()) ++used_per_target[o.target];
  }
  const int n_used = static_cast<int>(std::count(prep.used.begin(), prep.used.end(), true));
  if (n_used < kMinCaptures)
    return fail(ErrorKind::invalid,
                fmt::format("{} captures used; the solve needs at least {}", n_used, kMinCaptures));
  for (int k = 0; k < prep.targets; ++k)
    if (used_per_target[k] < 2)
      return fail(ErrorKind::invalid,
                  fmt::format("target {} has {} used captures; each target needs at least 2 (targets are "
                              "numbered 0..m-1 without gaps)",
                              k, used_per_target[k]));
  return prep;
}

std::vector<Eigen::Vector3d> residuals(const Prepared& prep, const Eigen::Matrix4d& T,
                                       const std::vector<Eigen::Vector3d>& q) {
  std::vector<Eigen::Vector3d> r;
  for (const Capture& c : prep.all) r.push_back(detail::point_base(c, T) - q[c.target]);
  return r;
}

// Robust per-axis sigma from residual norms: median norm over the chi(3) median, corrected for the
// degrees of freedom the fit took (p parameters out of 3n residuals).
double robust_sigma(const std::vector<double>& norms, int parameters) {
  std::vector<double> v = norms;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  const double n3 = 3.0 * static_cast<double>(v.size());
  return v[v.size() / 2] / kChi3Median * std::sqrt(n3 / std::max(1.0, n3 - parameters));
}

std::vector<double> used_norms(const Prepared& prep, const std::vector<Eigen::Vector3d>& r) {
  std::vector<double> norms;
  for (size_t i = 0; i < r.size(); ++i)
    if (prep.used[i]) norms.push_back(r[i].norm());
  return norms;
}

// Principal standard deviations (deg) of the flange orientations about their chordal mean.
Eigen::Vector3d rotation_spread_deg(const std::vector<Capture>& captures) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const Capture& c : captures) sum += c.T_base_flange.linear();
  const Eigen::Matrix3d mean = detail::nearest_rotation(sum);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Capture& c : captures) {
    const Eigen::AngleAxisd d(c.T_base_flange.linear() * mean.transpose());
    const Eigen::Vector3d v = d.angle() * d.axis();
    scatter += v * v.transpose();
  }
  scatter /= static_cast<double>(captures.size());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  return eig.eigenvalues().reverse().cwiseMax(0.0).cwiseSqrt() * kDegPerRad;
}

std::string describe_direction(const Eigen::VectorXd& v) {
  const Eigen::Vector3d rot = v.head<3>(), trans = v.segment<3>(3);
  if (trans.norm() >= rot.norm()) {
    const Eigen::Vector3d d = trans.normalized();
    return fmt::format("translation of X along the flange direction ({:.2f}, {:.2f}, {:.2f})", d.x(), d.y(),
                       d.z());
  }
  const Eigen::Vector3d d = rot.normalized();
  return fmt::format("rotation of X about the flange axis ({:.2f}, {:.2f}, {:.2f})", d.x(), d.y(), d.z());
}

struct Conditioning {
  Observability observability;
  std::string weakest;  // the least determined direction, in words
};

Conditioning conditioning(const std::vector<Capture>& used, int targets, const Eigen::Isometry3d& X) {
  Conditioning out;
  Observability& o = out.observability;
  double sum_sq = 0.0;
  o.p_sensor_min = o.p_sensor_max = used.front().p_sensor;
  for (const Capture& c : used) {
    sum_sq += c.p_sensor.squaredNorm();
    o.p_sensor_min = o.p_sensor_min.cwiseMin(c.p_sensor);
    o.p_sensor_max = o.p_sensor_max.cwiseMax(c.p_sensor);
  }
  o.lever_arm_mm = std::max(std::sqrt(sum_sq / static_cast<double>(used.size())), 1.0);
  const Eigen::MatrixXd J = detail::jacobian(used, targets, X, o.lever_arm_mm);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeThinV);
  o.singular_values = svd.singularValues();
  const double smallest = o.singular_values(o.singular_values.size() - 1);
  o.condition_number =
      smallest > 0 ? o.singular_values(0) / smallest : std::numeric_limits<double>::infinity();
  o.rotation_spread_deg = rotation_spread_deg(used);
  out.weakest = describe_direction(svd.matrixV().col(svd.matrixV().cols() - 1));
  return out;
}

// Weight of a residual under the loss (rho'(s), s = |r|^2): the factor it carries in the normal equations.
double loss_weight(LossKind loss, double scale, double norm) {
  switch (loss) {
    case LossKind::squared:
      return 1.0;
    case LossKind::huber:
      return norm <= scale ? 1.0 : scale / norm;
    case LossKind::cauchy:
      return 1.0 / (1.0 + (norm * norm) / (scale * scale));
  }
  return 1.0;
}

// Covariance of (phi, t) from the weighted Gauss-Newton normal matrix, scaled by the residual variance of
// the inliers; the fixed points are marginalised out by taking the block of the full inverse. With the
// robot's model and every used capture's joints, the robot's kinematic error is in it too
// (report.kinematic).
Eigen::Matrix<double, 6, 6> covariance(const Prepared& prep, const std::vector<Eigen::Vector3d>& r,
                                       SolveReport& report, const SolveOptions& options) {
  const std::vector<Capture> used = prep.used_captures();
  Eigen::MatrixXd J = detail::jacobian(used, prep.targets, report.T_flange_sensor_rigid, 1.0);
  Eigen::VectorXd weights(used.size()), r_weighted(3 * used.size());
  std::vector<Joints> joints;
  double sum_sq = 0.0;
  int inliers = 0, row = 0;
  for (size_t i = 0; i < prep.all.size(); ++i) {
    if (!prep.used[i]) continue;
    weights(row) = loss_weight(options.loss, report.loss_scale_mm, r[i].norm());
    J.middleRows<3>(3 * row) *= std::sqrt(weights(row));
    r_weighted.segment<3>(3 * row) = std::sqrt(weights(row)) * r[i];
    if (prep.joints[i]) joints.push_back(*prep.joints[i]);
    if (!report.captures[i].outlier) {
      sum_sq += r[i].squaredNorm();
      ++inliers;
    }
    ++row;
  }
  if (options.robot && joints.size() == used.size() && J.rows() > J.cols()) {
    const detail::KinematicUncertainty k =
        detail::kinematic_uncertainty(used, joints, report.T_flange_sensor_rigid, J, r_weighted, weights,
                                      *options.robot, options.kinematic_prior);
    const auto translation_std = [](const Eigen::MatrixXd& C) {
      return std::sqrt(C.block<3, 3>(3, 3).trace());
    };
    report.kinematic = SolveReport::KinematicError{k.scale, k.kinematic_rms_mm, k.noise_rms_mm,
                                                   translation_std(k.kinematic_covariance),
                                                   translation_std(k.noise_covariance)};
    return (k.noise_covariance + k.kinematic_covariance).topLeftCorner<6, 6>();
  }
  const double dof = 3.0 * inliers - static_cast<double>(J.cols());
  const double variance = dof > 0 ? sum_sq / dof : std::numeric_limits<double>::quiet_NaN();
  const Eigen::MatrixXd information = J.transpose() * J;
  const Eigen::MatrixXd inverse = information.ldlt().solve(Eigen::MatrixXd::Identity(J.cols(), J.cols()));
  return variance * inverse.topLeftCorner<6, 6>();
}

struct Estimate {
  Eigen::Matrix4d T_flange_sensor;
  Eigen::Isometry3d rigid;
  std::vector<Eigen::Vector3d> fixed_points_base;
};

void add_observability_warnings(const SolveOptions& options, const Conditioning& c, SolveReport& report) {
  const Observability& o = c.observability;
  if (o.condition_number > options.warn_condition)
    report.warnings.push_back(
        fmt::format("X is weakly determined: condition number {:.0f} (above {:.0f}); the "
                    "weakest direction is {}",
                    o.condition_number, options.warn_condition, c.weakest));
  const Eigen::Vector3d range = o.p_sensor_max - o.p_sensor_min;
  for (int axis : {0, 2}) {
    if (range(axis) < options.warn_point_range_mm)
      report.warnings.push_back(
          fmt::format("the fixed point spans only {:.1f} mm along {}_L (below {:.0f} mm): "
                      "spread it over the laser plane to determine the rotation",
                      range(axis), axis == 0 ? 'x' : 'z', options.warn_point_range_mm));
  }
  if (o.rotation_spread_deg(1) < options.warn_rotation_spread_deg)
    report.warnings.push_back(
        fmt::format("the flange rotations are mostly about one axis (second principal "
                    "spread {:.2f} deg, below {:.1f}): add tilts about another axis",
                    o.rotation_spread_deg(1), options.warn_rotation_spread_deg));
}

// The residuals larger than the repeatability and the image explain: X is as good as the robot's
// geometry, not its repeatability (DESIGN.md 13). Without a model, the warning cannot be given.
void add_kinematic_warning(const SolveOptions& options, SolveReport& report) {
  if (!options.robot) return;
  if (!report.kinematic) {
    report.warnings.push_back(
        "captures without joints: the robot's kinematic error is not in X's uncertainty (record the joints "
        "with every pose, DESIGN.md 13)");
    return;
  }
  const SolveReport::KinematicError& k = *report.kinematic;
  if (k.kinematic_std_mm > k.noise_std_mm)
    report.warnings.push_back(fmt::format(
        "the robot's kinematic error dominates X's uncertainty: {:.3f} mm of it, the repeatability and the "
        "image {:.3f} mm (an arm erring {:.1f} times the prior; the residuals show {:.3f} mm of it, X "
        "absorbs the rest unseen); {}",
        k.kinematic_std_mm, k.noise_std_mm, k.scale, k.kinematic_rms_mm,
        options.robot_corrected ? "it is what the robot calibration left: a robot run with more views, or a "
                                  "second board at another place, would reduce it"
                                : "a robot calibration (ROBOT START, handeye robot-calib) would remove it"));
}

void add_std_warnings(const SolveOptions& options, SolveReport& report) {
  const double rot = report.std_rotation_deg.maxCoeff(), trans = report.std_translation_mm.maxCoeff();
  if (rot > options.warn_std_rotation_deg)
    report.warnings.push_back(fmt::format("rotation standard deviation {:.3f} deg exceeds {:.3f} deg", rot,
                                          options.warn_std_rotation_deg));
  if (trans > options.warn_std_translation_mm)
    report.warnings.push_back(fmt::format("translation standard deviation {:.3f} mm exceeds {:.3f} mm", trans,
                                          options.warn_std_translation_mm));
}

void flag_outliers(const Prepared& prep, const std::vector<Eigen::Vector3d>& r, SolveReport& report) {
  for (size_t i = 0; i < prep.all.size(); ++i) {
    CaptureResidual& c = report.captures[i];
    c.outlier = c.used && r[i].norm() > report.outlier_threshold_mm;
    if (c.outlier)
      report.warnings.push_back(
          fmt::format("capture '{}' has residual {:.3f} mm, above the outlier threshold "
                      "{:.3f} mm: check it, or exclude it by id",
                      c.id, r[i].norm(), report.outlier_threshold_mm));
  }
}

// Runs the chosen method; fills what only that method knows (termination, loss scale, paper warnings).
Result<Estimate> estimate(const Prepared& prep, const std::vector<Observation>& observations,
                          const SolveOptions& options, SolveReport& report) {
  const std::vector<Capture> used = prep.used_captures();
  if (options.method == SolveMethod::paper) {
    const detail::PaperSolution paper = detail::solve_paper(used, prep.targets);
    Estimate e;
    e.T_flange_sensor = paper.T_flange_sensor;
    e.rigid.setIdentity();
    e.rigid.linear() = detail::nearest_rotation(paper.T_flange_sensor.topLeftCorner<3, 3>());
    e.rigid.translation() = paper.T_flange_sensor.block<3, 1>(0, 3);
    e.fixed_points_base = detail::mean_points_base(used, prep.targets, paper.T_flange_sensor);
    if (paper.rank < 12)
      report.warnings.push_back(
          fmt::format("paper: its system (eq. 14) has rank {} of 12; r2 is not determined "
                      "and the minimum-norm solution is given",
                      paper.rank));
    const bool y_replaced = std::any_of(observations.begin(), observations.end(),
                                        [](const Observation& o) { return o.p_sensor.y() != kPaperY; });
    if (y_replaced) report.warnings.push_back("paper: y set to 0.0001 for every capture, as published");
    return e;
  }

  auto linear = detail::solve_linear(used, prep.targets);
  if (!linear) return std::unexpected(linear.error());
  Estimate e{linear->T_flange_sensor.matrix(), linear->T_flange_sensor, linear->fixed_points_base};
  if (options.method == SolveMethod::linear) return e;

  const std::vector<Eigen::Vector3d> r0 = residuals(prep, e.T_flange_sensor, e.fixed_points_base);
  const int parameters = 6 + 3 * prep.targets;
  report.loss_scale_mm =
      options.loss_scale_mm > 0
          ? options.loss_scale_mm
          : std::max(kChi3P99 * robust_sigma(used_norms(prep, r0), parameters), kMinScaleMm);
  const detail::RefineResult ml =
      detail::refine_ml(used, *linear, options.loss, report.loss_scale_mm, options.max_iterations);
  report.termination = ml.termination;
  if (!ml.converged)
    report.warnings.push_back("ml: the nonlinear solve did not converge (" + ml.termination + ")");
  return Estimate{ml.solution.T_flange_sensor.matrix(), ml.solution.T_flange_sensor,
                  ml.solution.fixed_points_base};
}

}  // namespace

std::string_view to_string(SolveMethod method) {
  return name_of(kMethodNames, method);
}
std::string_view to_string(LossKind loss) {
  return name_of(kLossNames, loss);
}
std::optional<SolveMethod> parse_solve_method(std::string_view text) {
  return value_of(kMethodNames, text);
}
std::optional<LossKind> parse_loss_kind(std::string_view text) {
  return value_of(kLossNames, text);
}

Result<void> SolveOptions::validate() const {
  if (!(loss_scale_mm >= 0.0))
    return fail(ErrorKind::invalid, "loss_scale_mm must be >= 0 (0 picks it from the data)");
  if (!(outlier_threshold_mm >= 0.0))
    return fail(ErrorKind::invalid, "outlier_threshold_mm must be >= 0 (0 picks it from the data)");
  if (max_iterations < 1) return fail(ErrorKind::invalid, "max_iterations must be >= 1");
  if (!(min_singular_ratio > 0.0 && min_singular_ratio < 1.0))
    return fail(ErrorKind::invalid, "min_singular_ratio must be in (0, 1)");
  return {};
}

int SolveReport::used_count() const {
  return static_cast<int>(
      std::count_if(captures.begin(), captures.end(), [](const auto& c) { return c.used; }));
}

double repeatability_K(const std::vector<Observation>& observations, const Eigen::Matrix4d& T_flange_sensor) {
  int targets = 0;
  std::vector<Capture> captures;
  for (const Observation& o : observations) {
    captures.push_back({o.pose.to_isometry(), o.p_sensor, o.target});
    targets = std::max(targets, o.target + 1);
  }
  return detail::repeatability_K(captures, targets, T_flange_sensor);
}

Result<SolveReport> solve(const std::vector<Observation>& observations, const SolveOptions& options) {
  if (auto valid = options.validate(); !valid) return std::unexpected(valid.error());
  auto prep = prepare(observations, options);
  if (!prep) return std::unexpected(prep.error());

  SolveReport report;
  report.method = options.method;
  auto e = estimate(*prep, observations, options, report);
  if (!e) return std::unexpected(e.error());

  const std::vector<Capture> used = prep->used_captures();
  const Conditioning cond = conditioning(used, prep->targets, e->rigid);
  const Eigen::VectorXd& sv = cond.observability.singular_values;
  if (sv(sv.size() - 1) < options.min_singular_ratio * sv(0))
    return fail(
        ErrorKind::invalid,
        fmt::format("the captures do not determine X: {} is free (singular value ratio {:.1e}); the "
                    "poses need rotations about two axes and the fixed point spread over the laser plane",
                    cond.weakest, sv(sv.size() - 1) / sv(0)));

  report.T_flange_sensor = e->T_flange_sensor;
  report.T_flange_sensor_rigid = e->rigid;
  report.tool = EpsonPose::from_isometry(e->rigid);
  const Eigen::Matrix3d M = e->T_flange_sensor.topLeftCorner<3, 3>();
  report.orthonormality_error = (M.transpose() * M - Eigen::Matrix3d::Identity()).norm();
  report.fixed_points_base = e->fixed_points_base;
  report.observability = cond.observability;

  const std::vector<Eigen::Vector3d> r = residuals(*prep, e->T_flange_sensor, e->fixed_points_base);
  const std::vector<double> norms = used_norms(*prep, r);
  double sum_sq = 0.0;
  for (double v : norms) sum_sq += v * v;
  report.rms_mm = std::sqrt(sum_sq / static_cast<double>(norms.size()));
  for (size_t i = 0; i < observations.size(); ++i)
    report.captures.push_back(
        {observations[i].id, observations[i].target, prep->used[i], false, prep->all[i].p_sensor, r[i]});
  report.K_mm = detail::repeatability_K(used, prep->targets, e->T_flange_sensor);

  report.outlier_threshold_mm =
      options.outlier_threshold_mm > 0
          ? options.outlier_threshold_mm
          : std::max(kOutlierSigmas * robust_sigma(norms, 6 + 3 * prep->targets), kMinScaleMm);
  flag_outliers(*prep, r, report);
  add_observability_warnings(options, cond, report);
  if (options.method == SolveMethod::ml) {
    report.covariance = covariance(*prep, r, report, options);
    report.std_rotation_deg = report.covariance.diagonal().head<3>().cwiseSqrt() * kDegPerRad;
    report.std_translation_mm = report.covariance.diagonal().tail<3>().cwiseSqrt();
    add_std_warnings(options, report);
    add_kinematic_warning(options, report);
  }
  if (report.orthonormality_error > 1e-6)
    report.warnings.push_back(
        fmt::format("the matrix is not a rotation (|R^T R - I| = {:.3f}); tool and "
                    "quaternion are its nearest rotation",
                    report.orthonormality_error));
  return report;
}

}  // namespace handeye
