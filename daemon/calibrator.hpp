#pragma once
// The runs of the daemon: an automatic run (the target's plan, each pose through the run engine, then the
// evaluation, validation and acceptance), manual captures at poses someone else chose, the solve of a run,
// and the state every client sees. Each run's state moves only through next_state (calib/run_state), on
// disk and in memory alike. A run's kind (run_store.hpp) and target choose its plan and evaluation: a
// hand-eye run the circle target (or the sphere) and the solve, a sensor run the chessboard and the sensor
// calibration, whose accepted model the later runs use, a verification run new poses of the circle or
// the sphere measured with the active result's X, or the sawtooth gauge measured with it, a robot run
// chessboard views at one or two boards and the robot calibration, whose accepted model maps the flange
// poses of the later runs (DESIGN.md 13).
//
// The live view (daemon/live_view) is fed here: each take of a run, and live grabs between commands.
//
// Whoever reports the cell beyond its clients (MQTT) is told of every change of the status and of every
// alarm (StatusListener).
//
// Threading: every member except status(), raise(), request_abort(), request_stop(), resumable() and
// live() is called on one thread (the daemon's device worker); they block on the devices, each call with
// its timeout. Those six are safe from any thread (the live view is thread-safe); set_listener() comes
// before any of them.

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "calib/run_state.hpp"
#include "calib/run_target.hpp"
#include "daemon/config.hpp"
#include "daemon/evaluation.hpp"
#include "daemon/live_view.hpp"
#include "daemon/run_engine.hpp"
#include "daemon/run_store.hpp"
#include "daemon/taught_poses.hpp"

namespace handeye {

struct CalibStatus {
  std::optional<RunState> state;  // the current run's; nothing before the first run
  RunPhase phase = RunPhase::idle;
  int progress = 0, total = 0;    // poses done of the plan (automatic runs)
  std::string run;                // the current run's id, empty when none
  int captures = 0;               // accepted captures in the current run
  std::string result;             // run id of the accepted result, empty when none
  int results = 0;                // results accepted since the daemon started
  std::string sensor;             // run id of the accepted sensor model, empty: the configured one
  std::string robot;              // run id of the accepted robot model, empty: the controller's poses
  std::optional<Error> error;     // the last error
  std::optional<EpsonPose> pose;  // the last flange pose read
  // Since the daemon started: failed calls of the robot, the laser or the camera, and the captures taken
  // with the time they took in all (s; timing_ms's total: the moves to their poses to the writing of their
  // images); the last one's (ms).
  int device_errors = 0;
  int captures_taken = 0;
  double capture_s_total = 0.0;
  double capture_ms = 0.0;
  bool busy() const { return state == RunState::running || state == RunState::solving; }
};

// What the cell is told of unasked (MQTT <prefix>/alarm, proto/MQTT.md): a run that failed or ended in
// error; the drift check's alarms are to come the same way.
struct Alarm {
  std::chrono::system_clock::time_point time;
  std::string kind;  // kRunFailed, ...
  std::string message;
};
inline constexpr std::string_view kRunFailed = "run_failed";  // the message: the run's error

// Who is told of the calibrator's changes beyond the clients that ask (the MQTT reporter): every change of
// the status, and every alarm. Called one at a time, in the order of the changes, on the thread that made
// them (the device worker; the io thread's resumable()), without the status lock: status() may be read,
// but neither may block or change the calibrator.
struct StatusListener {
  std::function<void(const CalibStatus&)> on_change;
  std::function<void(const Alarm&)> on_alarm;
};

class Calibrator {
 public:
  Calibrator(const DaemonConfig& config, Devices devices, RunStore& store, LiveView::Options live = {});

  CalibStatus status() const;
  // Before the first command (before the Service that calls it is made); once.
  void set_listener(StatusListener listener);
  // An alarm to the listener, if any, now (thread-safe).
  void raise(std::string_view kind, std::string message);
  // Before a run is queued (arm), and from any thread while it runs: the run stops before its next move,
  // aborted (request_abort: CALIB ABORT) or interrupted and resumable (request_stop: the daemon stops).
  void arm();
  void request_abort();
  void request_stop();

  // Whether START resume=<id> may continue run `id` of `kind` (it reads only the run's files); a refusal
  // is also STATUS's error.
  Result<void> resumable(const std::string& id, RunKind kind);
  // An automatic run of `kind` on `target` (none: the kind's usual one, or the resumed run's) and `poses`
  // poses (0: the configured number), or the rest of an interrupted one. started(id, total) is called
  // once the run is on disk, before the first move. An error before that leaves the state as it was.
  Result<RunOutcome> run_auto(RunKind kind, std::optional<TargetKind> target, int poses,
                              const std::optional<std::string>& resume,
                              const std::function<void(const std::string&, int)>& started);
  // ROBOT START from=<id>: a robot run of sensor run `sensor_run`'s views, taken from its files, not the
  // robot (nothing moves); then evaluated as any robot run. started(id, total) as run_auto's.
  Result<RunOutcome> robot_from(const std::string& sensor_run,
                                const std::function<void(const std::string&, int)>& started);
  // One capture at the current pose into the current manual run (created on first use).
  Result<CaptureOutcome> capture(const std::optional<std::string>& id);
  // Solves the current run (manual, or the last automatic one), validates and, if it passes, accepts.
  Result<RunOutcome> solve_current();
  Result<void> set_laser(bool on);
  Result<EpsonPose> pose();
  // TEACH: the flange's reading now (pose and joints) becomes `target`'s taught pose, in force for the
  // next run.
  Result<TaughtPose> teach(TaughtTarget target);
  // Thread-safe, as TaughtPoses is.
  const TaughtPoses& taught() const { return taught_; }
  // While nothing else is asked: keeps the devices' idle connections open (the controller's).
  void keep_alive();
  // While nothing else is asked and a page watches the live view: one frame with the laser as it is, to
  // the live view, measured for the target the flange is at (live_target()).
  void grab_live();
  LiveView& live() { return live_; }

 private:
  enum class Stop { none, abort, shutdown };

  // Whether a run of `kind` on `target` may begin now: the target is configured, the devices answer and
  // the flange is near its taught pose. A refusal (ErrorKind::refused or not_found, or the device's error)
  // is also STATUS's error.
  Result<void> ready_to_run(RunKind kind, TargetKind target);
  Result<void> have_robot_model();  // robot runs need the controller's nominal model
  // The taught pose a move of the current run is checked against: its target's, or for a robot run the
  // pose of the board the move views.
  TaughtPose taught_pose_for(const EpsonPose& move) const;
  // Where `target` stands in the base frame by the taught pose in force; none when it has none.
  std::optional<Eigen::Isometry3d> placement_of(TaughtTarget target) const;
  void make_targets();
  // The target a live grab is measured for: the one whose taught pose is nearest the flange's last reading
  // (an operator jogging to a target sees its overlays), else the current run's, else the circle.
  TargetKind live_target() const;
  void show_take(const CaptureOutcome& take, const Frame& laser_on, const Frame& laser_off);
  // The engine's check of every move of the current run: near the taught pose of its target.
  Result<void> check_run_move(const EpsonPose& move) const;
  Dataset index_of(const RunTarget& target) const;
  Result<RunDir> open_run(RunKind kind, TargetKind target, int poses);
  // The target a run of `kind` plans and measures on; nullptr when it is not configured.
  struct Pipeline {
    RunKind kind;
    TargetKind target;
    const RunTarget* run_target;  // none: the target has no taught pose
    const Evaluation* evaluation;
  };
  std::vector<Pipeline> pipelines() const;
  std::optional<Pipeline> pipeline(RunKind kind, TargetKind target) const;
  const RunTarget* target_of(RunKind kind, TargetKind target) const;
  Result<const Evaluation*> evaluation_of(RunKind kind, TargetKind target) const;
  void use_sensor(const SensorModel& sensor);
  std::set<std::string> accepted_in(const RunDir& run) const;
  void check_against_sensor_run(RunOutcome& outcome) const;
  Result<void> keep_verified_result(const RunDir& run) const;
  Result<void> keep_robot_model(const RunDir& run) const;
  void count(const CaptureOutcome& c);
  void begin(RunDir run, int total);
  Result<void> apply(RunEvent event);
  std::unexpected<Error> refuse_start(const Error& error);
  std::unexpected<Error> stop_run(const Error& error);
  void alarm_if_failed();
  Result<RunOutcome> solve_run();
  Result<void> keep(const RunOutcome& outcome);
  template <typename F>
  void update(F&& f);

  DaemonConfig config_;
  RunStore& store_;
  TaughtPoses taught_;
  RunEngine engine_;
  // Every target plans and measures with the active sensor model.
  std::unique_ptr<CircleTarget> circle_;
  std::unique_ptr<CircleTarget> verify_circle_;  // new poses: past the calibration plan's
  std::unique_ptr<ChessboardTarget> board_;
  std::unique_ptr<SphereTarget> sphere_;         // when the sphere has a taught pose
  std::unique_ptr<SphereTarget> verify_sphere_;  // new poses, as verify_circle_
  std::unique_ptr<GaugeTarget> gauge_;           // when the gauge has a taught pose
  std::unique_ptr<RobotTarget> robot_;           // when the chessboard has a taught pose
  std::shared_ptr<const OverlaySetup> overlay_;  // what the live view measures with
  HandEyeEvaluation hand_eye_;
  SensorEvaluation sensor_;
  VerifyEvaluation verify_;
  GaugeEvaluation gauge_measurement_;
  RobotEvaluation robot_calib_;
  std::optional<RunDir> current_;   // the run captures go to
  std::set<std::string> accepted_;  // ids of its captures that the target accepted
  std::atomic<Stop> stop_{Stop::none};
  mutable std::mutex mutex_;  // guards status_
  CalibStatus status_;
  StatusListener listener_;
  std::mutex listener_mutex_;  // one call of the listener at a time
  LiveView live_;
};

}  // namespace handeye
