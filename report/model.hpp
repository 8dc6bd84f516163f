#pragma once
// What `handeye report` reads from run directories (DESIGN.md 10): calibrations (handeye-result/1), the
// repeatability verifications that checked them (handeye-verify/1, the paper's Table 3) and the sawtooth
// measurements made with them (handeye-measure/1, Table 4), each tied to its calibration; robot runs
// (handeye-robot-calib/1, DESIGN.md 13) are listed, and a calibration made through a robot run's corrected
// model (run.json robot_run, or active-robot.json in its directory) is told from one made with the
// controller's poses. Numbers are
// taken from the documents as their commands wrote them (K is calib/verify's); only what no document
// holds is derived here (the per-axis standard deviations, and the errors against the simulator's truth
// when one is given). Not given is NaN, never 0.

#include <Eigen/Geometry>

#include <array>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "calib/dataset.hpp"
#include "core/error.hpp"

namespace handeye::report {

inline constexpr double kNotGiven = std::numeric_limits<double>::quiet_NaN();

// The two methods of the paper's comparison, told apart by the calibration's dataset.json target.kind.
enum class Method { planar, sphere };
std::string_view method_name(Method m);  // "planar target", "sphere"

// The fixed point a verification measured: the circle plate's centre or the sphere's.
enum class Target { circle, sphere };
std::string_view target_name(Target t);  // "circle", "sphere"

// The columns of the summary: each method with the controller's flange poses, then each through a robot
// run's corrected model ("+ robot calib"). Group of a calibration: its method, + 2 when corrected.
inline constexpr int kGroups = 4;
std::string group_name(int group);  // "planar target", "sphere", "planar target + robot calib", ...
inline Method group_method(int group) {
  return group % 2 == 0 ? Method::planar : Method::sphere;
}
inline bool group_corrected(int group) {
  return group >= 2;
}

struct CaptureRow {
  std::string id;
  bool used = true;
  std::optional<Eigen::Vector3d> point_sensor;  // the fixed point in the sensor frame, mm
  double residual_mm = kNotGiven;               // |residual_mm|
};

struct Calibration {
  std::filesystem::path dir;
  std::string run;  // result.json "run"; empty for an offline directory
  Method method = Method::planar;
  std::string solve_method;  // result.json "method" (ml, linear, paper)
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  double K_mm = kNotGiven;
  double rms_mm = kNotGiven;
  std::optional<bool> accepted;         // daemon runs only
  std::vector<std::string> validation;  // why not accepted
  int captures_recorded = -1;           // daemon runs only
  std::vector<CaptureRow> captures;
  std::vector<std::string> warnings;
  Eigen::Vector3d std_translation_mm = Eigen::Vector3d::Constant(kNotGiven);  // result.json std
  Eigen::Vector3d std_rotation_deg = Eigen::Vector3d::Constant(kNotGiven);
  // Its flange poses came through a robot run's corrected model (DESIGN.md 13): run.json names robot_run,
  // or the directory holds active-robot.json (whose "run" names it). X is then relative to the corrected
  // model's flange, and its base frame the corrected model's.
  bool robot_corrected = false;
  std::string robot_run;  // that robot run, when named

  int used_count() const;
  int group() const { return static_cast<int>(method) + (robot_corrected ? 2 : 0); }
};

// A robot run (handeye-robot-calib/1): the arm's corrected model, and how much better it explains the
// chessboard views than the nominal one.
struct RobotRun {
  std::filesystem::path dir;
  std::string run;
  std::optional<bool> accepted;
  double rms_px = kNotGiven;          // reprojection RMS through the corrected model
  double rms_px_nominal = kNotGiven;  // through the nominal one
  int identified = -1;                // parameters identified
  int views = -1;
};

struct Verification {
  struct Point {
    std::string id;
    Eigen::Vector3d base = Eigen::Vector3d::Zero();  // mm
    std::optional<Eigen::Vector3d> sensor;           // "point_sensor", when the verification gives it
  };
  std::filesystem::path dir;
  std::string run;
  int calibration = -1;          // index into Report::calibrations
  std::optional<Target> target;  // result.json "target", else dataset.json target.kind
  std::vector<Point> points;
  Eigen::Vector3d mean_base = Eigen::Vector3d::Zero();
  double K_mm = kNotGiven;
  double max_deviation_mm = kNotGiven;
  Eigen::Vector3d std_mm = Eigen::Vector3d::Constant(kNotGiven);  // per axis, n - 1 (derived here)
  std::optional<bool> accepted;
};

struct Spacing {
  int from = 0, to = 0;
  double nominal_mm = kNotGiven, measured_mm = kNotGiven;
};

// One of Table 4's columns: EF, CD or AB.
struct GaugeDistance {
  std::string name;
  double nominal_mm = kNotGiven;
  double measured_mm = kNotGiven;  // the mean over the rounds
  double rmse_mm = kNotGiven;
  int rounds = 0;  // measurements made of it (the paper: 16)
};

struct Measurement {
  std::filesystem::path dir;
  std::string run;
  int calibration = -1;
  std::vector<Spacing> spacings;
  double rmse_mm = kNotGiven;
  std::array<GaugeDistance, 3> table4{{{"EF"}, {"CD"}, {"AB"}}};
  std::vector<std::string> missing;  // fields of handeye-measure/1 the document did not have
};

// The simulator's truth (handeye-truth/1, `handeye report --truth FILE`).
struct Truth {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();  // T_flange_sensor
  std::optional<Eigen::Vector3d> circle;                // fixed_points_base[0], mm
  std::optional<Eigen::Vector3d> sphere;                // T_base_sphere's translation, mm
};

// Where a daemon run's time went (dataset.json timing_ms, DESIGN.md 15): its captures' parts summed.
struct RunTiming {
  std::filesystem::path dir;
  std::string run;
  int captures = 0;   // those with timing_ms
  CaptureTiming sum;  // ms
};

struct Report {
  std::vector<Calibration> calibrations;
  std::vector<RobotRun> robot_runs;
  std::vector<Verification> verifications;
  std::vector<Measurement> measurements;
  std::vector<RunTiming> timings;  // the directories whose captures record their time, in the order given
  std::optional<Truth> truth;
};

// Reads every directory and ties each verification and measurement to its calibration: the directory
// whose result.json "run" equals its "result_run", else the one whose X equals its verified-result.json's.
// Errors (invalid, io) name the directory and file and what was wrong.
Result<Report> load_report(const std::vector<std::filesystem::path>& dirs);

// Errors (invalid, io) name the file; a truth without the circle's or the sphere's centre leaves it unset.
Result<Truth> load_truth(const std::filesystem::path& file);

// A calibration's X against the truth: |t - t_true| and the angle of R R_true^T. NaN without a truth, and
// for a calibration through a corrected robot model: its X is relative to that model's flange, which
// differs from the true flange by what a robot calibration cannot observe (the parameters it holds at
// nominal; DESIGN.md 13), so the difference is not an error of X.
struct XError {
  double translation_mm = kNotGiven, rotation_deg = kNotGiven;
};
XError x_error(const Report& report, const Calibration& c);
// Whether a calibration's X error is within twice its stated uncertainty (|std| of the translation, of
// the rotation), per part; nullopt where the error or the std is not given.
struct Coverage {
  std::optional<bool> translation, rotation;
};
Coverage coverage(const Report& report, const Calibration& c);
// |mean - the true centre of the verification's target|; NaN without a truth, a target or its centre, and
// for a calibration through a corrected robot model (its base frame is that model's: see x_error).
double mean_error_mm(const Report& report, const Verification& v);

// Per-axis sample standard deviation (n - 1) of points; NaN for fewer than two.
Eigen::Vector3d per_axis_std(const std::vector<Eigen::Vector3d>& points);

// The paper's figures (Wu et al. 2023, Tables 3 and 4). K and the RMSEs are printed there; the per-axis
// standard deviations, means, largest deviation and mean measured distances were computed from the
// tables' 16 rows with the same formulas as ours (n - 1 for the deviations, n for the RMSE).
struct PaperTable3 {
  int n;
  double K_mm;
  Eigen::Vector3d std_mm;
  Eigen::Vector3d mean_mm;
  double max_deviation_mm;
};
PaperTable3 paper_table3(Method m);
std::array<GaugeDistance, 3> paper_table4(Method m);

}  // namespace handeye::report
