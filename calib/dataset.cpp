#include "calib/dataset.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <utility>

namespace handeye {
namespace {

using nlohmann::json;

// Guide lines on a circle target: they run k * 180 / n degrees apart, so past a few dozen they merge into
// the plate at any camera's resolution; 90 (2 degrees apart) is handeyed.toml's limit too.
constexpr int kMaxGuideLines = 90;
// A sawtooth gauge's crests: the paper's has 10; a thousand is a gauge metres long.
constexpr int kMaxCrests = 1000;

// Each accessor names the field it wanted and what it expected, for the operator.
Result<const json*> member(const json& object, std::string_view key, std::string_view where) {
  if (!object.is_object()) return fail(ErrorKind::invalid, fmt::format("{}: expected an object", where));
  const auto it = object.find(key);
  if (it == object.end())
    return fail(ErrorKind::invalid, fmt::format("{}: field '{}' is missing", where, key));
  return &*it;
}

Result<std::string> string_field(const json& object, std::string_view key, std::string_view where) {
  auto m = member(object, key, where);
  if (!m) return std::unexpected(m.error());
  if (!(*m)->is_string() || (*m)->get<std::string>().empty())
    return fail(ErrorKind::invalid, fmt::format("{}: field '{}' must be a non-empty string", where, key));
  return (*m)->get<std::string>();
}

Result<double> number_field(const json& object, std::string_view key, std::string_view where) {
  auto m = member(object, key, where);
  if (!m) return std::unexpected(m.error());
  if (!(*m)->is_number())
    return fail(ErrorKind::invalid, fmt::format("{}: field '{}' must be a number", where, key));
  return (*m)->get<double>();
}

// A value as a message shows it: a number or string as written, an array or object by its type (dumping
// one nested a million deep would recurse as deep).
std::string describe(const json& v) {
  return v.is_primitive() ? v.dump() : v.type_name();
}

// An integer's value when it is one that fits an int: a huge one must not wrap into a valid range.
std::optional<int> int_value(const json& v) {
  if (v.is_number_unsigned())
    return v.get<std::uint64_t>() <= std::numeric_limits<int>::max() ? std::optional(v.get<int>())
                                                                     : std::nullopt;
  if (!v.is_number_integer()) return std::nullopt;
  const std::int64_t i = v.get<std::int64_t>();
  return std::in_range<int>(i) ? std::optional(static_cast<int>(i)) : std::nullopt;
}

// The parts of a capture's "timing_ms", in the order they happen.
constexpr std::array<std::pair<const char*, double CaptureTiming::*>, 6> kTimingParts{{
    {"move", &CaptureTiming::move},
    {"settle", &CaptureTiming::settle},
    {"laser", &CaptureTiming::laser},
    {"grab", &CaptureTiming::grab},
    {"measure", &CaptureTiming::measure},
    {"write", &CaptureTiming::write},
}};

Result<CaptureTiming> parse_timing(const json& j, const std::string& where) {
  CaptureTiming t;
  for (const auto& [name, part] : kTimingParts) {
    const auto it = j.is_object() ? j.find(name) : j.end();
    if (it == j.end() || !it->is_number() || !(it->get<double>() >= 0.0))
      return fail(ErrorKind::invalid,
                  fmt::format("{}: field 'timing_ms' must be {{\"move\", \"settle\", \"laser\", \"grab\", "
                              "\"measure\", \"write\"}} (milliseconds, each >= 0); '{}' is {}",
                              where, name, it == j.end() ? "missing" : it->dump()));
    t.*part = it->get<double>();
  }
  return t;
}

json timing_json(const CaptureTiming& t) {
  json j = json::object();
  for (const auto& [name, part] : kTimingParts) j[name] = std::round(t.*part * 10.0) / 10.0;
  return j;
}

// A capture's "joints": six finite numbers, degrees.
Result<Joints> parse_joints(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 6)
    return fail(ErrorKind::invalid,
                fmt::format("{}: field 'joints' must be [q1, q2, q3, q4, q5, q6] (degrees), got {}{}", where,
                            describe(j), j.is_array() ? fmt::format(" of {} elements", j.size()) : ""));
  Joints q{};
  for (size_t i = 0; i < q.size(); ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>()))
      return fail(ErrorKind::invalid, fmt::format("{}: field 'joints' element {} is not a finite number: {}",
                                                  where, i, describe(j[i])));
    q[i] = j[i].get<double>();
  }
  return q;
}

Result<DatasetCapture> parse_capture(const json& c, const std::string& where) {
  DatasetCapture out;
  auto id = string_field(c, "id", where);
  if (!id) return std::unexpected(id.error());
  out.id = *id;
  auto pose = member(c, "pose", where);
  if (!pose) return std::unexpected(pose.error());
  if (!(*pose)->is_array() || (*pose)->size() != 6)
    return fail(ErrorKind::invalid, fmt::format("{}: field 'pose' must be [X, Y, Z, U, V, W]", where));
  double v[6];
  for (int i = 0; i < 6; ++i) {
    if (!(**pose)[i].is_number())
      return fail(ErrorKind::invalid, fmt::format("{}: field 'pose' element {} is not a number", where, i));
    v[i] = (**pose)[i].get<double>();
  }
  out.pose = EpsonPose{v[0], v[1], v[2], v[3], v[4], v[5]};
  if (c.contains("joints")) {
    auto joints = parse_joints(c["joints"], fmt::format("{} (capture '{}')", where, out.id));
    if (!joints) return std::unexpected(joints.error());
    out.joints = *joints;
  }
  if (c.contains("board")) {
    const json& b = c["board"];
    if (!b.is_number_integer() || b.get<int>() < 1 || b.get<int>() > 2)
      return fail(ErrorKind::invalid, fmt::format("{} (capture '{}'): field 'board' must be 1 or 2, got {}",
                                                  where, out.id, b.dump()));
    out.board = b.get<int>();
  }
  if (c.contains("timing_ms")) {
    auto timing = parse_timing(c["timing_ms"], fmt::format("{} (capture '{}')", where, out.id));
    if (!timing) return std::unexpected(timing.error());
    out.timing = *timing;
  }
  auto on = string_field(c, "laser_on", where);
  if (!on) return std::unexpected(on.error());
  auto off = string_field(c, "laser_off", where);
  if (!off) return std::unexpected(off.error());
  out.laser_on = *on;
  out.laser_off = *off;
  return out;
}

Result<ChessboardSpec> parse_chessboard(const json& t, const std::string& where) {
  ChessboardSpec spec;
  auto corners = member(t, "inner_corners", where);
  if (!corners) return std::unexpected(corners.error());
  const std::optional<int> cols =
      (*corners)->is_array() && (*corners)->size() == 2 ? int_value((**corners)[0]) : std::nullopt;
  const std::optional<int> rows = cols ? int_value((**corners)[1]) : std::nullopt;
  if (!rows)
    return fail(ErrorKind::invalid,
                fmt::format("{}: field 'inner_corners' must be [cols, rows], two integers", where));
  spec.cols = *cols;
  spec.rows = *rows;
  auto square = number_field(t, "square_mm", where);
  if (!square) return std::unexpected(square.error());
  spec.square_mm = *square;
  if (t.contains("margin_mm")) {
    auto margin = number_field(t, "margin_mm", where);
    if (!margin) return std::unexpected(margin.error());
    spec.margin_mm = *margin;
  }
  if (auto ok = spec.validate(); !ok) return fail(ok.error(), where + ": ");
  return spec;
}

// A positive number field; `required` false: absent leaves `value` as it is.
Result<void> positive_field(const json& t, std::string_view key, const std::string& where, double& value,
                            bool required = true) {
  if (!required && !t.contains(key)) return {};
  auto v = number_field(t, key, where);
  if (!v) return std::unexpected(v.error());
  if (!(*v > 0)) return fail(ErrorKind::invalid, fmt::format("{}: {} must be > 0, got {}", where, key, *v));
  value = *v;
  return {};
}

Result<void> parse_circle(const json& t, const std::string& where, TargetSpec& spec) {
  if (auto ok = positive_field(t, "diameter_mm", where, spec.diameter_mm); !ok) return ok;
  if (!t.contains("guide_lines")) return {};
  const std::optional<int> g = int_value(t["guide_lines"]);
  if (!g || *g < 0 || *g > kMaxGuideLines)
    return fail(ErrorKind::invalid,
                fmt::format("{}: field 'guide_lines' must be an integer in [0, {}], got {}", where,
                            kMaxGuideLines, describe(t["guide_lines"])));
  spec.guide_lines = *g;
  return {};
}

Result<void> parse_sawtooth(const json& t, const std::string& where, SawtoothSpec& spec) {
  if (auto ok = positive_field(t, "pitch_mm", where, spec.pitch_mm); !ok) return ok;
  if (auto ok = positive_field(t, "height_mm", where, spec.height_mm); !ok) return ok;
  if (auto ok = positive_field(t, "width_mm", where, spec.width_mm, false); !ok) return ok;
  auto crests = member(t, "crests", where);
  if (!crests) return std::unexpected(crests.error());
  const std::optional<int> n = int_value(**crests);
  if (!n || *n < 2 || *n > kMaxCrests)
    return fail(ErrorKind::invalid,
                fmt::format("{}: field 'crests' must be an integer in [2, {}]", where, kMaxCrests));
  spec.crests = *n;
  return {};
}

// The target: a circle, sphere or sawtooth gauge (the hand-eye runs and their verification) or a
// chessboard (the sensor calibration).
Result<void> parse_target(const json& root, std::string_view source, Dataset& ds) {
  const std::string where = fmt::format("{}: target", source);
  auto t = member(root, "target", source);
  if (!t) return std::unexpected(t.error());
  auto kind = string_field(**t, "kind", where);
  if (!kind) return std::unexpected(kind.error());
  if (*kind == "chessboard") {
    auto board = parse_chessboard(**t, where);
    if (!board) return std::unexpected(board.error());
    ds.chessboard = *board;
    return {};
  }
  if (*kind == "sphere") {
    ds.sphere.emplace();
    return positive_field(**t, "diameter_mm", where, ds.sphere->diameter_mm);
  }
  if (*kind == "sawtooth") {
    ds.sawtooth.emplace();
    return parse_sawtooth(**t, where, *ds.sawtooth);
  }
  if (*kind != "circle")
    return fail(ErrorKind::invalid,
                fmt::format("{}: kind is '{}', expected 'circle', 'sphere', 'sawtooth' or 'chessboard'",
                            where, *kind));
  return parse_circle(**t, where, ds.target);
}

json target_json(const Dataset& ds) {
  switch (ds.kind()) {
    case TargetKind::chessboard:
      return {{"kind", "chessboard"},
              {"inner_corners", {ds.chessboard->cols, ds.chessboard->rows}},
              {"square_mm", ds.chessboard->square_mm},
              {"margin_mm", ds.chessboard->margin_mm}};
    case TargetKind::sphere:
      return {{"kind", "sphere"}, {"diameter_mm", ds.sphere->diameter_mm}};
    case TargetKind::sawtooth:
      return {{"kind", "sawtooth"},
              {"pitch_mm", ds.sawtooth->pitch_mm},
              {"crests", ds.sawtooth->crests},
              {"height_mm", ds.sawtooth->height_mm},
              {"width_mm", ds.sawtooth->width_mm}};
    case TargetKind::circle:
      break;
  }
  return {{"kind", "circle"}, {"diameter_mm", ds.target.diameter_mm}, {"guide_lines", ds.target.guide_lines}};
}

}  // namespace

std::string_view to_string(TargetKind kind) {
  switch (kind) {
    case TargetKind::chessboard:
      return "chessboard";
    case TargetKind::sphere:
      return "sphere";
    case TargetKind::sawtooth:
      return "sawtooth";
    case TargetKind::circle:
      break;
  }
  return "circle";
}

std::optional<TargetKind> parse_target_kind(std::string_view text) {
  for (TargetKind k : {TargetKind::circle, TargetKind::chessboard, TargetKind::sphere, TargetKind::sawtooth})
    if (to_string(k) == text) return k;
  return std::nullopt;
}

Result<Dataset> parse_dataset_json(std::string_view text, std::string_view source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number like 1e400
    return fail(ErrorKind::invalid, fmt::format("{}: not JSON: {}", source, e.what()));
  }
  auto format = string_field(root, "format", source);
  if (!format) return std::unexpected(format.error());
  if (*format != kDatasetFormat)
    return fail(ErrorKind::invalid,
                fmt::format("{}: format is '{}', expected '{}'", source, *format, kDatasetFormat));
  if (auto robot = member(root, "robot", source); robot) {
    auto convention = string_field(**robot, "convention", fmt::format("{}: robot", source));
    if (!convention) return std::unexpected(convention.error());
    if (*convention != "epson-xyzuvw")
      return fail(ErrorKind::invalid,
                  fmt::format("{}: robot convention is '{}', expected 'epson-xyzuvw'", source, *convention));
  }
  Dataset ds;
  if (root.contains("robot") && root["robot"].contains("model")) {
    auto model = robot_model_of(root["robot"]["model"], fmt::format("{}: robot.model", source));
    if (!model) return std::unexpected(model.error());
    ds.robot_model = std::move(*model);
  }
  if (auto target = parse_target(root, source, ds); !target) return std::unexpected(target.error());
  if (ds.chessboard && !root.contains("sensor")) {
    ds.sensor.clear();  // a sensor calibration's dataset makes the sensor
  } else {
    auto sensor = string_field(root, "sensor", source);
    if (!sensor) return std::unexpected(sensor.error());
    ds.sensor = *sensor;
  }
  auto captures = member(root, "captures", source);
  if (!captures) return std::unexpected(captures.error());
  if (!(*captures)->is_array())
    return fail(ErrorKind::invalid, fmt::format("{}: field 'captures' must be an array", source));
  std::set<std::string> ids;
  for (size_t i = 0; i < (*captures)->size(); ++i) {
    auto c = parse_capture((**captures)[i], fmt::format("{}: captures[{}]", source, i));
    if (!c) return std::unexpected(c.error());
    if (!ids.insert(c->id).second)
      return fail(ErrorKind::invalid,
                  fmt::format("{}: captures[{}]: id '{}' appears twice", source, i, c->id));
    ds.captures.push_back(std::move(*c));
  }
  return ds;
}

Result<void> check_robot_model(const Dataset& ds, std::string_view source) {
  if (!ds.robot_model) return {};
  constexpr double kMaxMm = 0.01, kMaxDeg = 0.001;
  const DatasetCapture* worst = nullptr;
  PoseDifference worst_d;
  double worst_share = 0.0;  // of the limits, the larger of the two
  for (const DatasetCapture& c : ds.captures) {
    if (!c.joints) continue;
    const PoseDifference d = pose_difference(ds.robot_model->flange(*c.joints), c.pose.to_isometry());
    if (const double share = std::max(d.translation_mm / kMaxMm, d.rotation_deg / kMaxDeg);
        share > worst_share)
      worst = &c, worst_d = d, worst_share = share;
  }
  if (worst_share <= 1.0) return {};
  return fail(
      ErrorKind::invalid,
      fmt::format("{}: robot.model is not the controller's: from the joints of capture '{}' it gives a pose "
                  "{:.4f} mm and {:.4f} deg from the reported one (at most {} mm and {} deg)",
                  source, worst->id, worst_d.translation_mm, worst_d.rotation_deg, kMaxMm, kMaxDeg));
}

std::string dataset_json(const Dataset& ds) {
  json captures = json::array();
  for (const DatasetCapture& c : ds.captures) {
    const EpsonPose& p = c.pose;
    json capture = {{"id", c.id},
                    {"pose", {p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg}},
                    {"laser_on", c.laser_on},
                    {"laser_off", c.laser_off}};
    if (c.joints) capture["joints"] = *c.joints;
    if (c.board) capture["board"] = *c.board;
    if (c.timing) capture["timing_ms"] = timing_json(*c.timing);
    captures.push_back(std::move(capture));
  }
  json root = {{"format", kDatasetFormat}, {"robot", {{"convention", "epson-xyzuvw"}}}};
  if (ds.robot_model) root["robot"]["model"] = robot_model_json(*ds.robot_model);
  if (!ds.sensor.empty()) root["sensor"] = ds.sensor;
  root["target"] = target_json(ds);
  root["captures"] = captures;
  return root.dump(2) + "\n";
}

CaptureTiming& CaptureTiming::operator+=(const CaptureTiming& o) {
  for (const auto& [name, part] : kTimingParts) this->*part += o.*part;
  return *this;
}

}  // namespace handeye
