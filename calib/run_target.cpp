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

}  // namespace handeye
