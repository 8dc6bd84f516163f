// handeye measure DIR --result RESULT.json: the sawtooth gauge measured with a hand-eye result (DESIGN.md 10,
// the paper's Table 4). Each capture's crest nearest x_L = 0 is mapped into the base frame with the result's
// X; the crests' lines, the spacings between them and the paper's EF, CD and AB tell how well X holds
// across poses turned and tilted differently.

#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "calib/sawtooth.hpp"
#include "calib/verify.hpp"
#include "io/dataset_io.hpp"
#include "io/files.hpp"
#include "tools/handeye/commands.hpp"

namespace handeye::cli {
namespace {

// Names here carry measure_ or Measure: the tool is one translation unit (unity build).
struct MeasureArgs {
  std::string dir;
  std::string result;
  std::string json;
  std::string robot;  // --robot: flange poses from this model and the joints (DESIGN.md 13)
  std::string ply;
  bool ascii = false;
  bool quiet = false;
};

std::string measure_point(const Eigen::Vector3d& p) {
  return fmt::format("({:10.4f}, {:10.4f}, {:10.4f})", p.x(), p.y(), p.z());
}

std::string measure_captures_text(const LoadedDataset& ds, const GaugeDatasetMeasurement& m) {
  const size_t used = m.observations.size(), n = m.captures.size();
  std::string out = fmt::format("handeye measure: {} captures, {} with a crest at x_L = 0{}\n", n, used,
                                used < n ? fmt::format(", {} left out:", n - used) : "");
  for (size_t i = 0; i < n; ++i)
    if (!m.captures[i].accepted())
      out += fmt::format("  {}  {}: {}\n", ds.index.captures[i].id, to_string(m.captures[i].rejection),
                         m.captures[i].reason);
  return out;
}

std::string measure_lines_text(const GaugeReport& r) {
  std::string out = fmt::format(
      "Crest lines (base frame, mm), direction ({:.5f}, {:.5f}, {:.5f}) {}:\n  crest  points  "
      "through{:28}RMS\n",
      r.direction.x(), r.direction.y(), r.direction.z(),
      r.direction_from_crests ? "from the crests' points"
                              : "assumed (the points do not spread along the crests)",
      "");
  for (const GaugeReport::CrestLine& l : r.crests)
    out +=
        fmt::format("  {:5}  {:6}  {}  {:.4f}\n", l.index, l.points.size(), measure_point(l.point), l.rms_mm);
  if (!r.unassigned.empty()) out += fmt::format("Not on any crest, left out ({}):\n", r.unassigned.size());
  for (const GaugeReport::Unassigned& u : r.unassigned)
    out += fmt::format("  {}  {}: {}\n", u.point.id, measure_point(u.point.base), u.reason);
  return out;
}

std::string measure_table4_text(const GaugeReport& r) {
  std::string out =
      fmt::format("Table 4 ({} rounds)  crests  nominal mm  measured mm  RMSE mm\n", r.rounds.size());
  for (const GaugeReport::Distance& d : r.table4)
    out += d.rounds.empty()
               ? fmt::format("  {:18}  {:>6}  {:10.3f}  not measured (no round has both crests)\n", d.name,
                             fmt::format("{}-{}", d.from, d.to), d.nominal_mm)
               : fmt::format("  {:18}  {:>6}  {:10.3f}  {:11.4f}  {:7.4f}\n", d.name,
                             fmt::format("{}-{}", d.from, d.to), d.nominal_mm, d.measured_mm, d.rmse_mm);
  const GaugeReport::Spacing* worst = nullptr;
  for (const GaugeReport::Spacing& s : r.spacings)
    if (!worst || std::abs(s.measured_mm - s.nominal_mm) > std::abs(worst->measured_mm - worst->nominal_mm))
      worst = &s;
  if (worst)
    out += fmt::format(
        "Spacings of {} crest pairs: RMSE {:.4f} mm (largest error {:+.4f} mm, crests {}-{})\n",
        r.spacings.size(), r.rmse_mm, worst->measured_mm - worst->nominal_mm, worst->from, worst->to);
  return out;
}

// Per capture, what became of it: the document's "captures" (beside handeye-measure/1's own fields).
nlohmann::json measure_captures_json(const LoadedDataset& ds, const GaugeDatasetMeasurement& m) {
  nlohmann::json out = nlohmann::json::array();
  for (size_t i = 0; i < m.captures.size(); ++i) {
    const CrestMeasurement& c = m.captures[i];
    nlohmann::json entry = {{"id", ds.index.captures[i].id},       {"used", c.accepted()},
                            {"rejection", to_string(c.rejection)}, {"reason", c.reason},
                            {"profile_points", c.profile.size()},  {"crests_in_profile", c.crests.size()}};
    entry["crest_sensor"] = c.accepted()
                                ? nlohmann::json::array({c.p_sensor.x(), c.p_sensor.y(), c.p_sensor.z()})
                                : nlohmann::json();
    out.push_back(std::move(entry));
  }
  return out;
}

Result<void> measure_write_ply(const MeasureArgs& args, const LoadedDataset& ds,
                               const GaugeDatasetMeasurement& m) {
  std::vector<std::string> ids;
  for (const DatasetCapture& c : ds.index.captures) ids.push_back(c.id);
  auto bytes = ply_file(m.cloud, ids, args.ascii ? PlyEncoding::ascii : PlyEncoding::binary_little_endian);
  if (!bytes) return std::unexpected(bytes.error());
  return write_file_atomic(args.ply, *bytes);
}

int run_measure(const MeasureArgs& args) {
  auto fail_with = [](const Error& e) {
    fmt::print(stderr, "handeye measure: error: {}\n", e.message);
    return 1;
  };
  auto result_text = read_text_file(args.result);
  auto X =
      result_text ? parse_T_flange_sensor(*result_text, args.result) : std::unexpected(result_text.error());
  if (!X) return fail_with(X.error());
  auto dataset = load_dataset(args.dir, args.robot);
  if (!dataset) return fail_with(dataset.error());
  if (dataset->index.kind() != TargetKind::sawtooth)
    return fail_with(
        {ErrorKind::invalid,
         fmt::format("{}: the target is a {}, not a sawtooth gauge: handeye measure needs target "
                     "kind \"sawtooth\" (DESIGN.md 10)",
                     (dataset->dir / "dataset.json").string(), to_string(dataset->index.kind()))});
  const bool show = !args.quiet && ::isatty(::fileno(stderr));
  auto measured = measure_gauge_dataset(*dataset, SawtoothOptions{}, *X, [show](int i, int n) {
    if (show) fmt::print(stderr, "\rhandeye measure: image pipeline {}/{}", i, n);
  });
  if (show) fmt::print(stderr, "\n");
  if (!measured) return fail_with(measured.error());
  if (!args.ply.empty())
    if (auto ok = measure_write_ply(args, *dataset, *measured); !ok) return fail_with(ok.error());
  if (!args.quiet) fmt::print("{}", measure_captures_text(*dataset, *measured));
  auto report = measure_gauge(measured->observations, *dataset->index.sawtooth);
  if (!report) return fail_with(report.error());
  if (!args.json.empty()) {
    nlohmann::json doc = measure_json(*report);
    doc["dataset"] = args.dir;
    doc["result"] = args.result;
    doc["captures"] = measure_captures_json(*dataset, *measured);
    if (auto ok = write_file_atomic(args.json, doc.dump(2) + "\n"); !ok) return fail_with(ok.error());
  }
  if (!args.quiet) fmt::print("{}{}", measure_lines_text(*report), measure_table4_text(*report));
  return 0;
}

}  // namespace

void add_measure_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<MeasureArgs>();
  CLI::App* cmd = app.add_subcommand(
      "measure", "Measure the sawtooth gauge with a hand-eye result (crest spacings, the paper's Table 4)");
  cmd->add_option("DIR", args->dir, "Dataset directory of poses on the sawtooth gauge")->required();
  cmd->add_option("--result", args->result, "The result to measure with (result JSON with T_flange_sensor)")
      ->required();
  cmd->add_option("--robot", args->robot,
                  "Flange poses from this robot model (handeye robot-calib's) and each capture's joints");
  cmd->add_option("--json", args->json, "Write the measurement (handeye-measure/1) to this file");
  cmd->add_option("--ply", args->ply, "Write every profile point in the base frame to this PLY file");
  cmd->add_flag("--ascii", args->ascii, "Write the PLY file as text (default binary little-endian)");
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing but errors");
  cmd->callback(
      [args, exit_code] { *exit_code = run_guarded("measure", [&] { return run_measure(*args); }); });
}

}  // namespace handeye::cli
