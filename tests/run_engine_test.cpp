// The run engine and the calibrator in-process, against a fake cell (tests/support/fake_cell): a robot
// that stands where it is told, a laser that is on or off, and a camera that renders the simulated world's
// view at the robot's true pose and the laser's state at the grab. Truth is the world's X; no sockets, no
// threads.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "daemon/calibrator.hpp"
#include "io/dataset_io.hpp"
#include "sim/scene_render.hpp"
#include "sim/sim_devices.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/fake_cell.hpp"
#include "tests/support/result_document.hpp"

namespace handeye {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class RunEngineTest : public testing::FakeCellTest {
 protected:
  Result<RunOutcome> run(Calibrator& calibrator, const std::optional<std::string>& resume = {},
                         RunKind kind = RunKind::automatic, std::optional<TargetKind> target = {}) {
    calibrator.arm();
    return calibrator.run_auto(kind, target, 0, resume, [&](const std::string& id, int) { started_ = id; });
  }
  // A sensor run of `poses` views from a nominal sensor model, the robot over the board.
  void configure_sensor_run(int poses) {
    config_.sensor = nominal_sensor(cell_.world);
    config_.chessboard.taught_pose = SimDevices::taught_pose(cell_.world, TargetKind::chessboard);
    config_.chessboard.plan.poses = poses;
    config_.chessboard.limits.min_used = 6;
    cell_.pose = *config_.chessboard.taught_pose;
  }
  // The run's state as the store has it on disk.
  RunState stored_state(const std::string& id) const {
    auto r = store_.load(id);
    return r ? r->record().state : RunState::error;
  }

  std::string started_;
};

double rotation_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

TEST_F(RunEngineTest, AnAutomaticRunFindsTheWorldsX) {
  Calibrator calibrator(config_, devices(), store_);
  auto outcome = run(calibrator);
  ASSERT_TRUE(outcome) << outcome.error().message;
  ASSERT_TRUE(outcome->hand_eye);
  const SolveReport& r = *outcome->hand_eye;
  EXPECT_EQ(r.used_count(), 10);
  // 10 poses, robot noise 0.02 mm / 0.005 deg, image noise: the whole daemon reaches ~0.08 mm / 0.08 deg
  // with 18; these bounds are about three times that for 10.
  EXPECT_LT((r.T_flange_sensor_rigid.translation() - cell_.world.T_flange_sensor.translation()).norm(), 0.4);
  EXPECT_LT(rotation_deg(r.T_flange_sensor_rigid.linear(), cell_.world.T_flange_sensor.linear()), 0.4);
  EXPECT_TRUE(outcome->accepted) << outcome->brief();
  EXPECT_EQ(stored_state(started_), RunState::done);
  EXPECT_EQ(calibrator.status().state, RunState::done);
  EXPECT_EQ(calibrator.status().progress, 10);
  EXPECT_EQ(calibrator.status().result, started_);
  EXPECT_EQ(cell_.moves, 10);  // planned with the true X: no re-centring
  EXPECT_FALSE(cell_.laser_on);
  EXPECT_TRUE(store_.active_result());
}

// Every capture records the joints read with its pose (DESIGN.md 13), in dataset.json; a robot that
// reports none records none, and its run is done all the same.
TEST_F(RunEngineTest, EveryCaptureRecordsTheJointsReadWithItsPose) {
  {
    Calibrator calibrator(config_, devices(), store_);
    ASSERT_TRUE(run(calibrator));
  }
  const std::vector<DatasetCapture> captures = store_.load(started_)->index().captures;
  ASSERT_EQ(captures.size(), 10u);
  for (size_t i = 0; i < captures.size(); ++i) {
    ASSERT_TRUE(captures[i].joints) << captures[i].id;
    EXPECT_EQ((*captures[i].joints)[0], static_cast<double>(i + 1)) << captures[i].id;  // after its move
  }
  cell_.reports_joints = false;
  cell_.pose = config_.run.taught_pose;
  Calibrator calibrator(config_, devices(), store_);
  ASSERT_TRUE(run(calibrator));
  EXPECT_EQ(stored_state(started_), RunState::done);
  const auto without = store_.load(started_);
  ASSERT_TRUE(without) << without.error().message;
  for (const DatasetCapture& c : without->index().captures) EXPECT_FALSE(c.joints) << c.id;
}

// Each capture records where its time went (dataset.json timing_ms), each part where it was spent: moves,
// settles and laser switches that take known times here are found in their parts, retakes included.
TEST_F(RunEngineTest, EachCaptureRecordsWhereItsTimeWent) {
  cell_.move_time = 60ms;
  cell_.laser_settle = 10ms;
  config_.run.settle = 25ms;
  const auto before = std::chrono::steady_clock::now();
  {
    Calibrator calibrator(config_, devices(), store_);
    ASSERT_TRUE(run(calibrator));
    const double last_ms = calibrator.status().capture_ms;
    const std::vector<DatasetCapture> captures = store_.load(started_)->index().captures;
    ASSERT_TRUE(captures.back().timing);
    EXPECT_NEAR(last_ms, captures.back().timing->total(), 0.5) << "STATUS capture_ms";
  }
  const double run_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - before).count();
  const std::vector<DatasetCapture> captures = store_.load(started_)->index().captures;
  ASSERT_EQ(captures.size(), 10u);
  double total_ms = 0.0;
  for (const DatasetCapture& c : captures) {
    ASSERT_TRUE(c.timing) << c.id;
    const CaptureTiming& t = *c.timing;
    // One move (planned with the true X: no re-centring), one settle, three laser switches (on, off, and
    // off after the frames), two of them settling.
    EXPECT_GE(t.move, 60.0) << c.id;
    EXPECT_LT(t.move, 60.0 + 50.0) << c.id;
    EXPECT_GE(t.settle, 25.0) << c.id;
    EXPECT_LT(t.settle, 25.0 + 50.0) << c.id;
    EXPECT_GE(t.laser, 20.0) << c.id;
    EXPECT_LT(t.laser, 20.0 + 50.0) << c.id;
    EXPECT_GT(t.grab, 0.0) << c.id;  // the fake camera renders each view
    EXPECT_GT(t.measure, 0.0) << c.id;
    EXPECT_GT(t.write, 0.0) << c.id;  // two PNGs
    total_ms += t.total();
  }
  EXPECT_LT(total_ms, run_ms) << "the captures' parts are parts of the run's time";
  EXPECT_EQ(cell_.moves, 10);
}

// A run whose image was cut short on disk (a crash, a full disk, a copy): CALIB SOLVE leaves that capture
// out, with the reason, and solves the others; the run is done, not in error.
TEST_F(RunEngineTest, ASolveLeavesOutACaptureWhoseImageCannotBeRead) {
  Calibrator calibrator(config_, devices(), store_);
  ASSERT_TRUE(run(calibrator));
  const fs::path run_dir = store_.load(started_)->path();
  const DatasetCapture cut = store_.load(started_)->index().captures[3];
  fs::resize_file(run_dir / cut.laser_on, fs::file_size(run_dir / cut.laser_on) / 2);
  auto resolved = calibrator.solve_current();
  ASSERT_TRUE(resolved) << resolved.error().message;
  EXPECT_EQ(resolved->hand_eye->used_count(), 9);
  EXPECT_EQ(resolved->recorded, 10);
  EXPECT_EQ(stored_state(started_), RunState::done);
  auto measured = measure_dataset(*load_dataset(run_dir), config_.run.capture);
  ASSERT_TRUE(measured);
  ASSERT_EQ(measured->captures.size(), 10u);
  EXPECT_EQ(measured->captures[3].rejection, Rejection::bad_image);
  EXPECT_NE(measured->captures[3].reason.find(cut.laser_on), std::string::npos)
      << measured->captures[3].reason;
}

// Table 3's check in the daemon: new poses (none of them the calibration plan's), each centre mapped to the
// base frame with the active result's X. The true X gathers them at the true centre; an X 1 mm off spreads
// them, and the verification does not pass.
TEST_F(RunEngineTest, AVerificationRunChecksTheActiveResultOnNewPoses) {
  config_.run.verify_poses = 8;
  config_.run.limits.max_K_mm = 0.2;
  Calibrator calibrator(config_, devices(), store_);
  auto none = run(calibrator, {}, RunKind::verify);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, ErrorKind::not_found);  // nothing to verify yet
  auto accept_X = [&](const Eigen::Isometry3d& X, const std::string& run_id) {
    ASSERT_TRUE(store_.accept(result_document(run_id, X)));
  };
  accept_X(cell_.world.T_flange_sensor, "truth");
  auto verified = run(calibrator, {}, RunKind::verify);
  ASSERT_TRUE(verified) << verified.error().message;
  EXPECT_TRUE(verified->accepted) << verified->brief();
  const nlohmann::json& v = verified->document;
  EXPECT_EQ(v["format"], "handeye-verify/1");
  EXPECT_EQ(v["result_run"], "truth");
  ASSERT_EQ(v["points_base"].size(), 8u);
  EXPECT_LE(v["K_mm"].get<double>(), 0.08);
  const Eigen::Vector3d mean(v["mean_base"][0], v["mean_base"][1], v["mean_base"][2]);
  EXPECT_LT((mean - cell_.world.T_base_target.translation()).norm(), 0.05);
  auto run_dir = store_.load(started_);
  ASSERT_TRUE(run_dir);
  const std::vector<EpsonPose> calibration_plan =
      CircleTarget({config_.sensor,
                    config_.target,
                    config_.run.capture,
                    config_.run.plan,
                    placement(config_.run.target_pose, config_.run.taught_pose, config_.run),
                    {}})
          .plan(8);
  for (const EpsonPose& p : run_dir->record().plan)
    for (const EpsonPose& c : calibration_plan)
      EXPECT_GT((p.to_isometry().translation() - c.to_isometry().translation()).norm(), 0.1);
  EXPECT_TRUE(calibrator.status().result.empty());  // a verification publishes no result

  Eigen::Isometry3d wrong = cell_.world.T_flange_sensor;
  wrong.translation().x() += 1.0;
  accept_X(wrong, "wrong");
  cell_.pose = config_.run.taught_pose;
  auto failed = run(calibrator, {}, RunKind::verify);
  ASSERT_TRUE(failed) << failed.error().message;
  EXPECT_FALSE(failed->accepted);
  EXPECT_GT(failed->document["K_mm"].get<double>(), 0.3);
  EXPECT_EQ(stored_state(started_), RunState::failed);
}

// A verification on the sphere stopped by a fault resumes on the sphere (its dataset's target), not on
// one asked for; one whose verified-result.json is gone does not resume at all, and moves nothing.
TEST_F(RunEngineTest, AVerificationResumesOnItsOwnTargetWithTheResultItChecks) {
  config_.run.verify_poses = 6;
  config_.sphere.taught_pose = SimDevices::taught_pose(cell_.world, TargetKind::sphere);
  cell_.pose = *config_.sphere.taught_pose;
  ASSERT_TRUE(store_.accept(result_document("truth", cell_.world.T_flange_sensor)));
  Calibrator calibrator(config_, devices(), store_);
  cell_.fail_move = 3;
  ASSERT_FALSE(run(calibrator, {}, RunKind::verify, TargetKind::sphere));
  const std::string id = started_;
  cell_.fail_move = -1;
  cell_.pose = *config_.sphere.taught_pose;
  auto other = run(calibrator, id, RunKind::verify, TargetKind::circle);
  ASSERT_FALSE(other);
  EXPECT_EQ(other.error().kind, ErrorKind::refused) << other.error().message;
  auto resumed = run(calibrator, id, RunKind::verify);
  ASSERT_TRUE(resumed) << resumed.error().message;
  EXPECT_EQ(resumed->document["target"], "sphere");
  EXPECT_EQ(resumed->document["result_run"], "truth");
  EXPECT_EQ(resumed->document["points_base"].size(), 6u);
  EXPECT_TRUE(resumed->accepted) << resumed->brief();

  cell_.pose = *config_.sphere.taught_pose;
  cell_.fail_move = cell_.moves + 2;
  ASSERT_FALSE(run(calibrator, {}, RunKind::verify, TargetKind::sphere));
  cell_.pose = *config_.sphere.taught_pose;
  cell_.fail_move = -1;
  fs::remove(dir_ / "runs" / started_ / "verified-result.json");
  const int moves = cell_.moves;
  auto lost = run(calibrator, started_, RunKind::verify);
  ASSERT_FALSE(lost);
  EXPECT_EQ(lost.error().kind, ErrorKind::refused);
  EXPECT_EQ(cell_.moves, moves);
}

TEST_F(RunEngineTest, ALaserThatMissesTheCentreIsReCentredOnIt) {
  // The drawing's X is 2 mm off across the laser plane, and the target's pose is known (target.pose): every
  // planned line misses the centre by about 2 mm.
  config_.run.nominal_X.translation() += cell_.world.T_flange_sensor.linear() * Eigen::Vector3d(0, 2.0, 0);
  config_.run.target_pose = EpsonPose::from_isometry(cell_.world.T_base_target);
  config_.run.plan.poses = 3;
  config_.run.limits.min_used = 3;
  cell_.move_time = 40ms;
  Calibrator calibrator(config_, devices(), store_);
  (void)run(calibrator);  // three captures do not make an accepted result; the captures are the point
  auto run_dir = store_.load(started_);
  ASSERT_TRUE(run_dir);
  EXPECT_EQ(run_dir->index().captures.size(), 3u);
  EXPECT_GT(cell_.moves, 3);  // at least one re-centring move
  EXPECT_LE(cell_.moves, 3 * (1 + config_.run.nudges));
  EXPECT_EQ(calibrator.status().captures, 3);  // each pose ends accepted
  // A capture's time is that of all its takes: the recorded captures' moves are every move made.
  double move_ms = 0.0;
  for (const DatasetCapture& c : run_dir->index().captures) move_ms += c.timing ? c.timing->move : 0.0;
  EXPECT_GE(move_ms, 40.0 * cell_.moves);
  EXPECT_LT(move_ms, (40.0 + 50.0) * cell_.moves);
}

// A pose is done when its last take is recorded: a stop or an abort while the laser is re-centred on a
// missed centre leaves the pose without a capture (not with the missed take), and the resumed run takes
// it again, so that every pose ends accepted.
TEST_F(RunEngineTest, APoseWhoseReCentringWasStoppedIsTakenAgainOnResume) {
  config_.run.nominal_X.translation() += cell_.world.T_flange_sensor.linear() * Eigen::Vector3d(0, 2.0, 0);
  config_.run.target_pose = EpsonPose::from_isometry(cell_.world.T_base_target);
  config_.run.plan.poses = 3;
  config_.run.limits.min_used = 3;
  for (const bool abort : {true, false}) {
    Calibrator calibrator(config_, devices(), store_);
    cell_.pose = config_.run.taught_pose;
    cell_.moves = 0;
    // The request arrives while the first pose's first take is grabbed: the laser misses its centre by
    // some 2 mm, and the next move would re-centre it.
    cell_.on_grab = [&] {
      if (cell_.moves == 1) abort ? calibrator.request_abort() : calibrator.request_stop();
    };
    ASSERT_FALSE(run(calibrator));
    EXPECT_EQ(cell_.moves, 1);
    EXPECT_EQ(stored_state(started_), abort ? RunState::aborted : RunState::interrupted);
    EXPECT_FALSE(store_.load(started_)->has_capture(RunEngine::plan_capture_id(0)))
        << "a missed take is not the pose's capture";
    cell_.on_grab = [] {};
    cell_.pose = config_.run.taught_pose;
    (void)run(calibrator, started_);  // three captures make no accepted result; the captures are the point
    EXPECT_EQ(calibrator.status().captures, 3) << "every pose ends accepted";
    EXPECT_EQ(store_.load(started_)->index().captures.size(), 3u);
  }
}

TEST_F(RunEngineTest, AFaultStopsTheRunWhichResumesWhereItStopped) {
  config_.run.plan.poses = 7;
  config_.run.limits.min_used = 7;
  cell_.fail_move = 4;
  Calibrator calibrator(config_, devices(), store_);
  auto failed = run(calibrator);
  ASSERT_FALSE(failed);
  EXPECT_EQ(failed.error().kind, ErrorKind::device);
  EXPECT_EQ(stored_state(started_), RunState::error);
  EXPECT_EQ(calibrator.status().state, RunState::error);
  EXPECT_EQ(calibrator.status().progress, 4);
  EXPECT_FALSE(cell_.laser_on);
  // Back to the taught pose, as an operator would, and resume: only the three poses left are visited.
  cell_.pose = config_.run.taught_pose;
  cell_.fail_move = -1;
  const int moves_before = cell_.moves;
  auto resumed = run(calibrator, started_);
  ASSERT_TRUE(resumed) << resumed.error().message;
  EXPECT_EQ(cell_.moves - moves_before, 3);
  EXPECT_EQ(resumed->hand_eye->used_count(), 7);
  EXPECT_EQ(calibrator.status().progress, 7);
  EXPECT_EQ(stored_state(started_), RunState::done);
}

TEST_F(RunEngineTest, AbortAndStopEndTheRunBeforeTheNextMove) {
  for (const bool abort : {true, false}) {
    Calibrator calibrator(config_, devices(), store_);
    cell_.moves = 0;
    cell_.pose = config_.run.taught_pose;
    // The request arrives while pose 3 is grabbed, as from the io thread.
    cell_.on_grab = [&] {
      if (cell_.moves == 3) abort ? calibrator.request_abort() : calibrator.request_stop();
    };
    auto stopped = run(calibrator);
    ASSERT_FALSE(stopped);
    EXPECT_EQ(cell_.moves, 3) << "no move after the request";
    const RunState expected = abort ? RunState::aborted : RunState::interrupted;
    EXPECT_EQ(stored_state(started_), expected);
    EXPECT_EQ(calibrator.status().state, expected);
    EXPECT_EQ(store_.load(started_)->index().captures.size(), 3u) << "the capture in hand is kept";
    EXPECT_FALSE(cell_.laser_on);
  }
}

TEST_F(RunEngineTest, NoMoveWhenTheRobotIsFarFromTheTaughtPose) {
  cell_.pose.x_mm += 400.0;
  Calibrator calibrator(config_, devices(), store_);
  auto refused = run(calibrator);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::refused);
  EXPECT_EQ(cell_.moves, 0);
  EXPECT_TRUE(store_.list().empty());  // nothing was started
  EXPECT_FALSE(calibrator.status().state);
  EXPECT_NE(calibrator.status().error.value_or(Error{}).message.find("plan.max_approach_mm"),
            std::string::npos);
}

TEST_F(RunEngineTest, ACameraTimeoutIsATimeoutAndTheCaptureIsNotRecorded) {
  cell_.camera_times_out = true;
  Calibrator calibrator(config_, devices(), store_);
  auto c = calibrator.capture(std::nullopt);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().kind, ErrorKind::timeout);
  EXPECT_FALSE(cell_.laser_on);
  const auto runs = store_.list();
  ASSERT_EQ(runs.size(), 1u);
  auto run_dir = store_.load(runs[0].id);
  ASSERT_TRUE(run_dir);
  EXPECT_TRUE(run_dir->index().captures.empty());
}

TEST_F(RunEngineTest, SensorStartWithoutAChessboardMovesNothing) {
  Calibrator calibrator(config_, devices(), store_);
  auto refused = run(calibrator, {}, RunKind::sensor);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::not_found);
  EXPECT_NE(refused.error().message.find("chessboard.taught_pose"), std::string::npos);
  EXPECT_EQ(cell_.moves, 0);
  EXPECT_TRUE(store_.list().empty());
}

// A sensor run from a nominal model: the calibrated model replaces it for the next run, on disk
// (active-sensor.yaml) and in the run after it, which records which sensor run it used.
TEST_F(RunEngineTest, AnAcceptedSensorRunIsTheModelOfTheRunsAfterIt) {
  configure_sensor_run(12);
  Calibrator calibrator(config_, devices(), store_);
  auto outcome = run(calibrator, {}, RunKind::sensor);
  ASSERT_TRUE(outcome) << outcome.error().message;
  ASSERT_TRUE(outcome->accepted) << outcome->brief();
  ASSERT_TRUE(outcome->sensor);
  const double fx_true = cell_.world.sensor.camera_matrix(0, 0);
  EXPECT_NEAR(outcome->sensor->sensor.camera_matrix(0, 0), fx_true, 1e-3 * fx_true);  // nominal: 1 % off
  auto active = store_.active_sensor();
  ASSERT_TRUE(active && *active);
  EXPECT_EQ((*active)->model.to_yaml(), outcome->sensor->sensor.to_yaml());
  EXPECT_EQ((*active)->run, started_);
  EXPECT_EQ(calibrator.status().sensor, started_);
  EXPECT_TRUE(calibrator.status().result.empty());  // a sensor model is not a hand-eye result
  const std::string sensor_run = started_;

  cell_.pose = config_.run.taught_pose;  // the operator jogs to the circle target
  auto c = calibrator.capture(std::nullopt);
  ASSERT_TRUE(c) << c.error().message;
  auto manual = store_.load(calibrator.status().run);
  ASSERT_TRUE(manual);
  EXPECT_EQ(manual->record().sensor_run, sensor_run);
  auto used = load_dataset(manual->path());
  ASSERT_TRUE(used) << used.error().message;
  EXPECT_EQ(used->sensor.to_yaml(), outcome->sensor->sensor.to_yaml());
}

// A sensor run stopped by a fault resumes as one (SENSOR START resume=) and is accepted; CALIB SOLVE, a
// hand-eye solve, refuses it rather than solve a chessboard as a circle.
TEST_F(RunEngineTest, ASensorRunResumesAfterAFaultAndIsNoHandEyeSolve) {
  configure_sensor_run(8);
  cell_.fail_move = 3;
  Calibrator calibrator(config_, devices(), store_);
  auto stopped = run(calibrator, {}, RunKind::sensor);
  ASSERT_FALSE(stopped);
  EXPECT_EQ(stored_state(started_), RunState::error);
  const std::string id = started_;
  EXPECT_FALSE(calibrator.resumable(id, RunKind::automatic));  // not as a hand-eye run
  cell_.pose = *config_.chessboard.taught_pose;
  auto resumed = run(calibrator, id, RunKind::sensor);
  ASSERT_TRUE(resumed) << resumed.error().message;
  EXPECT_TRUE(resumed->accepted) << resumed->brief();
  EXPECT_EQ(resumed->recorded, 8);
  EXPECT_EQ(calibrator.status().sensor, id);
  auto solve = calibrator.solve_current();
  ASSERT_FALSE(solve);
  EXPECT_EQ(solve.error().kind, ErrorKind::refused);
  EXPECT_EQ(stored_state(id), RunState::done);
}

// The board is not where the configuration says: no view finds it, the run ends in error with the
// reason, and the configured model stays the active one.
TEST_F(RunEngineTest, ASensorRunThatNeverSeesTheBoardChangesNothing) {
  configure_sensor_run(6);
  const EpsonPose board = EpsonPose::from_isometry(cell_.world.T_base_board);
  config_.chessboard.pose =
      EpsonPose{board.x_mm + 90.0, board.y_mm, board.z_mm, board.u_deg, board.v_deg, board.w_deg};
  Calibrator calibrator(config_, devices(), store_);
  auto outcome = run(calibrator, {}, RunKind::sensor);
  ASSERT_FALSE(outcome);
  EXPECT_NE(outcome.error().message.find("0 usable chessboard views, 6 needed"), std::string::npos)
      << outcome.error().message;
  EXPECT_EQ(stored_state(started_), RunState::error);
  EXPECT_FALSE(fs::exists(dir_ / "active-sensor.yaml"));
  EXPECT_TRUE(calibrator.status().sensor.empty());
}

// A target.pose far from where the taught pose puts the target (793 mm, as a typo would): the robot starts
// at the taught pose, so the approach check passes, but the first planned move would cross the cell. It is
// refused before it is sent, naming the distance and the limit, and the run fails where it stands.
TEST_F(RunEngineTest, AMoveFarFromTheTaughtPoseIsRefusedBeforeItIsSent) {
  EpsonPose far = EpsonPose::from_isometry(cell_.world.T_base_target);
  far.x_mm += 793.0;
  config_.run.target_pose = far;
  Calibrator calibrator(config_, devices(), store_);
  auto refused = run(calibrator);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::refused);
  EXPECT_NE(refused.error().message.find(
                "mm from where target.taught_pose puts it (limit plan.max_approach_mm = 250)"),
            std::string::npos)
      << refused.error().message;
  EXPECT_EQ(cell_.moves, 0);
  EXPECT_EQ(cell_.grabs.load(), 0);
  EXPECT_EQ(stored_state(started_), RunState::error);
}

// Each target's moves are checked against its own taught pose: a chessboard.pose off by 600 mm.
TEST_F(RunEngineTest, ASensorRunsMovesAreCheckedAgainstTheBoardsTaughtPose) {
  configure_sensor_run(6);
  EpsonPose far = EpsonPose::from_isometry(cell_.world.T_base_board);
  far.y_mm -= 600.0;
  config_.chessboard.pose = far;
  Calibrator calibrator(config_, devices(), store_);
  auto refused = run(calibrator, {}, RunKind::sensor);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("mm from where chessboard.taught_pose puts it"), std::string::npos)
      << refused.error().message;
  EXPECT_EQ(cell_.moves, 0);
}

// A robot run identifies the arm's errors against the controller's nominal model (DESIGN.md 13): without
// robot.model it is refused before anything moves.
TEST_F(RunEngineTest, ARobotRunWithoutTheControllersModelMovesNothing) {
  configure_sensor_run(6);
  Calibrator calibrator(config_, devices(), store_);
  auto refused = run(calibrator, {}, RunKind::robot);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::not_found);
  EXPECT_NE(refused.error().message.find("no robot.model"), std::string::npos) << refused.error().message;
  EXPECT_EQ(cell_.moves, 0);
  EXPECT_TRUE(store_.list().empty());
}

// A robot run views both boards, each move checked against the taught pose of the board it views: with
// the second board's pose configured 600 mm off, the first board's views are taken, each naming its
// board, and the first move to the second board is refused, naming chessboard.taught_pose_2.
TEST_F(RunEngineTest, ARobotRunsMovesAreCheckedAgainstTheTaughtPoseOfTheBoardTheyView) {
  configure_sensor_run(6);
  config_.robot_model = cell_.world.robot;
  config_.robot_calib.poses = 4;
  config_.chessboard.taught_pose_2 = SimDevices::board_2_taught_pose(cell_.world);
  EpsonPose far = EpsonPose::from_isometry(cell_.world.T_base_board_2);
  far.y_mm -= 600.0;
  config_.chessboard.pose_2 = far;
  Calibrator calibrator(config_, devices(), store_);
  auto refused = run(calibrator, {}, RunKind::robot);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("mm from where chessboard.taught_pose_2 puts it"), std::string::npos)
      << refused.error().message;
  EXPECT_EQ(cell_.moves, 2);
  auto run_dir = store_.load(started_);
  ASSERT_TRUE(run_dir);
  EXPECT_EQ(run_dir->record().kind, RunKind::robot);
  ASSERT_EQ(run_dir->index().captures.size(), 2u);
  for (const DatasetCapture& c : run_dir->index().captures) EXPECT_EQ(c.board, 1) << c.id;
}

// The check measures at the sensor: a turn about it that swings the flange 283 mm passes; a shift of
// 300 mm, or a NaN or an infinity, does not.
TEST(CheckMove, RefusesWhatIsNotFiniteOrTooFarFromTheTaughtSensorPose) {
  const EpsonPose taught{0, 400, 480, 0, 0, 180};
  const Eigen::Isometry3d X(Eigen::Translation3d(200.0, 0.0, 250.0));  // the sensor beside the flange
  const Eigen::Isometry3d turn(Eigen::AngleAxisd(M_PI / 2.0, Eigen::Vector3d::UnitZ()));
  const EpsonPose turned = EpsonPose::from_isometry(taught.to_isometry() * X * turn * X.inverse());
  ASSERT_GT((turned.to_isometry().translation() - taught.to_isometry().translation()).norm(), 250.0);
  EXPECT_TRUE(check_move(turned, taught, X, {}, "target.taught_pose"));
  for (const double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    EpsonPose p = taught;
    p.v_deg = bad;
    auto r = check_move(p, taught, X, {}, "target.taught_pose");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().kind, ErrorKind::refused);
    EXPECT_NE(r.error().message.find("six finite numbers"), std::string::npos) << r.error().message;
  }
  auto far = check_move({0, 400, 780, 0, 0, 180}, taught, X, {}, "sphere.taught_pose");
  ASSERT_FALSE(far);
  EXPECT_EQ(far.error().kind, ErrorKind::refused);
  EXPECT_EQ(far.error().message,
            "move to (0.0, 400.0, 780.0, 0.0, 0.0, 180.0) refused: the sensor would be 300 mm from where "
            "sphere.taught_pose puts it (limit plan.max_approach_mm = 250): is the target's configured pose "
            "right?");
}

// Issue 20: a resumed plan pose turned 180 deg about the sensor's x axis left the sensor where it was and
// sent the flange 663 mm away, below the table. The flange and the viewing direction are checked too,
// each by its own limit.
TEST(CheckMove, RefusesAFlangeSwungFarOrASensorTurnedOver) {
  const EpsonPose taught{0, 400, 480, 0, 0, 180};
  const Eigen::Isometry3d X(Eigen::Translation3d(15.0, -30.0, 330.0));  // the simulated cell's tool
  const auto about_sensor_x = [&](double deg) {
    const Eigen::Isometry3d turn(Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitX()));
    return EpsonPose::from_isometry(taught.to_isometry() * X * turn * X.inverse());
  };
  const auto flipped = check_move(about_sensor_x(180), taught, X, {}, "target.taught_pose");
  ASSERT_FALSE(flipped);
  EXPECT_NE(flipped.error().message.find("the flange would be 663 mm from where target.taught_pose puts it "
                                         "(limit plan.max_flange_mm = 600)"),
            std::string::npos)
      << flipped.error().message;
  // 100 deg over: the flange 505 mm off, within its limit, but the sensor looks 100 deg away.
  const auto over = check_move(about_sensor_x(100), taught, X, {}, "target.taught_pose");
  ASSERT_FALSE(over);
  EXPECT_NE(over.error().message.find("the sensor would look 100 deg away from where target.taught_pose puts "
                                      "it (limit plan.max_tilt_change_deg = 90)"),
            std::string::npos)
      << over.error().message;
  EXPECT_TRUE(check_move(about_sensor_x(100), taught, X, {.tilt_deg = 120.0}, "target.taught_pose"));
  EXPECT_TRUE(check_move(about_sensor_x(30), taught, X, {}, "target.taught_pose"));  // a plan's tilt
}

}  // namespace
}  // namespace handeye
