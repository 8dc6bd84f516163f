#include "calib/run_target.hpp"

namespace handeye {

CircleTarget::CircleTarget(CircleTargetSetup setup)
    : setup_(std::move(setup)), pipeline_(setup_.sensor, setup_.target, setup_.capture) {}

std::vector<EpsonPose> CircleTarget::plan(int poses) const {
  PosePlanOptions options = setup_.plan;
  if (poses > 0) options.poses = poses;
  std::vector<EpsonPose> flange;
  for (const PlannedPose& p :
       plan_poses(setup_.T_base_target, setup_.recentre.nominal_X, setup_.target, options, &setup_.sensor))
    flange.push_back(p.flange);
  return flange;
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

std::vector<EpsonPose> ChessboardTarget::plan(int poses) const {
  BoardPlanOptions options = setup_.plan;
  if (poses > 0) options.poses = poses;
  std::vector<EpsonPose> flange;
  for (const PlannedPose& p :
       plan_board_poses(setup_.T_base_board, setup_.nominal_X, setup_.board, options, setup_.sensor))
    flange.push_back(p.flange);
  return flange;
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

}  // namespace handeye
