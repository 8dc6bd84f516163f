// The `handeye` binary as a user runs it: summary, result files, and errors with exit codes.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/epson_pose.hpp"
#include "tests/support/process.hpp"
#include "tests/support/test_paths.hpp"

namespace {

namespace fs = std::filesystem;

using CliRun = handeye::testing::CommandRun;

// Its exit code, and stdout and stderr.
CliRun handeye(const std::string& args) {
  return handeye::testing::run_command(handeye::testing::kBin + "/handeye " + args + " 2>&1");
}

class HandeyeCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("handeye_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name)) << text;
    return path(name);
  }
  nlohmann::json read_json(const std::string& name) const {
    std::ifstream in(path(name));
    return nlohmann::json::parse(in);
  }

  const std::string table2_ = handeye::testing::kTestData + "/paper_table2.csv";
  fs::path dir_;
};

TEST_F(HandeyeCli, SolvesTable2AndWritesTheResultFormat) {
  const CliRun r = handeye("solve " + table2_ + " --json " + path("r.json") + " --yaml " + path("x.yaml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("K (eq. 16): 1.048"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Warnings:"), std::string::npos);

  const nlohmann::json j = read_json("r.json");
  EXPECT_EQ(j["format"], "handeye-result/1");
  EXPECT_EQ(j["method"], "ml");
  ASSERT_EQ(j["T_flange_sensor"].size(), 4u);
  EXPECT_EQ(j["T_flange_sensor"][3], nlohmann::json({0.0, 0.0, 0.0, 1.0}));
  EXPECT_NEAR(j["K_mm"].get<double>(), 1.0486, 0.0005);
  EXPECT_GT(j["rms_mm"].get<double>(), 0.0);
  ASSERT_EQ(j["captures"].size(), 18u);
  EXPECT_EQ(j["captures"][0]["id"], "1");
  EXPECT_TRUE(j["captures"][0]["used"].get<bool>());
  EXPECT_EQ(j["captures"][0]["point_sensor"].size(), 3u);
  EXPECT_EQ(j["captures"][0]["residual_mm"].size(), 3u);
  EXPECT_EQ(j["fixed_points_base"].size(), 1u);
  EXPECT_EQ(j["std"]["translation_mm"].size(), 3u);
  EXPECT_TRUE(j["std"]["rotation_deg"][0].is_number());
  EXPECT_TRUE(j["warnings"].is_array());

  // The tool, the quaternion and the matrix describe one transform.
  Eigen::Matrix4d T;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) T(row, col) = j["T_flange_sensor"][row][col];
  const auto t = j["tool_xyzuvw"].get<std::vector<double>>();
  ASSERT_EQ(t.size(), 6u);
  const Eigen::Matrix4d from_tool =
      handeye::EpsonPose{t[0], t[1], t[2], t[3], t[4], t[5]}.to_isometry().matrix();
  EXPECT_LT((from_tool - T).cwiseAbs().maxCoeff(), 1e-9);
  const auto q = j["quaternion_xyzw"].get<std::vector<double>>();
  ASSERT_EQ(q.size(), 4u);
  const Eigen::Matrix3d from_q = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).toRotationMatrix();
  EXPECT_LT((from_q - T.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff(), 1e-9);

  std::ifstream yaml(path("x.yaml"));
  std::stringstream y;
  y << yaml.rdbuf();
  EXPECT_NE(y.str().find("translation:  # metres\n    x: " + std::to_string(T(0, 3) / 1000.0).substr(0, 7)),
            std::string::npos)
      << y.str();
  EXPECT_NE(y.str().find("    w: "), std::string::npos);
}

TEST_F(HandeyeCli, PaperMethodAndExclusionAndTlset) {
  const CliRun r =
      handeye("solve " + table2_ + " --method paper --exclude 9,10 --tlset 3 -q --json " + path("p.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.rfind("TLSet 3, XY(", 0), 0u) << r.output;  // quiet: the TLSet line only
  const nlohmann::json j = read_json("p.json");
  EXPECT_EQ(j["method"], "paper");
  EXPECT_FALSE(j["captures"][8]["used"].get<bool>());
  EXPECT_FALSE(j["captures"][9]["used"].get<bool>());
  EXPECT_TRUE(j["captures"][10]["used"].get<bool>());
  EXPECT_TRUE(j["std"]["rotation_deg"][0].is_null());  // not estimated by paper: null, never 0
}

TEST_F(HandeyeCli, BadInputFailsWithLocationAndExitCode) {
  const std::string bad =
      write("bad.csv", "id,X,Y,Z,U,V,W,x,y,z\n1,1,2,3,4,5,6,7,8,9\n2,1,2,oops,4,5,6,7,8,9\n");
  CliRun r = handeye("solve " + bad);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find(bad + ":3: field 'Z': expected a number, got 'oops'"), std::string::npos)
      << r.output;

  r = handeye("solve " + path("missing.csv"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("cannot open"), std::string::npos) << r.output;

  r = handeye("solve " + write("empty.csv", ""));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("empty file"), std::string::npos) << r.output;

  r = handeye("solve " + dir_.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("dataset.json: No such file"), std::string::npos)
      << r.output;  // a directory, no dataset

  r = handeye("solve " + table2_ + " --exclude 99");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("excluded capture id '99' is not in the data"), std::string::npos) << r.output;

  r = handeye("solve " + table2_ + " --method best");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--method"), std::string::npos) << r.output;
}

// Files that crashed or hung handeye solve: an error naming the file and exit code 1 now.
TEST_F(HandeyeCli, BadFilesAreErrorsNotCrashes) {
  // A target index of 2e9 sized the solver's matrices (std::bad_alloc).
  const std::string huge_target =
      write("target.csv", "id,X,Y,Z,U,V,W,x,y,z,target\n1,1,2,3,4,5,6,7,8,9,2000000000\n");
  CliRun r = handeye("solve " + huge_target);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(huge_target + ":2: field 'target': expected a whole number in [0, 99]"),
            std::string::npos)
      << r.output;

  // A device never ends (/dev/zero read 4 GB, then std::bad_alloc); a FIFO blocked on open.
  r = handeye("solve /dev/zero");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("/dev/zero: not a regular file"), std::string::npos) << r.output;
  ASSERT_EQ(::mkfifo(path("fifo.csv").c_str(), 0600), 0);
  r = handeye("solve " + path("fifo.csv"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("fifo.csv: not a regular file"), std::string::npos) << r.output;

  // Larger than any points CSV may be: refused before it is read.
  fs::resize_file(write("big.csv", ""), (64u << 20) + 1);
  r = handeye("solve " + path("big.csv"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("big.csv: larger than 67108864 bytes"), std::string::npos) << r.output;
}

TEST_F(HandeyeCli, UndeterminedDataIsAnErrorNotANumber) {
  // Four captures, all with the same orientation: X's rotation cannot be found.
  const std::string csv = write("flat.csv",
                                "id,X,Y,Z,U,V,W,x,y,z\n"
                                "1,0,0,500,0,0,180,-10,0,80\n2,10,0,500,0,0,180,0,0,80\n"
                                "3,0,5,510,0,0,180,-10,0,90\n4,20,0,505,0,0,180,10,0,85\n");
  const CliRun r = handeye("solve " + csv + " --json " + path("no.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("do not determine X"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(path("no.json")));
}

}  // namespace
