// handeyed starts whatever it finds in its data directory (DESIGN.md 12): runs it cannot read are listed
// by RUNS as broken, their reasons logged, and the PLC port comes up. Under systemd's Restart=on-failure a
// daemon that exits here instead restarts for ever with the port dark.

#include <gtest/gtest.h>

#include <fstream>

#include "tests/support/daemon_fixture.hpp"

namespace handeye::testing {
namespace {

using namespace std::chrono_literals;

// A run directory with these files, as a crash, a full disk or a hand edit left them.
void write_run(const fs::path& runs, const std::string& id, const std::string& run_json,
               const std::string& dataset_json) {
  fs::create_directories(runs / id / "images");
  std::ofstream(runs / id / "run.json") << run_json;
  std::ofstream(runs / id / "dataset.json") << dataset_json;
}

std::string run_json(const std::string& id, const std::string& plan) {
  return R"({"format": "handeyed-run/1", "id": ")" + id +
         R"(", "kind": "auto", "state": "running", "plan": )" + plan + "}";
}

// Runs it cannot read, and an active-result.json cut short (a crash on a file system without ordered
// writes, a copy): the daemon starts without an active result, and says so at start, in the log with the
// file and the reason, and in STATUS's error.
TEST_F(Daemon, StartsWithRunsAndAResultItCannotReadAndReportsThem) {
  const fs::path runs = dir_ / "data" / "runs";
  const std::string empty_pose = "20250101-000001", truncated_index = "20250101-000002",
                    truncated_record = "20250101-000003";
  write_run(runs, empty_pose, run_json(empty_pose, "[[]]"), "{}");
  write_run(runs, truncated_index, run_json(truncated_index, "[[400, 0, 300, 0, 0, 180]]"),
            R"({"format": "handeye-dataset/1", "capt)");
  write_run(runs, truncated_record, R"({"format": "handeyed-run/1", "id": "2025)", "");
  std::ofstream(dir_ / "data" / "active-result.json") << R"({"format": "handeye-result/1", "run": "2025)";
  auto daemon = start_sim_daemon();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect(20s)) << "the daemon did not come up";
  EXPECT_TRUE(plc.ask("PING").ok);
  const std::string listed = plc.get("RUNS", "runs");
  for (const std::string& id : {empty_pose, truncated_index, truncated_record})
    EXPECT_NE(listed.find(id + ":broken"), std::string::npos) << listed;
  EXPECT_EQ(plc.get("STATUS", "state"), "idle");
  EXPECT_NE(plc.get("STATUS", "error").find("active-result.json"), std::string::npos);
  EXPECT_EQ(plc.ask("RESULT").code, proto::Code::not_found);
  const proto::Reply resume = plc.ask("CALIB START resume=" + truncated_index);
  EXPECT_FALSE(resume.ok);
  EXPECT_NE(resume.message.find("dataset.json"), std::string::npos) << resume.message;
  daemon->signal(SIGTERM);
  const auto status = daemon->wait(30s);
  ASSERT_TRUE(status);
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0);
  std::ifstream log(dir_ / "handeyed.log");
  const std::string text((std::istreambuf_iterator<char>(log)), {});
  for (const std::string& id : {empty_pose, truncated_index, truncated_record})
    EXPECT_NE(text.find("run " + id + " is broken"), std::string::npos) << text;
  EXPECT_NE(text.find("error: " + (dir_ / "data" / "active-result.json").string() + ": "), std::string::npos)
      << text;
  EXPECT_NE(text.find("there is no active result"), std::string::npos) << text;
}

}  // namespace
}  // namespace handeye::testing
