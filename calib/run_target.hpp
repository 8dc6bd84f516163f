#pragma once
// A run's target: what a run plans, what one capture measures, and whether to take it again. The seam
// between the run engine (daemon/run_engine, which moves the robot and records) and the method: the
// planar circle target and the sensor calibration's chessboard; sphere and sawtooth gauge are further
// implementations.
// Pure: images in, measurements and poses out.

#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "calib/capture.hpp"
#include "calib/chessboard.hpp"
#include "calib/dataset.hpp"
#include "calib/epson_pose.hpp"
#include "calib/pose_plan.hpp"
#include "calib/run_policy.hpp"

namespace handeye {

class RunTarget {
 public:
  virtual ~RunTarget() = default;
  // The flange poses of an automatic run, in order; poses <= 0: the configured number.
  virtual std::vector<EpsonPose> plan(int poses) const = 0;
  // One capture: laser-on and laser-off image at one pose.
  virtual CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const = 0;
  // Where to take the capture made at `flange` again (attempt: retakes made so far), or nothing: keep it.
  virtual std::optional<EpsonPose> retake(const EpsonPose& flange, const CaptureMeasurement& m,
                                          int attempt) const = 0;
  // The index a run of this target starts with (its target, no captures).
  virtual Dataset dataset() const = 0;
};

// The planar single-circle target (Wu et al. 2023): the plan of calib/pose_plan around the target's pose,
// the capture pipeline of calib/capture, and re-centring when the laser misses the centre.
struct CircleTargetSetup {
  SensorModel sensor;
  TargetSpec target;
  CaptureOptions capture;
  PosePlanOptions plan;
  Eigen::Isometry3d T_base_target = Eigen::Isometry3d::Identity();
  RecentreOptions recentre;  // its nominal_X also places the plan
};

class CircleTarget final : public RunTarget {
 public:
  explicit CircleTarget(CircleTargetSetup setup);
  std::vector<EpsonPose> plan(int poses) const override;
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  std::optional<EpsonPose> retake(const EpsonPose& flange, const CaptureMeasurement& m,
                                  int attempt) const override;
  Dataset dataset() const override;

 private:
  CircleTargetSetup setup_;
  CapturePipeline pipeline_;
};

// The chessboard of the sensor calibration (DESIGN.md 9): the plan of plan_board_poses around the board's
// pose under the nominal X and sensor, and a view accepted when its board is found whole (the circle
// measurement's other fields do not apply: NaN). No retake: a view without the board is left out by the
// calibration, with the reason.
struct ChessboardTargetSetup {
  SensorModel sensor;  // nominal: only the plan's in-image test uses it
  ChessboardSpec board;
  BoardPlanOptions plan;
  Eigen::Isometry3d T_base_board = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d nominal_X = Eigen::Isometry3d::Identity();
};

class ChessboardTarget final : public RunTarget {
 public:
  explicit ChessboardTarget(ChessboardTargetSetup setup) : setup_(std::move(setup)) {}
  std::vector<EpsonPose> plan(int poses) const override;
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  std::optional<EpsonPose> retake(const EpsonPose&, const CaptureMeasurement&, int) const override {
    return std::nullopt;
  }
  Dataset dataset() const override;

 private:
  ChessboardTargetSetup setup_;
};

}  // namespace handeye
