// TEACH and TAUGHT (DESIGN.md 14) on handeyed --sim, as a PLC and an operator use them: the flange's
// reading stored in DATA_DIR/taught.json and checked against POSE and the simulated arm's model, the next
// run planned and checked around it, the same over Modbus (command 8, register 21), and a taught.json the
// daemon cannot read.

#include <gtest/gtest.h>

#include <fstream>
#include <numbers>

#include "calib/robot_model.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/daemon_fixture.hpp"
#include "tests/support/modbus_plc.hpp"

namespace handeye::testing {
namespace {

using namespace std::chrono_literals;
namespace mb = proto::modbus;

// "x,y,z,u,v,w" (a reply's pose=) as a pose.
EpsonPose pose_of(std::string_view text) {
  double v[6] = {};
  EXPECT_EQ(std::sscanf(std::string(text).c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3],
                        &v[4], &v[5]),
            6)
      << text;
  return {v[0], v[1], v[2], v[3], v[4], v[5]};
}

// A pose in a JSON file: [x, y, z, u, v, w].
EpsonPose stored_pose(const nlohmann::json& six) {
  return {six.at(0), six.at(1), six.at(2), six.at(3), six.at(4), six.at(5)};
}

double mm_between(const EpsonPose& a, const EpsonPose& b) {
  return (a.to_isometry().translation() - b.to_isometry().translation()).norm();
}

// The largest difference of the six numbers (mm, deg): replies carry 3 decimals.
double largest_difference(const EpsonPose& a, const EpsonPose& b) {
  return std::max({std::abs(a.x_mm - b.x_mm), std::abs(a.y_mm - b.y_mm), std::abs(a.z_mm - b.z_mm),
                   std::abs(a.u_deg - b.u_deg), std::abs(a.v_deg - b.v_deg), std::abs(a.w_deg - b.w_deg)});
}

class Teach : public Daemon {
 protected:
  fs::path taught_file() const { return dir_ / "data" / "taught.json"; }
  std::string text_of(const fs::path& file) const {
    std::ifstream in(file);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  }
};

// The pose and joints taught are the robot's own (POSE's reading; the arm's nominal model puts the flange
// at those joints exactly where the controller reports it), they stay taught over a restart, and TAUGHT
// says where each pose comes from.
TEST_F(Teach, StoresTheFlangesPoseAndJointsAndTaughtSaysFile) {
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_EQ(proto::format_reply(plc.ask("TAUGHT")),
            "OK circle=config sphere=config sawtooth=config chessboard=config chessboard_2=config");
  const proto::Reply configured = plc.ask("TAUGHT target=sphere");
  EXPECT_EQ(configured.get("source").value_or(""), "config");
  EXPECT_EQ(configured.get("joints").value_or(""), "-");
  const proto::Reply here = plc.ask("POSE");
  ASSERT_TRUE(here.ok) << here.message;
  const EpsonPose flange = pose_of(here.get("pose").value_or(""));
  // The robot stands at the circle: the sphere's configured pose is elsewhere, so the test tells them apart.
  ASSERT_GT(mm_between(flange, pose_of(configured.get("pose").value_or(""))), 50.0);

  const proto::Reply taught = plc.ask("TEACH target=sphere");
  ASSERT_TRUE(taught.ok) << taught.message;
  EXPECT_EQ(taught.get("target").value_or(""), "sphere");
  EXPECT_EQ(taught.get("source").value_or(""), "file");
  EXPECT_LE(largest_difference(pose_of(taught.get("pose").value_or("")), flange), 1e-9);
  EXPECT_EQ(proto::format_reply(plc.ask("TAUGHT")),
            "OK circle=config sphere=file sawtooth=config chessboard=config chessboard_2=config");

  const nlohmann::json file = read_json(taught_file());
  ASSERT_TRUE(file.is_object()) << text_of(taught_file());
  EXPECT_EQ(file.value("format", ""), "handeye-taught/1");
  ASSERT_EQ(file["targets"].size(), 1u) << file.dump();
  const nlohmann::json& sphere = file["targets"]["sphere"];
  const EpsonPose stored = stored_pose(sphere.at("pose"));
  EXPECT_LE(largest_difference(stored, flange), 0.0005);  // POSE rounds to 3 decimals
  ASSERT_EQ(sphere.at("joints").size(), 6u);
  Joints q{};
  for (size_t i = 0; i < q.size(); ++i) q[i] = sphere["joints"][i].get<double>();
  const PoseDifference fk = pose_difference(default_sim_world().robot.flange(q), stored.to_isometry());
  // The joints of the same instant as the pose, to what the controller's rounding leaves (as a dataset's
  // check of robot.model allows).
  EXPECT_LT(fk.translation_mm, 0.01);
  EXPECT_LT(fk.rotation_deg, 0.001);

  daemon.reset();  // taught.json outlives the daemon
  daemon = start_sim_daemon();
  Plc after(port_);
  ASSERT_TRUE(after.connect());
  const proto::Reply again = after.ask("TAUGHT target=sphere");
  EXPECT_EQ(again.get("source").value_or(""), "file");
  EXPECT_EQ(again.get("pose").value_or(""), taught.get("pose").value_or("?"));
  EXPECT_EQ(again.get("joints").value_or(""), taught.get("joints").value_or("?"));
}

// A robot 900 mm from the configured circle pose may not start a run; once the circle is taught where it
// stands, the run starts, and its plan lies around the taught pose, not the configured one.
TEST_F(Teach, TheNextRunStartsFromAndPlansAroundTheTaughtPose) {
  auto daemon = start_sim_daemon_in("[robot]\nstart = [600.0, -200.0, 700.0, 0.0, 0.0, 180.0]\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const EpsonPose configured = pose_of(plc.ask("TAUGHT target=circle").get("pose").value_or(""));
  const proto::Reply refused = plc.ask("CALIB START poses=6");
  EXPECT_EQ(refused.code, proto::Code::busy) << refused.message;
  EXPECT_NE(refused.message.find("from target.taught_pose"), std::string::npos) << refused.message;

  const proto::Reply taught = plc.ask("TEACH target=circle");
  ASSERT_TRUE(taught.ok) << taught.message;
  const EpsonPose teach = pose_of(taught.get("pose").value_or(""));
  const proto::Reply started = plc.ask("CALIB START poses=6");
  ASSERT_TRUE(started.ok) << started.message;
  (void)plc.ask("CALIB ABORT");
  plc.wait_run();
  const nlohmann::json run =
      read_json(dir_ / "data" / "runs" / std::string(started.get("run").value_or("?")) / "run.json");
  ASSERT_EQ(run["plan"].size(), 6u) << run.dump();
  for (const nlohmann::json& p : run["plan"]) {
    const EpsonPose planned = stored_pose(p);
    EXPECT_LT(mm_between(planned, teach), 250.0) << p.dump();
    EXPECT_GT(mm_between(planned, configured), 500.0) << p.dump();
  }
}

// Modbus: register 21 names the target, command 8 teaches it; registers 20 and 21 read back on both
// functions, with mbpoll too; a target a command does not take, or outside the map, is 400 in register 4.
TEST_F(Teach, ModbusCommandEightTeachesRegisterTwentyOnesTarget) {
  const auto modbus_port = static_cast<std::uint16_t>(free_tcp_port());
  auto daemon = start_sim_daemon({}, {"--modbus-port", std::to_string(modbus_port)});
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  ModbusPlc registers(modbus_port);
  ASSERT_TRUE(registers.connect());
  EXPECT_EQ(registers.write(mb::kAlarms, 1), EMBXILADD);  // the daemon's
  ASSERT_EQ(registers.write(mb::kTarget, 4), 0);          // chessboard_2
  EXPECT_EQ(registers.command(8), 0);
  const auto r = registers.read();
  EXPECT_EQ(r[mb::kAlarms], 0);
  EXPECT_EQ(r[mb::kTarget], 4);
  EXPECT_EQ(registers.read(true)[mb::kTarget], 4);
  EXPECT_EQ(plc.get("TAUGHT", "chessboard_2"), "file");
  EXPECT_EQ(plc.get("TAUGHT", "circle"), "config");
  const nlohmann::json file = read_json(taught_file());
  const EpsonPose flange = pose_of(plc.get("POSE", "pose"));
  EXPECT_LE(largest_difference(stored_pose(file["targets"]["chessboard_2"].at("pose")), flange), 0.0005)
      << file.dump();
  const std::map<int, long> read_back = {{20, 0}, {21, 4}};
  EXPECT_EQ(mbpoll(modbus_port, "-r 20 -c 2 -t 4 127.0.0.1"), read_back);
  EXPECT_EQ(mbpoll(modbus_port, "-r 20 -c 2 -t 3 127.0.0.1"), read_back);

  ASSERT_EQ(registers.write(mb::kTarget, 3), 0);
  EXPECT_EQ(registers.command(3), 400);  // VERIFY START on the chessboard: no such run
  ASSERT_EQ(registers.write(mb::kTarget, 5), 0);
  EXPECT_EQ(registers.command(8), 400);  // no target 5
  EXPECT_EQ(registers.command(9), 400);  // CHECK START is not in the map yet
  EXPECT_EQ(plc.get("TAUGHT", "chessboard"), "config");
}

// A taught.json it cannot read: the daemon comes up, says which file and what it expected, and neither
// runs nor teaches until it is mended (its runs must not fall back to the configuration's poses unseen).
TEST_F(Teach, ATaughtJsonItCannotReadIsAClearErrorNotACrash) {
  fs::create_directories(dir_ / "data");
  const std::string broken =
      R"({"format": "handeye-taught/1", "targets": {"circle": {"pose": [400, 0, 300]}}})";
  std::ofstream(taught_file()) << broken;
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const std::string expected = taught_file().string() +
                               ": targets.circle.pose: expected [X, Y, Z, U, V, W] (mm, deg), six finite "
                               "numbers, got an array of 3";
  const std::string status = plc.get("STATUS", "error");  // as much as the line holds
  EXPECT_TRUE(status.starts_with(expected.substr(0, 100))) << status;
  for (const char* request : {"TAUGHT", "TEACH target=sphere", "CALIB START poses=6"}) {
    const proto::Reply r = plc.ask(request);
    EXPECT_EQ(r.code, proto::Code::internal) << request << ": " << r.message;
    EXPECT_NE(r.message.find(expected), std::string::npos) << request << ": " << r.message;
  }
  EXPECT_EQ(plc.get("RUNS", "runs"), "");
  EXPECT_EQ(text_of(taught_file()), broken);  // not overwritten

  daemon.reset();
  std::ofstream(taught_file()) << "{\"format\": \"handeye-taught/1\", \"targets\": {";  // cut short
  daemon = start_sim_daemon();
  Plc after(port_);
  ASSERT_TRUE(after.connect());
  const proto::Reply r = after.ask("TAUGHT");
  EXPECT_EQ(r.code, proto::Code::internal);
  EXPECT_NE(r.message.find(taught_file().string() + ": expected a JSON object with \"format\": "
                                                    "\"handeye-taught/1\""),
            std::string::npos)
      << r.message;
}

}  // namespace
}  // namespace handeye::testing
