// Whole runs of handeyed against the simulated cell: an automatic calibration with `handeye sim` as a
// second process, checked against the simulator's truth and re-solved offline; SIGKILL in the middle of a
// run, restart, resume; control refused while busy, and abort; manual captures; a calibration through the
// Modbus register map, started and read back with mbpoll.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <csignal>
#include <map>
#include <set>

#include "calib/robot_calib.hpp"
#include "calib/robot_model.hpp"
#include "calib/sensor_model.hpp"
#include "tests/support/daemon_fixture.hpp"
#include "tests/support/modbus_plc.hpp"

namespace handeye::testing {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

// Every capture of the run recorded the joints the pose server reported with its pose (DESIGN.md 13): six
// numbers beside the pose.
void expect_joints_on_every_capture(const fs::path& run_dir) {
  std::ifstream in(run_dir / "dataset.json");
  const nlohmann::json dataset = nlohmann::json::parse(in, nullptr, false);
  ASSERT_TRUE(dataset.is_object()) << run_dir;
  ASSERT_FALSE(dataset["captures"].empty()) << run_dir;
  for (const auto& c : dataset["captures"]) {
    ASSERT_TRUE(c.contains("joints")) << run_dir << " capture " << c["id"];
    ASSERT_TRUE(c["joints"].is_array()) << c["id"];
    EXPECT_EQ(c["joints"].size(), 6u) << c["id"];
    for (const auto& q : c["joints"]) EXPECT_TRUE(q.is_number()) << c["id"];
  }
}

TEST_F(Daemon, CalibratesTheSimulatedCellOfHandeyeSim) {
  const fs::path world = dir_ / "world.toml";
  std::ofstream(world) << "[robot]\nremote_port = 0\nserver_port = 0\nspeed_mm_s = 2000\n[laser]\nport = 0\n"
                       << kCalibratedSensorIdealArm;
  ChildProcess sim({kBin + "/handeye", "sim", "--world", world.string(), "--truth",
                    (dir_ / "truth.json").string(), "--write-config", (dir_ / "etc").string(), "--plc-port",
                    std::to_string(port_), "--data-dir", (dir_ / "data").string()});
  ASSERT_TRUE(sim.read_until("ready", 60s)) << "handeye sim did not start";
  ChildProcess daemon({kBin + "/handeyed", "--config", (dir_ / "etc" / "handeyed.toml").string()},
                      (dir_ / "handeyed.log").string());
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_EQ(plc.get("STATUS", "state"), "idle");
  const proto::Reply started = plc.ask("CALIB START poses=14");
  ASSERT_TRUE(started.ok) << started.message;
  const std::string run(started.get("run").value_or(""));
  EXPECT_EQ(started.get("poses").value_or(""), "14");
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  EXPECT_EQ(end.get("progress").value_or(""), "14/14");
  const proto::Reply result = plc.ask("CALIB RESULT");
  ASSERT_TRUE(result.ok) << result.message;
  EXPECT_EQ(result.get("run").value_or(""), run);
  EXPECT_LT(std::stod(std::string(result.get("K").value_or("9"))), 0.15);
  const auto [mm, deg] = error_against_truth(result, dir_ / "truth.json");
  EXPECT_LT(mm, 0.2);
  EXPECT_LT(deg, 0.2);

  // The run is a dataset that `handeye solve` reproduces exactly.
  const fs::path run_dir = dir_ / "data" / "runs" / run;
  expect_joints_on_every_capture(run_dir);
  const nlohmann::json daemon_result = read_json(run_dir / "result.json");
  ASSERT_EQ(daemon_result.value("format", ""), "handeye-result/1");
  ASSERT_EQ(std::system((kBin + "/handeye solve " + run_dir.string() + " --quiet --json " +
                         (dir_ / "again.json").string())
                            .c_str()),
            0);
  const nlohmann::json again = read_json(dir_ / "again.json");
  EXPECT_EQ(again["tool_xyzuvw"], daemon_result["tool_xyzuvw"]);
  EXPECT_EQ(again["K_mm"], daemon_result["K_mm"]);

  // Table 3's check: 16 new poses measured with that X gather at the true centre, as closely as X is true.
  ASSERT_TRUE(plc.ask("VERIFY START poses=16").ok);
  const proto::Reply verified = plc.wait_run();
  ASSERT_EQ(verified.get("state").value_or(""), "done") << verified.get("error").value_or("");
  EXPECT_EQ(verified.get("result").value_or(""), run);  // still the calibration's result
  const proto::Reply v = plc.ask("VERIFY RESULT");
  ASSERT_TRUE(v.ok) << v.message;
  EXPECT_EQ(v.get("n").value_or(""), "16/16");
  EXPECT_EQ(v.get("result").value_or(""), run);
  EXPECT_EQ(v.get("passed").value_or(""), "yes");
  EXPECT_LT(std::stod(std::string(v.get("K").value_or("9"))), 0.1);
  const nlohmann::json truth = read_json(dir_ / "truth.json");
  double mean[3] = {};
  ASSERT_EQ(std::sscanf(std::string(v.get("mean").value_or("")).c_str(), "%lf,%lf,%lf", &mean[0], &mean[1],
                        &mean[2]),
            3);
  const auto& q = truth["fixed_points_base"][0];
  EXPECT_LT(
      std::hypot(mean[0] - q[0].get<double>(), mean[1] - q[1].get<double>(), mean[2] - q[2].get<double>()),
      0.15);
  // The verification run is a dataset that `handeye verify` reproduces, with the X it checked.
  const fs::path verify_dir = dir_ / "data" / "runs" / std::string(v.get("run").value_or(""));
  expect_joints_on_every_capture(verify_dir);
  ASSERT_EQ(std::system((kBin + "/handeye verify " + verify_dir.string() + " --result " +
                         (verify_dir / "verified-result.json").string() + " -q --json " +
                         (dir_ / "verify.json").string())
                            .c_str()),
            0);
  EXPECT_EQ(read_json(dir_ / "verify.json")["K_mm"], read_json(verify_dir / "result.json")["K_mm"]);
  daemon.signal(SIGTERM);
  ASSERT_TRUE(daemon.wait(30s));
}

// The paper's comparison on the simulated cell (DESIGN.md 10): X from the sphere (the baseline), then that
// X checked on new sphere poses (Table 3) and used to measure the sawtooth gauge (Table 4), whose
// nominal spacings are the truth.
TEST_F(Daemon, TheSphereBaselineVerifiedOnTheSphereAndTheSawtoothGauge) {
  auto daemon = start_sim_daemon_in(kCalibratedSensorIdealArm);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const fs::path truth = dir_ / "data" / "sim-truth.json";
  ASSERT_TRUE(plc.ask("CALIB START target=sphere poses=14").ok);
  const proto::Reply calibrated = plc.wait_run();
  ASSERT_EQ(calibrated.get("state").value_or(""), "done") << calibrated.get("error").value_or("");
  const proto::Reply result = plc.ask("CALIB RESULT");
  ASSERT_TRUE(result.ok) << result.message;
  const std::string run(result.get("run").value_or(""));
  EXPECT_EQ(read_json(dir_ / "data" / "runs" / run / "result.json").value("target", ""), "sphere");
  const auto [mm, deg] = error_against_truth(result, truth);  // issue 12's target: 0.35 mm, 0.3 deg
  EXPECT_LT(mm, 0.35);
  EXPECT_LT(deg, 0.3);

  ASSERT_TRUE(plc.ask("VERIFY START target=sphere poses=8").ok);
  ASSERT_EQ(plc.wait_run().get("state").value_or(""), "done");
  const proto::Reply v = plc.ask("VERIFY RESULT");
  ASSERT_TRUE(v.ok) << v.message;
  EXPECT_EQ(v.get("target").value_or(""), "sphere");
  EXPECT_EQ(v.get("n").value_or(""), "8/8");
  EXPECT_LT(std::stod(std::string(v.get("K").value_or("9"))), 0.15);
  double mean[3] = {};
  ASSERT_EQ(std::sscanf(std::string(v.get("mean").value_or("")).c_str(), "%lf,%lf,%lf", &mean[0], &mean[1],
                        &mean[2]),
            3);
  const nlohmann::json truth_json = read_json(truth);
  const nlohmann::json& sphere = truth_json.at("T_base_sphere");
  EXPECT_LT(std::hypot(mean[0] - sphere[0][3].get<double>(), mean[1] - sphere[1][3].get<double>(),
                       mean[2] - sphere[2][3].get<double>()),
            0.15);

  // Two rounds of one pose per crest: every crest from two poses, EF, CD and AB twice.
  const proto::Reply gauge = plc.ask("VERIFY START target=sawtooth poses=20");
  ASSERT_TRUE(gauge.ok) << gauge.message;
  EXPECT_EQ(gauge.get("poses").value_or(""), "20");
  ASSERT_EQ(plc.wait_run().get("state").value_or(""), "done");
  const proto::Reply g = plc.ask("VERIFY RESULT");
  ASSERT_TRUE(g.ok) << g.message;
  EXPECT_EQ(g.get("target").value_or(""), "sawtooth");
  EXPECT_EQ(g.get("n").value_or(""), "20/20");
  EXPECT_EQ(g.get("result").value_or(""), run);
  EXPECT_EQ(g.get("passed").value_or(""), "yes");
  EXPECT_LT(std::stod(std::string(g.get("rmse").value_or("9"))), 0.1);
  EXPECT_NEAR(std::stod(std::string(g.get("EF").value_or("0"))), 20.0, 0.1);
  EXPECT_NEAR(std::stod(std::string(g.get("CD").value_or("0"))), 80.0, 0.1);
  EXPECT_NEAR(std::stod(std::string(g.get("AB").value_or("0"))), 180.0, 0.1);
  // The gauge is not a calibration target, nor the sphere a sensor run's.
  EXPECT_EQ(plc.ask("CALIB START target=sawtooth").code, proto::Code::bad_request);
  daemon->signal(SIGTERM);
  ASSERT_TRUE(daemon->wait(30s));
}

// The default cell's arm errs as real arms do (DESIGN.md 13): X is some 0.4 mm off, and the result says
// so: the robot's kinematic error is in its uncertainty (the run records the controller's model and the
// joints), the true error lies within the stated std's reach, and a std over validate.max_std_mm (0.2 mm)
// is not accepted, with the warning naming the cause. Before, the daemon accepted it as good to 0.08 mm.
TEST_F(Daemon, OnAnErringArmTheResultsUncertaintyCoversItsError) {
  auto daemon = start_sim_daemon_in(kCalibratedSensor);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply started = plc.ask("CALIB START");
  ASSERT_TRUE(started.ok) << started.message;
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  const fs::path result_file =
      dir_ / "data" / "runs" / std::string(started.get("run").value_or("")) / "result.json";
  const nlohmann::json document = read_json(result_file);
  ASSERT_TRUE(document.contains("kinematic_error")) << "the run did not record the model and the joints";
  const auto X = read_truth(result_file), X_true = read_truth(dir_ / "data" / "sim-truth.json");
  ASSERT_TRUE(X && X_true);
  const double mm = (X->translation() - X_true->translation()).norm();
  const auto& s = document["std"]["translation_mm"];
  const double std_norm = std::hypot(s[0].get<double>(), s[1].get<double>(), s[2].get<double>());
  std::printf("erring arm: X %.3f mm off; std norm %.3f mm\n", mm, std_norm);
  // One arm: the claim, 90 % of arms within 2 |std|, is tested over 20 arms in kinematic_error_test.
  EXPECT_LT(mm, 2 * std_norm);
  EXPECT_NE(document["validation"].dump().find("translation std"), std::string::npos)
      << document["validation"];
  EXPECT_NE(document["warnings"].dump().find("kinematic error dominates"), std::string::npos);
  EXPECT_NE(end.get("error").value_or("").find("not accepted"), std::string::npos)
      << end.get("error").value_or("");
}

// Where a hand-eye run's sensor stood at each capture, by `robot` from the joints and X: the RMS error of
// the distances between every two of them against the true arm's and X's. Distances do not see the base
// frame, which boards at unknown places leave free (DESIGN.md 13).
double sensor_distance_rms(const nlohmann::json& dataset, const RobotModel& robot, const Eigen::Isometry3d& X,
                           const RobotModel& true_robot, const Eigen::Isometry3d& X_true) {
  std::vector<Eigen::Vector3d> at, truly;
  for (const auto& c : dataset["captures"]) {
    const Joints q = c["joints"].get<Joints>();
    at.push_back((robot.flange(q) * X).translation());
    truly.push_back((true_robot.flange(q) * X_true).translation());
  }
  double sum = 0.0;
  int n = 0;
  for (size_t i = 0; i < at.size(); ++i)
    for (size_t j = i + 1; j < at.size(); ++j, ++n)
      sum += std::pow((at[i] - at[j]).norm() - (truly[i] - truly[j]).norm(), 2);
  return std::sqrt(sum / std::max(n, 1));
}

// ROBOT START on the erring arm (DESIGN.md 13): views of the cell's two chessboards, the arm's geometric
// errors identified, the corrected model accepted and used by the hand-eye run after it, which records it.
// Against the truth: the sensor's places at that run's captures, by the corrected model and its X, keep
// their distances better than by the controller's model and the X of a run before the robot run.
TEST_F(Daemon, ARobotRunCorrectsTheArmForTheRunsAfterIt) {
  auto daemon = start_sim_daemon_in(kCalibratedSensor);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_EQ(plc.ask("ROBOT RESULT").code, proto::Code::not_found);
  const auto hand_eye_run = [&] {
    const proto::Reply started = plc.ask("CALIB START");
    EXPECT_TRUE(started.ok) << started.message;
    EXPECT_EQ(plc.wait_run().get("state").value_or(""), "done");
    return dir_ / "data" / "runs" / std::string(started.get("run").value_or(""));
  };
  const fs::path before = hand_eye_run();

  const proto::Reply started = plc.ask("ROBOT START");
  ASSERT_TRUE(started.ok) << started.message;
  const std::string robot_run(started.get("run").value_or(""));
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  const proto::Reply r = plc.ask("ROBOT RESULT");
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.get("run").value_or(""), robot_run);
  const double rms = std::stod(std::string(r.get("rms_px").value_or("9")));
  const double rms_nominal = std::stod(std::string(r.get("rms_px_nominal").value_or("0")));
  std::printf("robot run: reprojection RMS %.3f px corrected, %.3f px nominal\n", rms, rms_nominal);
  EXPECT_LT(rms, 1.0);
  EXPECT_GT(rms_nominal, 2 * rms);
  EXPECT_EQ(r.get("identified").value_or(""), "17");
  const nlohmann::json robot_dataset = read_json(dir_ / "data" / "runs" / robot_run / "dataset.json");
  std::set<int> boards;
  for (const auto& c : robot_dataset["captures"]) boards.insert(c.value("board", 0));
  EXPECT_EQ(boards, (std::set<int>{1, 2})) << "the views of both boards, each named";

  const fs::path after = hand_eye_run();
  EXPECT_EQ(read_json(after / "run.json").value("robot_run", ""), robot_run);
  const nlohmann::json active = read_json(after / "active-robot.json");
  EXPECT_EQ(active.value("run", ""), robot_run);
  const nlohmann::json truth = read_json(dir_ / "data" / "sim-truth.json");
  const auto true_robot = robot_model_of(truth["robot"], "sim-truth.json");
  const auto nominal = robot_model_of(truth["robot_nominal"], "sim-truth.json");
  const auto corrected = robot_model_of(active, "active-robot.json");
  const auto X_true = read_truth(dir_ / "data" / "sim-truth.json");
  const auto X_before = read_truth(before / "result.json"), X_after = read_truth(after / "result.json");
  ASSERT_TRUE(true_robot && nominal && corrected && X_true && X_before && X_after);
  const nlohmann::json dataset = read_json(after / "dataset.json");
  const double plain = sensor_distance_rms(dataset, *nominal, *X_before, *true_robot, *X_true);
  const double calibrated = sensor_distance_rms(dataset, *corrected, *X_after, *true_robot, *X_true);
  const double K_before = read_json(before / "result.json")["K_mm"].get<double>();
  const double K_after = read_json(after / "result.json")["K_mm"].get<double>();
  std::printf("sensor distances' RMS error: %.4f mm plain, %.4f mm after the robot run; K %.4f -> %.4f mm\n",
              plain, calibrated, K_before, K_after);
  EXPECT_LT(calibrated, 0.3 * plain);
  EXPECT_LT(K_after, K_before);
  // X after it against the X the corrected model implies (its flange differs from the true arm's by what
  // the held j6 parameters put there): within twice the stated std's norm.
  std::vector<Joints> joints;
  for (const auto& c : dataset["captures"]) joints.push_back(c["joints"].get<Joints>());
  const Eigen::Isometry3d X_equivalent = robot_gauge(*true_robot, *corrected, joints).flange * *X_true;
  const nlohmann::json std_mm = read_json(after / "result.json")["std"]["translation_mm"];
  const double std_norm = Eigen::Vector3d(std_mm[0], std_mm[1], std_mm[2]).norm();
  const double error = (X_after->translation() - X_equivalent.translation()).norm();
  std::printf("X after it: %.4f mm off its equivalent, std norm %.4f mm\n", error, std_norm);
  EXPECT_LT(error, 2 * std_norm);
}

// ROBOT START from=<sensor run> (DESIGN.md 13): that run's views calibrate the robot again without a move:
// the robot stands where it stood, the robot run holds the sensor run's captures with their joints, and
// its model is accepted. A run that is not a sensor run, or none, is refused.
TEST_F(Daemon, ARobotRunFromASensorRunsViewsMovesNothing) {
  auto daemon = start_sim_daemon_in(kCalibratedSensor);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply sensor = plc.ask("SENSOR START");
  ASSERT_TRUE(sensor.ok) << sensor.message;
  ASSERT_EQ(plc.wait_run().get("state").value_or(""), "done");
  const std::string sensor_run(sensor.get("run").value_or(""));
  EXPECT_EQ(plc.ask("ROBOT START from=nothing-here").code, proto::Code::not_found);
  const std::string pose(plc.get("POSE", "pose"));

  const proto::Reply started = plc.ask("ROBOT START from=" + sensor_run);
  ASSERT_TRUE(started.ok) << started.message;
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  EXPECT_EQ(plc.get("POSE", "pose"), pose);
  const proto::Reply r = plc.ask("ROBOT RESULT");
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.get("views").value_or(""), "20/20");
  EXPECT_LT(std::stod(std::string(r.get("rms_px").value_or("9"))),
            std::stod(std::string(r.get("rms_px_nominal").value_or("0"))));
  const fs::path runs = dir_ / "data" / "runs";
  const nlohmann::json from = read_json(runs / sensor_run / "dataset.json");
  const nlohmann::json copy = read_json(runs / std::string(started.get("run").value_or("")) / "dataset.json");
  ASSERT_EQ(copy["captures"].size(), from["captures"].size());
  for (size_t i = 0; i < copy["captures"].size(); ++i) {
    EXPECT_EQ(copy["captures"][i]["id"], from["captures"][i]["id"]);
    EXPECT_EQ(copy["captures"][i]["joints"], from["captures"][i]["joints"]);
  }
  const proto::Reply not_sensor = plc.ask("ROBOT START from=" + std::string(started.get("run").value_or("")));
  EXPECT_EQ(not_sensor.code, proto::Code::busy) << not_sensor.message;
  EXPECT_NE(not_sensor.message.find("is a robot run"), std::string::npos) << not_sensor.message;
}

TEST_F(Daemon, SurvivesSigkillMidRunAndResumesWithEveryAcknowledgedCapture) {
  auto daemon = start_sim_daemon_in(kCalibratedSensorIdealArm);
  std::string run;
  int acknowledged = 0;
  {
    Plc plc(port_);
    ASSERT_TRUE(plc.connect());
    const proto::Reply started = plc.ask("CALIB START poses=12");
    ASSERT_TRUE(started.ok) << started.message;
    run = std::string(started.get("run").value_or(""));
    while (acknowledged < 5) {
      std::this_thread::sleep_for(100ms);
      const proto::Reply s = plc.ask("STATUS");
      ASSERT_EQ(s.get("state").value_or(""), "running");
      acknowledged = std::stoi(std::string(s.get("captures").value_or("0")));
    }
  }
  daemon->signal(SIGKILL);
  ASSERT_TRUE(daemon->wait(10s));
  const fs::path run_dir = dir_ / "data" / "runs" / run;
  const nlohmann::json before = read_json(run_dir / "dataset.json");
  ASSERT_GE(before["captures"].size(), static_cast<size_t>(acknowledged));
  auto bytes = [&](const nlohmann::json& c, const char* which) {
    std::ifstream in(run_dir / c[which].get<std::string>(), std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  std::map<std::string, std::string> images_before;  // id -> both images, as they were at the kill
  for (const auto& c : before["captures"])
    images_before[c["id"]] = bytes(c, "laser_on") + bytes(c, "laser_off");

  daemon = start_sim_daemon_in(kCalibratedSensorIdealArm);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_NE(plc.get("RUNS", "runs").find(run + ":interrupted"), std::string::npos);
  const proto::Reply resumed = plc.ask("CALIB START resume=" + run);
  ASSERT_TRUE(resumed.ok) << resumed.message;
  EXPECT_EQ(resumed.get("run").value_or(""), run);
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  const nlohmann::json after = read_json(run_dir / "dataset.json");
  ASSERT_EQ(after["captures"].size(), 12u);
  for (const auto& c :
       before["captures"]) {  // every capture on disk before the kill is still there, unchanged
    const auto same =
        std::ranges::find_if(after["captures"], [&](const auto& a) { return a["id"] == c["id"]; });
    ASSERT_NE(same, after["captures"].end()) << c["id"];
    EXPECT_EQ((*same)["pose"], c["pose"]);
    const std::string images = bytes(*same, "laser_on") + bytes(*same, "laser_off");
    EXPECT_GT(images.size(), 1000u) << c["id"];
    EXPECT_EQ(images, images_before[c["id"]]) << c["id"];
  }
  const auto [mm, deg] = error_against_truth(plc.ask("CALIB RESULT"), dir_ / "data" / "sim-truth.json");
  EXPECT_LT(mm, 0.25);
  EXPECT_LT(deg, 0.25);
}

TEST_F(Daemon, RefusesControlWhileBusyAndAbortsOnRequest) {
  auto daemon = start_sim_daemon();
  Plc plc(port_), other(port_);
  ASSERT_TRUE(plc.connect());
  ASSERT_TRUE(other.connect());
  ASSERT_TRUE(plc.ask("CALIB START poses=30").ok);
  for (const char* control : {"LASER ON", "TEACH target=circle", "CAPTURE", "CALIB START", "CALIB SOLVE"}) {
    const proto::Reply r = other.ask(control);
    EXPECT_FALSE(r.ok) << control;
    EXPECT_EQ(r.code, proto::Code::busy) << control;
  }
  EXPECT_EQ(other.get("TAUGHT", "circle"), "config");  // a read, answered while the run holds the robot
  const proto::Reply pose = other.ask("POSE");
  EXPECT_TRUE(pose.ok) << pose.message;
  EXPECT_TRUE(other.ask("PING").ok);
  const proto::Reply aborted = other.ask("CALIB ABORT");
  ASSERT_TRUE(aborted.ok) << aborted.message;
  EXPECT_EQ(aborted.get("state").value_or(""), "aborted");
  EXPECT_EQ(plc.get("STATUS", "state"), "aborted");
  EXPECT_NE(plc.get("RUNS", "runs").find(":aborted"), std::string::npos);
}

TEST_F(Daemon, ManualCapturesThenSolve) {
  auto daemon = start_sim_daemon_in(kCalibratedSensor);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply c = plc.ask("CAPTURE");
  ASSERT_TRUE(c.ok) << c.message;
  EXPECT_EQ(c.get("id").value_or(""), "0001");
  EXPECT_EQ(c.get("accepted").value_or(""), "yes");
  EXPECT_EQ(plc.get("STATUS", "captures"), "1");
  // One pose cannot determine X: the solve says so instead of answering.
  const proto::Reply solved = plc.ask("CALIB SOLVE");
  EXPECT_FALSE(solved.ok);
  EXPECT_EQ(solved.code, proto::Code::rejected);
}

// A controller that closes a Remote Ethernet client silent for 5 s: the daemon sits idle for 15 s, then
// a whole run goes through (keep-alive, DESIGN.md section 11).
TEST_F(Daemon, ARunCompletesAfterIdlingPastTheControllersRemoteTimeout) {
  auto daemon = start_sim_daemon_in("[robot]\nremote_timeout_s = 5\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  ASSERT_TRUE(plc.ask("POSE").ok);  // connected to the controller
  std::this_thread::sleep_for(15s);
  const proto::Reply pose = plc.ask("POSE");
  EXPECT_TRUE(pose.ok) << pose.message;
  const proto::Reply started = plc.ask("CALIB START poses=6");
  ASSERT_TRUE(started.ok) << started.message;
  const proto::Reply end = plc.wait_run();
  EXPECT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  EXPECT_EQ(end.get("progress").value_or(""), "6/6");
}

// A PLC on registers: mbpoll starts the run and reads the result back as 32-bit integers; the libmodbus
// client watches the state and finds a second start refused with the line protocol's 409.
TEST_F(Daemon, MbpollCalibratesThroughTheRegisterMap) {
  namespace mb = proto::modbus;
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon =
      start_sim_daemon_in(kCalibratedSensorIdealArm, {"--modbus-port", std::to_string(modbus_port)});
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  mbpoll(modbus_port, "-r 0 -t 4 127.0.0.1 1");  // CALIB START
  auto r =
      registers.wait_for([](const auto& x) { return x[mb::kState] == 1 && x[mb::kProgressTotal] > 0; }, 60s);
  ASSERT_EQ(r[mb::kState], 1) << "running";
  EXPECT_EQ(r[mb::kProgressTotal], 18);
  ASSERT_EQ(registers.write(mb::kCommand, 1), 0);  // again, while it runs
  r = registers.wait_for([](const auto& x) { return x[mb::kErrorCode] != 0; }, 10s);
  EXPECT_EQ(r[mb::kErrorCode], 409);
  r = registers.wait_for([](const auto& x) { return x[mb::kState] != 1 && x[mb::kState] != 2; }, 300s);
  ASSERT_EQ(r[mb::kState], 3) << plc.get("STATUS", "error");
  EXPECT_EQ(r[mb::kErrorCode], 0);  // the run's outcome: the 409 of the start it refused is gone
  EXPECT_EQ(r[mb::kProgressDone], 18);
  EXPECT_EQ(r[mb::kResultCounter], 1);

  // The result as mbpoll reads it (int32, high word first) is the line protocol's, to the micrometre.
  const auto k = mbpoll(modbus_port, "-r 5 -c 7 -t 4:int -B 127.0.0.1");
  EXPECT_EQ(mbpoll(modbus_port, "-r 5 -c 7 -t 3:int -B 127.0.0.1"), k);  // the same on function 4
  const proto::Reply result = plc.ask("CALIB RESULT");
  ASSERT_TRUE(result.ok) << result.message;
  EXPECT_NEAR(k.at(5) / 1000.0, std::stod(std::string(result.get("K").value_or("nan"))), 0.0006);
  const auto tool_values = mbpoll(modbus_port, "-r 7 -c 6 -t 4:int -B 127.0.0.1");
  std::string tool;
  for (int i = 0; i < 6; ++i) tool += (i ? "," : "") + std::to_string(tool_values.at(7 + 2 * i) / 1000.0);
  double line_tool[6], reg_tool[6];
  std::sscanf(std::string(result.get("tool").value_or("")).c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &line_tool[0],
              &line_tool[1], &line_tool[2], &line_tool[3], &line_tool[4], &line_tool[5]);
  std::sscanf(tool.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &reg_tool[0], &reg_tool[1], &reg_tool[2], &reg_tool[3],
              &reg_tool[4], &reg_tool[5]);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(reg_tool[i], line_tool[i], 0.0006) << "tool value " << i;
  proto::Reply from_registers;
  from_registers.fields.add("tool", tool);
  const auto [mm, deg] = error_against_truth(from_registers, dir_ / "data" / "sim-truth.json");
  EXPECT_LT(mm, 0.2);
  EXPECT_LT(deg, 0.2);
}

// A new sensor (handeyed --sim's nominal sensor.yaml): a sensor run, then a hand-eye run with its model,
// each checked against the simulator's truth; after a restart the calibrated model is still the one in use.
TEST_F(Daemon, CalibratesTheSensorThenTheHandEyeFromANominalSensor) {
  auto daemon = start_sim_daemon_in(kIdealArm);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const proto::Reply none = plc.ask("SENSOR RESULT");
  EXPECT_EQ(none.code, proto::Code::not_found);
  const proto::Reply started = plc.ask("SENSOR START poses=20");
  ASSERT_TRUE(started.ok) << started.message;
  const std::string sensor_run(started.get("run").value_or(""));
  EXPECT_EQ(started.get("poses").value_or(""), "20");
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state").value_or(""), "done") << end.get("error").value_or("");
  EXPECT_EQ(end.get("error").value_or(""), "-");
  EXPECT_EQ(end.get("result").value_or(""), "-");  // a sensor model is not a hand-eye result
  const proto::Reply sensor = plc.ask("SENSOR RESULT");
  ASSERT_TRUE(sensor.ok) << sensor.message;
  EXPECT_EQ(sensor.get("run").value_or(""), sensor_run);
  EXPECT_EQ(sensor.get("views").value_or(""), "20/20");
  EXPECT_LT(std::stod(std::string(sensor.get("rms_px").value_or("9"))), 0.2);
  EXPECT_LT(std::stod(std::string(sensor.get("plane_rms_mm").value_or("9"))), 0.05);
  const fs::path truth = dir_ / "data" / "sim-truth.json";
  const auto [ax_mm, ax_deg] = error_against_truth(sensor, truth);  // the AX = XB estimate
  EXPECT_LT(ax_mm, 0.1);
  EXPECT_LT(ax_deg, 0.05);
  const nlohmann::json truth_json = read_json(truth);
  auto active = SensorModel::parse_yaml(
      [&] {
        std::ifstream in(dir_ / "data" / "active-sensor.yaml");
        return std::string((std::istreambuf_iterator<char>(in)), {});
      }(),
      "active-sensor.yaml");
  ASSERT_TRUE(active) << active.error().message;
  const double fx_true = truth_json["sensor"]["camera_matrix"][0][0];
  EXPECT_NEAR(active->camera_matrix(0, 0), fx_true, 1e-3 * fx_true);

  // The run is a dataset that `handeye sensor-calib` turns into the same model.
  const fs::path run_dir = dir_ / "data" / "runs" / sensor_run;
  ASSERT_EQ(std::system((kBin + "/handeye sensor-calib " + run_dir.string() + " -q --out " +
                         (dir_ / "again.yaml").string() + " --json " + (dir_ / "again.json").string())
                            .c_str()),
            0);
  auto text = [](const fs::path& f) {
    std::ifstream in(f);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  EXPECT_EQ(text(dir_ / "again.yaml"), text(run_dir / "sensor.yaml"));
  EXPECT_TRUE(text(dir_ / "data" / "active-sensor.yaml").starts_with(text(dir_ / "again.yaml")));

  ASSERT_TRUE(plc.ask("CALIB START").ok);
  const proto::Reply calibrated = plc.wait_run();
  ASSERT_EQ(calibrated.get("state").value_or(""), "done") << calibrated.get("error").value_or("");
  const proto::Reply result = plc.ask("CALIB RESULT");
  ASSERT_TRUE(result.ok) << result.message;
  const auto [mm, deg] = error_against_truth(result, truth);
  EXPECT_LT(mm, 0.2);
  EXPECT_LT(deg, 0.2);
  // The two independent estimates, circle and AX = XB, agree about as well as each meets the truth.
  double vs[2] = {9, 9};
  EXPECT_EQ(std::sscanf(std::string(result.get("vs_sensor").value_or("")).c_str(), "%lf,%lf", &vs[0], &vs[1]),
            2);
  EXPECT_LT(vs[0], 0.25);
  EXPECT_LT(vs[1], 0.2);
  const std::string calib_run(result.get("run").value_or(""));
  EXPECT_EQ(read_json(dir_ / "data" / "runs" / calib_run / "run.json").value("sensor_run", ""), sensor_run);
  EXPECT_EQ(text(dir_ / "data" / "runs" / calib_run / "sensor.yaml"), text(run_dir / "sensor.yaml"));

  // A restart keeps the calibrated model: a manual capture's run is made with it.
  daemon->signal(SIGTERM);
  ASSERT_TRUE(daemon->wait(30s));
  daemon = start_sim_daemon_in(kIdealArm);
  Plc again(port_);
  ASSERT_TRUE(again.connect());
  EXPECT_EQ(again.get("SENSOR RESULT", "run"), sensor_run);
  ASSERT_TRUE(again.ask("CAPTURE").ok);
  const std::string manual = again.get("STATUS", "run");
  EXPECT_EQ(text(dir_ / "data" / "runs" / manual / "sensor.yaml"), text(run_dir / "sensor.yaml"));
}

}  // namespace
}  // namespace handeye::testing
