// handeye report on small hand-written run directories: a planar and a sphere calibration, each with its
// repeatability verification and its sawtooth measurement, one pair tied as the daemon ties them (run ids)
// and one as offline directories are (the X in verified-result.json). The documents' numbers are chosen
// so that the expected tables are worked out by hand below, independent of the code under test; so are the
// errors against a truth file (--truth). A second set, three planar and three sphere calibrations (as
// over three noise seeds), each verified on the circle and on the sphere and measuring the sawtooth, checks
// the summary: mean, sd and range per method, and the verdicts; two more planar calibrations made through a
// robot run's corrected model, and the robot run, check the groups "+ robot calib". The HTML pages are
// checked for being self-contained, then rendered by headless Chromium and the screenshots checked for the
// plots: each calibration's (or method's) colour in the panels that should show it, and only there.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/test_paths.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The series colours of calibrations [1] and [2] (report/tables.cpp), and the panel fill
// and grid of report/svg.hpp, as OpenCV's BGR.
const cv::Vec3b kBlue(0xb2, 0x72, 0x00), kVermillion(0x00, 0x5e, 0xd5);
const cv::Scalar kPanelLow(0xe8 - 3, 0xe2 - 3, 0xdd - 3), kPanelHigh(0xf8 + 3, 0xf5 + 3, 0xf3 + 3);

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

void write_json(const fs::path& p, const json& j) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << j.dump(2);
}

json matrix(double tx, double ty, double tz) {
  return json::array({{1.0, 0.0, 0.0, tx}, {0.0, 0.0, -1.0, ty}, {0.0, 1.0, 0.0, tz}, {0.0, 0.0, 0.0, 1.0}});
}

// matrix()'s rotation turned by deg about the base z axis: Rz(deg) * R, whose error against R is deg.
json turned(double deg, double tx, double ty, double tz) {
  const double c = std::cos(deg * M_PI / 180.0), s = std::sin(deg * M_PI / 180.0);
  return json::array({{c, 0.0, s, tx}, {s, 0.0, -c, ty}, {0.0, 1.0, 0.0, tz}, {0.0, 0.0, 0.0, 1.0}});
}

json translation(double x, double y, double z) {
  return json::array({{1.0, 0.0, 0.0, x}, {0.0, 1.0, 0.0, y}, {0.0, 0.0, 1.0, z}, {0.0, 0.0, 0.0, 1.0}});
}

json dataset(const json& target, int captures) {
  json list = json::array();
  for (int i = 1; i <= captures; ++i) {
    const std::string id = "000" + std::to_string(i);
    list.push_back({{"id", id},
                    {"pose", {400.0, 10.0 * i, 300.0, 90.0, 0.0, 180.0}},
                    {"laser_on", "images/" + id + "-on.png"},
                    {"laser_off", "images/" + id + "-off.png"}});
  }
  return {{"format", "handeye-dataset/1"},
          {"robot", {{"convention", "epson-xyzuvw"}}},
          {"sensor", "sensor.yaml"},
          {"target", target},
          {"captures", list}};
}

// Table 4 rounds as calib/sawtooth writes them: {"round", "measured_mm"}.
json rounds(std::initializer_list<double> values) {
  json out = json::array();
  int round = 0;
  for (double v : values) out.push_back({{"round", round++}, {"measured_mm", v}});
  return out;
}

json capture(const std::string& id, bool used, json point_sensor, json residual) {
  return {{"id", id}, {"used", used}, {"point_sensor", point_sensor}, {"residual_mm", residual}};
}

// Points about `mean` by `scale` times offsets whose per-axis deviations (n - 1 = 4) are worked out by hand:
// x: +-0.1 four times and 0 -> sqrt(0.04 / 4) = 0.1; y and z: +-0.2 -> 0.2; four offsets of length 0.3 and
// one of 0, so K = sqrt(4 * 0.09 / 4) = 0.3 and the largest deviation is 0.3 too.
json verify_points(double mx, double my, double mz, double scale, bool with_sensor) {
  const double offsets[5][3] = {
      {0.1, 0.2, 0.2}, {0.1, -0.2, -0.2}, {-0.1, 0.2, -0.2}, {-0.1, -0.2, 0.2}, {0, 0, 0}};
  json points = json::array();
  for (int i = 0; i < 5; ++i) {
    json p = {
        {"id", "01" + std::to_string(i)},
        {"point", {mx + scale * offsets[i][0], my + scale * offsets[i][1], mz + scale * offsets[i][2]}}};
    if (with_sensor) p["point_sensor"] = {-12.0 + 6.0 * i, 0.0, 95.0 - 2.0 * i};
    points.push_back(p);
  }
  return points;
}

class ReportCli : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("handeye_report_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    make_planar();
    make_sphere();
  }
  // HANDEYE_KEEP_TEST_OUTPUT=1 keeps the directories, the page and its screenshot to look at.
  void TearDown() override {
    if (!std::getenv("HANDEYE_KEEP_TEST_OUTPUT")) fs::remove_all(root_);
  }

  // A daemon's runs: run-0001 calibrated on the planar target, run-0002 verified it, run-0003 measured the
  // sawtooth with it; each names the calibration run it used (result_run).
  void make_planar() {
    const json X = matrix(18.0, -30.0, 329.0);
    write_json(root_ / "cal-planar" / "dataset.json",
               dataset({{"kind", "circle"}, {"diameter_mm", 35.0}, {"guide_lines", 9}}, 5));
    // |residual|: 5, 10, 20, 15 um used; 40 um left out.
    const json result = {{"format", "handeye-result/1"},
                         {"method", "ml"},
                         {"T_flange_sensor", X},
                         {"K_mm", 0.0512},
                         {"rms_mm", 0.0301},
                         {"captures",
                          {capture("0001", true, {-15.0, 0.0, 60.0}, {0.003, 0.004, 0.0}),
                           capture("0002", true, {-5.0, 0.0, 75.0}, {0.0, 0.006, 0.008}),
                           capture("0003", true, {5.0, 0.0, 90.0}, {0.012, 0.0, 0.016}),
                           capture("0004", true, {15.0, 0.0, 100.0}, {0.009, 0.012, 0.0}),
                           capture("0005", false, {0.0, 0.0, 80.0}, {0.024, 0.032, 0.0})}},
                         {"warnings", json::array()},
                         {"run", "run-0001"},
                         {"accepted", true},
                         {"validation", json::array()},
                         {"captures_recorded", 5}};
    write_json(root_ / "cal-planar" / "result.json", result);

    write_json(root_ / "ver-planar" / "dataset.json", dataset({{"kind", "circle"}}, 5));
    write_json(root_ / "ver-planar" / "verified-result.json", result);
    write_json(root_ / "ver-planar" / "result.json",
               {{"format", "handeye-verify/1"},
                {"points_base", verify_points(10.0, 20.0, 30.0, 1.0, true)},
                {"mean_base", {10.0, 20.0, 30.0}},
                {"K_mm", 0.3},
                {"max_deviation_mm", 0.3},
                {"result_run", "run-0001"},
                {"run", "run-0002"},
                {"accepted", true}});

    // Spacing errors +10, -15, +20, -30 um: rmse sqrt((1 + 2.25 + 4 + 9) / 4) * 0.01 = 0.0202 mm. EF from its
    // two rounds 20.010, 19.985: mean 19.9975, RMSE sqrt((1 + 2.25) / 2) * 0.01 = 0.0127 (given); CD only by
    // its rounds 80.020, 79.990: mean 80.0050, RMSE sqrt((4 + 1) / 2) * 0.01 = 0.0158 (derived).
    write_json(root_ / "saw-planar" / "dataset.json", dataset({{"kind", "sawtooth"}, {"pitch_mm", 20.0}}, 4));
    write_json(root_ / "saw-planar" / "result.json",
               {{"format", "handeye-measure/1"},
                {"spacings",
                 {{{"from", 0}, {"to", 1}, {"nominal_mm", 20.0}, {"measured_mm", 20.010}},
                  {{"from", 4}, {"to", 5}, {"nominal_mm", 20.0}, {"measured_mm", 19.985}},
                  {{"from", 0}, {"to", 4}, {"nominal_mm", 80.0}, {"measured_mm", 80.020}},
                  {{"from", 0}, {"to", 9}, {"nominal_mm", 180.0}, {"measured_mm", 179.970}}}},
                {"rmse_mm", 0.0202},
                {"table4",
                 {{"EF",
                   {{"nominal_mm", 20.0},
                    {"measured_mm", 19.9975},
                    {"rmse_mm", 0.0127},
                    {"rounds", rounds({20.010, 19.985})}}},
                  {"CD", {{"nominal_mm", 80.0}, {"rounds", rounds({80.020, 79.990})}}},
                  {"AB",
                   {{"nominal_mm", 180.0},
                    {"measured_mm", 179.97},
                    {"rmse_mm", 0.03},
                    {"rounds", rounds({179.97})}}}}},
                {"result_run", "run-0001"},
                {"run", "run-0003"}});
  }

  // Offline directories: no run ids; the verification and the measurement hold the sphere calibration's X
  // in verified-result.json. The verification's offsets are twice the planar's: std 0.2, 0.4, 0.4, K 0.6;
  // it measured the sphere (its dataset.json says).
  void make_sphere() {
    const json X = matrix(18.5, -29.0, 330.0);
    write_json(root_ / "cal-sphere" / "dataset.json",
               dataset({{"kind", "sphere"}, {"diameter_mm", 30.0}}, 4));
    const json result = {{"format", "handeye-result/1"},
                         {"method", "ml"},
                         {"T_flange_sensor", X},
                         {"K_mm", 0.0805},
                         {"rms_mm", 0.0402},
                         {"captures",
                          {capture("0001", true, {-10.0, 1.0, 70.0}, {0.03, 0.04, 0.0}),
                           capture("0002", true, {0.0, 1.5, 85.0}, {0.0, 0.05, 0.0}),
                           capture("0003", true, {10.0, 0.5, 95.0}, {0.02, 0.0, 0.0}),
                           capture("0004", true, {-2.0, 1.0, 65.0}, {0.06, 0.08, 0.0})}}};
    write_json(root_ / "cal-sphere" / "result.json", result);

    write_json(root_ / "ver-sphere" / "dataset.json",
               dataset({{"kind", "sphere"}, {"diameter_mm", 30.0}}, 5));
    write_json(root_ / "ver-sphere" / "verified-result.json", result);
    write_json(root_ / "ver-sphere" / "result.json",
               {{"format", "handeye-verify/1"},
                {"points_base", verify_points(-5.0, 340.0, 100.0, 2.0, false)},
                {"mean_base", {-5.0, 340.0, 100.0}},
                {"K_mm", 0.6},
                {"max_deviation_mm", 0.6}});

    // Spacing errors +50, -60, +90 um: rmse sqrt((25 + 36 + 81) / 3) * 0.01 = 0.0688; no AB in table4.
    write_json(root_ / "saw-sphere" / "verified-result.json", result);
    write_json(
        root_ / "saw-sphere" / "result.json",
        {{"format", "handeye-measure/1"},
         {"spacings",
          {{{"from", 0}, {"to", 1}, {"nominal_mm", 20.0}, {"measured_mm", 20.050}},
           {{"from", 0}, {"to", 4}, {"nominal_mm", 80.0}, {"measured_mm", 79.940}},
           {{"from", 0}, {"to", 9}, {"nominal_mm", 180.0}, {"measured_mm", 180.090}}}},
         {"rmse_mm", 0.0688},
         {"table4",
          {{"EF",
            {{"nominal_mm", 20.0}, {"measured_mm", 20.05}, {"rmse_mm", 0.05}, {"rounds", rounds({20.05})}}},
           {"CD",
            {{"nominal_mm", 80.0},
             {"measured_mm", 79.94},
             {"rmse_mm", 0.06},
             {"rounds", rounds({79.94})}}}}}});
  }

  // Three calibrations per method, [1]-[3] planar target, [4]-[6] sphere, tied by run ids; [6] not accepted.
  // Against the truth (X = matrix(18, -30, 329), circle at 10, 20, 30, sphere at -5, 340, 100), per method:
  //   X error, translation: 0.5, 0.7, 0.9 (mean 0.7, sd 0.2) | 1.0, 1.5, 2.0 (1.5, 0.5); pooled sd
  //     sqrt((2 * 0.04 + 2 * 0.25) / 4) = 0.3808, the difference 0.8 is 2.1 of it;
  //   X error, rotation: 0.1, 0.2, 0.3 deg (0.2, 0.1) | 0.5, 0.5, 0.8 (0.6, sqrt(0.03) = 0.1732);
  //   K on the circle: 0.1, 0.2, 0.3 (0.2, 0.1) | 0.4, 0.5, 0.9 (0.6, sqrt(0.07) = 0.2646); pooled 0.2;
  //   K on the sphere: 0.3, 0.5, 0.4 (0.4, 0.1) | 0.2, 0.5, 0.35 (0.35, 0.15); pooled sqrt(0.065 / 4) =
  //     0.1275 > 0.05: within the spread;
  //   mean's error on the circle: 0.05, 0.1, 0.15 (0.1, 0.05) | 0.2, 0.3, 0.4 (0.3, 0.1);
  //   mean's error on the sphere: 0.3 thrice (0.3, 0) | 0.1, 0.2, 0.3 (0.2, 0.1): pooled sqrt(0.02 / 4);
  //   EF RMSE: 0.02, 0.03, 0.04 (0.03, 0.01) | 0.05, 0.06, 0.07 (0.06, 0.01); CD and AB 0.01 and 0.02
  //     more, all spacings 0.005 more.
  std::string make_seeds() const {
    const fs::path at = root_ / "seeds";
    struct Seed {
      const char* name;
      bool sphere;
      double dt[3], rot_deg, K_circle, circle_off[3], K_sphere, sphere_dz, EF;
    };
    const Seed seeds[] = {{"p0", false, {0.3, 0.4, 0}, 0.1, 0.1, {0.03, 0.04, 0}, 0.3, 0.3, 0.02},
                          {"p1", false, {0, 0, 0.7}, 0.2, 0.2, {0, 0, 0.1}, 0.5, 0.3, 0.03},
                          {"p2", false, {0, 0.9, 0}, 0.3, 0.3, {0, 0.15, 0}, 0.4, 0.3, 0.04},
                          {"s0", true, {0.6, 0.8, 0}, 0.5, 0.4, {0.12, 0.16, 0}, 0.2, 0.1, 0.05},
                          {"s1", true, {0, 0, 1.5}, 0.5, 0.5, {0, 0, 0.3}, 0.5, 0.2, 0.06},
                          {"s2", true, {1.2, 1.6, 0}, 0.8, 0.9, {0.24, 0.32, 0}, 0.35, 0.3, 0.07}};
    std::string cal, rest;
    for (const Seed& s : seeds) {
      const std::string run = std::string("cal-") + s.name;
      const json kind = s.sphere ? json{{"kind", "sphere"}, {"diameter_mm", 30.0}}
                                 : json{{"kind", "circle"}, {"diameter_mm", 35.0}};
      write_json(at / run / "dataset.json", dataset(kind, 2));
      write_json(at / run / "result.json",
                 {{"format", "handeye-result/1"},
                  {"method", "ml"},
                  {"T_flange_sensor", turned(s.rot_deg, 18.0 + s.dt[0], -30.0 + s.dt[1], 329.0 + s.dt[2])},
                  {"K_mm", 0.05},
                  {"rms_mm", 0.03},
                  {"captures", json::array()},
                  {"run", run},
                  {"accepted", std::string(s.name) != "s2"},
                  {"validation", std::string(s.name) != "s2" ? json::array() : json{"too few captures"}}});
      // On the circle offline (dataset.json names the target), on the sphere as the daemon notes it.
      write_json(at / ("verc-" + std::string(s.name)) / "dataset.json", dataset({{"kind", "circle"}}, 5));
      const double* o = s.circle_off;
      write_json(at / ("verc-" + std::string(s.name)) / "result.json",
                 {{"format", "handeye-verify/1"},
                  {"points_base", verify_points(10 + o[0], 20 + o[1], 30 + o[2], s.K_circle / 0.3, false)},
                  {"mean_base", {10 + o[0], 20 + o[1], 30 + o[2]}},
                  {"K_mm", s.K_circle},
                  {"result_run", run}});
      write_json(at / ("vers-" + std::string(s.name)) / "result.json",
                 {{"format", "handeye-verify/1"},
                  {"points_base", verify_points(-5.0, 340.0, 100.0 + s.sphere_dz, s.K_sphere / 0.3, false)},
                  {"mean_base", {-5.0, 340.0, 100.0 + s.sphere_dz}},
                  {"K_mm", s.K_sphere},
                  {"target", "sphere"},
                  {"result_run", run}});
      json table4;
      for (auto [name, nominal, more] :
           {std::tuple{"EF", 20.0, 0.0}, {"CD", 80.0, 0.01}, {"AB", 180.0, 0.02}})
        table4[name] = {{"nominal_mm", nominal}, {"rmse_mm", s.EF + more}, {"rounds", rounds({nominal})}};
      write_json(at / ("saw-" + std::string(s.name)) / "result.json", {{"format", "handeye-measure/1"},
                                                                       {"spacings", json::array()},
                                                                       {"rmse_mm", s.EF + 0.005},
                                                                       {"table4", table4},
                                                                       {"result_run", run}});
      cal += " " + (at / run).string();
      for (const char* d : {"verc-", "vers-", "saw-"})
        rest += " " + (at / (d + std::string(s.name))).string();
    }
    write_json(at / "truth.json", {{"format", "handeye-truth/1"},
                                   {"T_flange_sensor", matrix(18.0, -30.0, 329.0)},
                                   {"fixed_points_base", {{10.0, 20.0, 30.0}}},
                                   {"T_base_sphere", translation(-5.0, 340.0, 100.0)}});
    return cal + rest;
  }

  // After make_seeds(): a robot run (rob-1) and two planar calibrations through its corrected model, one
  // named by run.json (as the daemon records it), one by the active-robot.json in its directory; each
  // verified on the circle (K 0.05, 0.07: mean 0.06, sd 0.0141), its mean 0.2 mm off the true centre (not
  // reported: the corrected model's base frame is not the true one). The seeds' calibrations state a std:
  // translation |(0, 0.36, 0.48)| = 0.6 mm, rotation |(0, 0.075, 0.1)| = 0.125 deg; twice that covers the
  // planar target's X errors 0.5, 0.7, 0.9 mm and 0.1, 0.2 deg (not 0.3), the sphere's 1.0 mm only.
  std::string make_corrected() const {
    const fs::path at = root_ / "seeds";
    for (const char* name : {"p0", "p1", "p2", "s0", "s1", "s2"}) {
      const fs::path file = at / (std::string("cal-") + name) / "result.json";
      json result = json::parse(slurp(file));
      result["std"] = {{"translation_mm", {0.0, 0.36, 0.48}}, {"rotation_deg", {0.0, 0.075, 0.1}}};
      write_json(file, result);
    }
    write_json(at / "rob" / "result.json",
               {{"format", "handeye-robot-calib/1"},
                {"run", "rob-1"},
                {"accepted", true},
                {"reprojection_rms_px", {{"nominal", 2.5}, {"corrected", 0.6}}},
                {"identified", {"j2.a_mm", "j2.alpha_deg", "j3.a_mm"}},
                {"views", {{{"id", "0001"}, {"board", 1}}, {{"id", "0002"}, {"board", 2}}}}});
    std::string dirs = " " + (at / "rob").string();
    for (auto [name, K] : {std::pair{"rp0", 0.05}, {"rp1", 0.07}}) {
      const std::string run = std::string("cal-") + name;
      write_json(at / run / "dataset.json", dataset({{"kind", "circle"}, {"diameter_mm", 35.0}}, 2));
      write_json(at / run / "result.json", {{"format", "handeye-result/1"},
                                            {"method", "ml"},
                                            {"T_flange_sensor", matrix(18.0, -30.0, 329.2)},
                                            {"K_mm", 0.04},
                                            {"rms_mm", 0.03},
                                            {"captures", json::array()},
                                            {"run", run},
                                            {"accepted", true}});
      if (std::string(name) == "rp0")
        write_json(at / run / "run.json",
                   {{"format", "handeyed-run/1"}, {"id", run}, {"robot_run", "rob-1"}});
      else
        write_json(at / run / "active-robot.json", {{"format", "handeye-robot/1"}, {"run", "rob-1"}});
      const fs::path verification = at / (std::string("verc-") + name);
      write_json(verification / "result.json",
                 {{"format", "handeye-verify/1"},
                  {"points_base", verify_points(10.2, 20.0, 30.0, K / 0.3, false)},
                  {"mean_base", {10.2, 20.0, 30.0}},
                  {"K_mm", K},
                  {"target", "circle"},
                  {"result_run", run}});
      dirs += " " + (at / run).string() + " " + verification.string();
    }
    return dirs;
  }

  // The line of out_ that starts (after spaces) with `start`.
  std::string line(const std::string& start) const {
    std::istringstream lines(out_);
    for (std::string l; std::getline(lines, l);)
      if (const size_t at = l.find_first_not_of(' ');
          at != std::string::npos && l.compare(at, start.size(), start) == 0)
        return l.substr(at);
    return "(no line " + start + ")";
  }

  std::string dirs() const {
    std::string out;
    for (const char* d : {"cal-planar", "ver-planar", "saw-planar", "cal-sphere", "ver-sphere", "saw-sphere"})
      out += " " + (root_ / d).string();
    return out;
  }

  // Runs handeye with args; its stdout and stderr land in out_ and err_.
  int run(const std::string& args) {
    const std::string command = handeye::testing::kBin + "/handeye " + args + " > " +
                                (root_ / "out.txt").string() + " 2> " + (root_ / "err.txt").string();
    const int status = std::system(command.c_str());
    out_ = slurp(root_ / "out.txt");
    err_ = slurp(root_ / "err.txt");
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  // The words after `label` on the text's line that starts with it (then two spaces).
  std::vector<std::string> row(const std::string& label) const {
    std::istringstream lines(out_);
    for (std::string line; std::getline(lines, line);) {
      const size_t start = line.find_first_not_of(' ');
      if (start == std::string::npos || line.compare(start, label.size() + 2, label + "  ") != 0) continue;
      std::istringstream words(line.substr(start + label.size()));
      std::vector<std::string> out;
      for (std::string w; words >> w;) out.push_back(w);
      return out;
    }
    ADD_FAILURE() << "no row " << label << " in\n" << out_;
    return {};
  }

  fs::path root_;
  std::string out_, err_;
};

using Words = std::vector<std::string>;

TEST_F(ReportCli, Table3SideBySideWithThePaper) {
  ASSERT_EQ(run("report" + dirs()), 0) << err_;
  // Per verification: ours, the paper's (planar target, then sphere).
  EXPECT_EQ(row("n"), (Words{"5", "16", "5", "16"}));
  EXPECT_EQ(row("K (eq. 16)"), (Words{"0.3000", "0.2145", "0.6000", "0.3893"}));
  EXPECT_EQ(row("std x"), (Words{"0.1000", "0.0673", "0.2000", "0.1265"}));
  EXPECT_EQ(row("std y"), (Words{"0.2000", "0.0743", "0.4000", "0.2158"}));
  EXPECT_EQ(row("std z"), (Words{"0.2000", "0.1897", "0.4000", "0.2983"}));
  EXPECT_EQ(row("mean x"), (Words{"10.0000", "-8.3417", "-5.0000", "-8.3459"}));
  EXPECT_EQ(row("mean z"), (Words{"30.0000", "105.0220", "100.0000", "105.7027"}));
  EXPECT_EQ(row("largest deviation"), (Words{"0.3000", "0.3597", "0.6000", "0.6735"}));
  // The columns are named by calibration and by the verification's run (or, offline, its directory).
  EXPECT_NE(out_.find("[1] planar target: run-0002"), std::string::npos) << out_;
  EXPECT_NE(out_.find("[2] sphere: ver-sphere"), std::string::npos) << out_;
}

// A daemon run's captures record where their time went (timing_ms): the report sums them per run.
TEST_F(ReportCli, WhereEachRunsTimeWent) {
  json doc = json::parse(slurp(root_ / "cal-planar" / "dataset.json"));
  for (json& c : doc["captures"])
    c["timing_ms"] = {{"move", 400.0}, {"settle", 20.0},  {"laser", 60.0},
                      {"grab", 100.0}, {"measure", 20.0}, {"write", 0.0}};
  doc["captures"][0]["timing_ms"]["move"] = 900.0;  // a retake's second move: the mean is 500 ms
  write_json(root_ / "cal-planar" / "dataset.json", doc);
  ASSERT_EQ(run("report" + dirs()), 0) << err_;
  // 5 captures of 1100, 600, 600, 600, 600 ms: 3.5 s, of which the moves 2500 ms, the grabs 500 ms.
  const Words expected{"5",   "500", "(71", "%)", "20", "(3", "%)", "60", "(9",  "%)", "100",
                       "(14", "%)",  "20",  "(3", "%)", "0",  "(0", "%)", "700", "3.5"};
  EXPECT_EQ(row("run-0001"), expected);
  EXPECT_EQ(out_.find("ver-planar  "), std::string::npos) << "an offline directory records no time";
}

TEST_F(ReportCli, Table4SideBySideWithThePaper) {
  ASSERT_EQ(run("report" + dirs()), 0) << err_;
  // nominal, measured, RMSE, n (ours), measured, RMSE (paper); planar target, then sphere.
  EXPECT_EQ(row("EF"), (Words{"20.0000", "19.9975", "0.0127", "2", "20.0265", "0.2301", "20.0000", "20.0500",
                              "0.0500", "1", "19.9833", "0.4037"}));
  EXPECT_EQ(row("CD"), (Words{"80.0000", "80.0050", "0.0158", "2", "80.1143", "0.2629", "80.0000", "79.9400",
                              "0.0600", "1", "79.9975", "0.4136"}));
  EXPECT_EQ(row("AB"), (Words{"180.0000", "179.9700", "0.0300", "1", "179.9766", "0.3000", "-", "-", "-", "-",
                              "180.0966", "0.4596"}));
  EXPECT_EQ(row("all spacings"), (Words{"0.0202", "4", "-", "0.0688", "3", "-"}));
  EXPECT_NE(out_.find("saw-sphere/result.json has no table4.AB"), std::string::npos) << out_;
}

TEST_F(ReportCli, EachCalibrationsOwnFigures) {
  ASSERT_EQ(run("report" + dirs()), 0) << err_;
  const Words planar = row("[1]"), sphere = row("[2]");
  // target, run, method, K, RMS, captures used, accepted, directory
  EXPECT_EQ(planar, (Words{"planar", "target", "run-0001", "ml", "0.0512", "0.0301", "4", "of", "5", "yes",
                           (root_ / "cal-planar").string()}));
  EXPECT_EQ(sphere, (Words{"sphere", "offline", "ml", "0.0805", "0.0402", "4", "of", "4", "n/a", "(offline)",
                           (root_ / "cal-sphere").string()}));
}

// The truth: X = turned(0.25 deg) at 18, -30, 329.5; the circle at 10, 20.3, 30.4; the sphere at -5, 340.6,
// 100.8. Planar X (matrix(18, -30, 329)): 0.5 mm and 0.25 deg off; sphere X (18.5, -29, 330): |(0.5, 1, 0.5)|
// = 1.2247 mm and 0.25 deg. The planar verification's mean (circle, 10, 20, 30) is |(0, 0.3, 0.4)| = 0.5 off,
// the sphere's (-5, 340, 100) |(0, 0.6, 0.8)| = 1.0.
TEST_F(ReportCli, AgainstTheTruth) {
  write_json(root_ / "truth.json", {{"format", "handeye-truth/1"},
                                    {"T_flange_sensor", turned(0.25, 18.0, -30.0, 329.5)},
                                    {"fixed_points_base", {{10.0, 20.3, 30.4}}},
                                    {"T_base_sphere", translation(-5.0, 340.6, 100.8)}});
  ASSERT_EQ(run("report" + dirs() + " --truth " + (root_ / "truth.json").string()), 0) << err_;
  // target, run, method, K, RMS, X error (mm, deg), captures used, accepted, directory
  EXPECT_EQ(row("[1]"), (Words{"planar", "target", "run-0001", "ml", "0.0512", "0.0301", "0.5000", "0.2500",
                               "4", "of", "5", "yes", (root_ / "cal-planar").string()}));
  EXPECT_EQ(row("[2]"), (Words{"sphere", "offline", "ml", "0.0805", "0.0402", "1.2247", "0.2500", "4", "of",
                               "4", "n/a", "(offline)", (root_ / "cal-sphere").string()}));
  EXPECT_EQ(row("mean's error (truth)"), (Words{"0.5000", "-", "1.0000", "-"}));
  EXPECT_NE(out_.find("[1] planar target: run-0002, on the circle"), std::string::npos) << out_;
  EXPECT_NE(out_.find("[2] sphere: ver-sphere, on the sphere"), std::string::npos) << out_;
  // One calibration per method: no summary.
  EXPECT_EQ(out_.find("Summary"), std::string::npos) << out_;

  write_json(
      root_ / "bad-truth.json",
      {{"format", "handeye-truth/1"}, {"T_flange_sensor", matrix(0, 0, 0)}, {"T_base_sphere", {1, 2, 3}}});
  EXPECT_EQ(run("report" + dirs() + " --truth " + (root_ / "bad-truth.json").string()), 1);
  EXPECT_NE(err_.find((root_ / "bad-truth.json").string() + ": T_base_sphere: expected a 4x4 matrix"),
            std::string::npos)
      << err_;
  EXPECT_EQ(run("report" + dirs() + " --truth " + (root_ / "cal-planar" / "dataset.json").string()), 1);
  EXPECT_NE(err_.find("T_flange_sensor"), std::string::npos) << err_;
}

// make_seeds() works the figures out.
TEST_F(ReportCli, SummaryOverSeeds) {
  const std::string seeds = make_seeds();
  ASSERT_EQ(run("report" + seeds + " --truth " + (root_ / "seeds" / "truth.json").string()), 0) << err_;
  // Per method: n, mean, sd, min..max, the paper's.
  EXPECT_EQ(row("X error, translation (mm)"), (Words{"3", "0.7000", "0.2000", "0.5000..0.9000", "-", "3",
                                                     "1.5000", "0.5000", "1.0000..2.0000", "-"}));
  EXPECT_EQ(row("X error, rotation (deg)"), (Words{"3", "0.2000", "0.1000", "0.1000..0.3000", "-", "3",
                                                   "0.6000", "0.1732", "0.5000..0.8000", "-"}));
  EXPECT_EQ(row("Table 3 K, on the circle (mm)"),
            (Words{"3", "0.2000", "0.1000", "0.1000..0.3000", "0.2145", "3", "0.6000", "0.2646",
                   "0.4000..0.9000", "0.3893"}));
  EXPECT_EQ(row("Table 3 K, on the sphere (mm)"),
            (Words{"3", "0.4000", "0.1000", "0.3000..0.5000", "0.2145", "3", "0.3500", "0.1500",
                   "0.2000..0.5000", "0.3893"}));
  EXPECT_EQ(row("mean's error, on the circle (mm)"), (Words{"3", "0.1000", "0.0500", "0.0500..0.1500", "-",
                                                            "3", "0.3000", "0.1000", "0.2000..0.4000", "-"}));
  EXPECT_EQ(row("mean's error, on the sphere (mm)"), (Words{"3", "0.3000", "0.0000", "0.3000..0.3000", "-",
                                                            "3", "0.2000", "0.1000", "0.1000..0.3000", "-"}));
  EXPECT_EQ(row("Table 4 EF RMSE (mm)"), (Words{"3", "0.0300", "0.0100", "0.0200..0.0400", "0.2301", "3",
                                                "0.0600", "0.0100", "0.0500..0.0700", "0.4037"}));
  EXPECT_EQ(row("Table 4 CD RMSE (mm)"), (Words{"3", "0.0400", "0.0100", "0.0300..0.0500", "0.2629", "3",
                                                "0.0700", "0.0100", "0.0600..0.0800", "0.4136"}));
  EXPECT_EQ(row("Table 4 AB RMSE (mm)"), (Words{"3", "0.0500", "0.0100", "0.0400..0.0600", "0.3000", "3",
                                                "0.0800", "0.0100", "0.0700..0.0900", "0.4596"}));
  EXPECT_EQ(row("all spacings rmse (mm)"), (Words{"3", "0.0350", "0.0100", "0.0250..0.0450", "-", "3",
                                                  "0.0650", "0.0100", "0.0550..0.0750", "-"}));

  EXPECT_EQ(line("X error, translation (mm):"),
            "X error, translation (mm): planar target better on average, 0.7000 against 1.5000 mm; the "
            "difference, 0.8000 mm, exceeds the spread (pooled sd 0.3808 mm, 2.1 times)");
  EXPECT_EQ(line("X error, rotation (deg):"),
            "X error, rotation (deg): planar target better on average, 0.2000 against 0.6000 deg; the "
            "difference, 0.4000 deg, exceeds the spread (pooled sd 0.1414 deg, 2.8 times)");
  EXPECT_EQ(line("Table 3 K, on the circle (mm):"),
            "Table 3 K, on the circle (mm): planar target better on average, 0.2000 against 0.6000 mm; the "
            "difference, 0.4000 mm, exceeds the spread (pooled sd 0.2000 mm, 2.0 times) (the paper: planar "
            "target better, 0.2145 against 0.3893)");
  EXPECT_EQ(
      line("Table 3 K, on the sphere (mm):"),
      "Table 3 K, on the sphere (mm): sphere better on average, 0.3500 against 0.4000 mm; the difference, "
      "0.0500 mm, is within the spread (pooled sd 0.1275 mm): no clear difference (the paper: planar "
      "target better, 0.2145 against 0.3893)");
  EXPECT_EQ(line("mean's error, on the sphere (mm):"),
            "mean's error, on the sphere (mm): sphere better on average, 0.2000 against 0.3000 mm; the "
            "difference, 0.1000 mm, exceeds the spread (pooled sd 0.0707 mm, 1.4 times)");
  EXPECT_EQ(
      line("Table 4 EF RMSE (mm):"),
      "Table 4 EF RMSE (mm): planar target better on average, 0.0300 against 0.0600 mm; the difference, "
      "0.0300 mm, exceeds the spread (pooled sd 0.0100 mm, 3.0 times) (the paper: planar target better, "
      "0.2301 against 0.4037)");
  EXPECT_NE(out_.find("not accepted, yet counted: [6]"), std::string::npos) << out_;

  // Six calibrations: the per-calibration tables only with --each.
  EXPECT_LT(out_.find("Summary over 6 calibrations"), out_.find("Per-calibration tables left out")) << out_;
  EXPECT_EQ(out_.find("Table 3: repeatability"), std::string::npos) << out_;
  ASSERT_EQ(run("report" + seeds + " --each"), 0) << err_;
  EXPECT_LT(out_.find("Summary over 6 calibrations"), out_.find("Table 3: repeatability")) << out_;
  EXPECT_NE(out_.find("Table 4: sawtooth"), std::string::npos) << out_;
  EXPECT_EQ(out_.find("X error"), std::string::npos) << "no truth given:\n" << out_;
  EXPECT_EQ(row("[6]")[0], "sphere");

  // One method only: its figures, and verdicts that say so.
  const fs::path at = root_ / "seeds";
  std::string planar;
  for (const char* d : {"cal-p0", "cal-p1", "verc-p0", "verc-p1"}) planar += " " + (at / d).string();
  ASSERT_EQ(run("report" + planar), 0) << err_;
  EXPECT_EQ(row("Table 3 K, on the circle (mm)"),
            (Words{"2", "0.1500", "0.0707", "0.1000..0.2000", "0.2145", "-", "-", "-", "-", "0.3893"}));
  EXPECT_EQ(line("Table 3 K, on the circle (mm):"),
            "Table 3 K, on the circle (mm): only the planar target's calibrations have it");
  // Two calibrations: the tables follow the summary unasked.
  EXPECT_NE(out_.find("Table 3: repeatability"), std::string::npos) << out_;
}

void expect_self_contained(const std::string& page);

// make_corrected() works the figures out.
TEST_F(ReportCli, WithAndWithoutTheRobotCalibration) {
  std::string dirs = make_seeds();
  dirs += make_corrected();  // after make_seeds: it adds the std to the seeds' results
  ASSERT_EQ(run("report" + dirs + " --truth " + (root_ / "seeds" / "truth.json").string()), 0) << err_;
  for (const char* group :
       {"planar target: 3 calibrations", "sphere: 3 calibrations",
        "planar target + robot calib: 2 calibrations", "sphere + robot calib: 0 calibrations"})
    EXPECT_NE(out_.find(group), std::string::npos) << group << " in\n" << out_;
  // Per group: n, mean, sd, min..max, the paper's (its method's).
  EXPECT_EQ(row("Table 3 K, on the circle (mm)"), (Words{"3",
                                                         "0.2000",
                                                         "0.1000",
                                                         "0.1000..0.3000",
                                                         "0.2145",
                                                         "3",
                                                         "0.6000",
                                                         "0.2646",
                                                         "0.4000..0.9000",
                                                         "0.3893",
                                                         "2",
                                                         "0.0600",
                                                         "0.0141",
                                                         "0.0500..0.0700",
                                                         "0.2145",
                                                         "-",
                                                         "-",
                                                         "-",
                                                         "-",
                                                         "0.3893"}));
  // No X error or mean's error through a corrected model (its flange and base are not the true ones).
  EXPECT_EQ(row("X error, translation (mm)"), (Words{"3",
                                                     "0.7000",
                                                     "0.2000",
                                                     "0.5000..0.9000",
                                                     "-",
                                                     "3",
                                                     "1.5000",
                                                     "0.5000",
                                                     "1.0000..2.0000",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-",
                                                     "-"}));
  EXPECT_EQ(row("mean's error, on the circle (mm)")[10], "-");
  // pooled sd sqrt((2 * 0.01 + 0.0002) / 3) = 0.0821; 0.14 is 1.7 times it.
  EXPECT_EQ(
      line("Table 3 K, on the circle (mm), planar target + robot calib against planar target:"),
      "Table 3 K, on the circle (mm), planar target + robot calib against planar target: planar target + "
      "robot calib better on average, 0.0600 against 0.2000 mm; the difference, 0.1400 mm, exceeds the "
      "spread (pooled sd 0.0821 mm, 1.7 times)");
  EXPECT_EQ(
      line("Table 3 K, on the circle (mm): ").rfind("Table 3 K, on the circle (mm): planar target better", 0),
      0u)
      << out_;
  EXPECT_EQ(out_.find("sphere + robot calib against"), std::string::npos) << out_;
  EXPECT_NE(out_.find("X error within twice the stated |std| (result.json std): planar target: translation 3 "
                      "of 3, rotation 2 of 3; sphere: translation 1 of 3, rotation 0 of 3"),
            std::string::npos)
      << out_;
  // The robot run, listed apart.
  EXPECT_EQ(row("R1"),
            (Words{"rob-1", "0.6000", "2.5000", "3", "2", "yes", (root_ / "seeds" / "rob").string()}));

  ASSERT_EQ(run("report" + dirs + " --each --truth " + (root_ / "seeds" / "truth.json").string()), 0) << err_;
  // target, run, method, K, RMS, |std| (mm, deg), X error (mm, deg; * beyond twice the std), captures, ...
  const Words p2 = row("[3]"), corrected = row("[8]");
  ASSERT_GE(p2.size(), 10u);
  EXPECT_EQ((Words{p2.begin() + 6, p2.begin() + 11}), (Words{"0.6000", "0.1250", "0.9000", "0.3000*", "0"}));
  ASSERT_GE(corrected.size(), 14u);
  EXPECT_EQ((Words{corrected.begin(), corrected.begin() + 14}),
            (Words{"planar", "target", "+", "robot", "calib", "cal-rp1", "ml", "0.0400", "0.0300", "-", "-",
                   "-", "-", "0"}));
  EXPECT_NE(out_.find("[7] through robot run rob-1's corrected model"), std::string::npos) << out_;
  EXPECT_NE(out_.find("[8] planar target + robot calib: verc-rp1, on the circle"), std::string::npos) << out_;

  // The HTML page: four columns per summary plot, the robot run's table.
  const fs::path html = root_ / "corrected.html";
  ASSERT_EQ(run("report" + dirs + " --html " + html.string()), 0) << err_;
  const std::string page = slurp(html);
  expect_self_contained(page);
  for (const char* text : {"planar target + robot calib: 2 calibrations", "Robot calibrations", "rob-1",
                           "planar target + robot calib against planar target"})
    EXPECT_NE(page.find(text), std::string::npos) << text;
}

TEST_F(ReportCli, ErrorsNameTheDirectoryAndFile) {
  fs::create_directories(root_ / "empty");
  EXPECT_EQ(run("report " + (root_ / "empty").string()), 1);
  EXPECT_NE(err_.find("cannot open " + (root_ / "empty" / "result.json").string()), std::string::npos)
      << err_;

  write_json(root_ / "sensor-run" / "result.json", {{"format", "handeye-sensor/1"}});
  EXPECT_EQ(run("report " + (root_ / "sensor-run").string()), 1);
  EXPECT_NE(err_.find((root_ / "sensor-run" / "result.json").string() + ": format 'handeye-sensor/1'"),
            std::string::npos)
      << err_;

  // A verification without the calibration it checked.
  EXPECT_EQ(run("report " + (root_ / "ver-planar").string()), 1);
  EXPECT_NE(err_.find((root_ / "ver-planar").string() + ": it used calibration run run-0001"),
            std::string::npos)
      << err_;
  EXPECT_EQ(run("report " + (root_ / "cal-planar").string() + " " + (root_ / "ver-sphere").string()), 1);
  EXPECT_NE(err_.find("the X of " + (root_ / "ver-sphere" / "verified-result.json").string()),
            std::string::npos)
      << err_;

  // A calibration's dataset.json names its method.
  fs::remove(root_ / "cal-sphere" / "dataset.json");
  EXPECT_EQ(run("report " + (root_ / "cal-sphere").string()), 1);
  EXPECT_NE(err_.find((root_ / "cal-sphere" / "dataset.json").string()), std::string::npos) << err_;
}

// A panel of the screenshot (report/svg.cpp: the light grey plot area) and how much of each series is in it.
struct Panel {
  cv::Rect box;
  int blue = 0, vermillion = 0;
};

int count_colour(const cv::Mat& image, const cv::Rect& box, const cv::Vec3b& colour) {
  int n = 0;
  for (int y = box.y; y < box.y + box.height; ++y)
    for (int x = box.x; x < box.x + box.width; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - colour[0]) <= 12 && std::abs(p[1] - colour[1]) <= 12 &&
          std::abs(p[2] - colour[2]) <= 12)
        ++n;
    }
  return n;
}

// The panels in reading order: rows top to bottom, each left to right. A panel's fill and grid are a
// bluish grey (blue above red), which tells them from the neutral grey edges of text and lines.
std::vector<Panel> find_panels(const cv::Mat& image) {
  cv::Mat mask(image.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      bool in = p[0] - p[2] >= 3;
      for (int c = 0; c < 3; ++c) in = in && p[c] >= kPanelLow[c] && p[c] <= kPanelHigh[c];
      mask.at<uchar>(y, x) = in ? 255 : 0;
    }
  // Close over the data drawn on the panel and the grid's anti-aliased edges.
  cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids);
  std::vector<Panel> panels;
  for (int i = 1; i < n; ++i) {
    const cv::Rect box(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                       stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    if (box.width >= 200 && box.height >= 150)
      panels.push_back({box, count_colour(image, box, kBlue), count_colour(image, box, kVermillion)});
  }
  std::sort(panels.begin(), panels.end(), [](const Panel& a, const Panel& b) {
    return std::abs(a.box.y - b.box.y) > 40 ? a.box.y < b.box.y : a.box.x < b.box.x;
  });
  return panels;
}

void expect_self_contained(const std::string& page) {
  for (const char* outside : {"http:", "https:", "<script", "<link", "src="})
    EXPECT_EQ(page.find(outside), std::string::npos) << "the page fetches or runs something: " << outside;
}

// html rendered by headless Chromium in a 1280 px window into png; empty when it fails (and the test with
// it).
cv::Mat screenshot(const fs::path& root, const fs::path& html, const fs::path& png) {
  EXPECT_EQ(std::system("command -v chromium > /dev/null 2>&1"), 0)
      << "chromium is not installed: this test renders the HTML report with it (apt-get install chromium; "
         "tools/setup.sh installs it)";
  const std::string command =
      "HOME=" + root.string() + " timeout 120 chromium --headless --no-sandbox --disable-gpu " +
      "--hide-scrollbars --force-device-scale-factor=1 --user-data-dir=" +
      (root / "chromium-profile").string() + " --screenshot=" + png.string() +
      " --window-size=1280,3600 file://" + html.string() + " > " + (root / "chromium.log").string() + " 2>&1";
  EXPECT_EQ(std::system(command.c_str()), 0) << slurp(root / "chromium.log");
  const cv::Mat image = cv::imread(png.string(), cv::IMREAD_COLOR);
  EXPECT_FALSE(image.empty()) << "no screenshot at " << png;
  EXPECT_TRUE(image.empty() || image.cols == 1280);
  return image;
}

std::string describe(const std::vector<Panel>& panels) {
  std::string found;
  for (const Panel& p : panels)
    found += "\n  " + std::to_string(p.box.width) + "x" + std::to_string(p.box.height) + " at " +
             std::to_string(p.box.x) + ", " + std::to_string(p.box.y) + ": blue " + std::to_string(p.blue) +
             ", vermillion " + std::to_string(p.vermillion);
  return found;
}

TEST_F(ReportCli, HtmlIsSelfContainedAndShowsThePlots) {
  const fs::path html = root_ / "report.html", png = root_ / "report.png";
  ASSERT_EQ(run("report" + dirs() + " --html " + html.string()), 0) << err_;
  const std::string page = slurp(html);
  expect_self_contained(page);
  for (const char* text :
       {"<style>", "<svg", "Table 3", "Table 4", "0.2145", "0.4596", "Residual per capture"})
    EXPECT_NE(page.find(text), std::string::npos) << text;
  // The bars' hover text: |residual_mm| of (0.012, 0, 0.016) and of the left-out (0.024, 0.032, 0).
  for (const char* tip : {"0003: 20.0 µm<", "0005: 40.0 µm (left out)<"})
    EXPECT_NE(page.find(tip), std::string::npos) << tip;

  const cv::Mat image = screenshot(root_, html, png);
  ASSERT_FALSE(image.empty());

  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(gray < 250), static_cast<int>(image.total() / 20)) << "a blank page";

  // Residual per capture, [1] then [2] side by side; the scatter x-y and x-z; the measuring range of [1]
  // and [2]; the spacing errors. Calibration [1] is blue, [2] vermillion.
  const std::vector<Panel> panels = find_panels(image);
  const std::string found = describe(panels);
  ASSERT_EQ(panels.size(), 7u) << "panels found in " << png << ":" << found;
  const int kSome = 20;
  for (size_t i : {0, 4}) {
    EXPECT_GT(panels[i].blue, kSome) << "panel " << i << found;
    EXPECT_EQ(panels[i].vermillion, 0) << "panel " << i << found;
    EXPECT_GT(panels[i + 1].vermillion, kSome) << "panel " << i + 1 << found;
    EXPECT_EQ(panels[i + 1].blue, 0) << "panel " << i + 1 << found;
    EXPECT_NEAR(panels[i].box.y, panels[i + 1].box.y, 4)
        << "panels " << i << " and " << i + 1 << " side by side";
    EXPECT_LT(panels[i].box.x, panels[i + 1].box.x);
  }
  for (size_t i : {2, 3, 6}) {
    EXPECT_GT(panels[i].blue, kSome) << "panel " << i << found;
    EXPECT_GT(panels[i].vermillion, kSome) << "panel " << i << found;
  }
  EXPECT_NEAR(panels[2].box.y, panels[3].box.y, 4) << "the two views of the scatter side by side";
  EXPECT_NEAR(panels[2].box.width, panels[2].box.height, 4) << "the scatter's axes to the same scale";
  EXPECT_LT(panels[3].box.y + panels[3].box.height, panels[4].box.y);
  EXPECT_LT(panels[5].box.y + panels[5].box.height, panels[6].box.y);
  for (const Panel& p : panels) EXPECT_LE(p.box.x + p.box.width, 1280) << "wider than the window";
}

// Six calibrations: the summary's table, verdicts and one plot per figure (10 with the truth), the planar
// target's calibrations blue in the left half of each panel, the sphere's vermillion in the right; nothing
// per calibration.
TEST_F(ReportCli, HtmlSummaryPlotsOneDotPerCalibration) {
  const fs::path html = root_ / "seeds.html", png = root_ / "seeds.png";
  ASSERT_EQ(run("report" + make_seeds() + " --truth " + (root_ / "seeds" / "truth.json").string() +
                " --html " + html.string()),
            0)
      << err_;
  const std::string page = slurp(html);
  expect_self_contained(page);
  for (const char* text :
       {"Summary over 6 calibrations", "exceeds the spread", "0.3893", "[5] sphere: 0.5000 mm<"})
    EXPECT_NE(page.find(text), std::string::npos) << text;
  for (const char* text : {"Table 3: repeatability", "Residual per capture"})
    EXPECT_EQ(page.find(text), std::string::npos) << text;

  const cv::Mat image = screenshot(root_, html, png);
  ASSERT_FALSE(image.empty());
  const std::vector<Panel> panels = find_panels(image);
  const std::string found = describe(panels);
  ASSERT_EQ(panels.size(), 10u) << "panels found in " << png << ":" << found;
  for (size_t i = 0; i < panels.size(); ++i) {
    const cv::Rect& b = panels[i].box;
    const cv::Rect left(b.x, b.y, b.width / 2, b.height),
        right(b.x + b.width / 2, b.y, b.width - b.width / 2, b.height);
    EXPECT_GT(count_colour(image, left, kBlue), 60) << "panel " << i << found;
    EXPECT_GT(count_colour(image, right, kVermillion), 60) << "panel " << i << found;
    EXPECT_EQ(count_colour(image, right, kBlue), 0) << "panel " << i << found;
    EXPECT_EQ(count_colour(image, left, kVermillion), 0) << "panel " << i << found;
    EXPECT_LE(b.x + b.width, 1280) << "wider than the window";
  }
  EXPECT_NEAR(panels[0].box.y, panels[2].box.y, 4) << "three plots a row" << found;
  EXPECT_GT(panels[3].box.y, panels[0].box.y + panels[0].box.height) << found;
}

}  // namespace
