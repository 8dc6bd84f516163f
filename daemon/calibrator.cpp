#include "daemon/calibrator.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <set>
#include <thread>

#include "calib/pose_plan.hpp"
#include "calib/result_format.hpp"
#include "io/dataset_io.hpp"

namespace handeye {
namespace {

std::string capture_id(size_t index) {
  return fmt::format("{:04d}", index + 1);
}

// The first NNNN not yet in the run: a generated id never replaces one the operator gave.
std::string free_capture_id(const RunDir& run) {
  size_t i = 0;
  while (run.has_capture(capture_id(i))) ++i;
  return capture_id(i);
}

// The flange pose that moves the sensor by `dy` along its Y_L (across the laser plane), under the nominal X:
// a centre measured at y_L = dy then lies on the plane.
EpsonPose shifted_across_plane(const EpsonPose& flange, const Eigen::Isometry3d& X, double dy) {
  const Eigen::Isometry3d shift(Eigen::Translation3d(0.0, dy, 0.0));
  return EpsonPose::from_isometry(flange.to_isometry() * X * shift * X.inverse());
}

std::vector<std::string> validate(const SolveReport& r, const ValidationLimits& v) {
  std::vector<std::string> problems;
  if (r.used_count() < v.min_used)
    problems.push_back(fmt::format("{} captures used, at least {} needed", r.used_count(), v.min_used));
  if (r.K_mm > v.max_K_mm) problems.push_back(fmt::format("K = {:.4f} mm exceeds {} mm", r.K_mm, v.max_K_mm));
  if (!(r.std_translation_mm.maxCoeff() <= v.max_std_mm))
    problems.push_back(fmt::format("translation std {:.4f} mm exceeds {} mm", r.std_translation_mm.maxCoeff(),
                                   v.max_std_mm));
  if (!(r.std_rotation_deg.maxCoeff() <= v.max_std_deg))
    problems.push_back(
        fmt::format("rotation std {:.4f} deg exceeds {} deg", r.std_rotation_deg.maxCoeff(), v.max_std_deg));
  return problems;
}

}  // namespace

std::string_view to_string(RunState state) {
  switch (state) {
    case RunState::idle:
      return "idle";
    case RunState::running:
      return "running";
    case RunState::solving:
      return "solving";
    case RunState::done:
      return "done";
    case RunState::error:
      return "error";
    case RunState::aborted:
      return "aborted";
  }
  return "idle";
}

Calibrator::Calibrator(DaemonConfig config, Devices devices, RunStore& store)
    : config_(std::move(config)),
      devices_(std::move(devices)),
      store_(store),
      pipeline_(config_.sensor, config_.target, config_.run.capture) {
  if (auto active = store_.active_result(); active && active->contains("run") && (*active)["run"].is_string())
    status_.result = (*active)["run"].get<std::string>();
}

CalibStatus Calibrator::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

void Calibrator::request_abort() {
  abort_ = true;
}

void Calibrator::arm() {
  abort_ = false;
}

template <typename F>
void Calibrator::update(F&& f) {
  std::lock_guard lock(mutex_);
  f(status_);
}

Result<void> Calibrator::ensure_connected() {
  if (connected_) return {};
  if (auto ok = devices_.robot->connect(); !ok) return fail(ok.error(), "robot: ");
  if (auto ok = devices_.camera->open(); !ok) return std::unexpected(ok.error());
  // Aravis applies them at open; a V4L2 device gets them here, or says it has no such control.
  for (auto ok : {devices_.camera->set_exposure_us(config_.camera.exposure_us),
                  devices_.camera->set_gain(config_.camera.gain)})
    if (!ok) spdlog::warn("{}", ok.error().message);
  connected_ = true;
  return {};
}

Result<std::pair<Frame, Frame>> Calibrator::grab_pair() {
  std::pair<Frame, Frame> frames;
  for (const bool on : {true, false}) {
    if (auto ok = devices_.laser->set(on); !ok) return std::unexpected(ok.error());
    std::this_thread::sleep_for(devices_.laser->settle_time());
    auto frame = devices_.camera->grab(config_.run.grab_timeout);
    if (!frame) return std::unexpected(frame.error());
    (on ? frames.first : frames.second) = std::move(*frame);
  }
  return frames;
}

// Grabs, reads the pose, measures and records the capture.
Result<CaptureOutcome> Calibrator::capture_at(RunDir& run, const std::string& id) {
  update([](CalibStatus& s) { s.phase = "grabbing"; });
  auto frames = grab_pair();
  if (!frames) return std::unexpected(frames.error());
  auto pose = devices_.robot->flange_pose();
  if (!pose) return fail(pose.error(), "robot: ");
  update([&](CalibStatus& s) {
    s.phase = "processing";
    s.pose = *pose;
  });
  CaptureOutcome out{id, *pose, pipeline_.measure(frames->first.image, frames->second.image), 0};
  if (auto ok = run.add_capture(id, *pose, frames->first, frames->second); !ok)
    return std::unexpected(ok.error());
  out.captures = static_cast<int>(run.index().captures.size());
  return out;
}

std::vector<EpsonPose> Calibrator::make_plan(int poses) const {
  PosePlanOptions options = config_.run.plan;
  if (poses > 0) options.poses = poses;
  std::vector<EpsonPose> plan;
  for (const PlannedPose& p :
       plan_poses(target_pose(config_.run), config_.run.nominal_X, config_.target, options, &config_.sensor))
    plan.push_back(p.flange);
  return plan;
}

std::unexpected<Error> Calibrator::fail_run(RunDir& run, const Error& error, RunState state) {
  connected_ = false;  // whatever failed, reconnect before the next command
  (void)run.set_state(state == RunState::aborted ? "aborted" : "interrupted");
  (void)devices_.laser->set(false);
  update([&](CalibStatus& s) {
    s.state = state;
    s.phase = "idle";
    s.error = error.message;
  });
  return std::unexpected(error);
}

Result<void> Calibrator::check_approach(const EpsonPose& here) const {
  const double mm =
      (here.to_isometry().translation() - config_.run.taught_pose.to_isometry().translation()).norm();
  if (mm <= config_.run.max_approach_mm) return {};
  return fail(
      ErrorKind::refused,
      fmt::format("the robot is {:.0f} mm from target.taught_pose (limit plan.max_approach_mm = {:.0f}): "
                  "teach the target, or jog the robot near it, before CALIB START",
                  mm, config_.run.max_approach_mm));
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

// Moves to the planned pose and captures; re-centres the line on the circle while it misses.
Result<CaptureOutcome> Calibrator::capture_planned(RunDir& run, const std::string& id, EpsonPose target) {
  for (int attempt = 0;; ++attempt) {
    update([](CalibStatus& s) { s.phase = "moving"; });
    if (auto ok = devices_.robot->move_to(target, config_.run.move_timeout); !ok)
      return fail(ok.error(), "robot: ");
    if (auto ok = pose(); !ok) return std::unexpected(ok.error());  // for POSE meanwhile
    update([](CalibStatus& s) { s.phase = "settling"; });
    std::this_thread::sleep_for(config_.run.settle);
    auto c = capture_at(run, id);
    if (!c) return c;
    const double miss = c->measurement.p_sensor.y();
    if (c->measurement.accepted() || attempt >= config_.run.nudges || !std::isfinite(miss) ||
        std::abs(miss) <= config_.run.capture.max_miss_mm || abort_)
      return c;
    target = shifted_across_plane(target, config_.run.nominal_X, miss);
  }
}

std::expected<void, Calibrator::Refusal> Calibrator::ready_to_run() {
  update([](CalibStatus& s) { s.pose.reset(); });  // POSE waits for this run's first reading
  auto here = pose();                              // connects
  if (!here) return std::unexpected(Refusal{true, refuse_start(here.error()).error()});
  if (auto ok = check_approach(*here); !ok)
    return std::unexpected(Refusal{false, refuse_start(ok.error()).error()});
  return {};
}

Result<SolveOutcome> Calibrator::run_auto(int poses, const std::optional<std::string>& resume,
                                          const std::function<void(const std::string&, int)>& started) {
  if (auto ok = ready_to_run(); !ok) return std::unexpected(ok.error().error);
  auto loaded =
      resume ? store_.load(*resume) : store_.create("auto", make_plan(poses), config_.sensor, config_.target);
  if (!loaded) return refuse_start(loaded.error());
  if (resume && (loaded->record().kind != "auto" || loaded->record().state == "done"))
    return refuse_start(
        Error{ErrorKind::refused,
              fmt::format("run {} is a {} run in state {}: only unfinished automatic runs resume", *resume,
                          loaded->record().kind, loaded->record().state)});
  current_ = std::move(*loaded);
  RunDir& run = *current_;
  if (auto ok = run.set_state("running"); !ok) return refuse_start(ok.error());
  accepted_ = resume ? accepted_in(run) : std::set<std::string>{};
  const std::vector<EpsonPose> plan = run.record().plan;
  update([&](CalibStatus& s) {
    s = {RunState::running, 0,        static_cast<int>(plan.size()),
         run.record().id,   "moving", static_cast<int>(accepted_.size()),
         s.result,          "",       s.pose};
  });
  started(run.record().id, static_cast<int>(plan.size()));
  for (size_t i = 0; i < plan.size(); ++i) {
    if (abort_) return fail_run(run, Error{ErrorKind::refused, "aborted by request"}, RunState::aborted);
    if (const std::string id = capture_id(i); !run.has_capture(id)) {
      auto c = capture_planned(run, id, plan[i]);
      if (!c) return fail_run(run, c.error(), RunState::error);
      count(*c);
    }
    update([&](CalibStatus& s) { s.progress = static_cast<int>(i + 1); });
  }
  (void)devices_.laser->set(false);
  if (abort_) return fail_run(run, Error{ErrorKind::refused, "aborted by request"}, RunState::aborted);
  return solve_run(run);
}

// A run that could not begin: nothing was moved; the state stays, the error is said.
std::unexpected<Error> Calibrator::refuse_start(const Error& error) {
  update([&](CalibStatus& s) { s.error = error.message; });
  return std::unexpected(error);
}

Result<CaptureOutcome> Calibrator::capture(const std::optional<std::string>& id) {
  if (auto ok = ensure_connected(); !ok) return std::unexpected(ok.error());
  if (!current_ || current_->record().kind != "manual") {
    auto run = store_.create("manual", {}, config_.sensor, config_.target);
    if (!run) return std::unexpected(run.error());
    current_ = std::move(*run);
    accepted_.clear();
    update([&](CalibStatus& s) {
      s = {RunState::idle, 0, 0, current_->record().id, "idle", 0, s.result, "", s.pose};
    });
  }
  auto c = capture_at(*current_, id.value_or(free_capture_id(*current_)));
  if (c)
    count(*c);
  else
    connected_ = false;
  (void)devices_.laser->set(false);
  update([](CalibStatus& s) { s.phase = "idle"; });
  return c;
}

Result<SolveOutcome> Calibrator::solve_current() {
  if (!current_) return fail(ErrorKind::not_found, "no run to solve: CAPTURE at some poses, or CALIB START");
  return solve_run(*current_);
}

Result<SolveOutcome> Calibrator::solve_run(RunDir& run) {
  update([](CalibStatus& s) {
    s.state = RunState::solving;
    s.phase = "solving";
  });
  auto outcome = [&]() -> Result<SolveOutcome> {
    // From the files, as `handeye solve DIR` does: the recorded run reproduces this result exactly.
    auto dataset = load_dataset(run.path());
    if (!dataset) return std::unexpected(dataset.error());
    auto measured = measure_dataset(*dataset, config_.run.capture);
    if (!measured) return std::unexpected(measured.error());
    auto report = solve(measured->observations);
    if (!report) return std::unexpected(report.error());
    SolveOutcome o{
        run.record().id, std::move(*report), static_cast<int>(dataset->index.captures.size()), false, {}};
    o.problems = validate(o.report, config_.run.limits);
    o.accepted = o.problems.empty();
    return o;
  }();
  Result<void> written =
      outcome ? run.write_result(result_document(*outcome)) : std::unexpected(outcome.error());
  if (written && outcome->accepted) written = store_.accept(result_document(*outcome));
  const bool accepted = written && outcome->accepted;
  if (run.record().kind == "auto") {  // an automatic run ends here, whatever the solve gave
    if (auto ok = run.set_state(accepted ? "done" : "failed"); !ok && written) written = ok;
  }
  update([&](CalibStatus& s) {
    s.state = written ? RunState::done : RunState::error;  // done: solved, accepted or not
    s.phase = "idle";
    if (accepted) s.result = run.record().id;
    s.error = !outcome   ? outcome.error().message
              : !written ? written.error().message
              : accepted ? ""
                         : fmt::format("result not accepted: {}", fmt::join(outcome->problems, "; "));
  });
  if (!written) return std::unexpected(written.error());
  return outcome;
}

Result<void> Calibrator::set_laser(bool on) {
  return devices_.laser->set(on);
}

Result<EpsonPose> Calibrator::pose() {
  if (auto ok = ensure_connected(); !ok) return std::unexpected(ok.error());
  auto p = devices_.robot->flange_pose();
  if (!p) {
    connected_ = false;
    return fail(p.error(), "robot: ");
  }
  update([&](CalibStatus& s) { s.pose = *p; });
  return p;
}

nlohmann::json Calibrator::result_document(const SolveOutcome& o) {
  nlohmann::json j = result_json(o.report);
  j["run"] = o.run;
  j["accepted"] = o.accepted;
  j["validation"] = o.problems;
  j["captures_recorded"] = o.total;
  return j;
}

}  // namespace handeye
