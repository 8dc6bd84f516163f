// End to end on disk: `handeye render` writes a dataset of the simulated world with robot noise, and
// `handeye solve DIR` recovers each capture's centre and X against the renderer's truth; a chessboard
// dataset, and `handeye sensor-calib DIR` recovers the camera, the laser plane and X; `handeye verify`
// checks X on new poses. The accuracy checks render with --ideal-arm: they test the image pipeline and the
// solve to what the sensor and the repeatability allow, which the erring arm's 0.4 mm would hide
// (tests/kinematic_error_test.cpp and the daemon's erring-arm run test what that arm does).

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string_view>
#include <tuple>

#include "calib/robot_model.hpp"
#include "tests/support/test_paths.hpp"

namespace {

namespace fs = std::filesystem;

int run(const std::string& args) {
  const int status = std::system((handeye::testing::kBin + "/handeye " + args).c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

Eigen::Matrix4d matrix(const nlohmann::json& j) {
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = j[r][c];
  return T;
}

class DatasetCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("handeye_ds_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(DatasetCli, RenderThenSolveRecoversTheTruth) {
  ASSERT_EQ(run("render --ideal-arm --out " + dir_.string() + " --poses 18 --seed 5 > /dev/null"), 0);
  for (const char* f :
       {"dataset.json", "sensor.yaml", "truth.json", "images/0001-on.png", "images/0018-off.png"})
    EXPECT_TRUE(fs::exists(dir_ / f)) << f;
  ASSERT_EQ(run("solve " + dir_.string() + " -q --json " + (dir_ / "result.json").string()), 0);

  const nlohmann::json truth = read_json(dir_ / "truth.json"), result = read_json(dir_ / "result.json");
  ASSERT_EQ(result["measurements"].size(), 18u);
  std::vector<double> errors;
  for (size_t i = 0; i < 18; ++i) {
    const auto& m = result["measurements"][i];
    ASSERT_TRUE(m["accepted"].get<bool>()) << m["reason"];
    Eigen::Vector3d measured, expected;
    for (int k = 0; k < 3; ++k)
      measured(k) = m["point_sensor"][k], expected(k) = truth["captures"][i]["point_sensor"][k];
    errors.push_back((measured - expected).norm());
  }
  std::nth_element(errors.begin(), errors.begin() + 9, errors.end());
  EXPECT_LE(errors[9], 0.03) << "median centre error";

  const Eigen::Matrix4d X = matrix(result["T_flange_sensor"]), X_true = matrix(truth["T_flange_sensor"]);
  const double trans = (X.block<3, 1>(0, 3) - X_true.block<3, 1>(0, 3)).norm();
  const double rot =
      Eigen::AngleAxisd(Eigen::Matrix3d(X.topLeftCorner<3, 3>() * X_true.topLeftCorner<3, 3>().transpose()))
          .angle() *
      180.0 / std::numbers::pi;
  RecordProperty("translation_error_mm", std::to_string(trans));
  RecordProperty("rotation_error_deg", std::to_string(rot));
  EXPECT_LT(trans, 0.2);
  EXPECT_LT(rot, 0.15);
}

// Table 3's experiment offline: 16 new poses (past the calibration plan's), each capture's centre mapped
// into the base frame. With the true X the scatter is the noise's and the mean is the true centre; an X
// 1 mm off spreads the points as the poses turn.
TEST_F(DatasetCli, VerifyOnNewPosesGivesKAndTheTrueFixedPoint) {
  ASSERT_EQ(run("render --ideal-arm --out " + dir_.string() + " --poses 16 --first 100 --seed 7 > /dev/null"),
            0);
  const fs::path out = dir_ / "verify.json";
  ASSERT_EQ(run("verify " + dir_.string() + " --result " + (dir_ / "truth.json").string() + " -q --json " +
                out.string()),
            0);
  const nlohmann::json truth = read_json(dir_ / "truth.json"), v = read_json(out);
  EXPECT_EQ(v["format"], "handeye-verify/1");
  ASSERT_EQ(v["points_base"].size(), 16u);
  EXPECT_LE(v["K_mm"].get<double>(), 0.08);
  EXPECT_GE(v["max_deviation_mm"].get<double>(), v["K_mm"].get<double>());
  const auto& q = truth["fixed_points_base"][0];
  const Eigen::Vector3d mean(v["mean_base"][0], v["mean_base"][1], v["mean_base"][2]);
  EXPECT_LT((mean - Eigen::Vector3d(q[0], q[1], q[2])).norm(), 0.05);

  nlohmann::json wrong = truth;
  wrong["T_flange_sensor"][0][3] = wrong["T_flange_sensor"][0][3].get<double>() + 1.0;
  std::ofstream(dir_ / "wrong.json") << wrong.dump();
  ASSERT_EQ(run("verify " + dir_.string() + " --result " + (dir_ / "wrong.json").string() + " -q --json " +
                out.string()),
            0);
  EXPECT_GT(read_json(out)["K_mm"].get<double>(), 0.3);

  std::ofstream(dir_ / "no-x.json") << R"({"format": "handeye-result/1"})";
  EXPECT_EQ(run("verify " + dir_.string() + " --result " + (dir_ / "no-x.json").string() + " 2> " +
                (dir_ / "err.txt").string()),
            1);
  std::ifstream err(dir_ / "err.txt");
  const std::string message((std::istreambuf_iterator<char>(err)), {});
  EXPECT_NE(message.find("no-x.json: expected a result or truth document with T_flange_sensor"),
            std::string::npos)
      << message;
}

// An image that is not there: that capture is left out, named with the reason, and the others solved.
TEST_F(DatasetCli, BrokenDatasetNamesTheFile) {
  ASSERT_EQ(run("render --out " + dir_.string() + " --poses 5 > /dev/null"), 0);
  fs::remove(dir_ / "images" / "0003-on.png");
  EXPECT_EQ(run("solve " + dir_.string() + " > " + (dir_ / "out.txt").string()), 0);
  std::ifstream out(dir_ / "out.txt");
  std::string text((std::istreambuf_iterator<char>(out)), {});
  EXPECT_NE(text.find("left out: " + (dir_ / "images" / "0003-on.png").string() + ": no such image"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("4 of 4 captures used"), std::string::npos) << text;
}

// A PNG of width x height that is only its header (signature, IHDR, an empty IDAT, IEND; CRCs right): what
// a decoder reads before it allocates the image.
std::string png_header(std::uint32_t width, std::uint32_t height) {
  const auto be32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                       static_cast<char>(v)};
  };
  const auto crc32 = [](std::string_view bytes) {
    std::uint32_t c = 0xffffffffu;
    for (unsigned char b : bytes) {
      c ^= b;
      for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return ~c;
  };
  const std::string ihdr = "IHDR" + be32(width) + be32(height) + std::string("\x08\x00\x00\x00\x00", 5);
  const auto chunk = [&](const std::string& type_and_data) {
    return be32(static_cast<std::uint32_t>(type_and_data.size() - 4)) + type_and_data +
           be32(crc32(type_and_data));
  };
  return "\x89PNG\r\n\x1a\n" + chunk(ihdr) + chunk("IDAT") + chunk("IEND");
}

// Files that crashed handeye solve, or were taken as valid: each an error naming the file, exit code 1.
TEST_F(DatasetCli, BadFilesAreErrorsNotCrashes) {
  ASSERT_EQ(run("render --out " + dir_.string() + " --poses 4 > /dev/null"), 0);
  const nlohmann::json good = read_json(dir_ / "dataset.json");
  const auto solve_with = [&](const nlohmann::json& index) {
    std::ofstream(dir_ / "dataset.json") << index.dump();
    const int code = run("solve " + dir_.string() + " -q 2> " + (dir_ / "err.txt").string());
    std::ifstream err(dir_ / "err.txt");
    return std::pair{code, std::string((std::istreambuf_iterator<char>(err)), {})};
  };

  nlohmann::json index = good;
  index["sensor"] = "/dev/zero";  // read 4.2 GB, then std::bad_alloc
  auto [code, message] = solve_with(index);
  EXPECT_EQ(code, 1);
  EXPECT_NE(message.find("/dev/zero: not a regular file"), std::string::npos) << message;

  for (const nlohmann::json& lines : {nlohmann::json(1e300), nlohmann::json(-5), nlohmann::json(91)}) {
    index = good;
    index["target"]["guide_lines"] = lines;  // taken (1e300 to int: undefined behaviour)
    std::tie(code, message) = solve_with(index);
    EXPECT_EQ(code, 1) << lines;
    EXPECT_NE(message.find("target: field 'guide_lines' must be an integer in [0, 90], got " + lines.dump()),
              std::string::npos)
        << message;
  }

  // sensor.yaml: a matrix whose rows OpenCV cannot read (it asked for 80 GB: the sensor_yaml fuzzer's), and
  // a 3x3 of three channels (copied as 3x9 into the camera matrix: a stack overflow).
  std::ifstream in(dir_ / "sensor.yaml");
  const std::string yaml((std::istreambuf_iterator<char>(in)), {});
  in.close();
  const auto zeros = [](int n) {
    std::string out;
    for (int i = 0; i < n; ++i) out += "0, ";
    return out;
  };
  const auto solve_with_sensor = [&](const std::string& from, const std::string& to) {
    std::string bad = yaml;
    const size_t at = bad.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    std::ofstream(dir_ / "bad.yaml") << bad.replace(at, from.size(), to);
    index = good;
    index["sensor"] = "bad.yaml";
    return solve_with(index);
  };
  std::tie(code, message) = solve_with_sensor("rows: 1\n", "rows: (\n");
  EXPECT_EQ(code, 1);
  // What OpenCV reads "(" as (0, or INT_MAX) differs between builds; that the shape is refused does not.
  EXPECT_NE(message.find("bad.yaml: key 'distortion_coefficients' is "), std::string::npos) << message;
  EXPECT_NE(message.find("x5, expected 1x5"), std::string::npos) << message;
  std::tie(code, message) =
      solve_with_sensor("dt: d\n   data: [ 1250., 0., 6.4129999999999995e+02, 0., 1250.,",
                        "dt: \"3d\"\n   data: [ 1250., 0., 6.4129999999999995e+02, 0., 1250., " + zeros(18));
  EXPECT_EQ(code, 1);
  EXPECT_NE(message.find("bad.yaml: key 'camera_matrix' has 3 channels, expected a 3x3 matrix of numbers"),
            std::string::npos)
      << message;

  // A document that is a list (the sensor_yaml fuzzer's): OpenCV threw from its node lookup, uncaught.
  std::tie(code, message) = solve_with_sensor(yaml, "%YAML:1.0\n---\n- i\n");
  EXPECT_EQ(code, 1);
  EXPECT_NE(message.find("bad.yaml:3: not a line of sensor.yaml"), std::string::npos) << message;

  // Text on which OpenCV's YAML parser loops for ever (the sensor_yaml fuzzer's): refused before it.
  std::tie(code, message) = solve_with_sensor(yaml, "%YAML:1.0\n---l: 0\n1:.-data-\nx");
  EXPECT_EQ(code, 1);
  EXPECT_NE(message.find("bad.yaml:2: not a line of sensor.yaml"), std::string::npos) << message;

  // A 60000 x 60000 PNG header: OpenCV threw from imread (uncaught), or would allocate 3.6 GB. Now that
  // capture is left out with the reason in the table (exit 1: 3 of 4 captures are too few).
  const auto table = [&] {
    const int status = run("solve " + dir_.string() + " > " + (dir_ / "out.txt").string() + " 2> /dev/null");
    std::ifstream out(dir_ / "out.txt");
    return std::pair{status, std::string((std::istreambuf_iterator<char>(out)), {})};
  };
  std::ofstream(dir_ / "dataset.json") << good.dump();
  std::ofstream(dir_ / "images" / "0002-on.png") << png_header(60000, 60000);
  std::tie(code, message) = table();
  EXPECT_EQ(code, 1);
  EXPECT_NE(message.find("0002-on.png: a 60000x60000 image; at most 64 megapixels are read"),
            std::string::npos)
      << message;
  std::ofstream(dir_ / "images" / "0002-on.png") << "not a PNG";
  std::tie(code, message) = table();
  EXPECT_EQ(code, 1);
  EXPECT_NE(message.find("0002-on.png: not a PNG image"), std::string::npos) << message;
}

// The erring arm seen from the cell's two chessboards (DESIGN.md 13): `handeye robot-calib` identifies its
// errors, and the X it finds (relative to the corrected flange) is nearer the truth than the AX = XB
// estimate under the nominal model; the report names what it held and how well it saw.
TEST_F(DatasetCli, RobotCalibFromTwoBoardsCorrectsTheArm) {
  const fs::path one = dir_ / "board1", two = dir_ / "board2";
  ASSERT_EQ(
      run("render --target chessboard --board 1 --out " + one.string() + " --poses 25 --seed 3 > /dev/null"),
      0);
  ASSERT_EQ(
      run("render --target chessboard --board 2 --out " + two.string() + " --poses 25 --seed 4 > /dev/null"),
      0);
  const nlohmann::json truth = read_json(one / "truth.json");
  std::ofstream(dir_ / "nominal.json") << truth["robot_nominal"].dump();
  ASSERT_EQ(run("robot-calib " + one.string() + " " + two.string() + " --robot " +
                (dir_ / "nominal.json").string() + " --out " + (dir_ / "corrected.json").string() +
                " --json " + (dir_ / "report.json").string() + " > " + (dir_ / "out.txt").string()),
            0);
  const nlohmann::json report = read_json(dir_ / "report.json");
  EXPECT_EQ(report["format"], "handeye-robot-calib/1");
  EXPECT_EQ(report["identified"].size(), 17u);
  EXPECT_EQ(report["fixed"][0], "j1.d_mm");
  const double nominal_px = report["reprojection_rms_px"]["nominal"],
               corrected_px = report["reprojection_rms_px"]["corrected"];
  EXPECT_LT(corrected_px, nominal_px / 3);
  const Eigen::Matrix4d X = matrix(report["T_flange_sensor"]), X_true = matrix(truth["T_flange_sensor"]);
  const double robot_calib_mm = (X.block<3, 1>(0, 3) - X_true.block<3, 1>(0, 3)).norm();
  ASSERT_EQ(run("sensor-calib " + one.string() + " -q"), 0);
  const Eigen::Matrix4d X_ax_xb =
      matrix(read_json(one / "sensor-report.json")["hand_eye"]["T_flange_sensor"]);
  const double ax_xb_mm = (X_ax_xb.block<3, 1>(0, 3) - X_true.block<3, 1>(0, 3)).norm();
  std::printf("robot-calib: rms %.3f -> %.3f px; X %.3f mm off (AX = XB under the nominal model: %.3f mm)\n",
              nominal_px, corrected_px, robot_calib_mm, ax_xb_mm);
  EXPECT_LT(robot_calib_mm, ax_xb_mm);
  EXPECT_TRUE(handeye::parse_robot_model(read_text(dir_ / "corrected.json"), "corrected.json"));
  EXPECT_NE(read_text(dir_ / "out.txt").find("not observable"), std::string::npos);

  // The circle target's hand-eye run on the same arm (captures the robot calibration did not use), solved
  // with the reported poses and with the corrected model's poses of the joints (--robot): the fixed point
  // scatters less. (X against the truth is no judge here: X is relative to the corrected flange, which
  // may trade a wrist error for X and still put the sensor where it is.)
  const fs::path circle = dir_ / "circle";
  ASSERT_EQ(run("render --out " + circle.string() + " --poses 18 --seed 6 > /dev/null"), 0);
  ASSERT_EQ(run("solve " + circle.string() + " --quiet --json " + (dir_ / "plain.json").string()), 0);
  ASSERT_EQ(run("solve " + circle.string() + " --quiet --robot " + (dir_ / "corrected.json").string() +
                " --json " + (dir_ / "corrected-result.json").string()),
            0);
  const nlohmann::json plain = read_json(dir_ / "plain.json"),
                       corrected = read_json(dir_ / "corrected-result.json");
  const auto off = [&](const nlohmann::json& result) {
    return (matrix(result["T_flange_sensor"]).block<3, 1>(0, 3) - X_true.block<3, 1>(0, 3)).norm();
  };
  std::printf(
      "circle run: K %.4f mm with the reported poses, %.4f with the corrected model (X %.3f, %.3f mm "
      "off)\n",
      plain["K_mm"].get<double>(), corrected["K_mm"].get<double>(), off(plain), off(corrected));
  EXPECT_LT(corrected["K_mm"].get<double>(), plain["K_mm"].get<double>());
  // What the corrected model still errs is in X's uncertainty as an arm's error (io/dataset_io.hpp), and
  // it is far less than the nominal model's.
  ASSERT_TRUE(corrected.contains("kinematic_error"));
  ASSERT_TRUE(plain.contains("kinematic_error"));
  EXPECT_LT(corrected["kinematic_error"]["scale"].get<double>(),
            plain["kinematic_error"]["scale"].get<double>());
}

// Ten views of the chessboard: sensor.yaml's camera and the report's X against truth.json.
TEST_F(DatasetCli, RenderChessboardThenSensorCalibRecoversTheSensor) {
  ASSERT_EQ(run("render --ideal-arm --target chessboard --out " + dir_.string() +
                " --poses 10 --seed 3 > /dev/null"),
            0);
  EXPECT_FALSE(fs::exists(dir_ / "sensor.yaml")) << "a sensor calibration's dataset has none";
  ASSERT_EQ(run("sensor-calib " + dir_.string() + " -q"), 0);
  ASSERT_TRUE(fs::exists(dir_ / "sensor.yaml"));
  const nlohmann::json truth = read_json(dir_ / "truth.json"),
                       report = read_json(dir_ / "sensor-report.json");
  EXPECT_EQ(report["format"], "handeye-sensor/1");
  EXPECT_EQ(report["views"].size(), 10u);
  std::ifstream yaml(dir_ / "sensor.yaml");
  const std::string text((std::istreambuf_iterator<char>(yaml)), {});
  EXPECT_NE(text.find("camera_matrix"), std::string::npos);
  EXPECT_LT(report["reprojection_rms_px"].get<double>(), 0.3);
  EXPECT_LT(report["laser_plane_rms_mm"].get<double>(), 0.05);
  const Eigen::Matrix4d X = matrix(report["hand_eye"]["T_flange_sensor"]),
                        X_true = matrix(truth["T_flange_sensor"]);
  EXPECT_LT((X.block<3, 1>(0, 3) - X_true.block<3, 1>(0, 3)).norm(), 0.3);
  // The circle dataset is not a sensor calibration's: said so, no report written.
  const fs::path circle = dir_ / "circle";
  ASSERT_EQ(run("render --out " + circle.string() + " --poses 4 > /dev/null"), 0);
  EXPECT_EQ(run("sensor-calib " + circle.string() + " -q 2> " + (dir_ / "err.txt").string()), 1);
  std::ifstream err(dir_ / "err.txt");
  const std::string message((std::istreambuf_iterator<char>(err)), {});
  EXPECT_NE(message.find("not a chessboard"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(circle / "sensor-report.json"));
}

}  // namespace
