#include "daemon/calibrator.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cassert>
#include <limits>
#include <nlohmann/json.hpp>

#include "calib/verify.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"

namespace handeye {
namespace {

// The first NNNN not yet in the run: a generated id never replaces one the operator gave.
std::string free_capture_id(const RunDir& run) {
  size_t i = 0;
  while (run.has_capture(RunEngine::plan_capture_id(i))) ++i;
  return RunEngine::plan_capture_id(i);
}

EngineSettings engine_settings(const DaemonConfig& c) {
  return {c.run.settle, c.run.move_timeout, c.run.grab_timeout, c.camera.exposure_us, c.camera.gain};
}

// Each setup with the target's pose in the base frame (placement()).
CircleTargetSetup circle_setup(const DaemonConfig& c, const Eigen::Isometry3d& T_base_target) {
  return {c.sensor, c.target, c.run.capture, c.run.plan, T_base_target, {c.run.nudges, c.run.nominal_X}};
}

// A verification's poses start this far into the plan's sequence: none is a calibration's.
constexpr int kVerifyFirst = 100;

CircleTargetSetup verify_setup(const DaemonConfig& c, const Eigen::Isometry3d& T_base_target) {
  CircleTargetSetup s = circle_setup(c, T_base_target);
  s.plan.poses = c.run.verify_poses;
  s.plan.first = kVerifyFirst;
  return s;
}

SphereTargetSetup sphere_setup(const DaemonConfig& c, const Eigen::Isometry3d& T_base_sphere, int first = 0,
                               int poses = 0) {
  SphereTargetSetup s{c.sensor,           c.sphere.sphere,    c.run.capture, c.run.plan,
                      c.sphere.min_ratio, c.sphere.max_ratio, T_base_sphere, c.run.nominal_X};
  s.plan.first = first;
  if (poses > 0) s.plan.poses = poses;
  return s;
}

// The gauge's profiles are the capture's stripe, cut into flanks as the crest options' defaults say.
SawtoothOptions gauge_options(const DaemonConfig& c) {
  return {c.run.capture.stripe, {}};
}

GaugeTargetSetup gauge_setup(const DaemonConfig& c, const Eigen::Isometry3d& T_base_gauge) {
  return {c.sensor, c.sawtooth.gauge, gauge_options(c), c.sawtooth.plan, T_base_gauge, c.run.nominal_X};
}

ChessboardTargetSetup board_setup(const DaemonConfig& c, const Eigen::Isometry3d& T_base_board) {
  return {c.sensor, c.chessboard.board, c.chessboard.plan, T_base_board, c.run.nominal_X};
}

// The robot run's boards: the chessboard, and the second board where it has a taught pose, each with its
// share of robot.poses.
std::vector<ChessboardTargetSetup> robot_setups(const DaemonConfig& c, const Eigen::Isometry3d& T_base_board,
                                                const std::optional<Eigen::Isometry3d>& T_base_board_2) {
  std::vector<ChessboardTargetSetup> boards{board_setup(c, T_base_board)};
  if (T_base_board_2) boards.push_back(board_setup(c, *T_base_board_2));
  const int n = static_cast<int>(boards.size());
  for (int b = 0; b < n; ++b) boards[b].plan.poses = board_share(c.robot_calib.poses, n, b);
  return boards;
}

// The target a pose is taught for: the chessboard's two boards are one kind.
TargetKind kind_of(TaughtTarget target) {
  switch (target) {
    case TaughtTarget::sphere:
      return TargetKind::sphere;
    case TaughtTarget::sawtooth:
      return TargetKind::sawtooth;
    case TaughtTarget::chessboard:
    case TaughtTarget::chessboard_2:
      return TargetKind::chessboard;
    case TaughtTarget::circle:
      break;
  }
  return TargetKind::circle;
}

std::string run_of(const std::optional<nlohmann::json>& result) {
  return result && result->contains("run") && (*result)["run"].is_string()
             ? (*result)["run"].get<std::string>()
             : std::string();
}

// ROBOT START from=: a sensor run's captures into a robot run; the first failure, if any.
std::optional<Error> copy_views(const LoadedDataset& views, RunDir& run) {
  std::optional<Error> failed;
  each_capture(
      views,
      [&](const DatasetCapture& c, cv::Mat on, cv::Mat off) {
        const auto frame = [](cv::Mat image) {
          Frame f;
          f.image = std::move(image);
          return f;
        };
        if (auto ok = run.add_capture(c.id, {c.pose, c.joints}, frame(on), frame(off), c.board);
            !ok && !failed)
          failed = ok.error();
      },
      [&](const DatasetCapture&, const Error& why) {
        if (!failed) failed = why;
      });
  return failed;
}

}  // namespace

Calibrator::Calibrator(const DaemonConfig& config, Devices devices, RunStore& store, LiveView::Options live)
    : config_(config),
      store_(store),
      taught_(config, store.data_dir()),
      engine_(std::move(devices), engine_settings(config)),
      hand_eye_(config.run.capture, config.run.limits),
      sensor_(config.chessboard.calib, config.chessboard.limits),
      verify_(config.run.capture, config.run.limits),
      gauge_measurement_(gauge_options(config), config.sawtooth.max_spacing_error_mm),
      robot_calib_({.flange_noise_mm = config.chessboard.calib.robot_noise_mm,
                    .flange_noise_deg = config.chessboard.calib.robot_noise_deg},
                   config.robot_calib.max_rms_px),
      live_(live) {
  use_sensor(config_.sensor);
  if (const auto active = store_.active_result()) status_.result = active->run;
  if (auto problem = store_.active_result_problem()) status_.error = std::move(*problem);  // STATUS says it
  if (auto problem = taught_.problem()) status_.error = std::move(*problem);
  if (auto active = store_.active_sensor(); active && *active) status_.sensor = (*active)->run;
  if (auto active = store_.active_robot(); active && *active) status_.robot = (*active)->run;
  engine_.set_hooks(
      {.phase = [this](RunPhase p) { update([&](CalibStatus& s) { s.phase = p; }); },
       .pose = [this](const EpsonPose& p) { update([&](CalibStatus& s) { s.pose = p; }); },
       .stop = [this] { return stop_ != Stop::none; },
       .check_move = [this](const EpsonPose& p) { return check_run_move(p); },
       .device_error = [this](const Error&) { update([](CalibStatus& s) { ++s.device_errors; }); },
       .taken = [this](const CaptureOutcome& c, const Frame& on,
                       const Frame& off) { show_take(c, on, off); }});
}

CalibStatus Calibrator::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

void Calibrator::set_listener(StatusListener listener) {
  listener_ = std::move(listener);
}

void Calibrator::raise(std::string_view kind, std::string message) {
  if (!listener_.on_alarm) return;
  std::lock_guard in_order(listener_mutex_);
  listener_.on_alarm({std::chrono::system_clock::now(), std::string(kind), std::move(message)});
}

void Calibrator::arm() {
  stop_ = Stop::none;
}

void Calibrator::request_abort() {
  stop_ = Stop::abort;
}

void Calibrator::request_stop() {
  stop_ = Stop::shutdown;
}

// The targets plan and measure with this model from now on (a sensor run was accepted).
void Calibrator::use_sensor(const SensorModel& sensor) {
  config_.sensor = sensor;
  make_targets();
}

std::optional<Eigen::Isometry3d> Calibrator::placement_of(TaughtTarget target) const {
  const auto taught = taught_.of(target);
  if (!taught) return std::nullopt;
  return placement(configured_place(config_, target).pose, taught->flange.pose, config_.run);
}

// With the sensor model and the taught poses in force: each target that has a taught pose.
void Calibrator::make_targets() {
  const auto circle = placement_of(TaughtTarget::circle);
  assert(circle);  // target.taught_pose is required
  circle_ = std::make_unique<CircleTarget>(circle_setup(config_, *circle));
  verify_circle_ = std::make_unique<CircleTarget>(verify_setup(config_, *circle));
  if (const auto board = placement_of(TaughtTarget::chessboard)) {
    board_ = std::make_unique<ChessboardTarget>(board_setup(config_, *board));
    robot_ = std::make_unique<RobotTarget>(
        robot_setups(config_, *board, placement_of(TaughtTarget::chessboard_2)));
  }
  if (const auto sphere = placement_of(TaughtTarget::sphere)) {
    sphere_ = std::make_unique<SphereTarget>(sphere_setup(config_, *sphere));
    verify_sphere_ = std::make_unique<SphereTarget>(
        sphere_setup(config_, *sphere, kVerifyFirst, config_.run.verify_poses));
  }
  if (const auto gauge = placement_of(TaughtTarget::sawtooth))
    gauge_ = std::make_unique<GaugeTarget>(gauge_setup(config_, *gauge));
  overlay_ = std::make_shared<const OverlaySetup>(
      OverlaySetup{config_.sensor, config_.target, config_.chessboard.board, config_.sphere.sphere,
                   config_.sawtooth.gauge, config_.run.capture, gauge_options(config_)});
}

// The one table of what plans, measures and judges a run: (run kind, target) -> target, evaluation. A
// target without its taught pose has no RunTarget (its runs are refused); a pair not in the table is a run
// that does not exist (a sensor run on the circle, a hand-eye run on the gauge).
std::vector<Calibrator::Pipeline> Calibrator::pipelines() const {
  return {
      {RunKind::automatic, TargetKind::circle, circle_.get(), &hand_eye_},
      {RunKind::manual, TargetKind::circle, circle_.get(), &hand_eye_},
      {RunKind::automatic, TargetKind::sphere, sphere_.get(), &hand_eye_},
      {RunKind::manual, TargetKind::sphere, sphere_.get(), &hand_eye_},
      {RunKind::sensor, TargetKind::chessboard, board_.get(), &sensor_},
      {RunKind::verify, TargetKind::circle, verify_circle_.get(), &verify_},
      {RunKind::verify, TargetKind::sphere, verify_sphere_.get(), &verify_},
      {RunKind::verify, TargetKind::sawtooth, gauge_.get(), &gauge_measurement_},
      {RunKind::robot, TargetKind::chessboard, robot_.get(), &robot_calib_},
  };
}

std::optional<Calibrator::Pipeline> Calibrator::pipeline(RunKind kind, TargetKind target) const {
  for (const Pipeline& p : pipelines())
    if (p.kind == kind && p.target == target) return p;
  return std::nullopt;
}

const RunTarget* Calibrator::target_of(RunKind kind, TargetKind target) const {
  const auto p = pipeline(kind, target);
  return p ? p->run_target : nullptr;
}

// A run on disk may name a pair the table does not hold (run.json edited, or another version's): an error,
// never an assert.
Result<const Evaluation*> Calibrator::evaluation_of(RunKind kind, TargetKind target) const {
  if (const auto p = pipeline(kind, target)) return p->evaluation;
  return fail(ErrorKind::invalid, fmt::format("a {} run on the {} target cannot be evaluated",
                                              to_string(kind), to_string(target)));
}

template <typename F>
void Calibrator::update(F&& f) {
  std::unique_lock lock(mutex_);
  f(status_);
  if (!listener_.on_change) return;
  const CalibStatus now = status_;
  // Taken before the status lock is let go, so that the listener sees the changes in their order, and
  // released after it, so that no reader of status() waits on the listener.
  std::lock_guard in_order(listener_mutex_);
  lock.unlock();
  listener_.on_change(now);
}

// The current run's state moves, on disk and in STATUS.
Result<void> Calibrator::apply(RunEvent event) {
  auto ok = current_->apply(event);
  update([&](CalibStatus& s) { s.state = current_->record().state; });
  return ok;
}

void Calibrator::begin(RunDir run, int total) {
  current_ = std::move(run);
  const RunRecord& r = current_->record();
  update([&](CalibStatus& s) {
    s.state = r.state;
    s.phase = RunPhase::idle;
    s.progress = 0;
    s.total = total;
    s.run = r.id;
    s.captures = static_cast<int>(accepted_.size());
    s.error.reset();
  });
}

// The accepted captures of a run from its files (after a restart nothing else remembers them).
std::set<std::string> Calibrator::accepted_in(const RunDir& run) const {
  std::set<std::string> ids;
  const RunTarget* target = target_of(run.record().kind, run.index().kind());
  if (!target) return ids;
  if (auto dataset = load_dataset(run.path()))
    each_capture(
        *dataset,
        [&](const DatasetCapture& c, const cv::Mat& on, const cv::Mat& off) {
          if (target->measure(on, off).accepted()) ids.insert(c.id);
        },
        [](const DatasetCapture&, const Error&) {});  // an image that cannot be read: not accepted
  return ids;
}

void Calibrator::count(const CaptureOutcome& c) {
  if (c.measurement.accepted())
    accepted_.insert(c.id);
  else
    accepted_.erase(c.id);
  update([&](CalibStatus& s) {
    s.captures = static_cast<int>(accepted_.size());
    ++s.captures_taken;
    s.capture_ms = c.timing.total();
    s.capture_s_total += s.capture_ms / 1000.0;
  });
}

// A run that could not begin: nothing was moved; the state stays, the error is said.
std::unexpected<Error> Calibrator::refuse_start(const Error& error) {
  update([&](CalibStatus& s) { s.error = error; });
  return std::unexpected(error);
}

// A run that stops before its end: aborted, interrupted by the daemon's stop, or stopped by a fault.
std::unexpected<Error> Calibrator::stop_run(const Error& error) {
  const Stop stop = stop_;
  const Error said = stop == Stop::abort      ? Error{ErrorKind::refused, "aborted by request"}
                     : stop == Stop::shutdown ? Error{ErrorKind::refused, "the daemon is stopping"}
                                              : error;
  (void)engine_.set_laser(false);
  (void)apply(stop == Stop::abort      ? RunEvent::abort
              : stop == Stop::shutdown ? RunEvent::stop
                                       : RunEvent::fault);
  update([&](CalibStatus& s) {
    s.phase = RunPhase::idle;
    s.error = said;
  });
  alarm_if_failed();
  return std::unexpected(said);
}

// A run that failed or ended in error (not one aborted or stopped with the daemon) is an alarm.
void Calibrator::alarm_if_failed() {
  const CalibStatus s = status();
  if (s.state == RunState::failed || s.state == RunState::error)
    raise(kRunFailed, s.error ? s.error->message : std::string("(no error given)"));
}

Result<void> Calibrator::resumable(const std::string& id, RunKind kind) {
  if (auto run = store_.load_resumable(id, kind); !run) return refuse_start(run.error());
  return {};
}

TaughtPose Calibrator::taught_pose_for(const EpsonPose& move) const {
  const TaughtTarget target = current_->record().kind == RunKind::robot && robot_->board_of(move) == 2
                                  ? TaughtTarget::chessboard_2
                                  : taught_target(current_->index().kind());
  const auto taught = taught_.of(target);
  assert(taught);  // ready_to_run refused a run on a target without one, and none is ever untaught
  return *taught;
}

Result<void> Calibrator::check_run_move(const EpsonPose& move) const {
  const TaughtPose taught = taught_pose_for(move);
  const RunConfig& r = config_.run;
  return check_move(
      move, taught.flange.pose, r.nominal_X,
      {.sensor_mm = r.max_approach_mm, .flange_mm = r.max_flange_mm, .tilt_deg = r.max_tilt_change_deg},
      taught.key);
}

Result<void> Calibrator::ready_to_run(RunKind kind, TargetKind target) {
  if (auto problem = taught_.problem()) return refuse_start(*problem);
  const auto taught = taught_.of(taught_target(target));
  if (!taught || !target_of(kind, target))
    return refuse_start(
        {ErrorKind::not_found,
         target == TargetKind::chessboard
             ? fmt::format(
                   "no chessboard taught: {} needs TEACH target=chessboard (or chessboard.taught_pose) "
                   "and the board's inner_corners and square_mm",
                   resume_command(kind))
         : taught ? fmt::format("a {} run has no {} target", to_string(kind), to_string(target))
                  : fmt::format("no {0} taught: a run on it needs TEACH target={0} (or {0}.taught_pose)",
                                to_string(target))});
  if (kind == RunKind::verify && !store_.active_result())
    return refuse_start({ErrorKind::not_found,
                         "no accepted result to verify: run CALIB START (or CAPTURE + CALIB SOLVE) first"});
  if (kind == RunKind::robot)
    if (auto ok = have_robot_model(); !ok) return ok;
  update([](CalibStatus& s) { s.pose.reset(); });  // POSE waits for this run's first reading
  auto here = pose();                              // connects
  if (!here) return refuse_start(here.error());
  if (auto ok = check_approach(*here, taught->flange.pose, config_.run.max_approach_mm, taught->key,
                               resume_command(kind));
      !ok)
    return refuse_start(ok.error());
  return {};
}

Result<void> Calibrator::have_robot_model() {
  if (config_.robot_model) return {};
  return refuse_start(
      {ErrorKind::not_found,
       "no robot.model in the configuration: ROBOT START identifies the arm's errors from the "
       "controller's nominal model (DESIGN.md 13)"});
}

// The index a run on `target` starts with: its target, and the controller's model its poses come from.
Dataset Calibrator::index_of(const RunTarget& target) const {
  Dataset index = target.dataset();
  index.robot_model = config_.robot_model;
  return index;
}

// The new run a START makes: `target`'s plan, and for a verification the result it checks.
Result<RunDir> Calibrator::open_run(RunKind kind, TargetKind target, int poses) {
  const RunTarget& planner = *target_of(kind, target);
  std::vector<EpsonPose> plan = planner.plan(poses);
  if (plan.empty())
    return fail(ErrorKind::invalid, "no pose of the plan shows the whole target in the image");
  if (const int need = config_.chessboard.limits.min_used;
      kind == RunKind::sensor && static_cast<int>(plan.size()) < need)
    return fail(ErrorKind::invalid, fmt::format("the plan has {} views that show the whole board, fewer than "
                                                "validate.sensor_min_views = {}: ask for more poses",
                                                plan.size(), need));
  const CalibStatus now = status();
  auto run = store_.create({.kind = kind,
                            .plan = std::move(plan),
                            .sensor_run = kind == RunKind::sensor ? "" : now.sensor,
                            .robot_run = kind == RunKind::robot ? "" : now.robot},
                           index_of(planner), config_.sensor, config_.camera.format);
  if (!run) return run;
  auto kept = kind == RunKind::verify ? keep_verified_result(*run) : Result<void>{};
  if (kept) kept = keep_robot_model(*run);
  if (!kept) {
    (void)run->apply(RunEvent::fault);  // on disk, but it could never be evaluated: not resumable
    return std::unexpected(kept.error());
  }
  return run;
}

Result<RunOutcome> Calibrator::run_auto(RunKind kind, std::optional<TargetKind> asked, int poses,
                                        const std::optional<std::string>& resume,
                                        const std::function<void(const std::string&, int)>& started) {
  TargetKind target = asked.value_or(
      kind == RunKind::sensor || kind == RunKind::robot ? TargetKind::chessboard : TargetKind::circle);
  std::optional<RunDir> resumed;
  if (resume) {
    auto run = store_.load_resumable(*resume, kind);
    if (!run) return refuse_start(run.error());
    if (asked && *asked != run->index().kind())
      return refuse_start(
          {ErrorKind::refused, fmt::format("run {} is on the {}, not the {}", *resume,
                                           to_string(run->index().kind()), to_string(*asked))});
    target = run->index().kind();
    if (kind == RunKind::verify && !std::filesystem::exists(run->path() / VerifyEvaluation::kVerifiedResult))
      return refuse_start({ErrorKind::refused, fmt::format("run {} has no {}: start a new verification",
                                                           *resume, VerifyEvaluation::kVerifiedResult)});
    resumed = std::move(*run);
  }
  if (auto ok = ready_to_run(kind, target); !ok) return std::unexpected(ok.error());
  // Not used after solve_run(), whose acceptance of a sensor model replaces the targets.
  const RunTarget& planner = *target_of(kind, target);
  auto loaded = resumed ? Result<RunDir>(std::move(*resumed)) : open_run(kind, target, poses);
  if (!loaded) return refuse_start(loaded.error());
  if (resume && kind != RunKind::sensor && loaded->record().sensor_run != status().sensor)
    return refuse_start({ErrorKind::refused,
                         fmt::format("run {} was made with another sensor model than the active one: start a "
                                     "new run ({})",
                                     *resume, resume_command(kind))});
  if (resume && kind != RunKind::robot && loaded->record().robot_run != status().robot)
    return refuse_start({ErrorKind::refused,
                         fmt::format("run {} was made with another robot model than the active one: start a "
                                     "new run ({})",
                                     *resume, resume_command(kind))});
  if (resume)
    if (auto ok = loaded->apply(RunEvent::resume); !ok) return refuse_start(ok.error());
  accepted_ = resume ? accepted_in(*loaded) : std::set<std::string>{};
  const int total = static_cast<int>(loaded->record().plan.size());
  begin(std::move(*loaded), total);
  started(current_->record().id, total);
  auto captured = engine_.capture_plan(*current_, planner, [&](size_t i, const CaptureOutcome* c) {
    if (c) count(*c);
    update([&](CalibStatus& s) { s.progress = static_cast<int>(i + 1); });
  });
  if (!captured || stop_ != Stop::none) return stop_run(captured ? Error{} : captured.error());
  (void)engine_.set_laser(false);
  if (auto ok = apply(RunEvent::poses_done); !ok) return stop_run(ok.error());
  return solve_run();
}

// Its plan is the sensor run's, every pose of it already captured: a run interrupted while the views are
// copied resumes as any robot run, moving to the rest.
Result<RunOutcome> Calibrator::robot_from(const std::string& sensor_run,
                                          const std::function<void(const std::string&, int)>& started) {
  if (auto ok = have_robot_model(); !ok) return std::unexpected(ok.error());
  auto source = store_.load(sensor_run);
  if (!source) return refuse_start(source.error());
  if (source->record().kind != RunKind::sensor)
    return refuse_start(
        {ErrorKind::refused, fmt::format("run {} is a {} run: ROBOT START from= takes a sensor "
                                         "run's views",
                                         sensor_run, to_string(source->record().kind))});
  auto views = load_dataset(source->path());
  if (!views) return refuse_start(views.error());
  Dataset index = views->index;
  index.captures.clear();
  index.sensor = Dataset{}.sensor;  // the active model, as a robot run's
  index.robot_model = config_.robot_model;
  auto run =
      store_.create({.kind = RunKind::robot, .plan = source->record().plan, .sensor_run = status().sensor},
                    std::move(index), config_.sensor, config_.camera.format);
  if (!run) return refuse_start(run.error());
  const std::optional<Error> copy_failed = engine_.keeping_alive([&] { return copy_views(*views, *run); });
  accepted_.clear();
  const int total = static_cast<int>(run->record().plan.size());
  begin(std::move(*run), total);
  started(current_->record().id, total);
  if (copy_failed) return stop_run(*copy_failed);
  update([&](CalibStatus& s) { s.progress = total; });
  if (auto ok = apply(RunEvent::poses_done); !ok) return stop_run(ok.error());
  return solve_run();
}

Result<CaptureOutcome> Calibrator::capture(const std::optional<std::string>& id) {
  if (auto ok = engine_.connect(); !ok) return std::unexpected(ok.error());  // no empty run for a dead cell
  if (!current_ || current_->record().kind != RunKind::manual) {
    const CalibStatus now = status();
    auto run = store_.create({.kind = RunKind::manual, .sensor_run = now.sensor, .robot_run = now.robot},
                             index_of(*circle_), config_.sensor, config_.camera.format);
    if (!run) return std::unexpected(run.error());
    if (auto ok = keep_robot_model(*run); !ok) return std::unexpected(ok.error());
    accepted_.clear();
    begin(std::move(*run), 0);
  } else if (auto ok = apply(RunEvent::capture); !ok) {
    return std::unexpected(ok.error());
  }
  auto c = engine_.capture_here(*current_, id.value_or(free_capture_id(*current_)), *circle_);
  if (c) count(*c);
  update([](CalibStatus& s) { s.phase = RunPhase::idle; });
  return c;
}

Result<RunOutcome> Calibrator::solve_current() {
  if (!current_) return fail(ErrorKind::not_found, "no run to solve: CAPTURE at some poses, or CALIB START");
  if (const RunRecord& r = current_->record(); !is_hand_eye(r.kind))
    return fail(ErrorKind::refused,
                fmt::format("run {} is a {} run: CALIB SOLVE solves hand-eye runs ({} resume={} continues an "
                            "unfinished {} run)",
                            r.id, to_string(r.kind), resume_command(r.kind), r.id, to_string(r.kind)));
  if (auto ok = apply(RunEvent::solve); !ok) return std::unexpected(ok.error());
  return solve_run();
}

// The result a verification run checks, in the run (so that `handeye verify` reproduces it): the active
// one when the run starts.
Result<void> Calibrator::keep_verified_result(const RunDir& run) const {
  const auto result = store_.active_result();
  if (!result) return fail(ErrorKind::not_found, "no accepted result to verify");
  return write_file_atomic(run.path() / VerifyEvaluation::kVerifiedResult, result->document.dump(2) + "\n");
}

// The robot model a run (other than a robot run) maps its flange poses through: the active one when the
// run starts, in the run, so that the offline tool reproduces it; none: the controller's poses.
Result<void> Calibrator::keep_robot_model(const RunDir& run) const {
  if (run.record().robot_run.empty()) return {};
  const auto active = store_.active_robot();
  if (!active) return std::unexpected(active.error());
  if (!*active) return fail(ErrorKind::not_found, "active-robot.json is gone");
  nlohmann::json doc = robot_model_json((*active)->model);
  doc["run"] = (*active)->run;
  return write_file_atomic(run.path() / Evaluation::kRobotModel, doc.dump(2) + "\n");
}

// A hand-eye run made with a sensor run's model: its X against that run's AX = XB estimate, when both map
// the flange poses alike (an X relative to a corrected model's flange is not one relative to the
// controller's).
void Calibrator::check_against_sensor_run(RunOutcome& o) const {
  const std::string& sensor_run = current_->record().sensor_run;
  if (!o.hand_eye || sensor_run.empty()) return;
  if (const auto sensor = store_.load(sensor_run);
      !sensor || sensor->record().robot_run != current_->record().robot_run)
    return;
  const auto result = store_.active_sensor_result();
  if (!result || run_of(result) != sensor_run || !result->contains("hand_eye")) return;  // none made
  const auto X_ax_xb = T_flange_sensor_of(result->at("hand_eye"),
                                          (store_.data_dir() / "runs" / sensor_run / "result.json").string());
  if (!X_ax_xb) {
    spdlog::warn("no hand-eye estimate to check against: {}", X_ax_xb.error().message);
    return;
  }
  o.document["hand_eye_check"] = hand_eye_check(o.hand_eye->T_flange_sensor_rigid, *X_ax_xb, sensor_run);
}

// The outcome on disk: the run's result (and a sensor run's model, as `handeye sensor-calib` writes it, or
// a robot run's, as `handeye robot-calib` does), then, when accepted, the active result, sensor model or
// robot model.
Result<void> Calibrator::keep(const RunOutcome& o) {
  if (o.sensor)
    if (auto ok = write_file_atomic(current_->path() / "sensor.yaml", o.sensor->sensor.to_yaml()); !ok)
      return ok;
  if (o.robot)
    if (auto ok = write_file_atomic(current_->path() / "robot.json",
                                    robot_model_json(o.robot->robot).dump(2) + "\n");
        !ok)
      return ok;
  if (auto ok = current_->write_result(o.document); !ok) return ok;
  if (!o.accepted || current_->record().kind == RunKind::verify)
    return {};  // a verification replaces nothing
  if (o.robot) return store_.accept_robot(o.robot->robot, current_->record().id);
  if (!o.sensor) return store_.accept(o.document);
  if (auto ok = store_.accept_sensor(o.sensor->sensor, current_->record().id); !ok) return ok;
  use_sensor(o.sensor->sensor);
  return {};
}

// The run is solving: evaluated from its files, validated, and accepted when it passes.
Result<RunOutcome> Calibrator::solve_run() {
  update([](CalibStatus& s) { s.phase = RunPhase::solving; });
  const std::string& id = current_->record().id;
  const RunKind kind = current_->record().kind;
  const auto evaluation = evaluation_of(current_->record().kind, current_->index().kind());
  // The worker's idle keep-alive waits for this job: the robot is kept alive while the run solves.
  auto outcome = evaluation
                     ? engine_.keeping_alive([&] { return (*evaluation)->evaluate(current_->path(), id); })
                     : Result<RunOutcome>(std::unexpected(evaluation.error()));
  if (outcome) check_against_sensor_run(*outcome);
  Result<void> written = outcome ? keep(*outcome) : std::unexpected(outcome.error());
  const bool accepted = written && outcome->accepted;
  if (auto ok = apply(!written   ? RunEvent::fault
                      : accepted ? RunEvent::accepted
                                 : RunEvent::rejected);
      !ok && written)
    written = ok;
  update([&](CalibStatus& s) {
    s.phase = RunPhase::idle;
    if (accepted && kind == RunKind::sensor) {
      s.sensor = id;
    } else if (accepted && kind == RunKind::robot) {
      s.robot = id;
    } else if (accepted && is_hand_eye(kind)) {
      s.result = id;
      ++s.results;
    }
    if (!written)
      s.error = written.error();
    else if (accepted)
      s.error.reset();
    else
      s.error = Error{ErrorKind::invalid,
                      fmt::format("result not accepted: {}", fmt::join(outcome->problems, "; "))};
  });
  alarm_if_failed();
  if (!written) return std::unexpected(written.error());
  return outcome;
}

Result<void> Calibrator::set_laser(bool on) {
  return engine_.set_laser(on);
}

Result<EpsonPose> Calibrator::pose() {
  return engine_.pose();
}

Result<TaughtPose> Calibrator::teach(TaughtTarget target) {
  auto here = engine_.flange();
  if (!here) return std::unexpected(here.error());
  auto taught = taught_.teach(target, *here);
  if (taught) make_targets();  // the next run plans and checks its moves around it
  return taught;
}

void Calibrator::keep_alive() {
  if (auto ok = engine_.keep_alive(); !ok)
    spdlog::warn("keeping the robot's connection: {}", ok.error().message);
}

TargetKind Calibrator::live_target() const {
  const CalibStatus now = status();
  const TargetKind fallback = current_ ? current_->index().kind() : TargetKind::circle;
  if (!now.pose) return fallback;
  const Eigen::Vector3d here = now.pose->to_isometry().translation();
  std::optional<TargetKind> nearest;
  double nearest_mm = std::numeric_limits<double>::infinity();
  for (const TaughtTarget target : kEveryTaughtTarget) {
    const auto taught = taught_.of(target);
    if (!taught) continue;
    const double mm = (taught->flange.pose.to_isometry().translation() - here).norm();
    if (mm < nearest_mm) std::tie(nearest, nearest_mm) = std::pair{kind_of(target), mm};
  }
  return nearest.value_or(fallback);
}

void Calibrator::grab_live() {
  if (!live_.watched()) return;
  LiveFrame frame{.setup = overlay_,
                  .target = live_target(),
                  .state = std::string(status_word(status().state)),
                  .laser = engine_.laser()};
  if (auto grabbed = engine_.grab_live(live_.options().grab_timeout)) {
    frame.laser_on = frame.laser_off = grabbed->image;
    frame.frame_id = grabbed->frame_id;
    frame.timestamp = grabbed->timestamp;
  } else {
    frame.error = grabbed.error();
  }
  live_.show(std::move(frame));
}

// A run's take, for the live view: measured for the run's target, with the run's measurement.
void Calibrator::show_take(const CaptureOutcome& take, const Frame& laser_on, const Frame& laser_off) {
  live_.show({.laser_on = laser_on.image,
              .laser_off = laser_off.image,
              .measured = take.measurement,
              .setup = overlay_,
              .target = current_ ? current_->index().kind() : TargetKind::circle,
              .capture = take.id,
              .state = std::string(status_word(status().state)),
              .frame_id = laser_on.frame_id,
              .timestamp = laser_on.timestamp});
}

}  // namespace handeye
