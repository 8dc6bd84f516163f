#include "daemon/calibrator.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/dataset_io.hpp"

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

CircleTargetSetup circle_setup(const DaemonConfig& c) {
  return {c.sensor, c.target, c.run.capture, c.run.plan, target_pose(c.run), {c.run.nudges, c.run.nominal_X}};
}

}  // namespace

Calibrator::Calibrator(const DaemonConfig& config, Devices devices, RunStore& store)
    : config_(config),
      store_(store),
      engine_(std::move(devices), engine_settings(config)),
      target_(circle_setup(config)),
      evaluation_(config.run.capture, config.run.limits) {
  if (auto active = store_.active_result(); active && active->contains("run") && (*active)["run"].is_string())
    status_.result = (*active)["run"].get<std::string>();
  engine_.set_hooks({.phase = [this](RunPhase p) { update([&](CalibStatus& s) { s.phase = p; }); },
                     .pose = [this](const EpsonPose& p) { update([&](CalibStatus& s) { s.pose = p; }); },
                     .stop = [this] { return stop_ != Stop::none; }});
}

CalibStatus Calibrator::status() const {
  std::lock_guard lock(mutex_);
  return status_;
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

template <typename F>
void Calibrator::update(F&& f) {
  std::lock_guard lock(mutex_);
  f(status_);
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
    s = {r.state,   RunPhase::idle, 0,     total, r.id, static_cast<int>(accepted_.size()), s.result,
         s.results, std::nullopt,   s.pose};
  });
}

// The accepted captures of a run from its files (after a restart nothing else remembers them).
std::set<std::string> Calibrator::accepted_in(const RunDir& run) const {
  std::set<std::string> ids;
  auto dataset = load_dataset(run.path());
  auto measured = dataset ? measure_dataset(*dataset, config_.run.capture) : std::unexpected(dataset.error());
  for (size_t i = 0; measured && i < measured->captures.size(); ++i)
    if (measured->captures[i].accepted()) ids.insert(dataset->index.captures[i].id);
  return ids;
}

void Calibrator::count(const CaptureOutcome& c) {
  if (c.measurement.accepted())
    accepted_.insert(c.id);
  else
    accepted_.erase(c.id);
  update([&](CalibStatus& s) { s.captures = static_cast<int>(accepted_.size()); });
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
  return std::unexpected(said);
}

Result<void> Calibrator::resumable(const std::string& id) {
  if (auto run = store_.load_resumable(id); !run) return refuse_start(run.error());
  return {};
}

Result<void> Calibrator::ready_to_run() {
  update([](CalibStatus& s) { s.pose.reset(); });  // POSE waits for this run's first reading
  auto here = pose();                              // connects
  if (!here) return refuse_start(here.error());
  if (auto ok = check_approach(*here, config_.run.taught_pose, config_.run.max_approach_mm); !ok)
    return refuse_start(ok.error());
  return {};
}

Result<RunOutcome> Calibrator::run_auto(int poses, const std::optional<std::string>& resume,
                                        const std::function<void(const std::string&, int)>& started) {
  if (auto ok = ready_to_run(); !ok) return std::unexpected(ok.error());
  auto loaded = resume ? store_.load_resumable(*resume)
                       : store_.create("auto", target_.plan(poses), config_.sensor, config_.target);
  if (!loaded) return refuse_start(loaded.error());
  if (resume)
    if (auto ok = loaded->apply(RunEvent::resume); !ok) return refuse_start(ok.error());
  accepted_ = resume ? accepted_in(*loaded) : std::set<std::string>{};
  const int total = static_cast<int>(loaded->record().plan.size());
  begin(std::move(*loaded), total);
  started(current_->record().id, total);
  auto captured = engine_.capture_plan(*current_, target_, [&](size_t i, const CaptureOutcome* c) {
    if (c) count(*c);
    update([&](CalibStatus& s) { s.progress = static_cast<int>(i + 1); });
  });
  if (!captured || stop_ != Stop::none) return stop_run(captured ? Error{} : captured.error());
  (void)engine_.set_laser(false);
  if (auto ok = apply(RunEvent::poses_done); !ok) return stop_run(ok.error());
  return solve_run();
}

Result<CaptureOutcome> Calibrator::capture(const std::optional<std::string>& id) {
  if (auto ok = engine_.connect(); !ok) return std::unexpected(ok.error());  // no empty run for a dead cell
  if (!current_ || current_->record().kind != "manual") {
    auto run = store_.create("manual", {}, config_.sensor, config_.target);
    if (!run) return std::unexpected(run.error());
    accepted_.clear();
    begin(std::move(*run), 0);
  } else if (auto ok = apply(RunEvent::capture); !ok) {
    return std::unexpected(ok.error());
  }
  auto c = engine_.capture_here(*current_, id.value_or(free_capture_id(*current_)), target_);
  if (c) count(*c);
  update([](CalibStatus& s) { s.phase = RunPhase::idle; });
  return c;
}

Result<RunOutcome> Calibrator::solve_current() {
  if (!current_) return fail(ErrorKind::not_found, "no run to solve: CAPTURE at some poses, or CALIB START");
  if (auto ok = apply(RunEvent::solve); !ok) return std::unexpected(ok.error());
  return solve_run();
}

// The run is solving: evaluated from its files, validated, and accepted when it passes.
Result<RunOutcome> Calibrator::solve_run() {
  update([](CalibStatus& s) { s.phase = RunPhase::solving; });
  const std::string& id = current_->record().id;
  auto outcome = evaluation_.evaluate(current_->path(), id);
  Result<void> written =
      outcome ? current_->write_result(outcome->document) : std::unexpected(outcome.error());
  if (written && outcome->accepted) written = store_.accept(outcome->document);
  const bool accepted = written && outcome->accepted;
  if (auto ok = apply(!written   ? RunEvent::fault
                      : accepted ? RunEvent::accepted
                                 : RunEvent::rejected);
      !ok && written)
    written = ok;
  update([&](CalibStatus& s) {
    s.phase = RunPhase::idle;
    if (accepted) {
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
  if (!written) return std::unexpected(written.error());
  return outcome;
}

Result<void> Calibrator::set_laser(bool on) {
  return engine_.set_laser(on);
}

Result<EpsonPose> Calibrator::pose() {
  return engine_.pose();
}

void Calibrator::keep_alive() {
  if (auto ok = engine_.keep_alive(); !ok)
    spdlog::warn("keeping the robot's connection: {}", ok.error().message);
}

}  // namespace handeye
