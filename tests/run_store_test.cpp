// The daemon's pure-ish parts against hand-made truth: the target's pose from a taught pose, the run store's
// crash recovery, and its captures on disk.

#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "calib/pose_plan.hpp"
#include "daemon/config.hpp"
#include "daemon/run_store.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/result_document.hpp"

namespace handeye {
namespace {

namespace fs = std::filesystem;

TEST(TargetPose, FollowsFromTheTaughtPoseUnderTheNominalX) {
  const SimWorld w = default_sim_world();
  RunConfig run;
  run.nominal_X = w.T_flange_sensor;
  // Taught as the operator does: line along guide line 0 (phi = 0) through the centre at mid-range.
  run.taught_pose =
      EpsonPose::from_isometry(pose_for(w.T_base_target, w.T_flange_sensor, {0.0, 0.0, 80.0}, 0.0, 0.0, 0.0));
  const Eigen::Isometry3d T = placement(run.target_pose, run.taught_pose, run);
  EXPECT_LT((T.translation() - w.T_base_target.translation()).norm(), 1e-9);
  EXPECT_LT((T.linear() - w.T_base_target.linear()).norm(), 1e-9);
  run.target_pose = EpsonPose{1.0, 2.0, 3.0, 4.0, 5.0, 6.0};  // configured: used as it is
  EXPECT_LT(
      (placement(run.target_pose, run.taught_pose, run).matrix() - run.target_pose->to_isometry().matrix())
          .norm(),
      1e-12);
}

class RunStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("run_store_" + std::to_string(::getpid()) +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override {
    ::umount2(dir_.c_str(), MNT_DETACH);  // a small disk's (nothing mounted: a harmless EINVAL)
    fs::remove_all(dir_);
  }
  static Frame frame(int value) {
    Frame f;
    f.image = cv::Mat(8, 10, CV_8UC1, cv::Scalar(value));
    return f;
  }
  // A run as the daemon left it, then its file `name` replaced by `text` (a crash, a hand edit).
  std::string run_with(RunStore& store, const std::string& name, const std::string& text) {
    auto run = store.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
    EXPECT_TRUE(run);
    std::ofstream(run->path() / name) << text;
    return run->record().id;
  }
  fs::path dir_;
  SensorModel sensor_ = default_sim_world().sensor;
};

std::string run_json(const std::string& id, const std::string& plan) {
  return R"({"format": "handeyed-run/1", "id": ")" + id +
         R"(", "kind": "auto", "state": "running", "plan": )" + plan + "}";
}

// The daemon starts whatever it finds: a run.json whose plan is not poses (a segfault once), a
// truncated dataset.json or run.json, is a broken run, listed with the reason; the others are as they were.
TEST_F(RunStoreTest, ARunThatCannotBeReadIsBrokenWithTheReasonAndTheStoreOpens) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  std::map<std::string, std::string> why;  // id -> what the reason names
  for (const std::string plan :
       {"[[]]", "[[1, 2, 3]]", R"([["a", 2, 3, 4, 5, 6]])", "{}", "[[1, 2, 3, 4, 5, 6, 7]]"}) {
    const std::string id = run_with(store, "run.json", "");
    std::ofstream(dir_ / "runs" / id / "run.json") << run_json(id, plan);
    why[id] = "plan";
  }
  const std::string truncated_index = run_with(store, "dataset.json", R"({"format": "handeye-datas)");
  why[truncated_index] = "dataset.json";
  const std::string truncated_record = run_with(store, "run.json", R"({"format": "handeyed-run/1", "id)");
  why[truncated_record] = "run.json";
  const std::string good = run_with(store, "notes.txt", "");  // running when the daemon died

  RunStore again(dir_);
  ASSERT_TRUE(again.open());
  const auto runs = again.list();
  ASSERT_EQ(runs.size(), why.size() + 1);
  for (const RunRecord& r : runs) {
    if (r.id == good) {
      EXPECT_EQ(r.state, RunState::interrupted);
      continue;
    }
    EXPECT_EQ(to_string(r.state), "broken") << r.id;
    EXPECT_NE(r.problem.find(why[r.id]), std::string::npos) << r.id << ": " << r.problem;
    auto resume = again.load_resumable(r.id, RunKind::automatic);
    ASSERT_FALSE(resume) << r.id;
    EXPECT_NE(resume.error().message.find(why[r.id]), std::string::npos) << resume.error().message;
  }
  EXPECT_TRUE(again.load_resumable(good, RunKind::automatic));
}

// The data directory on a file system of `size` of its own (a tmpfs, in a mount namespace of the test's
// own; needs root); false where it cannot be made.
bool mount_small_disk(const fs::path& dir, const std::string& size) {
  fs::create_directories(dir);
  return ::unshare(CLONE_NEWNS) == 0 && ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) == 0 &&
         ::mount("tmpfs", dir.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
}

// Files the file system holds that the run's index does not name: temporaries and orphaned images.
std::vector<std::string> unnamed_files(const RunDir& run) {
  std::set<std::string> named{"run.json", "dataset.json", "sensor.yaml"};
  for (const DatasetCapture& c : run.index().captures) named.insert({c.laser_on, c.laser_off});
  std::vector<std::string> extra;
  for (const auto& e : fs::recursive_directory_iterator(run.path()))
    if (const std::string rel = fs::relative(e.path(), run.path()).string();
        e.is_regular_file() && !named.contains(rel))
      extra.push_back(rel);
  return extra;
}

// A full disk during a run: the capture fails saying so, and leaves no temporary or orphaned file; the run
// in memory is the run on disk, and a new run is not left half made. A daemon that starts on the full disk
// lists the run broken (it cannot be marked interrupted); once there is room it is interrupted and
// resumable.
TEST_F(RunStoreTest, AFullDiskFailsTheCaptureCleanlyAndTheStoreStillOpens) {
  if (!mount_small_disk(dir_, "256k")) GTEST_SKIP() << "no tmpfs of our own here (needs root)";
  sensor_.image_width = sensor_.image_height = 200;  // the frames': a run needs room for one capture
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto run = store.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_TRUE(run);
  Frame noise;  // incompressible: each PNG some 40 KB
  noise.image = cv::Mat(200, 200, CV_8UC1);
  Result<void> added;
  int n = 0;
  for (; n < 20; ++n) {
    cv::randu(noise.image, 0, 255);
    if (added = run->add_capture(fmt::format("{:04d}", n + 1), {}, noise, noise); !added) break;
  }
  ASSERT_FALSE(added) << "the disk did not fill";
  EXPECT_EQ(added.error().kind, ErrorKind::no_space) << added.error().message;
  EXPECT_EQ(unnamed_files(*run), std::vector<std::string>{});
  EXPECT_EQ(run->index().captures.size(), static_cast<size_t>(n));
  EXPECT_EQ(RunStore(dir_).load(run->record().id)->index().captures.size(), static_cast<size_t>(n));

  {  // the rest of the disk, to the last byte
    std::ofstream filler(dir_ / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), block.size())) {
    }
  }
  RunStore full(dir_);
  ASSERT_TRUE(full.open());
  auto none = full.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, ErrorKind::no_space) << none.error().message;
  ASSERT_EQ(full.list().size(), 1u) << "a run that could not be made is not left behind";
  EXPECT_EQ(to_string(full.list()[0].state), "broken");
  EXPECT_NE(full.list()[0].problem.find("cannot mark it interrupted"), std::string::npos)
      << full.list()[0].problem;
  EXPECT_FALSE(full.load_resumable(run->record().id, RunKind::automatic));
  fs::remove(dir_ / "filler");
  RunStore room(dir_);
  ASSERT_TRUE(room.open());
  EXPECT_EQ(room.list()[0].state, RunState::interrupted);
  EXPECT_TRUE(room.load_resumable(run->record().id, RunKind::automatic));
}

// CALIB START on a disk with room for the run's small files but not for its first capture: the run is
// not made (no OK, then a failed capture), no_space (ERR 507), and nothing is left behind; with room, it is.
TEST_F(RunStoreTest, ARunIsNotMadeWithoutRoomForItsFirstCapture) {
  if (!mount_small_disk(dir_, "512k")) GTEST_SKIP() << "no tmpfs of our own here (needs root)";
  sensor_.image_width = sensor_.image_height = 200;  // a capture: up to 80 KB of images (mono8)
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  {
    std::ofstream filler(dir_ / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), block.size())) {
    }
  }
  fs::resize_file(dir_ / "filler", fs::file_size(dir_ / "filler") - (48 << 10));  // 48 KB free
  auto none = store.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, ErrorKind::no_space) << none.error().message;
  EXPECT_NE(none.error().message.find("200x200"), std::string::npos) << none.error().message;
  EXPECT_TRUE(store.list().empty());
  EXPECT_TRUE(fs::is_empty(dir_ / "runs"));
  fs::resize_file(dir_ / "filler", fs::file_size(dir_ / "filler") - (256 << 10));
  auto run = store.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_TRUE(run) << run.error().message;
  EXPECT_TRUE(run->add_capture("0001", {}, frame(1), frame(2)));
}

TEST_F(RunStoreTest, CapturesAreOnDiskAndARunningRunIsInterruptedAfterARestart) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  const std::vector<EpsonPose> plan{{1, 2, 3, 4, 5, 6}, {7, 8, 9, 10, 11, 12}};
  auto run = store.create({.kind = RunKind::automatic, .plan = plan, .sensor_run = "s1"}, {}, sensor_);
  ASSERT_TRUE(run) << run.error().message;
  ASSERT_TRUE(run->add_capture("0001", {plan[0], Joints{10, -20, 30, 0, -45.5, 180}}, frame(200), frame(10)));
  // The daemon dies here. A new one finds the run, its capture and its plan.
  RunStore again(dir_);
  ASSERT_TRUE(again.open());
  const auto runs = again.list();
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].state, RunState::interrupted);
  auto loaded = again.load(runs[0].id);
  ASSERT_TRUE(loaded) << loaded.error().message;
  ASSERT_EQ(loaded->record().plan.size(), 2u);
  EXPECT_DOUBLE_EQ(loaded->record().plan[1].z_mm, 9.0);
  EXPECT_EQ(loaded->record().sensor_run, "s1");
  ASSERT_EQ(loaded->index().captures.size(), 1u);
  EXPECT_TRUE(loaded->has_capture("0001"));
  EXPECT_DOUBLE_EQ(loaded->index().captures[0].pose.w_deg, 6.0);
  EXPECT_EQ(loaded->index().captures[0].joints, (Joints{10, -20, 30, 0, -45.5, 180}));
  EXPECT_TRUE(fs::exists(loaded->path() / "images" / "0001-on.png"));
  EXPECT_TRUE(fs::exists(loaded->path() / "sensor.yaml"));
  // A capture taken again under the same id replaces the first, not doubles it; its images have names of
  // their own (the index is the commit point), and the superseded pair is gone.
  ASSERT_TRUE(loaded->add_capture("0001", {plan[1]}, frame(1), frame(2)));
  ASSERT_EQ(loaded->index().captures.size(), 1u);
  const DatasetCapture& retaken = loaded->index().captures[0];
  EXPECT_NE(retaken.laser_on, "images/0001-on.png");
  EXPECT_TRUE(fs::exists(loaded->path() / retaken.laser_on));
  EXPECT_TRUE(fs::exists(loaded->path() / retaken.laser_off));
  EXPECT_FALSE(fs::exists(loaded->path() / "images" / "0001-on.png"));
  EXPECT_DOUBLE_EQ(retaken.pose.z_mm, 9.0);
  EXPECT_FALSE(retaken.joints);  // taken again from a robot that reported none
}

// Read once: the summary is what was accepted, and a file written behind the store's back is not read.
TEST_F(RunStoreTest, TheActiveResultIsReplacedOnlyByAccept) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  EXPECT_FALSE(store.active_result());
  ASSERT_TRUE(store.accept(result_document("a")));
  const auto active = store.active_result();
  ASSERT_TRUE(active);
  EXPECT_EQ(active->run, "a");
  EXPECT_DOUBLE_EQ(active->K_mm, 0.05);
  EXPECT_TRUE(std::isnan(active->std_translation_mm[2]));  // null: not estimated
  EXPECT_EQ(active->used, 1);
  EXPECT_EQ(active->recorded, 3);
  auto run = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_TRUE(run);
  ASSERT_TRUE(run->write_result({{"run", run->record().id}, {"accepted", false}}));
  RunStore again(dir_);
  ASSERT_TRUE(again.open());
  EXPECT_EQ(again.active_result()->run, "a");  // a rejected result changed nothing
  EXPECT_FALSE(store.active_result_problem());
  std::ofstream(dir_ / "active-result.json") << "{}";
  EXPECT_EQ(store.active_result()->run, "a");
  EXPECT_FALSE(store.accept({{"run", "b"}, {"K_mm", 0.05}}));  // no result: refused, nothing written
  EXPECT_EQ(store.active_result()->run, "a");
}

// An active-result.json cut short: no active result, and the reason, naming the file, for the start's log.
TEST_F(RunStoreTest, AnActiveResultThatCannotBeReadIsAProblemNotAResult) {
  {
    RunStore store(dir_);
    ASSERT_TRUE(store.open());
    EXPECT_FALSE(store.active_result_problem());  // none yet: no problem
  }
  std::ofstream(dir_ / "active-result.json") << R"({"run": "20260101-000000", "K_mm": 0.0)";
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  EXPECT_FALSE(store.active_result());
  const auto problem = store.active_result_problem();
  ASSERT_TRUE(problem);
  EXPECT_NE(problem->message.find("active-result.json: "), std::string::npos) << problem->message;
  EXPECT_NE(problem->message.find("unexpected end of input"), std::string::npos) << problem->message;
}

TEST_F(RunStoreTest, NoSuchRunNamesIt) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto run = store.load("20260101-000000");
  ASSERT_FALSE(run);
  EXPECT_NE(run.error().message.find("no run \"20260101-000000\""), std::string::npos) << run.error().message;
}

// A sensor run resumes only as one, and a hand-eye run only as one: each is told which command does.
TEST_F(RunStoreTest, ARunResumesOnlyUnderItsOwnKind) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto sensor_run = store.create({.kind = RunKind::sensor, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_TRUE(sensor_run);
  ASSERT_TRUE(RunStore(dir_).open());  // a restart: the run is interrupted
  const std::string id = sensor_run->record().id;
  EXPECT_TRUE(store.load_resumable(id, RunKind::sensor));
  auto wrong = store.load_resumable(id, RunKind::automatic);
  ASSERT_FALSE(wrong);
  EXPECT_EQ(wrong.error().kind, ErrorKind::refused);
  EXPECT_NE(wrong.error().message.find("SENSOR START resume=" + id), std::string::npos)
      << wrong.error().message;
}

// The accepted sensor model is read back as written; one that cannot be read is an error, never a quiet
// fall-back to the configured model.
TEST_F(RunStoreTest, TheActiveSensorIsReadBackOrRefused) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto none = store.active_sensor();
  ASSERT_TRUE(none);
  EXPECT_FALSE(*none);
  SensorModel calibrated = sensor_;
  calibrated.camera_matrix(0, 0) = 1251.25;
  auto s1 = store.create({.kind = RunKind::sensor}, {}, sensor_);
  ASSERT_TRUE(s1);
  ASSERT_TRUE(s1->write_result({{"run", s1->record().id}, {"reprojection_rms_px", 0.07}}));
  ASSERT_TRUE(store.accept_sensor(calibrated, s1->record().id));
  auto active = RunStore(dir_).active_sensor();
  ASSERT_TRUE(active && *active);
  EXPECT_DOUBLE_EQ((*active)->model.camera_matrix(0, 0), 1251.25);
  EXPECT_EQ((*active)->run, s1->record().id);  // one file names both: no second commit point
  EXPECT_EQ(store.active_sensor_result()->value("reprojection_rms_px", 0.0), 0.07);
  // A model put there by hand names no run: it is used, and has no result.
  std::ofstream(dir_ / "active-sensor.yaml") << calibrated.to_yaml();
  active = store.active_sensor();
  ASSERT_TRUE(active && *active);
  EXPECT_TRUE((*active)->run.empty());
  EXPECT_FALSE(store.active_sensor_result());
  std::ofstream(dir_ / "active-sensor.yaml") << "camera_matrix: [1, 2\n";
  auto broken = store.active_sensor();
  ASSERT_FALSE(broken);
  EXPECT_NE(broken.error().message.find("active-sensor.yaml"), std::string::npos) << broken.error().message;
}

// RUNS reads the store's index, not every run.json on each request: what the store wrote is listed at once,
// and a run.json gone behind its back since open() does not change the listing.
TEST_F(RunStoreTest, TheListingComesFromTheIndexAndShowsEachWriteAtOnce) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto first = store.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  auto second = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_TRUE(first && second);
  ASSERT_TRUE(first->apply(RunEvent::abort));
  fs::remove(first->path() / "run.json");
  const auto runs = store.list();
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].id, first->record().id);
  EXPECT_EQ(runs[0].state, RunState::aborted);
  EXPECT_EQ(runs[1].state, RunState::manual);
  const RunStore::Page page = store.list(1, 5);
  ASSERT_EQ(page.runs.size(), 1u);
  EXPECT_EQ(page.runs[0].id, second->record().id);
  EXPECT_EQ(page.total, 2u);
}

// A run that fails for want of file handles (issue 20: 1,100 sockets, "laser: Too many open files") cannot
// write its run.json either: the listing says what the daemon knows (error), not what the disk still says;
// a restart finds it running and marks it interrupted, as after a crash. The write is made to fail by a
// directory where its temporary file goes (an exhausted RLIMIT_NOFILE fails it too, but also the
// sanitizers' own checks, which need file handles).
TEST_F(RunStoreTest, TheListingShowsAFailedRunThatCouldNotBeWrittenAsFailed) {
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  auto run = store.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
  ASSERT_TRUE(run);
  const fs::path blocker = run->path() / fmt::format(".run.json.tmp-{}", ::getpid());
  fs::create_directory(blocker);
  const auto failed = run->apply(RunEvent::fault);
  fs::remove(blocker);
  ASSERT_FALSE(failed) << "run.json was written through a directory";
  EXPECT_EQ(store.list().at(0).state, RunState::error);
  RunStore again(dir_);
  ASSERT_TRUE(again.open());
  EXPECT_EQ(again.list().at(0).state, RunState::interrupted);
}

std::vector<std::string> ids(const std::vector<RunRecord>& runs) {
  std::vector<std::string> out;
  for (const RunRecord& r : runs) out.push_back(r.id);
  return out;
}

// daemon.keep_runs: a new run deletes the oldest finished runs, but never the active result's or sensor's
// run, nor an unfinished one (an interrupted run resumes); with only those left the store keeps more.
TEST_F(RunStoreTest, KeepRunsDeletesTheOldestFinishedRunsOnly) {
  std::vector<std::string> id;
  {  // five runs, made before the limit was set
    RunStore unlimited(dir_);
    ASSERT_TRUE(unlimited.open());
    for (const RunEvent end :
         {RunEvent::abort, RunEvent::abort, RunEvent::stop, RunEvent::abort, RunEvent::fault}) {
      auto run = unlimited.create({.kind = RunKind::automatic, .plan = {{1, 2, 3, 4, 5, 6}}}, {}, sensor_);
      ASSERT_TRUE(run) << run.error().message;
      ASSERT_TRUE(run->apply(end));
      id.push_back(run->record().id);
    }
    ASSERT_TRUE(unlimited.accept(result_document(id[0])));
    ASSERT_TRUE(unlimited.accept_sensor(sensor_, id[1]));
  }
  RunStore store(dir_, {.keep_runs = 3});
  ASSERT_TRUE(store.open());
  auto next = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_TRUE(next) << next.error().message;
  const std::vector<std::string> kept{id[0], id[1], id[2], next->record().id};
  EXPECT_EQ(ids(store.list()), kept);
  EXPECT_FALSE(fs::exists(dir_ / "runs" / id[3]));
  EXPECT_FALSE(fs::exists(dir_ / "runs" / id[4]));
  RunStore again(dir_);
  ASSERT_TRUE(again.open());
  EXPECT_EQ(ids(again.list()), kept);
  EXPECT_EQ(again.list()[2].state, RunState::interrupted);
}

// What an operator puts in runs/ beside the runs: a backup of one (its run.json and all) and a folder of
// notes. RUNS lists runs only, those named as the daemon names them; the others are no run to resume.
TEST_F(RunStoreTest, OnlyDirectoriesNamedAsRunsAreListed) {
  std::string id;
  {
    RunStore store(dir_);
    ASSERT_TRUE(store.open());
    id = run_with(store, "notes.txt", "");
  }
  fs::copy(dir_ / "runs" / id, dir_ / "runs" / "0-operator-backup", fs::copy_options::recursive);
  fs::create_directories(dir_ / "runs" / "notes");
  RunStore store(dir_);
  ASSERT_TRUE(store.open());
  EXPECT_EQ(ids(store.list()), std::vector<std::string>{id});
  auto backup = store.load("0-operator-backup");
  ASSERT_FALSE(backup);
  EXPECT_EQ(backup.error().kind, ErrorKind::not_found) << backup.error().message;
}

// Retention deletes the daemon's own finished runs only: never what it cannot read (a broken run with its
// images intact; a copy of a run under a run's name, whose run.json names the run it came from), nor what
// is not a run at all (an operator's backup); these stay, listed as they were or not at all.
TEST_F(RunStoreTest, RetentionDeletesOnlyTheDaemonsOwnFinishedRuns) {
  const fs::path runs = dir_ / "runs";
  std::string broken, finished;
  {
    RunStore unlimited(dir_);
    ASSERT_TRUE(unlimited.open());
    for (std::string* id : {&broken, &finished}) {
      auto run = unlimited.create({.kind = RunKind::manual}, {}, sensor_);
      ASSERT_TRUE(run && run->add_capture("0001", {}, frame(200), frame(10)));
      ASSERT_TRUE(run->apply(RunEvent::solve) && run->apply(RunEvent::rejected));
      *id = run->record().id;
    }
  }
  std::ofstream(runs / broken / "dataset.json") << R"({"format": "handeye-datas)";
  const std::string copy = "20000101-000000";  // oldest by name
  fs::copy(runs / finished, runs / copy, fs::copy_options::recursive);
  fs::copy(runs / finished, runs / "0-operator-backup", fs::copy_options::recursive);
  RunStore store(dir_, {.keep_runs = 1});
  ASSERT_TRUE(store.open());
  auto next = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_TRUE(next) << next.error().message;
  EXPECT_EQ(ids(store.list()), (std::vector<std::string>{copy, broken, next->record().id}));
  EXPECT_FALSE(fs::exists(runs / finished));
  EXPECT_TRUE(fs::exists(runs / broken / "images" / "0001-on.png"));
  EXPECT_TRUE(fs::exists(runs / copy / "run.json"));
  EXPECT_TRUE(fs::exists(runs / "0-operator-backup" / "images" / "0001-on.png"));
  EXPECT_NE(store.list()[0].problem.find("names run " + finished), std::string::npos)
      << store.list()[0].problem;
}

// daemon.max_data_mb: CAPTURE in a loop deletes the older finished run, then is refused with no_space (ERR
// 507) once only the run itself is left, and so is a new run; the run is as it was, within one capture of
// the limit.
TEST_F(RunStoreTest, MaxBytesRefusesTheCaptureWhenNothingCanBeDeleted) {
  constexpr std::uintmax_t kMaxBytes = 40000;
  RunStore store(dir_, {.max_bytes = kMaxBytes});
  ASSERT_TRUE(store.open());
  Frame noise;  // incompressible: each PNG some 4 KB
  noise.image = cv::Mat(64, 64, CV_8UC1);
  auto old = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_TRUE(old);
  ASSERT_TRUE(old->add_capture("0001", {}, noise, noise));
  ASSERT_TRUE(old->apply(RunEvent::solve) && old->apply(RunEvent::rejected));
  auto run = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_TRUE(run);
  Result<void> added;
  for (int n = 1; n <= 20 && added; ++n) {
    cv::randu(noise.image, 0, 255);
    added = run->add_capture(fmt::format("{:04d}", n), {}, noise, noise);
  }
  ASSERT_FALSE(added) << "the limit was never reached";
  EXPECT_EQ(added.error().kind, ErrorKind::no_space);
  EXPECT_NE(added.error().message.find("over daemon.max_data_mb"), std::string::npos)
      << added.error().message;
  EXPECT_EQ(ids(store.list()), std::vector<std::string>{run->record().id}) << "the older run goes first";
  EXPECT_EQ(RunStore(dir_).load(run->record().id)->index().captures.size(), run->index().captures.size());
  std::uintmax_t bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir_ / "runs"))
    if (e.is_regular_file()) bytes += e.file_size();
  EXPECT_LT(bytes, kMaxBytes + 12000) << "over the limit by more than one capture";
  auto refused = store.create({.kind = RunKind::manual}, {}, sensor_);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::no_space);
}

}  // namespace
}  // namespace handeye
