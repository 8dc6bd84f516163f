#pragma once
// Calibration pose plan: flange poses at which the laser line crosses the circle centre, chosen so that
// the data determine X (DESIGN.md section 3): the centre spread over the laser plane (x_L, z_L), the laser
// line turned about the target normal through the guide-line directions, and tilts about two axes.
//
// Each pose is built in the target frame: the laser line runs at angle phi in the plate through the
// centre; the sensor looks down the plate normal, tilted by alpha about the line and by beta about the
// laser-plane normal (both keep the line where it is), and placed so that the centre is at p_L.

#include <Eigen/Geometry>
#include <optional>
#include <string_view>
#include <vector>

#include "calib/chessboard.hpp"
#include "calib/sensor_model.hpp"
#include "calib/target.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"

namespace handeye {

struct PosePlanOptions {
  int poses = 18;
  double x_half_range_mm = 20.0;  // x_L of the centre within [-h, h]
  double z_min_mm = 55.0;         // z_L of the centre within [z_min, z_max]
  double z_max_mm = 105.0;
  double max_tilt_deg = 15.0;      // |alpha|, |beta| at most this
  double guide_offset_deg = 10.0;  // laser line this far from guide line k (0: on the line)
  // The first pose's index in the low-discrepancy sequence: a verification plan starts past the
  // calibration's (say at 100), so that its poses are new ones.
  int first = 0;

  Result<void> validate() const;
};

// How far a move may take the robot from the taught pose of the target in use (check_move).
struct MoveLimits {
  // The sensor (under the nominal T_flange_sensor) from where the taught pose puts it (plan.max_approach_mm).
  double sensor_mm = 250.0;
  // The flange from the taught pose's flange (plan.max_flange_mm): a plan turns the sensor about the
  // target, and a long tool swings the flange by more than the sensor moves (330 mm from flange to sensor:
  // up to 460 mm in the sensor calibration's plan), so this is the looser of the two.
  double flange_mm = 600.0;
  // The sensor's viewing direction (z_L) from the taught pose's (plan.max_tilt_change_deg): the plans tilt
  // it by tens of degrees and turn it about itself freely; a pose turned over would drive the arm through
  // the target or the table.
  double tilt_deg = 90.0;
};

// Every move a run sends, planned or re-centred: six finite numbers, and within `limits` of the taught
// pose of the target in use: a target pose configured far off, a resumed plan made with another X, or a
// NaN in it, must not take the robot across the cell. Refused (ErrorKind::refused) otherwise, naming the
// pose, what is too far, the limit's key and taught_key.
Result<void> check_move(const EpsonPose& move, const EpsonPose& taught,
                        const Eigen::Isometry3d& T_flange_sensor, const MoveLimits& limits,
                        std::string_view taught_key);

struct PlannedPose {
  EpsonPose flange;             // T_base_flange to command
  Eigen::Vector3d p_sensor;     // where the centre should appear (under the nominal X)
  double line_angle_deg = 0.0;  // direction of the laser line in the target plane, from x_G
};

// T_flange_sensor is the nominal (mounting drawing) X. With a sensor model, poses whose circle would not
// lie wholly in the image are pulled towards the middle of the range until it does.
std::vector<PlannedPose> plan_poses(const Eigen::Isometry3d& T_base_target,
                                    const Eigen::Isometry3d& T_flange_sensor, const TargetSpec& target,
                                    const PosePlanOptions& options, const SensorModel* sensor = nullptr);

// The flange pose that puts the centre at p_L with the laser line at phi and tilts alpha, beta (rad).
Eigen::Isometry3d pose_for(const Eigen::Isometry3d& T_base_target, const Eigen::Isometry3d& T_flange_sensor,
                           const Eigen::Vector3d& p_sensor, double phi, double alpha, double beta);

// The sphere baseline's plan (DESIGN.md 10): as the circle's, over the same ranges and tilts, with the
// sphere's centre off the laser plane by sqrt(R^2 - r^2) for r/R drawn from [min_ratio, max_ratio] (the
// band where the centre is best determined), beyond the plane as the camera sees it (a centre on the
// camera's side hides the cut from it behind the sphere's bulge), and the sensor turned by up to 90 deg
// about the vertical (a sphere has no guide lines). p_sensor is where the centre should appear.
std::vector<PlannedPose> plan_sphere_poses(const Eigen::Isometry3d& T_base_sphere,
                                           const Eigen::Isometry3d& T_flange_sensor, const SphereSpec& sphere,
                                           const PosePlanOptions& options, const SensorModel& sensor,
                                           double min_ratio = 0.6, double max_ratio = 0.92);

// The sawtooth gauge's measurement plan (DESIGN.md 10): rounds of one pose per crest, in crest order,
// each putting its crest at x_L = 0 (so that the crest is measured from poses of its own), each round at
// its own place along the crests (so that a crest's points give its direction), at a depth in
// [z_min_mm, z_max_mm], the laser line across the crests turned by up to max_turn_deg, and tilted by up to
// max_tilt_deg about two axes. p_sensor is where the crest point on the laser line should appear.
struct GaugePlanOptions {
  int rounds = 3;
  double z_min_mm = 70.0;
  double z_max_mm = 90.0;
  double max_turn_deg = 12.0;
  double max_tilt_deg = 12.0;
  int first = 0;  // index in the low-discrepancy sequence, as PosePlanOptions::first

  Result<void> validate() const;
};
std::vector<PlannedPose> plan_gauge_poses(const Eigen::Isometry3d& T_base_gauge,
                                          const Eigen::Isometry3d& T_flange_sensor, const SawtoothSpec& gauge,
                                          const GaugePlanOptions& options);

// Sensor calibration plan (DESIGN.md 9): flange poses that show the chessboard whole, spread over the
// image and the measuring range in depth, facing the camera, turned about its normal and tilted up to
// max_tilt_deg from there, with its centre near the laser plane so that the laser crosses it.
struct BoardPlanOptions {
  int poses = 20;
  double x_half_range_mm = 15.0;  // the board centre's x_L within [-h, h]
  double y_half_range_mm = 8.0;   // and its distance from the laser plane, y_L
  double z_min_mm = 55.0;
  double z_max_mm = 105.0;
  double max_tilt_deg = 30.0;
  double edge_margin_px = 20.0;  // every inner corner at least this far inside the image

  Result<void> validate() const;
};

// Poses drawn from a low-discrepancy sequence over (x_L, y_L, z_L, turn, tilts); a pose whose board would
// not lie wholly in the image (under the nominal X and sensor) is passed over. Fewer than options.poses
// when the image cannot hold the board often enough.
std::vector<PlannedPose> plan_board_poses(const Eigen::Isometry3d& T_base_board,
                                          const Eigen::Isometry3d& T_flange_sensor,
                                          const ChessboardSpec& board, const BoardPlanOptions& options,
                                          const SensorModel& sensor);

}  // namespace handeye
