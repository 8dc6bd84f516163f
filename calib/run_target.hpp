#pragma once
// A run's target: what a run plans, what one capture measures, and whether to take it again. The seam
// between the run engine (daemon/run_engine, which moves the robot and records) and the method: the
// planar circle target, the sphere of the paper's baseline, the sawtooth gauge it measures, and the
// sensor calibration's chessboard.
// Pure: images in, measurements and poses out.

#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/capture.hpp"
#include "calib/chessboard.hpp"
#include "calib/dataset.hpp"
#include "calib/pose_plan.hpp"
#include "calib/run_policy.hpp"
#include "calib/sawtooth.hpp"
#include "calib/sphere.hpp"
#include "core/epson_pose.hpp"

namespace handeye {

// What measures the fixed point of a dataset's captures, chosen by its target: the circle's pipeline or
// the sphere's. The one place a recorded run picks its measurement (a re-solve, `handeye solve`, the
// daemon's evaluation); a chessboard or gauge dataset, which has no fixed point, is an error naming
// `where` and what measures it instead.
Result<std::unique_ptr<FixedPointPipeline>> fixed_point_pipeline(const SensorModel& sensor,
                                                                 const Dataset& index,
                                                                 const CaptureOptions& options,
                                                                 const std::string& where);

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
  // Which board a capture made at `planned` shows, for a target of two boards (the capture's "board",
  // DESIGN.md 13); nothing: the target is one.
  virtual std::optional<int> board_of(const EpsonPose& /*planned*/) const { return std::nullopt; }
};

// A target whose captures are never taken again: a capture it cannot use is left out with the reason.
class TargetWithoutRetakes : public RunTarget {
 public:
  std::optional<EpsonPose> retake(const EpsonPose&, const CaptureMeasurement&, int) const final {
    return std::nullopt;
  }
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

// The standard sphere of the paper's baseline (DESIGN.md 10): plan_sphere_poses around the sphere's pose
// under the nominal X, the arc pipeline of calib/sphere. No retake: the plan already keeps r/R in its
// band, and a capture without a good arc is left out with the reason.
struct SphereTargetSetup {
  SensorModel sensor;
  SphereSpec sphere;
  CaptureOptions capture;
  PosePlanOptions plan;  // the circle plan's ranges and tilts
  double min_ratio = 0.6, max_ratio = 0.92;
  Eigen::Isometry3d T_base_sphere = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d nominal_X = Eigen::Isometry3d::Identity();
};

class SphereTarget final : public TargetWithoutRetakes {
 public:
  explicit SphereTarget(SphereTargetSetup setup);
  std::vector<EpsonPose> plan(int poses) const override;
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  Dataset dataset() const override;

 private:
  SphereTargetSetup setup_;
  SpherePipeline pipeline_;
};

// The sawtooth gauge (DESIGN.md 10): rounds of one pose per crest (plan_gauge_poses), a capture accepted
// when its profile has a crest at x_L = 0 (p_sensor is that crest). No retake.
struct GaugeTargetSetup {
  SensorModel sensor;
  SawtoothSpec gauge;
  SawtoothOptions options;
  GaugePlanOptions plan;
  Eigen::Isometry3d T_base_gauge = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d nominal_X = Eigen::Isometry3d::Identity();
};

class GaugeTarget final : public TargetWithoutRetakes {
 public:
  explicit GaugeTarget(GaugeTargetSetup setup);
  // poses > 0: that many poses / crests rounds (at least one).
  std::vector<EpsonPose> plan(int poses) const override;
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  Dataset dataset() const override;

 private:
  GaugeTargetSetup setup_;
  SawtoothPipeline pipeline_;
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

class ChessboardTarget final : public TargetWithoutRetakes {
 public:
  explicit ChessboardTarget(ChessboardTargetSetup setup) : setup_(std::move(setup)) {}
  std::vector<EpsonPose> plan(int poses) const override;
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  Dataset dataset() const override;

 private:
  ChessboardTargetSetup setup_;
};

// The chessboards of a robot run (DESIGN.md 13): the sensor calibration's plan at each board's place, the
// poses shared between them, so that the joints spread over distances, tilts and turns of J4 and J6 at one
// or two places of the workspace. The index names the sensor model (the run's, which the robot calibration
// uses) and the views are the chessboard's; a view's board is the one nearest where its pose puts the
// sensor (under the nominal X: the plan keeps the sensor within 105 mm of its board).
// Board b's share of `poses` views over `boards` boards: the first boards get the odd ones.
int board_share(int poses, int boards, int b);

class RobotTarget final : public TargetWithoutRetakes {
 public:
  explicit RobotTarget(std::vector<ChessboardTargetSetup> boards);  // one or two
  // poses > 0: that many in all (the first board gets the odd one); else each board's configured number.
  std::vector<EpsonPose> plan(int poses) const override;
  CaptureMeasurement measure(const cv::Mat& laser_on, const cv::Mat& laser_off) const override;
  Dataset dataset() const override;
  std::optional<int> board_of(const EpsonPose& planned) const override;

 private:
  std::vector<ChessboardTargetSetup> setups_;
  std::vector<ChessboardTarget> boards_;
};

}  // namespace handeye
