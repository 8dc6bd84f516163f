#pragma once
// The calibration itself, as the daemon runs it: an automatic run (plan, then per pose move, settle,
// laser on + grab, laser off + grab, measure, re-centre the line on the circle if it misses, record;
// then solve, validate, accept), manual captures at poses someone else chose, and the solve of a run.
//
// Threading: every member except status() and request_abort() is called on one thread (the daemon's
// device worker); they block on the devices, each call with its timeout. status() and request_abort()
// are safe from any thread.

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "calib/capture.hpp"
#include "calib/solve.hpp"
#include "daemon/config.hpp"
#include "daemon/run_store.hpp"
#include "drivers/camera.hpp"
#include "drivers/laser.hpp"
#include "drivers/robot.hpp"

namespace handeye {

struct Devices {
  std::unique_ptr<Robot> robot;
  std::unique_ptr<Laser> laser;
  std::unique_ptr<Camera> camera;
};

// STATUS: the states of DESIGN.md section 7.
enum class RunState { idle, running, solving, done, error, aborted };
std::string_view to_string(RunState state);

struct CalibStatus {
  RunState state = RunState::idle;
  int progress = 0, total = 0;    // poses done of the plan (automatic runs)
  std::string run;                // the current run's id, empty when none
  std::string phase = "idle";     // idle | moving | settling | grabbing | processing | solving
  int captures = 0;               // captures recorded in the current run
  std::string result;             // run id of the accepted result, empty when none
  std::string error;              // the last error, empty when none
  std::optional<EpsonPose> pose;  // the last flange pose read
};

struct CaptureOutcome {
  std::string id;
  EpsonPose pose;
  CaptureMeasurement measurement;
  int captures = 0;  // in the run, this one included
};

struct SolveOutcome {
  std::string run;
  SolveReport report;
  int total = 0;  // captures in the run
  bool accepted = false;
  std::vector<std::string> problems;  // why it was not accepted
};

class Calibrator {
 public:
  Calibrator(DaemonConfig config, Devices devices, RunStore& store);

  CalibStatus status() const;
  // Before a run is queued (arm), and from any thread while it runs (request_abort): a run stops before
  // its next move.
  void arm();
  void request_abort();

  // An automatic run of `poses` poses (0: the configured number), or the rest of an interrupted one.
  // It begins only with the robot reachable and near the taught pose; started(id, total) is called once
  // the run is on disk, before the first move. An error before that leaves the state as it was.
  Result<SolveOutcome> run_auto(int poses, const std::optional<std::string>& resume,
                                const std::function<void(const std::string&, int)>& started);
  // One capture at the current pose into the current manual run (created on first use).
  Result<CaptureOutcome> capture(const std::optional<std::string>& id);
  // Solves the current run (manual, or the last automatic one), validates and, if it passes, accepts.
  Result<SolveOutcome> solve_current();
  Result<void> set_laser(bool on);
  Result<EpsonPose> pose();

  // The result JSON of an outcome (the result format plus run, accepted, validation).
  static nlohmann::json result_document(const SolveOutcome& outcome);

  // Whether a run may begin now: the devices answer (device = true otherwise) and the flange is near the
  // taught pose (plan.max_approach_mm). A refusal is also STATUS's error.
  struct Refusal {
    bool device = false;
    Error error;
  };
  std::expected<void, Refusal> ready_to_run();

 private:
  Result<void> ensure_connected();
  Result<void> check_approach(const EpsonPose& here) const;
  Result<CaptureOutcome> capture_planned(RunDir& run, const std::string& id, EpsonPose target);
  std::set<std::string> accepted_in(const RunDir& run) const;
  void count(const CaptureOutcome& c);
  std::unexpected<Error> refuse_start(const Error& error);
  Result<CaptureOutcome> capture_at(RunDir& run, const std::string& id);
  Result<std::pair<Frame, Frame>> grab_pair();
  Result<SolveOutcome> solve_run(RunDir& run);
  std::vector<EpsonPose> make_plan(int poses) const;
  template <typename F>
  void update(F&& f);
  std::unexpected<Error> fail_run(RunDir& run, const Error& error, RunState state);

  DaemonConfig config_;
  Devices devices_;
  RunStore& store_;
  CapturePipeline pipeline_;
  std::optional<RunDir> current_;   // the run captures go to
  std::set<std::string> accepted_;  // ids of its captures that the pipeline accepted
  bool connected_ = false;
  std::atomic<bool> abort_{false};
  mutable std::mutex mutex_;  // guards status_
  CalibStatus status_;
};

}  // namespace handeye
