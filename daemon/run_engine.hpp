#pragma once
// The steps of every run, in order: move, settle, laser on + grab, laser off + grab, read the pose (and
// the joints), measure, take again while the target asks, record. What a capture measures and where to go
// next are the target's (calib/run_target); what is made of the captures is the evaluation's
// (daemon/evaluation); the run's state and the acceptance are the calibrator's. The engine only drives the
// devices and writes each take to the run before it says it is done.
//
// Threading: one thread (the daemon's device worker); every device call has its timeout.

#include <chrono>
#include <functional>
#include <future>
#include <memory>
#include <string>

#include "calib/capture.hpp"
#include "calib/run_state.hpp"
#include "calib/run_target.hpp"
#include "core/epson_pose.hpp"
#include "core/flange_reading.hpp"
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

struct EngineSettings {
  std::chrono::milliseconds settle{200};          // after a move, before the first frame
  std::chrono::milliseconds move_timeout{60000};  // one move
  std::chrono::milliseconds grab_timeout{2000};   // one frame
  double exposure_us = 2000.0;                    // applied once the camera is open
  double gain = 0.0;
};

struct CaptureOutcome;

// What the engine tells while it works (on its own thread) and asks before each move.
struct EngineHooks {
  std::function<void(RunPhase)> phase = [](RunPhase) {};
  std::function<void(const EpsonPose&)> pose = [](const EpsonPose&) {};  // every flange pose read
  std::function<bool()> stop = [] { return false; };                     // stop before the next move
  // Every move, planned or re-centred, before it is sent: a refusal fails the capture and the robot stays.
  std::function<Result<void>(const EpsonPose&)> check_move = [](const EpsonPose&) -> Result<void> {
    return {};
  };
  // Every failed call of the robot, the laser or the camera (for the metrics' count of device errors).
  std::function<void(const Error&)> device_error = [](const Error&) {};
  // Every take once measured, retakes too, before it is recorded: its frames (the live view shows them).
  std::function<void(const CaptureOutcome&, const Frame& laser_on, const Frame& laser_off)> taken =
      [](const CaptureOutcome&, const Frame&, const Frame&) {};
};

struct CaptureOutcome {
  std::string id;
  FlangeReading flange;  // the pose, and the joints where the robot reports them, read with the frames
  CaptureMeasurement measurement;
  std::optional<int> board = std::nullopt;  // which board it shows, when the target has two
  CaptureTiming timing;                     // where its time went, retakes included (dataset.json timing_ms)
};

class RunEngine {
 public:
  RunEngine(Devices devices, EngineSettings settings);

  void set_hooks(EngineHooks hooks) { hooks_ = std::move(hooks); }
  // Connects robot and camera on first use, and again after any failure.
  Result<void> connect();
  // One frame with the laser as it is (the live view): the camera opened if need be, not the robot, so
  // that the live image shows while the robot is unreachable; the laser is never switched.
  Result<Frame> grab_live(std::chrono::milliseconds timeout);
  // The flange as the robot reports it now: the pose, and the joints where it reports them.
  Result<FlangeReading> flange();
  Result<EpsonPose> pose();  // flange()'s pose
  Result<void> set_laser(bool on);
  // The laser as last switched through the engine, or as it said when the first live grab asked it;
  // nullopt before, or after a switch that failed.
  std::optional<bool> laser() const { return laser_; }
  // The robot's keep_alive() once connected (an unconnected robot has nothing to keep).
  Result<void> keep_alive();
  // f() on a thread of its own while this one keeps the robot alive (keep_alive() every second): work that
  // asks nothing of the robot (measuring and writing a capture, solving a run) takes seconds, minutes on a
  // loaded machine, and a controller closes Remote Ethernet silent past its timeout and stops the program:
  // its pose server is then gone for good.
  template <typename F>
  auto keeping_alive(F&& f) {
    auto work = std::async(std::launch::async, std::forward<F>(f));
    while (work.wait_for(std::chrono::seconds(1)) != std::future_status::ready) (void)keep_alive();
    return work.get();
  }

  // One capture where the robot stands, recorded in `run` under `id`.
  Result<CaptureOutcome> capture_here(RunDir& run, const std::string& id, const RunTarget& target);
  // Moves to `planned` and captures; takes it again while the target asks. Only the last take is
  // recorded: until then the pose has no capture, so a run stopped while it re-centres (a stop, an abort,
  // a crash) takes the pose again when it resumes, rather than keep a take that missed.
  Result<CaptureOutcome> capture_at(RunDir& run, const std::string& id, EpsonPose planned,
                                    const RunTarget& target);
  // Every pose of the run's plan whose capture is not yet recorded, in order; done(i, c) after pose i
  // (c: nothing when it was recorded before). A stop request ends it before the next move (refused).
  Result<void> capture_plan(RunDir& run, const RunTarget& target,
                            const std::function<void(size_t, const CaptureOutcome*)>& done);

  // The id of capture i of a plan.
  static std::string plan_capture_id(size_t i);

 private:
  // One take where the robot stands, not yet recorded: both frames, the flange reading, the measurement.
  struct Take {
    CaptureOutcome outcome;
    Frame laser_on, laser_off;
  };
  Result<Take> take(const std::string& id, const RunTarget& target);
  Result<CaptureOutcome> record(RunDir& run, const Take& take);
  Result<std::pair<Frame, Frame>> grab_pair(CaptureTiming& timing);
  std::unexpected<Error> failed(const Error& error, std::string_view context = "");
  std::unexpected<Error> lost(const Error& error, std::string_view context = "");
  Result<void> open_camera();

  Devices devices_;
  EngineSettings settings_;
  EngineHooks hooks_;
  bool connected_ = false;    // the robot
  bool camera_open_ = false;  // the camera, by connect() or grab_live()
  std::optional<bool> laser_;
  bool laser_asked_ = false;  // grab_live asked the laser its state
};

}  // namespace handeye
