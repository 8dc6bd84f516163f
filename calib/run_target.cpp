#include "calib/run_target.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>

namespace handeye {
namespace {

std::vector<EpsonPose> flanges_of(const std::vector<PlannedPose>& plan) {
  std::vector<EpsonPose> flange;
  for (const PlannedPose& p : plan) flange.push_back(p.flange);
  return flange;
}

}  // namespace

Result<std::unique_ptr<FixedPointPipeline>> fixed_point_pipeline(const SensorModel& sensor,
                                                                 const Dataset& index,
                                                                 const CaptureOptions& options,
                                                                 const std::string& where) {
  switch (index.kind()) {
    case TargetKind::circle:
      return std::make_unique<CapturePipeline>(sensor, index.target, options);
    case TargetKind::sphere:
      return std::make_unique<SpherePipeline>(sensor, *index.sphere, options);
    case TargetKind::chessboard:
      return fail(ErrorKind::invalid,
                  fmt::format("{}: a chessboard dataset is a sensor calibration's (handeye sensor-calib), "
                              "not a hand-eye run's",
                              where));
    case TargetKind::sawtooth:
      return fail(
          ErrorKind::invalid,
          fmt::format("{}: a sawtooth gauge has no fixed point: it is measured (handeye measure)", where));
  }
  return fail(ErrorKind::invalid, fmt::format("{}: a target without a fixed point", where));
}

CircleTarget::CircleTarget(CircleTargetSetup setup)
    : setup_(std::move(setup)), pipeline_(setup_.sensor, setup_.target, setup_.capture) {}

std::vector<EpsonPose> CircleTarget::plan(int poses) const {
  PosePlanOptions options = setup_.plan;
  if (poses > 0) options.poses = poses;
  return flanges_of(
      plan_poses(setup_.T_base_target, setup_.recentre.nominal_X, setup_.target, options, &setup_.sensor));
}

CaptureMeasurement CircleTarget::measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const {
  return pipeline_.measure(laser_on, laser_off);
}

std::optional<EpsonPose> CircleTarget::retake(const EpsonPose& flange, const CaptureMeasurement& m,
                                              int attempt) const {
  return recentred_pose(flange, m, attempt, setup_.recentre);
}

Dataset CircleTarget::dataset() const {
  Dataset d;
  d.target = setup_.target;
  return d;
}

SphereTarget::SphereTarget(SphereTargetSetup setup)
    : setup_(std::move(setup)), pipeline_(setup_.sensor, setup_.sphere, setup_.capture) {}

std::vector<EpsonPose> SphereTarget::plan(int poses) const {
  PosePlanOptions options = setup_.plan;
  if (poses > 0) options.poses = poses;
  return flanges_of(plan_sphere_poses(setup_.T_base_sphere, setup_.nominal_X, setup_.sphere, options,
                                      setup_.sensor, setup_.min_ratio, setup_.max_ratio));
}

CaptureMeasurement SphereTarget::measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const {
  return pipeline_.measure(laser_on, laser_off);
}

Dataset SphereTarget::dataset() const {
  Dataset d;
  d.sphere = setup_.sphere;
  return d;
}

GaugeTarget::GaugeTarget(GaugeTargetSetup setup)
    : setup_(std::move(setup)), pipeline_(setup_.sensor, setup_.gauge, setup_.options) {}

std::vector<EpsonPose> GaugeTarget::plan(int poses) const {
  GaugePlanOptions options = setup_.plan;
  if (poses > 0) options.rounds = std::max(1, poses / setup_.gauge.crests);
  return flanges_of(plan_gauge_poses(setup_.T_base_gauge, setup_.nominal_X, setup_.gauge, options));
}

CaptureMeasurement GaugeTarget::measure(const cv::Mat& laser_on, const cv::Mat&) const {
  const CrestMeasurement crest = pipeline_.measure(laser_on);
  CaptureMeasurement m;
  m.stripe_points = static_cast<int>(crest.profile.size());
  m.p_sensor = crest.p_sensor;
  switch (crest.rejection) {
    case CrestRejection::none:
      break;
    case CrestRejection::bad_image:
      return m.reject(Rejection::bad_image, crest.reason);
    case CrestRejection::few_points:
      return m.reject(Rejection::few_stripe_points, crest.reason);
    case CrestRejection::no_crest:
      return m.reject(Rejection::no_crest, crest.reason);
    case CrestRejection::poor_flank_fit:
      return m.reject(Rejection::poor_flank_fit, crest.reason);
  }
  return m;
}

Dataset GaugeTarget::dataset() const {
  Dataset d;
  d.sawtooth = setup_.gauge;
  return d;
}

std::vector<EpsonPose> ChessboardTarget::plan(int poses) const {
  BoardPlanOptions options = setup_.plan;
  if (poses > 0) options.poses = poses;
  return flanges_of(
      plan_board_poses(setup_.T_base_board, setup_.nominal_X, setup_.board, options, setup_.sensor));
}

CaptureMeasurement ChessboardTarget::measure(const cv::Mat&, const cv::Mat& laser_off) const {
  CaptureMeasurement m;
  const ChessboardDetection found = detect_chessboard(laser_off, setup_.board);
  if (!found.found()) m.reject(Rejection::no_board, found.reason);
  return m;
}

// The sensor model is what the run makes: the index names none (DESIGN.md 9).
Dataset ChessboardTarget::dataset() const {
  Dataset d;
  d.sensor.clear();
  d.chessboard = setup_.board;
  return d;
}

int board_share(int poses, int boards, int b) {
  return poses / boards + (b < poses % boards ? 1 : 0);
}

RobotTarget::RobotTarget(std::vector<ChessboardTargetSetup> boards) : setups_(std::move(boards)) {
  assert(!setups_.empty() && setups_.size() <= 2);
  for (const ChessboardTargetSetup& s : setups_) boards_.emplace_back(s);
}

std::vector<EpsonPose> RobotTarget::plan(int poses) const {
  std::vector<EpsonPose> plan;
  const int n = static_cast<int>(boards_.size());
  for (int b = 0; b < n; ++b) {
    const int share = poses > 0 ? std::max(1, board_share(poses, n, b)) : 0;
    std::vector<EpsonPose> of_board = boards_[b].plan(share);
    plan.insert(plan.end(), of_board.begin(), of_board.end());
  }
  return plan;
}

CaptureMeasurement RobotTarget::measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const {
  return boards_.front().measure(laser_on, laser_off);
}

Dataset RobotTarget::dataset() const {
  Dataset d = boards_.front().dataset();
  d.sensor = Dataset{}.sensor;  // the run's model: the calibration's camera and laser plane
  return d;
}

std::optional<int> RobotTarget::board_of(const EpsonPose& planned) const {
  if (boards_.size() == 1) return std::nullopt;
  const auto distance = [&](const ChessboardTargetSetup& s) {
    return ((planned.to_isometry() * s.nominal_X).translation() - s.T_base_board.translation()).norm();
  };
  return distance(setups_[0]) <= distance(setups_[1]) ? 1 : 2;
}

}  // namespace handeye
