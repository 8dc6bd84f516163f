#include "daemon/run_engine.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <thread>

namespace handeye {
namespace {

// The milliseconds since it was made or last called: a capture's parts, timed one after another.
class Lap {
 public:
  double operator()() {
    const auto now = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - from_).count();
    from_ = now;
    return ms;
  }

 private:
  std::chrono::steady_clock::time_point from_ = std::chrono::steady_clock::now();
};

}  // namespace

RunEngine::RunEngine(Devices devices, EngineSettings settings)
    : devices_(std::move(devices)), settings_(settings) {}

std::string RunEngine::plan_capture_id(size_t i) {
  return fmt::format("{:04d}", i + 1);
}

// A device's failure, counted.
std::unexpected<Error> RunEngine::failed(const Error& error, std::string_view context) {
  hooks_.device_error(error);
  return fail(error, context);
}

// Whatever failed, connect again before the next command.
std::unexpected<Error> RunEngine::lost(const Error& error, std::string_view context) {
  connected_ = camera_open_ = false;
  return failed(error, context);
}

Result<void> RunEngine::connect() {
  if (!connected_) {
    if (auto ok = devices_.robot->connect(); !ok) return failed(ok.error(), "robot: ");
    connected_ = true;
  }
  return open_camera();
}

Result<void> RunEngine::open_camera() {
  if (camera_open_) return {};
  if (auto ok = devices_.camera->open(); !ok) return failed(ok.error());
  // Aravis applies them at open; a V4L2 device gets them here, or says it has no such control.
  for (auto ok :
       {devices_.camera->set_exposure_us(settings_.exposure_us), devices_.camera->set_gain(settings_.gain)})
    if (!ok) spdlog::warn("{}", ok.error().message);
  camera_open_ = true;
  return {};
}

Result<Frame> RunEngine::grab_live(std::chrono::milliseconds timeout) {
  if (auto ok = open_camera(); !ok) return std::unexpected(ok.error());
  if (!laser_ && !laser_asked_) {  // once: a laser that cannot say must not slow every live grab
    laser_asked_ = true;
    if (auto on = devices_.laser->state()) laser_ = *on;
  }
  auto frame = devices_.camera->grab(timeout);
  if (frame) return frame;
  camera_open_ = false;  // opened again by the next grab or command; the robot's connection stays kept alive
  return failed(frame.error());
}

Result<FlangeReading> RunEngine::flange() {
  if (auto ok = connect(); !ok) return std::unexpected(ok.error());
  auto reading = devices_.robot->flange_pose();
  if (!reading) return lost(reading.error(), "robot: ");
  hooks_.pose(reading->pose);
  return reading;
}

Result<EpsonPose> RunEngine::pose() {
  auto reading = flange();
  if (!reading) return std::unexpected(reading.error());
  return reading->pose;
}

Result<void> RunEngine::keep_alive() {
  if (!connected_) return {};
  if (auto ok = devices_.robot->keep_alive(); !ok) return lost(ok.error(), "robot: ");
  return {};
}

Result<void> RunEngine::set_laser(bool on) {
  laser_.reset();
  if (auto ok = devices_.laser->set(on); !ok) return failed(ok.error());
  laser_ = on;
  return {};
}

Result<std::pair<Frame, Frame>> RunEngine::grab_pair(CaptureTiming& timing) {
  std::pair<Frame, Frame> frames;
  Lap lap;
  for (const bool on : {true, false}) {
    laser_.reset();
    if (auto ok = devices_.laser->set(on); !ok) return std::unexpected(ok.error());
    laser_ = on;
    std::this_thread::sleep_for(devices_.laser->settle_time());
    timing.laser += lap();
    auto frame = devices_.camera->grab(settings_.grab_timeout);
    timing.grab += lap();
    if (!frame) return std::unexpected(frame.error());
    (on ? frames.first : frames.second) = std::move(*frame);
  }
  return frames;
}

Result<RunEngine::Take> RunEngine::take(const std::string& id, const RunTarget& target) {
  if (auto ok = connect(); !ok) return std::unexpected(ok.error());
  hooks_.phase(RunPhase::grabbing);
  CaptureTiming timing;
  auto frames = grab_pair(timing);
  Lap lap;
  (void)set_laser(false);  // whatever happened, the laser is not left on
  timing.laser += lap();
  if (!frames) return lost(frames.error());
  auto reading = devices_.robot->flange_pose();
  timing.move += lap();
  if (!reading) return lost(reading.error(), "robot: ");
  hooks_.pose(reading->pose);
  hooks_.phase(RunPhase::processing);
  auto measurement = keeping_alive([&] { return target.measure(frames->first.image, frames->second.image); });
  timing.measure += lap();
  Take taken{{.id = id, .flange = *reading, .measurement = std::move(measurement), .timing = timing},
             std::move(frames->first),
             std::move(frames->second)};
  hooks_.taken(taken.outcome, taken.laser_on, taken.laser_off);
  return taken;
}

Result<CaptureOutcome> RunEngine::record(RunDir& run, const Take& take) {
  auto added = keeping_alive([&] {
    return run.add_capture(take.outcome.id, take.outcome.flange, take.laser_on, take.laser_off,
                           take.outcome.board, take.outcome.timing);
  });
  if (!added) return std::unexpected(added.error());
  CaptureOutcome recorded = take.outcome;
  const auto& captures = run.index().captures;
  const auto it = std::ranges::find(captures, recorded.id, &DatasetCapture::id);
  if (it != captures.end() && it->timing) recorded.timing = *it->timing;  // with the images' writing
  return recorded;
}

Result<CaptureOutcome> RunEngine::capture_here(RunDir& run, const std::string& id, const RunTarget& target) {
  auto here = take(id, target);
  if (!here) return std::unexpected(here.error());
  return record(run, *here);
}

Result<CaptureOutcome> RunEngine::capture_at(RunDir& run, const std::string& id, EpsonPose planned,
                                             const RunTarget& target) {
  CaptureTiming timing;  // of every take of the pose
  for (int attempt = 0;; ++attempt) {
    if (hooks_.stop()) return fail(ErrorKind::refused, "stopped by request");
    if (auto ok = hooks_.check_move(planned); !ok) return std::unexpected(ok.error());
    if (auto ok = connect(); !ok) return std::unexpected(ok.error());
    hooks_.phase(RunPhase::moving);
    Lap lap;
    if (auto ok = devices_.robot->move_to(planned, settings_.move_timeout); !ok)
      return lost(ok.error(), "robot: ");
    if (auto p = pose(); !p) return std::unexpected(p.error());  // for POSE while the run holds the robot
    timing.move += lap();
    hooks_.phase(RunPhase::settling);
    std::this_thread::sleep_for(settings_.settle);
    timing.settle += lap();
    auto here = take(id, target);
    if (!here) return std::unexpected(here.error());
    timing += here->outcome.timing;
    here->outcome.timing = timing;
    auto again = target.retake(planned, here->outcome.measurement, attempt);
    here->outcome.board = target.board_of(planned);
    if (!again) return record(run, *here);
    planned = *again;
  }
}

Result<void> RunEngine::capture_plan(RunDir& run, const RunTarget& target,
                                     const std::function<void(size_t, const CaptureOutcome*)>& done) {
  const std::vector<EpsonPose> plan = run.record().plan;
  for (size_t i = 0; i < plan.size(); ++i) {
    const std::string id = plan_capture_id(i);
    if (run.has_capture(id)) {
      done(i, nullptr);
      continue;
    }
    auto c = capture_at(run, id, plan[i], target);
    if (!c) return std::unexpected(c.error());
    done(i, &*c);
  }
  hooks_.phase(RunPhase::idle);
  return {};
}

}  // namespace handeye
