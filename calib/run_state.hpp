#pragma once
// The life of a run, one type for memory (STATUS), disk (run.json) and the protocol (RUNS): the states,
// the events that move a run between them, and the one transition function.
//
//   (created) ─> running ─poses done─> solving ─accepted─> done
//                   │  ^                  │    └─rejected─> failed
//                   │  └─resume───┐       └─fault─> error
//                   ├─fault─> error ──────┤
//                   ├─abort─> aborted ────┤
//                   └─stop──> interrupted ┘   (SIGTERM, crash: found "running" or "solving" at start)
//   (created) ─> manual ─solve─> solving ─> done | failed | error ─capture─> manual
//   CALIB SOLVE solves any run that is not running or solving: done, failed, error, aborted, interrupted.
//
// Resumable: error, aborted, interrupted and failed automatic runs (failed ones have every pose and are
// only solved again). A run whose files cannot be read (or, found running, not marked interrupted) is
// broken: it is listed with the reason, and no event applies to it.

#include <optional>
#include <string_view>

namespace handeye {

// What a run does (run.json "kind"): an automatic or a manual hand-eye run, an automatic sensor run
// (chessboard), a verification run (new poses measured with the active result's X), a robot run (chessboard
// views at one or two boards for the robot calibration, DESIGN.md 13).
enum class RunKind { automatic, manual, sensor, verify, robot };
// "auto", "manual", "sensor", "verify", "robot": as run.json has it
std::string_view to_string(RunKind kind);
std::optional<RunKind> parse_run_kind(std::string_view text);
// The command that starts and resumes runs of this kind: CALIB START, SENSOR START, VERIFY START, ROBOT
// START.
std::string_view resume_command(RunKind kind);
// Whether a run of this kind solves X from its captures (CALIB SOLVE may solve it).
bool is_hand_eye(RunKind kind);

enum class RunState {
  manual,       // a manual run taking captures (CAPTURE)
  running,      // an automatic run moving through its plan
  solving,      // the run's captures are being evaluated
  done,         // evaluated, and the result accepted
  failed,       // evaluated, the result not accepted
  error,        // stopped by a fault (a device, the disk), or the evaluation itself failed
  aborted,      // stopped by CALIB ABORT
  interrupted,  // the daemon stopped while it ran (SIGTERM, crash, power loss)
  broken,       // its files cannot be read: only ever listed (RUNS), never written to run.json
};

enum class RunEvent {
  capture,     // a manual capture joins the run
  poses_done,  // the last planned pose is recorded
  solve,       // CALIB SOLVE
  accepted,    // the evaluation met the limits
  rejected,    // the evaluation did not meet them
  fault,       // a device or the disk failed, or the evaluation could not be made
  abort,       // CALIB ABORT
  stop,        // the daemon stops (SIGTERM), or was found to have died
  resume,      // CALIB START resume=<id>
};

// The state after `event`, or nothing when the event cannot happen in `state`.
std::optional<RunState> next_state(RunState state, RunEvent event);

// What a run is doing while running or solving (STATUS phase=).
enum class RunPhase { idle, moving, settling, grabbing, processing, solving };

std::string_view to_string(RunState state);
std::string_view to_string(RunPhase phase);
std::optional<RunState> parse_run_state(std::string_view text);

// STATUS state= of DESIGN.md section 7 for the current run (nothing: no run): a failed result is still
// `done` (solved, not accepted); a manual or interrupted run is `idle`; a broken one (never current) is
// `error`. Every interface shows this, each in its own form (a word, a Modbus register).
enum class StatusState { idle, running, solving, done, error, aborted };
StatusState status_state(std::optional<RunState> state);
std::string_view to_string(StatusState state);
std::string_view status_word(std::optional<RunState> state);  // to_string(status_state(state))

}  // namespace handeye
