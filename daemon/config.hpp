#pragma once
// handeyed's configuration (TOML, /etc/handeyed/handeyed.toml): the PLC port, the data directory, the
// three devices, the sensor model, the target and the pose plan, and the thresholds a result must meet.
// Read once at start; every problem is reported with file, line, key and what was expected
// (handeyed --check-config prints them and exits).

#include <array>
#include <chrono>
#include <filesystem>
#include <optional>
#include <string>

#include "calib/capture.hpp"
#include "calib/chessboard.hpp"
#include "calib/pose_plan.hpp"
#include "calib/robot_model.hpp"
#include "calib/run_policy.hpp"
#include "calib/sensor_calib.hpp"
#include "calib/sensor_model.hpp"
#include "calib/target.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"
#include "daemon/access.hpp"
#include "daemon/devices.hpp"
#include "proto/protocol.hpp"

namespace handeye {

struct RunConfig {
  PosePlanOptions plan;
  // The flange pose with the line along guide line 0 through the centre. The configuration's taught poses
  // (here and in the targets' sections) are read through TaughtPoses: taught.json's take precedence.
  EpsonPose taught_pose;
  Eigen::Isometry3d nominal_X = Eigen::Isometry3d::Identity();  // T_flange_sensor from the mounting drawing
  std::optional<EpsonPose> target_pose;           // T_base_target when known; else from the taught pose
  std::chrono::milliseconds settle{200};          // after a move, before the first frame
  std::chrono::milliseconds move_timeout{60000};  // one move
  std::chrono::milliseconds grab_timeout{2000};   // one frame
  int nudges = 2;  // re-centring moves per pose when the line misses the centre by more than the limit
  // A run starts only with the flange this close to the taught pose (mm): a taught pose left at its
  // placeholder, or a robot parked elsewhere, must not send the robot across the cell.
  double max_approach_mm = 250.0;
  // Every move of a run (check_move): the sensor within max_approach_mm of where the taught pose puts it,
  // the flange within max_flange_mm, the viewing direction within max_tilt_change_deg.
  double max_flange_mm = MoveLimits{}.flange_mm;
  double max_tilt_change_deg = MoveLimits{}.tilt_deg;
  CaptureOptions capture;
  ValidationLimits limits;
  int verify_poses = 16;  // VERIFY START's new poses (the paper's Table 3 has 16)
};

// The sensor calibration's chessboard (DESIGN.md 9) and its automatic run (SENSOR START).
struct ChessboardConfig {
  ChessboardSpec board;
  std::optional<EpsonPose> taught_pose;  // the sensor over the board's centre; none: SENSOR START refused
  std::optional<EpsonPose> pose;         // T_base_board when known; else from the taught pose
  // A second board at another place of the workspace, for the robot run (DESIGN.md 13); none: the robot
  // run views the first board only.
  std::optional<EpsonPose> taught_pose_2;
  std::optional<EpsonPose> pose_2;
  BoardPlanOptions plan;  // its depth range is the circle plan's (the sensor's range)
  SensorLimits limits;
  SensorCalibOptions calib;
};

// The robot run (ROBOT START, DESIGN.md 13): chessboard views at chessboard.taught_pose(_2), the robot
// calibration from them, accepted when its corrected reprojection RMS is within the limit.
struct RobotCalibConfig {
  int poses = 30;           // robot.poses: views in all, shared between the boards
  double max_rms_px = 1.0;  // validate.robot_max_rms_px
};

// The paper's other targets (DESIGN.md 10): the standard sphere of its baseline calibration (CALIB START
// target=sphere, VERIFY START target=sphere) and the sawtooth gauge it measures (VERIFY START
// target=sawtooth). Each is optional; its runs are refused while it has no taught pose.
struct SphereConfig {
  SphereSpec sphere;
  std::optional<EpsonPose> taught_pose;  // the laser line across the sphere's top, its centre mid-range
  std::optional<EpsonPose> pose;         // T_base_sphere when known; else from the taught pose
  double min_ratio = 0.6;                // the plan's band of r/R (the cut's radius over the sphere's)
  double max_ratio = 0.92;
};

struct GaugeConfig {
  SawtoothSpec gauge;
  std::optional<EpsonPose> taught_pose;  // the laser line across the crests over the gauge's middle
  std::optional<EpsonPose> pose;         // T_base_gauge (frame W, target.hpp) when known
  GaugePlanOptions plan;                 // its rounds: VERIFY START's default poses / crests
  double max_spacing_error_mm = 0.2;     // a measurement passes when every spacing is this near nominal
};

// [mqtt] (DESIGN.md 15): the plant's broker, which the daemon publishes the cell's state, results and
// alarms to (proto/MQTT.md). Off while host is empty.
struct MqttConfig {
  std::string host;  // name or address of the broker; empty: no MQTT
  std::uint16_t port = 1883;
  std::string cell;          // the cell's name: the client id handeyed-<cell> and the default prefix
  std::string topic_prefix;  // as set; empty: handeyed/<cell>
  std::string prefix() const { return topic_prefix.empty() ? "handeyed/" + cell : topic_prefix; }
  std::string username;           // none: the broker's anonymous access
  std::string password;           // read from mqtt.password_file (which only its owner may read)
  std::filesystem::path ca_file;  // set: TLS, the broker's certificate checked against it and the host
  int qos = 1;                    // of every message, 0..2
};

struct DaemonConfig {
  std::string source;                // the file it came from
  std::string listen = "127.0.0.1";  // numeric; the cell network's address once set
  std::uint16_t port = 5020;
  std::uint16_t modbus_port = 5021;                // the Modbus TCP interface for PLCs; 0: off
  std::uint16_t http_port = 8080;                  // the operator's console and its JSON API; 0: off
  proto::LineEnd line_end = proto::LineEnd::any;   // how the PLC ends its request lines
  proto::Framing framing = proto::Framing::lines;  // or one request per S7 STRING (Siemens TSEND)
  std::filesystem::path data_dir = "/var/lib/handeyed";
  std::string log_level = "info";
  AccessPolicy access;     // daemon.allow, daemon.control_allow, daemon.token
  ClientLimits limits;     // daemon.max_clients(_per_host), daemon.idle_timeout_s, daemon.request_timeout_s
  int keep_runs = 200;     // runs kept in data_dir/runs (the oldest finished ones go first)
  int max_data_mb = 4096;  // and at most this much of them

  DeviceChoices devices;  // the drivers of robot, laser and camera, with their settings
  CameraSettings camera;  // for any camera driver; the size is the sensor model's
  SensorModel sensor;
  std::optional<RobotModel> robot_model;  // robot.model: the controller's nominal model (DESIGN.md 13)
  TargetSpec target;
  RunConfig run;
  ChessboardConfig chessboard;
  RobotCalibConfig robot_calib;
  SphereConfig sphere;
  GaugeConfig sawtooth;
  MqttConfig mqtt;
};

Result<DaemonConfig> load_daemon_config(const std::filesystem::path& file);
// The file handles the configured clients of the interfaces and a run need at most.
std::uintmax_t file_handles_needed(const DaemonConfig& config);
// Only the sections of `file` that handeyed --sim --config FILE takes, over `config`: [daemon] (where the
// interfaces listen and who may use them), [validate] (what a run must meet to be accepted) and [mqtt]
// (the plant's broker); any other section in it is an error.
Result<void> apply_sim_sections(const std::filesystem::path& file, DaemonConfig& config);

// The targets a pose is taught for (TEACH target=, DESIGN.md 14), in proto::kTaughtTargets' order: the
// four targets, and the chessboard's second board (the robot run's).
enum class TaughtTarget { circle, sphere, sawtooth, chessboard, chessboard_2 };
inline constexpr std::array kEveryTaughtTarget = {TaughtTarget::circle, TaughtTarget::sphere,
                                                  TaughtTarget::sawtooth, TaughtTarget::chessboard,
                                                  TaughtTarget::chessboard_2};
static_assert(kEveryTaughtTarget.size() == proto::kTaughtTargets.size());
std::string_view to_string(TaughtTarget target);  // "circle", ..., "chessboard_2"
std::optional<TaughtTarget> parse_taught_target(std::string_view name);
TaughtTarget taught_target(TargetKind kind);  // a run's on `kind`: the chessboard's is its first board

// What the configuration says of where a target is: its taught pose and that key, and its pose in the base
// frame when known. Read through TaughtPoses (daemon/taught_poses.hpp), which knows what TEACH taught.
struct ConfiguredPlace {
  std::optional<EpsonPose> taught_pose;
  std::string_view key;           // "target.taught_pose", ..., "chessboard.taught_pose_2"
  std::optional<EpsonPose> pose;  // T_base_target (target.pose, sphere.pose, ...)
};
ConfiguredPlace configured_place(const DaemonConfig& config, TaughtTarget target);

// A target's pose in the base frame: `pose` when configured, or where its taught pose puts it under the
// nominal X (the centre on the laser line at the middle of the range, the target facing the sensor, x
// along the line).
Eigen::Isometry3d placement(const std::optional<EpsonPose>& pose, const EpsonPose& taught,
                            const RunConfig& run);

}  // namespace handeye
