#include "report/model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

#include "calib/dataset.hpp"
#include "calib/result_format.hpp"
#include "calib/sawtooth.hpp"
#include "calib/verify.hpp"
#include "io/files.hpp"

namespace handeye::report {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr std::string_view kVerifiedResultFile = "verified-result.json";  // as daemon/evaluation names it
constexpr std::string_view kRobotModelFile = "active-robot.json";         // as daemon/evaluation names it
constexpr std::string_view kRobotCalibFormat = "handeye-robot-calib/1";   // as calib/robot_calib writes it
// Two documents name the same X when every element agrees this closely: a copy written with fewer digits
// still matches, two calibrations never do.
constexpr double kSameXTolerance = 1e-6;

// The number at key, or NaN when it is missing or not a number (the JSON writers put null for NaN).
double report_number(const json& j, std::string_view key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : kNotGiven;
}

std::optional<Eigen::Vector3d> report_vec3(const json& j) {
  if (!j.is_array() || j.size() != 3) return std::nullopt;
  for (const json& v : j)
    if (!v.is_number()) return std::nullopt;
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

std::optional<Eigen::Vector3d> report_vec3_at(const json& j, std::string_view key) {
  const auto it = j.find(key);
  return it == j.end() ? std::nullopt : report_vec3(*it);
}

std::string report_string(const json& j, std::string_view key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

std::optional<bool> report_bool(const json& j, std::string_view key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_boolean() ? std::optional<bool>(it->get<bool>()) : std::nullopt;
}

std::vector<std::string> report_strings(const json& j, std::string_view key) {
  std::vector<std::string> out;
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array()) return out;
  for (const json& s : *it)
    if (s.is_string()) out.push_back(s.get<std::string>());
  return out;
}

Result<json> report_read_json(const fs::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  json doc = json::parse(*text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object())
    return fail(ErrorKind::invalid, fmt::format("{}: not a JSON object", path.string()));
  return doc;
}

Result<Method> report_method_named(std::string_view kind, const std::string& where) {
  if (kind == "circle") return Method::planar;
  if (kind == "sphere") return Method::sphere;
  return fail(
      ErrorKind::invalid,
      fmt::format("{}: target kind '{}': a calibration's target is 'circle' (the planar target) or 'sphere'",
                  where, kind));
}

// The method of a calibration: its dataset's target (or, without dataset.json, the target the daemon
// notes in result.json).
Result<Method> report_method_of(const fs::path& dir, const json& result) {
  const fs::path path = dir / "dataset.json";
  if (!fs::exists(path) && result.contains("target") && result["target"].is_string())
    return report_method_named(result["target"].get<std::string>(), (dir / "result.json").string());
  auto text = read_text_file(path);
  if (!text)
    return fail(text.error().kind,
                text.error().message + " (a calibration's dataset.json names its target, and so the method)");
  auto dataset = parse_dataset_json(*text, path.string());
  if (!dataset) return std::unexpected(dataset.error());
  return report_method_named(to_string(dataset->kind()), path.string());
}

std::vector<CaptureRow> report_captures(const json& doc) {
  std::vector<CaptureRow> rows;
  const auto it = doc.find("captures");
  if (it == doc.end() || !it->is_array()) return rows;
  for (const json& c : *it) {
    if (!c.is_object()) continue;
    CaptureRow row;
    row.id = report_string(c, "id");
    row.used = report_bool(c, "used").value_or(true);
    row.point_sensor = report_vec3_at(c, "point_sensor");
    if (auto r = report_vec3_at(c, "residual_mm")) row.residual_mm = r->norm();
    rows.push_back(std::move(row));
  }
  return rows;
}

// Whether the calibration's flange poses came through a robot run's corrected model, and which: the
// daemon's run.json names it (robot_run), and the run holds the model (active-robot.json, with its run).
Result<void> report_robot_model_of(const fs::path& dir, Calibration& c) {
  if (fs::exists(dir / "run.json")) {
    auto record = report_read_json(dir / "run.json");
    if (!record) return std::unexpected(record.error());
    c.robot_run = report_string(*record, "robot_run");
  }
  if (c.robot_run.empty() && fs::exists(dir / kRobotModelFile)) {
    auto model = report_read_json(dir / kRobotModelFile);
    if (!model) return std::unexpected(model.error());
    c.robot_run = report_string(*model, "run");
  }
  c.robot_corrected = !c.robot_run.empty() || fs::exists(dir / kRobotModelFile);
  return {};
}

Result<Calibration> report_calibration(const fs::path& dir, const json& doc, const fs::path& file) {
  Calibration c;
  c.dir = dir;
  auto method = report_method_of(dir, doc);
  if (!method) return std::unexpected(method.error());
  c.method = *method;
  auto X = T_flange_sensor_of(doc, file.string());
  if (!X) return std::unexpected(X.error());
  c.X = X->matrix();
  c.run = report_string(doc, "run");
  c.solve_method = report_string(doc, "method");
  c.K_mm = report_number(doc, "K_mm");
  c.rms_mm = report_number(doc, "rms_mm");
  c.accepted = report_bool(doc, "accepted");
  c.validation = report_strings(doc, "validation");
  if (const double n = report_number(doc, "captures_recorded"); std::isfinite(n))
    c.captures_recorded = static_cast<int>(n);
  c.captures = report_captures(doc);
  c.warnings = report_strings(doc, "warnings");
  if (const auto std_dev = doc.find("std"); std_dev != doc.end() && std_dev->is_object()) {
    c.std_translation_mm = report_vec3_at(*std_dev, "translation_mm").value_or(c.std_translation_mm);
    c.std_rotation_deg = report_vec3_at(*std_dev, "rotation_deg").value_or(c.std_rotation_deg);
  }
  if (auto ok = report_robot_model_of(dir, c); !ok) return std::unexpected(ok.error());
  return c;
}

// What a verification measured: the daemon notes it in result.json, an offline directory's dataset.json
// names it.
std::optional<Target> report_target_of(const fs::path& dir, const json& doc) {
  std::string kind = report_string(doc, "target");
  if (kind.empty() && fs::exists(dir / "dataset.json"))
    if (auto dataset = report_read_json(dir / "dataset.json"); dataset && dataset->contains("target"))
      kind = report_string((*dataset)["target"], "kind");
  if (kind == "circle") return Target::circle;
  if (kind == "sphere") return Target::sphere;
  return std::nullopt;
}

// The translation of a 4x4 matrix [[...], [...], [...], [0, 0, 0, 1]].
std::optional<Eigen::Vector3d> report_translation(const json& T) {
  if (!T.is_array() || T.size() != 4) return std::nullopt;
  json t = json::array();
  for (int r = 0; r < 3; ++r) t.push_back(T[r].is_array() && T[r].size() == 4 ? T[r][3] : json());
  return report_vec3(t);
}

Result<Verification> report_verification(const fs::path& dir, const json& doc, const fs::path& file) {
  Verification v;
  v.dir = dir;
  v.run = report_string(doc, "run");
  v.target = report_target_of(dir, doc);
  const auto points = doc.find("points_base");
  if (points == doc.end() || !points->is_array() || points->empty())
    return fail(
        ErrorKind::invalid,
        fmt::format("{}: expected points_base [{{\"id\", \"point\": [x, y, z]}}, ...]", file.string()));
  std::vector<Eigen::Vector3d> base;
  for (size_t i = 0; i < points->size(); ++i) {
    const json& p = (*points)[i];
    auto point = p.is_object() ? report_vec3_at(p, "point") : std::nullopt;
    if (!point)
      return fail(ErrorKind::invalid,
                  fmt::format("{}: points_base[{}]: expected \"point\": [x, y, z]", file.string(), i));
    v.points.push_back({report_string(p, "id"), *point, report_vec3_at(p, "point_sensor")});
    base.push_back(*point);
  }
  v.K_mm = report_number(doc, "K_mm");
  if (!std::isfinite(v.K_mm))
    return fail(ErrorKind::invalid, fmt::format("{}: expected K_mm, a number", file.string()));
  v.max_deviation_mm = report_number(doc, "max_deviation_mm");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : base) mean += p / static_cast<double>(base.size());
  v.mean_base = report_vec3_at(doc, "mean_base").value_or(mean);
  v.std_mm = per_axis_std(base);
  v.accepted = report_bool(doc, "accepted");
  return v;
}

RobotRun report_robot_run(const fs::path& dir, const json& doc) {
  RobotRun r;
  r.dir = dir;
  r.run = report_string(doc, "run");
  r.accepted = report_bool(doc, "accepted");
  if (const auto rms = doc.find("reprojection_rms_px"); rms != doc.end() && rms->is_object()) {
    r.rms_px = report_number(*rms, "corrected");
    r.rms_px_nominal = report_number(*rms, "nominal");
  }
  if (const auto it = doc.find("identified"); it != doc.end() && it->is_array())
    r.identified = static_cast<int>(it->size());
  if (const auto it = doc.find("views"); it != doc.end() && it->is_array())
    r.views = static_cast<int>(it->size());
  return r;
}

// One of table4's entries; the mean and RMSE come from its rounds when the entry lacks them.
void report_gauge_distance(const json& table4, GaugeDistance& d, std::vector<std::string>& missing) {
  const auto it = table4.find(d.name);
  if (it == table4.end() || !it->is_object()) {
    missing.push_back("table4." + d.name);
    return;
  }
  d.nominal_mm = report_number(*it, "nominal_mm");
  d.measured_mm = report_number(*it, "measured_mm");
  d.rmse_mm = report_number(*it, "rmse_mm");
  std::vector<double> rounds;
  if (const auto r = it->find("rounds"); r != it->end() && r->is_array())
    for (const json& x : *r) {  // {"round", "measured_mm"} as calib/sawtooth writes them, or bare numbers
      const double v = x.is_number()   ? x.get<double>()
                       : x.is_object() ? report_number(x, "measured_mm")
                                       : kNotGiven;
      if (std::isfinite(v)) rounds.push_back(v);
    }
  d.rounds = static_cast<int>(rounds.size());
  for (const char* key : {"nominal_mm", "measured_mm", "rmse_mm", "rounds"})
    if (!it->contains(key)) missing.push_back(fmt::format("table4.{}.{}", d.name, key));
  if (rounds.empty()) return;
  double sum = 0.0, sum_sq = 0.0;
  for (double x : rounds) sum += x, sum_sq += (x - d.nominal_mm) * (x - d.nominal_mm);
  if (!std::isfinite(d.measured_mm)) d.measured_mm = sum / static_cast<double>(rounds.size());
  if (!std::isfinite(d.rmse_mm)) d.rmse_mm = std::sqrt(sum_sq / static_cast<double>(rounds.size()));
}

std::vector<Spacing> report_spacings(const json& doc, std::vector<std::string>& missing) {
  std::vector<Spacing> out;
  const auto it = doc.find("spacings");
  if (it == doc.end() || !it->is_array()) {
    missing.push_back("spacings");
    return out;
  }
  for (const json& s : *it) {
    if (!s.is_object()) continue;
    const double from = report_number(s, "from"), to = report_number(s, "to");
    Spacing sp{std::isfinite(from) ? static_cast<int>(from) : -1,
               std::isfinite(to) ? static_cast<int>(to) : -1, report_number(s, "nominal_mm"),
               report_number(s, "measured_mm")};
    if (std::isfinite(sp.nominal_mm) && std::isfinite(sp.measured_mm)) out.push_back(sp);
  }
  return out;
}

Measurement report_measurement(const fs::path& dir, const json& doc) {
  Measurement m;
  m.dir = dir;
  m.run = report_string(doc, "run");
  m.spacings = report_spacings(doc, m.missing);
  m.rmse_mm = report_number(doc, "rmse_mm");
  if (!doc.contains("rmse_mm")) m.missing.push_back("rmse_mm");
  const auto table4 = doc.find("table4");
  if (table4 == doc.end() || !table4->is_object()) {
    m.missing.push_back("table4");
    return m;
  }
  for (GaugeDistance& d : m.table4) report_gauge_distance(*table4, d, m.missing);
  return m;
}

// What ties a verification or a measurement to the calibration it used.
struct ReportTie {
  std::string result_run;
  std::optional<Eigen::Matrix4d> verified_X;
};

Result<ReportTie> report_tie(const fs::path& dir, const json& doc) {
  ReportTie tie{report_string(doc, "result_run"), std::nullopt};
  const fs::path verified = dir / kVerifiedResultFile;
  if (!fs::exists(verified)) return tie;
  auto checked = report_read_json(verified);
  if (!checked) return std::unexpected(checked.error());
  auto X = T_flange_sensor_of(*checked, verified.string());
  if (!X) return std::unexpected(X.error());
  tie.verified_X = X->matrix();
  return tie;
}

Result<int> report_calibration_of(const std::vector<Calibration>& calibrations, const ReportTie& tie,
                                  const fs::path& dir) {
  if (!tie.result_run.empty())
    for (size_t i = 0; i < calibrations.size(); ++i)
      if (calibrations[i].run == tie.result_run) return static_cast<int>(i);
  if (tie.verified_X)
    for (size_t i = 0; i < calibrations.size(); ++i)
      if ((calibrations[i].X - *tie.verified_X).cwiseAbs().maxCoeff() < kSameXTolerance)
        return static_cast<int>(i);
  const std::string which =
      !tie.result_run.empty() ? fmt::format("calibration run {} (result.json result_run)", tie.result_run)
      : tie.verified_X        ? fmt::format("the X of {}", (dir / kVerifiedResultFile).string())
                              : std::string();
  if (which.empty())
    return fail(ErrorKind::invalid,
                fmt::format("{}: result.json has no result_run and there is no {}: cannot tell which "
                            "calibration it used",
                            dir.string(), kVerifiedResultFile));
  return fail(ErrorKind::invalid, fmt::format("{}: it used {}, which none of the directories given holds; "
                                              "give that calibration's run directory too",
                                              dir.string(), which));
}

// A verification or measurement waiting for every calibration to be read.
struct ReportPending {
  fs::path dir;
  json doc;
  bool verification;
};

// The directory's result into the report (a verification or measurement into `pending`); its "run".
Result<std::string> report_read_dir(const fs::path& dir, Report& report,
                                    std::vector<ReportPending>& pending) {
  const fs::path file = dir / "result.json";
  auto doc = report_read_json(file);
  if (!doc) return std::unexpected(doc.error());
  std::string run = report_string(*doc, "run");
  const std::string format = report_string(*doc, "format");
  if (format == kResultFormat) {
    auto c = report_calibration(dir, *doc, file);
    if (!c) return std::unexpected(c.error());
    report.calibrations.push_back(std::move(*c));
  } else if (format == kVerifyFormat || format == kMeasureFormat) {
    pending.push_back({dir, std::move(*doc), format == kVerifyFormat});
  } else if (format == kRobotCalibFormat) {
    report.robot_runs.push_back(report_robot_run(dir, *doc));
  } else {
    return fail(
        ErrorKind::invalid,
        fmt::format("{}: format '{}': expected {} (a calibration), {} (a repeatability verification), "
                    "{} (a sawtooth measurement) or {} (a robot calibration)",
                    file.string(), format, kResultFormat, kVerifyFormat, kMeasureFormat, kRobotCalibFormat));
  }
  return run;
}

Result<void> report_tie_pending(const ReportPending& p, Report& report) {
  auto tie = report_tie(p.dir, p.doc);
  if (!tie) return std::unexpected(tie.error());
  auto index = report_calibration_of(report.calibrations, *tie, p.dir);
  if (!index) return std::unexpected(index.error());
  if (!p.verification) {
    report.measurements.push_back(report_measurement(p.dir, p.doc));
    report.measurements.back().calibration = *index;
    return {};
  }
  auto v = report_verification(p.dir, p.doc, p.dir / "result.json");
  if (!v) return std::unexpected(v.error());
  v->calibration = *index;
  report.verifications.push_back(std::move(*v));
  return {};
}

Result<void> report_check_distinct(const std::vector<fs::path>& dirs) {
  std::vector<fs::path> seen;
  for (const fs::path& dir : dirs) {
    std::error_code ec;
    const fs::path canonical = fs::weakly_canonical(dir, ec);
    if (std::find(seen.begin(), seen.end(), canonical) != seen.end())
      return fail(ErrorKind::invalid, fmt::format("{}: given twice", dir.string()));
    seen.push_back(canonical);
  }
  return {};
}

}  // namespace

std::string_view method_name(Method m) {
  return m == Method::planar ? "planar target" : "sphere";
}

std::string_view target_name(Target t) {
  return t == Target::circle ? "circle" : "sphere";
}

std::string group_name(int group) {
  return fmt::format("{}{}", method_name(group_method(group)),
                     group_corrected(group) ? " + robot calib" : "");
}

int Calibration::used_count() const {
  return static_cast<int>(
      std::count_if(captures.begin(), captures.end(), [](const CaptureRow& c) { return c.used; }));
}

Eigen::Vector3d per_axis_std(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 2) return Eigen::Vector3d::Constant(kNotGiven);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) sum_sq += (p - mean).cwiseAbs2();
  return (sum_sq / static_cast<double>(points.size() - 1)).cwiseSqrt();
}

// The run's captures' timing_ms summed, when its dataset.json has any (a daemon run's).
std::optional<RunTiming> report_timing(const fs::path& dir, const std::string& run) {
  auto text = read_text_file(dir / "dataset.json");
  auto dataset =
      text ? parse_dataset_json(*text, (dir / "dataset.json").string()) : std::unexpected(text.error());
  if (!dataset) return std::nullopt;  // a calibration's dataset.json is read (and its errors said) elsewhere
  RunTiming t{dir, run, 0, {}};
  for (const DatasetCapture& c : dataset->captures)
    if (c.timing) {
      ++t.captures;
      t.sum += *c.timing;
    }
  if (t.captures == 0) return std::nullopt;
  return t;
}

Result<Report> load_report(const std::vector<fs::path>& dirs) {
  if (auto ok = report_check_distinct(dirs); !ok) return std::unexpected(ok.error());
  Report report;
  std::vector<ReportPending> pending;
  for (const fs::path& dir : dirs) {
    auto run = report_read_dir(dir, report, pending);
    if (!run) return std::unexpected(run.error());
    if (auto timing = report_timing(dir, *run)) report.timings.push_back(*timing);
  }
  for (const ReportPending& p : pending)
    if (auto ok = report_tie_pending(p, report); !ok) return std::unexpected(ok.error());
  return report;
}

Result<Truth> load_truth(const fs::path& file) {
  auto text = read_text_file(file);
  if (!text) return std::unexpected(text.error());
  auto X = parse_T_flange_sensor(*text, file.string());
  if (!X) return std::unexpected(X.error());
  Truth truth{*X, std::nullopt, std::nullopt};
  const json doc = json::parse(*text, nullptr, false);  // an object: parse_T_flange_sensor read X from it
  if (const auto it = doc.find("fixed_points_base"); it != doc.end()) {
    truth.circle = it->is_array() && !it->empty() ? report_vec3((*it)[0]) : std::nullopt;
    if (!truth.circle)
      return fail(ErrorKind::invalid,
                  fmt::format("{}: fixed_points_base: expected [[x, y, z]]", file.string()));
  }
  if (const auto it = doc.find("T_base_sphere"); it != doc.end()) {
    truth.sphere = report_translation(*it);
    if (!truth.sphere)
      return fail(ErrorKind::invalid, fmt::format("{}: T_base_sphere: expected a 4x4 matrix", file.string()));
  }
  return truth;
}

XError x_error(const Report& report, const Calibration& c) {
  if (!report.truth || c.robot_corrected) return {};
  const Eigen::Isometry3d X(c.X), &X_true = report.truth->X;
  return {(X.translation() - X_true.translation()).norm(),
          Eigen::AngleAxisd(X.linear() * X_true.linear().transpose()).angle() * 180.0 / std::numbers::pi};
}

Coverage coverage(const Report& report, const Calibration& c) {
  const XError e = x_error(report, c);
  auto within = [](double error, const Eigen::Vector3d& std_dev) -> std::optional<bool> {
    if (!std::isfinite(error) || !std_dev.allFinite()) return std::nullopt;
    return error <= 2.0 * std_dev.norm();
  };
  return {within(e.translation_mm, c.std_translation_mm), within(e.rotation_deg, c.std_rotation_deg)};
}

double mean_error_mm(const Report& report, const Verification& v) {
  if (!report.truth || !v.target) return kNotGiven;
  if (v.calibration >= 0 && report.calibrations[v.calibration].robot_corrected) return kNotGiven;
  const std::optional<Eigen::Vector3d>& centre =
      *v.target == Target::circle ? report.truth->circle : report.truth->sphere;
  return centre ? (v.mean_base - *centre).norm() : kNotGiven;
}

PaperTable3 paper_table3(Method m) {
  if (m == Method::planar)
    return {16, 0.2145, {0.0673, 0.0743, 0.1897}, {-8.3417, 341.3967, 105.0220}, 0.3597};
  return {16, 0.3893, {0.1265, 0.2158, 0.2983}, {-8.3459, 341.4065, 105.7027}, 0.6735};
}

std::array<GaugeDistance, 3> paper_table4(Method m) {
  if (m == Method::planar)
    return {{{"EF", 20.0, 20.0265, 0.2301, 16},
             {"CD", 80.0, 80.1143, 0.2629, 16},
             {"AB", 180.0, 179.9766, 0.3000, 16}}};
  return {{{"EF", 20.0, 19.9833, 0.4037, 16},
           {"CD", 80.0, 79.9975, 0.4136, 16},
           {"AB", 180.0, 180.0966, 0.4596, 16}}};
}

}  // namespace handeye::report
