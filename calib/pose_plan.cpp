#include "calib/pose_plan.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace handeye {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

// The radical inverse of i in the given base: a low-discrepancy sequence in [0, 1), so that any number of
// poses covers the ranges evenly and the plan is the same every time.
double halton(int i, int base) {
  double f = 1.0, r = 0.0;
  for (int n = i + 1; n > 0; n /= base) {
    f /= base;
    r += f * (n % base);
  }
  return r;
}

bool circle_in_view(const SensorModel& sensor, const Eigen::Isometry3d& T_camera_target,
                    const TargetSpec& target) {
  const double margin = 0.03 * sensor.image_width;
  for (int k = 0; k < 36; ++k) {
    const double a = k * 10.0 * kRad, r = 1.15 * target.radius_mm();
    const auto px = sensor.project(T_camera_target * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.0));
    if (!px || px->x() < margin || px->y() < margin || px->x() > sensor.image_width - margin ||
        px->y() > sensor.image_height - margin)
      return false;
  }
  return true;
}

// Pose i of the plan's sequence: the point's x_L and z_L over the ranges, and the two tilts.
struct PoseSample {
  Eigen::Vector3d p;
  double alpha, beta;
};
PoseSample sample_pose(int i, const PosePlanOptions& o) {
  return {Eigen::Vector3d(o.x_half_range_mm * (2.0 * halton(i, 2) - 1.0), 0.0,
                          o.z_min_mm + (o.z_max_mm - o.z_min_mm) * halton(i, 3)),
          o.max_tilt_deg * (2.0 * halton(i, 5) - 1.0) * kRad,
          o.max_tilt_deg * (2.0 * halton(i, 7) - 1.0) * kRad};
}

}  // namespace

Result<void> PosePlanOptions::validate() const {
  if (poses < 4 || poses > 1000) return fail(ErrorKind::invalid, "pose plan: poses must be in [4, 1000]");
  if (!(x_half_range_mm >= 0.0)) return fail(ErrorKind::invalid, "pose plan: x_half_range_mm must be >= 0");
  if (!(z_min_mm > 0.0 && z_max_mm >= z_min_mm))
    return fail(ErrorKind::invalid, "pose plan: need 0 < z_min_mm <= z_max_mm");
  if (!(max_tilt_deg >= 0.0 && max_tilt_deg <= 45.0))
    return fail(ErrorKind::invalid, "pose plan: max_tilt_deg must be in [0, 45]");
  if (!(std::abs(guide_offset_deg) < 90.0))
    return fail(ErrorKind::invalid, "pose plan: guide_offset_deg must be in (-90, 90)");
  if (first < 0 || first > 100000) return fail(ErrorKind::invalid, "pose plan: first must be in [0, 100000]");
  return {};
}

Result<void> check_move(const EpsonPose& move, const EpsonPose& taught,
                        const Eigen::Isometry3d& T_flange_sensor, const MoveLimits& limits,
                        std::string_view taught_key) {
  const std::array six{move.x_mm, move.y_mm, move.z_mm, move.u_deg, move.v_deg, move.w_deg};
  const std::string pose = fmt::format("({:.1f})", fmt::join(six, ", "));
  if (!std::ranges::all_of(six, [](double v) { return std::isfinite(v); }))
    return fail(ErrorKind::refused,
                fmt::format("move to {} refused: a pose is six finite numbers (X, Y, Z, U, V, W)", pose));
  const Eigen::Isometry3d T_move = move.to_isometry() * T_flange_sensor;
  const Eigen::Isometry3d T_taught = taught.to_isometry() * T_flange_sensor;
  const auto refused = [&](std::string_view what, double value, std::string_view unit, std::string_view key,
                           double limit) {
    return fail(ErrorKind::refused,
                fmt::format("move to {} refused: {} {:.0f} {} from where {} puts it (limit {} = {:.0f}): is "
                            "the target's configured pose right?",
                            pose, what, value, unit, taught_key, key, limit));
  };
  // Vectors, not expressions: translation() of a temporary product would outlive it.
  const Eigen::Vector3d sensor_move = T_move.translation(), sensor_taught = T_taught.translation();
  const double sensor_mm = (sensor_move - sensor_taught).norm();
  if (!(sensor_mm <= limits.sensor_mm))
    return refused("the sensor would be", sensor_mm, "mm", "plan.max_approach_mm", limits.sensor_mm);
  const Eigen::Vector3d flange_move = move.to_isometry().translation(),
                        flange_taught = taught.to_isometry().translation();
  const double flange_mm = (flange_move - flange_taught).norm();
  if (!(flange_mm <= limits.flange_mm))
    return refused("the flange would be", flange_mm, "mm", "plan.max_flange_mm", limits.flange_mm);
  const double cos_tilt = std::clamp(T_move.linear().col(2).dot(T_taught.linear().col(2)), -1.0, 1.0);
  const double tilt_deg = std::acos(cos_tilt) * 180.0 / M_PI;
  if (!(tilt_deg <= limits.tilt_deg))
    return refused("the sensor would look", tilt_deg, "deg away", "plan.max_tilt_change_deg",
                   limits.tilt_deg);
  return {};
}

Eigen::Isometry3d pose_for(const Eigen::Isometry3d& T_base_target, const Eigen::Isometry3d& T_flange_sensor,
                           const Eigen::Vector3d& p_sensor, double phi, double alpha, double beta) {
  // Sensor axes in the target frame: x_L along the line, z_L down the normal (into the plate).
  const Eigen::Vector3d x(std::cos(phi), std::sin(phi), 0.0), z(0.0, 0.0, -1.0);
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  R = R * Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(beta, Eigen::Vector3d::UnitY());
  Eigen::Isometry3d T_target_sensor = Eigen::Isometry3d::Identity();
  T_target_sensor.linear() = R;
  T_target_sensor.translation() = -R * p_sensor;  // the centre (target origin) lands at p_sensor
  return T_base_target * T_target_sensor * T_flange_sensor.inverse();
}

std::vector<PlannedPose> plan_poses(const Eigen::Isometry3d& T_base_target,
                                    const Eigen::Isometry3d& T_flange_sensor, const TargetSpec& target,
                                    const PosePlanOptions& o, const SensorModel* sensor) {
  std::vector<PlannedPose> plan;
  for (int i = o.first; i < o.first + o.poses; ++i) {
    const int line = i % std::max(1, target.guide_lines);
    const double phi = (line * 180.0 / std::max(1, target.guide_lines) + o.guide_offset_deg) * kRad;
    auto [p, alpha, beta] = sample_pose(i, o);
    const Eigen::Vector3d middle(0.0, 0.0, 0.5 * (o.z_min_mm + o.z_max_mm));
    Eigen::Isometry3d T = pose_for(T_base_target, T_flange_sensor, p, phi, alpha, beta);
    for (int shrink = 0; sensor && shrink < 12; ++shrink) {
      const Eigen::Isometry3d T_camera_target =
          sensor->T_camera_laser * (T * T_flange_sensor).inverse() * T_base_target;
      if (circle_in_view(*sensor, T_camera_target, target)) break;
      p = middle + 0.85 * (p - middle);
      alpha *= 0.85;
      beta *= 0.85;
      T = pose_for(T_base_target, T_flange_sensor, p, phi, alpha, beta);
    }
    plan.push_back({EpsonPose::from_isometry(T), p, phi / kRad});
  }
  return plan;
}

std::vector<PlannedPose> plan_sphere_poses(const Eigen::Isometry3d& T_base_sphere,
                                           const Eigen::Isometry3d& T_flange_sensor, const SphereSpec& sphere,
                                           const PosePlanOptions& o, const SensorModel& sensor,
                                           double min_ratio, double max_ratio) {
  const double beyond = sensor.T_camera_laser.inverse().translation().y() > 0.0 ? -1.0 : 1.0;
  std::vector<PlannedPose> plan;
  for (int i = o.first; i < o.first + o.poses; ++i) {
    auto [p, alpha, beta] = sample_pose(i, o);
    const double ratio = min_ratio + (max_ratio - min_ratio) * halton(i, 11);
    p.y() = beyond * sphere.radius_mm() * std::sqrt(1.0 - ratio * ratio);
    const double phi = (2.0 * halton(i, 13) - 1.0) * std::numbers::pi / 2.0;
    const Eigen::Isometry3d T = pose_for(T_base_sphere, T_flange_sensor, p, phi, alpha, beta);
    plan.push_back({EpsonPose::from_isometry(T), p, phi / kRad});
  }
  return plan;
}

Result<void> GaugePlanOptions::validate() const {
  if (rounds < 1 || rounds > 100) return fail(ErrorKind::invalid, "gauge plan: rounds must be in [1, 100]");
  if (!(z_min_mm > 0.0 && z_max_mm >= z_min_mm))
    return fail(ErrorKind::invalid, "gauge plan: need 0 < z_min_mm <= z_max_mm");
  if (!(max_turn_deg >= 0.0 && max_turn_deg <= 45.0 && max_tilt_deg >= 0.0 && max_tilt_deg <= 30.0))
    return fail(ErrorKind::invalid, "gauge plan: max_turn_deg must be in [0, 45], max_tilt_deg in [0, 30]");
  if (first < 0 || first > 100000)
    return fail(ErrorKind::invalid, "gauge plan: first must be in [0, 100000]");
  return {};
}

std::vector<PlannedPose> plan_gauge_poses(const Eigen::Isometry3d& T_base_gauge,
                                          const Eigen::Isometry3d& T_flange_sensor, const SawtoothSpec& gauge,
                                          const GaugePlanOptions& o) {
  std::vector<PlannedPose> plan;
  for (int round = 0; round < o.rounds; ++round) {
    for (int k = 0; k < gauge.crests; ++k) {
      const int i = o.first + round * gauge.crests + k;
      const Eigen::Vector3d p(0.0, 0.0, o.z_min_mm + (o.z_max_mm - o.z_min_mm) * halton(i, 3));
      const double phi = o.max_turn_deg * (2.0 * halton(i, 2) - 1.0) * kRad;
      const double alpha = o.max_tilt_deg * (2.0 * halton(i, 5) - 1.0) * kRad;
      const double beta = o.max_tilt_deg * (2.0 * halton(i, 7) - 1.0) * kRad;
      // Each round crosses the gauge at its own place along the crests (the first through the middle,
      // then within a third of their length either way), so that a crest's points make a line.
      const double along = gauge.width_mm / 3.0 * (2.0 * halton(round, 2) - 1.0);
      const Eigen::Isometry3d T_base_crest =
          T_base_gauge * Eigen::Translation3d(gauge.crest_x(k), along, 0.0);
      const Eigen::Isometry3d T = pose_for(T_base_crest, T_flange_sensor, p, phi, alpha, beta);
      plan.push_back({EpsonPose::from_isometry(T), p, phi / kRad});
    }
  }
  return plan;
}

Result<void> BoardPlanOptions::validate() const {
  if (poses < 3 || poses > 500)
    return fail(ErrorKind::invalid, fmt::format("board plan poses must be 3..500, got {}", poses));
  if (!(z_min_mm > 0.0 && z_max_mm >= z_min_mm))
    return fail(ErrorKind::invalid, "board plan needs 0 < z_min_mm <= z_max_mm");
  if (!(x_half_range_mm >= 0.0 && y_half_range_mm >= 0.0 && max_tilt_deg >= 0.0 && max_tilt_deg < 80.0 &&
        edge_margin_px >= 0.0))
    return fail(ErrorKind::invalid, "board plan ranges must be >= 0 (tilt under 80 deg)");
  return {};
}

namespace {

// Element k of the van der Corput sequence in base b: the Halton sequence's coordinates, in [0, 1).
double radical_inverse(int k, int b) {
  double f = 1.0, r = 0.0;
  for (int i = k; i > 0; i /= b) {
    f /= b;
    r += f * (i % b);
  }
  return r;
}

bool board_in_image(const Eigen::Isometry3d& T_camera_board, const ChessboardSpec& board,
                    const SensorModel& sensor, double margin) {
  for (const Eigen::Vector3d& c : board.corners()) {
    const auto px = sensor.project(T_camera_board * c);
    if (!px || px->x() < margin || px->y() < margin || px->x() > sensor.image_width - 1 - margin ||
        px->y() > sensor.image_height - 1 - margin)
      return false;
  }
  return true;
}

}  // namespace

std::vector<PlannedPose> plan_board_poses(const Eigen::Isometry3d& T_base_board,
                                          const Eigen::Isometry3d& T_flange_sensor,
                                          const ChessboardSpec& board, const BoardPlanOptions& o,
                                          const SensorModel& sensor) {
  // The board faces the camera (its z against the optical axis), then turns about its normal and tilts:
  // a camera calibration wants views within some 30 deg of face-on, not the laser's 35 deg beside it.
  const Eigen::Vector3d z = -(sensor.T_camera_laser.inverse().linear().col(2));
  const Eigen::Vector3d x = (Eigen::Vector3d::UnitX() - z.x() * z).normalized();
  Eigen::Matrix3d facing;
  facing << x, z.cross(x), z;
  std::vector<PlannedPose> plan;
  const double tilt = o.max_tilt_deg * std::numbers::pi / 180.0;
  for (int k = 1; static_cast<int>(plan.size()) < o.poses && k <= 50 * o.poses; ++k) {
    const Eigen::Vector3d p((2.0 * radical_inverse(k, 2) - 1.0) * o.x_half_range_mm,
                            (2.0 * radical_inverse(k, 3) - 1.0) * o.y_half_range_mm,
                            o.z_min_mm + radical_inverse(k, 5) * (o.z_max_mm - o.z_min_mm));
    const double phi = (2.0 * radical_inverse(k, 7) - 1.0) * std::numbers::pi / 2.0;
    const double alpha = (2.0 * radical_inverse(k, 11) - 1.0) * tilt;
    const double beta = (2.0 * radical_inverse(k, 13) - 1.0) * tilt;
    Eigen::Isometry3d T_sensor_board = Eigen::Isometry3d::Identity();
    T_sensor_board.linear() = facing * Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()) *
                              Eigen::AngleAxisd(beta, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitZ());
    T_sensor_board.translation() = p;
    if (!board_in_image(sensor.T_camera_laser * T_sensor_board, board, sensor, o.edge_margin_px)) continue;
    const Eigen::Isometry3d T = T_base_board * T_sensor_board.inverse() * T_flange_sensor.inverse();
    plan.push_back({EpsonPose::from_isometry(T), p, phi * 180.0 / std::numbers::pi});
  }
  return plan;
}

}  // namespace handeye
