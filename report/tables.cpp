#include "report/tables.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace handeye::report {
namespace {

// Between columns, and wider before a column group (a calibration's in Tables 3 and 4).
size_t table_gap(const Table& t, size_t column) {
  return column < t.group_start.size() && t.group_start[column] ? 4 : 2;
}

// Characters on screen: UTF-8 continuation bytes take no column ("µ", "−").
size_t table_width(std::string_view s) {
  return static_cast<size_t>(std::count_if(s.begin(), s.end(), [](char c) { return (c & 0xC0) != 0x80; }));
}

std::string table_pad(std::string_view s, size_t width, bool left) {
  const std::string fill(width > table_width(s) ? width - table_width(s) : 0, ' ');
  return left ? std::string(s) + fill : fill + std::string(s);
}

std::string table_count(int n) {
  return n > 0 ? std::to_string(n) : "-";
}

// A verification's or measurement's name in a column heading: its run, or its directory offline.
std::string table_source(const std::string& run, const std::filesystem::path& dir) {
  return run.empty() ? dir.filename().string() : run;
}

std::string table_accepted(const std::optional<bool>& accepted) {
  return accepted ? (*accepted ? "yes" : "no") : "n/a (offline)";
}

std::vector<size_t> table_widths(const Table& t) {
  std::vector<size_t> w(t.left_aligned.size(), 0);
  for (const auto& row : t.rows)
    for (size_t c = 0; c < row.size() && c < w.size(); ++c) w[c] = std::max(w[c], table_width(row[c].text));
  for (const auto& row : t.header) {
    size_t c = 0;
    for (const Cell& cell : row) {
      const size_t span = static_cast<size_t>(cell.span), last = std::min(c + span, w.size()) - 1;
      size_t have = 0;
      for (size_t k = c; k <= last; ++k) have += w[k] + (k > c ? table_gap(t, k) : 0);
      // A heading wider than its columns widens them alike, so that they stay evenly spaced beneath it.
      for (size_t k = c, extra = table_width(cell.text) > have ? table_width(cell.text) - have : 0; extra > 0;
           k = k == last ? c : k + 1, --extra)
        ++w[k];
      c += span;
    }
  }
  return w;
}

std::string table_line(const Table& t, const std::vector<Cell>& row, const std::vector<size_t>& w) {
  const std::vector<bool>& left = t.left_aligned;
  std::string line = " ";
  size_t c = 0;
  for (const Cell& cell : row) {
    const size_t span = static_cast<size_t>(cell.span);
    size_t width = 0;
    for (size_t k = c; k < c + span && k < w.size(); ++k) width += w[k] + (k > c ? table_gap(t, k) : 0);
    line += std::string(table_gap(t, c), ' ') +
            table_pad(cell.text, width, span > 1 || left[std::min(c, left.size() - 1)]);
    c += span;
  }
  while (!line.empty() && line.back() == ' ') line.pop_back();
  return line + "\n";
}

std::vector<Cell> table_row(std::string label, const std::vector<std::string>& values) {
  std::vector<Cell> row{{std::move(label)}};
  for (const std::string& v : values) row.push_back({v});
  return row;
}

void table3_add_column(const Report& report, const Verification& v, std::vector<std::vector<Cell>>& rows) {
  const PaperTable3 paper = paper_table3(report.calibrations[v.calibration].method);
  const std::vector<std::pair<std::string, std::string>> values = {
      {std::to_string(v.points.size()), std::to_string(paper.n)},
      {format_mm(v.K_mm), format_mm(paper.K_mm)},
      {format_mm(v.std_mm.x()), format_mm(paper.std_mm.x())},
      {format_mm(v.std_mm.y()), format_mm(paper.std_mm.y())},
      {format_mm(v.std_mm.z()), format_mm(paper.std_mm.z())},
      {format_mm(v.mean_base.x()), format_mm(paper.mean_mm.x())},
      {format_mm(v.mean_base.y()), format_mm(paper.mean_mm.y())},
      {format_mm(v.mean_base.z()), format_mm(paper.mean_mm.z())},
      {format_mm(v.max_deviation_mm), format_mm(paper.max_deviation_mm)},
      {format_mm(mean_error_mm(report, v)), "-"}};
  for (size_t r = 0; r < rows.size(); ++r) {
    rows[r].push_back({values[r].first});
    rows[r].push_back({values[r].second, 1, "", true});
  }
}

void table4_add_column(const Report& report, const Measurement& m, std::vector<std::vector<Cell>>& rows) {
  const std::array<GaugeDistance, 3> paper = paper_table4(report.calibrations[m.calibration].method);
  for (size_t i = 0; i < 3; ++i) {
    const GaugeDistance& d = m.table4[i];
    for (std::string v :
         {format_mm(d.nominal_mm), format_mm(d.measured_mm), format_mm(d.rmse_mm), table_count(d.rounds)})
      rows[i].push_back({std::move(v)});
    rows[i].push_back({format_mm(paper[i].measured_mm), 1, "", true});
    rows[i].push_back({format_mm(paper[i].rmse_mm), 1, "", true});
  }
  for (std::string v : {std::string(), std::string(), format_mm(m.rmse_mm),
                        table_count(static_cast<int>(m.spacings.size())), std::string("-"), std::string()})
    rows[3].push_back({std::move(v)});
}

}  // namespace

std::string_view series_colour(int calibration) {
  static constexpr std::string_view kPalette[] = {"#0072b2", "#d55e00", "#009e73",
                                                  "#cc79a7", "#e69f00", "#56b4e9"};
  return kPalette[static_cast<size_t>(calibration) % std::size(kPalette)];
}

std::string calibration_label(const Report& report, int calibration) {
  return fmt::format("[{}] {}", calibration + 1, group_name(report.calibrations[calibration].group()));
}

std::string format_mm(double v) {
  return std::isfinite(v) ? fmt::format("{:.4f}", v) : "-";
}

std::string Table::text() const {
  std::string out = title + "\n";
  if (!rows.empty()) {
    const std::vector<size_t> w = table_widths(*this);
    for (const auto& row : header) out += table_line(*this, row, w);
    for (const auto& row : rows) out += table_line(*this, row, w);
  }
  for (const std::string& note : notes) out += "  " + note + "\n";
  return out;
}

Table calibrations_table(const Report& report) {
  Table t;
  t.title = "Calibrations (K: eq. 16 over the captures used; RMS of the residuals; mm)";
  const bool truth = report.truth.has_value();
  const bool stated = std::any_of(report.calibrations.begin(), report.calibrations.end(), [](const auto& c) {
    return c.std_translation_mm.allFinite() || c.std_rotation_deg.allFinite();
  });
  t.header = {
      table_row("", {"target", "run", "method", "K", "RMS", "captures used", "accepted", "directory"})};
  t.left_aligned = {true, true, true, true, false, false, false, true, true};
  // Optional columns, inserted after RMS: the stated uncertainty, then (with the truth) the X error.
  if (stated) {
    t.header[0].insert(t.header[0].begin() + 6, {{"|std| (mm)"}, {"|std| (deg)"}});
    t.left_aligned.insert(t.left_aligned.begin() + 6, {false, false});
    t.notes.push_back("|std|: the norm of result.json's std of the translation and of the rotation");
  }
  const size_t error_at = stated ? 8 : 6;
  if (truth) {
    t.title += "; X against the truth";
    t.header[0].insert(t.header[0].begin() + static_cast<long>(error_at),
                       {{"X error (mm)"}, {"X error (deg)"}});
    t.left_aligned.insert(t.left_aligned.begin() + static_cast<long>(error_at), {false, false});
    t.notes.push_back("X error: |t - t_true| and the angle of R R_true^T, against the truth given (--truth)");
    if (stated) t.notes.push_back("*: the X error exceeds twice the stated |std|");
  }
  for (size_t i = 0; i < report.calibrations.size(); ++i) {
    const Calibration& c = report.calibrations[i];
    const int index = static_cast<int>(i);
    std::string used = fmt::format("{} of {}", c.used_count(), c.captures.size());
    if (c.captures_recorded > static_cast<int>(c.captures.size()))
      used += fmt::format(" ({} recorded)", c.captures_recorded);
    std::vector<Cell> row = table_row(
        fmt::format("[{}]", i + 1), {group_name(c.group()), c.run.empty() ? "offline" : c.run,
                                     c.solve_method.empty() ? "-" : c.solve_method, format_mm(c.K_mm),
                                     format_mm(c.rms_mm), used, table_accepted(c.accepted), c.dir.string()});
    if (stated)
      row.insert(row.begin() + 6,
                 {{format_mm(c.std_translation_mm.norm())}, {format_mm(c.std_rotation_deg.norm())}});
    if (truth) {
      const XError e = x_error(report, c);
      const Coverage cover = coverage(report, c);
      auto mark = [](const std::optional<bool>& within) { return within == false ? "*" : ""; };
      row.insert(row.begin() + static_cast<long>(error_at),
                 {{format_mm(e.translation_mm) + mark(cover.translation)},
                  {format_mm(e.rotation_deg) + mark(cover.rotation)}});
    }
    row[0].colour = series_colour(index);
    t.rows.push_back(std::move(row));
    if (c.accepted == false)
      t.notes.push_back(fmt::format(
          "[{}] not accepted: {}", i + 1,
          c.validation.empty() ? "no reason given" : fmt::format("{}", fmt::join(c.validation, "; "))));
    for (const std::string& w : c.warnings) t.notes.push_back(fmt::format("[{}] warning: {}", i + 1, w));
    if (c.robot_corrected)
      t.notes.push_back(fmt::format(
          "[{}] through robot run {}'s corrected model: X relative to its flange, so no X error against the "
          "true flange",
          i + 1, c.robot_run.empty() ? "(unnamed)" : c.robot_run));
  }
  return t;
}

Table robot_runs_table(const Report& report) {
  Table t;
  t.title =
      "Robot calibrations (reprojection RMS of the chessboard views through the corrected and the "
      "nominal model, px)";
  t.header = {
      table_row("", {"run", "RMS corrected", "RMS nominal", "identified", "views", "accepted", "directory"})};
  t.left_aligned = {true, true, false, false, false, false, true, true};
  for (size_t i = 0; i < report.robot_runs.size(); ++i) {
    const RobotRun& r = report.robot_runs[i];
    t.rows.push_back(table_row(
        fmt::format("R{}", i + 1),
        {r.run.empty() ? "offline" : r.run, format_mm(r.rms_px), format_mm(r.rms_px_nominal),
         table_count(r.identified), table_count(r.views), table_accepted(r.accepted), r.dir.string()}));
  }
  if (t.rows.empty()) t.notes.push_back("no robot run (handeye-robot-calib/1) among the directories given");
  return t;
}

Table timing_table(const Report& report) {
  Table t;
  t.title = "Where the time went (per capture, ms, and its share; retakes included)";
  t.header = {table_row("", {"run", "captures", "move", "settle", "laser", "grab", "measure", "write",
                             "per capture", "in all (s)"})};
  t.left_aligned = {true, true, false, false, false, false, false, false, false, false, false};
  for (const RunTiming& r : report.timings) {
    const CaptureTiming& s = r.sum;
    const double total = s.total();
    const auto part = [&](double ms) {
      return fmt::format("{:.0f} ({:.0f} %)", ms / r.captures, total > 0.0 ? 100.0 * ms / total : 0.0);
    };
    t.rows.push_back(table_row(
        "", {r.run.empty() ? r.dir.filename().string() : r.run, table_count(r.captures), part(s.move),
             part(s.settle), part(s.laser), part(s.grab), part(s.measure), part(s.write),
             fmt::format("{:.0f}", total / r.captures), fmt::format("{:.1f}", total / 1000.0)}));
  }
  t.notes.push_back(
      "move: the robot's moves and flange readings; laser: its switching and settling; grab: the camera's "
      "two frames; measure: the image pipeline; write: the two images to disk");
  return t;
}

Table table3(const Report& report) {
  Table t;
  t.title = "Table 3: repeatability: one fixed point measured from new poses, in the base frame (mm)";
  if (report.verifications.empty()) {
    t.notes.push_back("no verification (handeye-verify/1) among the directories given");
    return t;
  }
  std::vector<Cell> names{{""}}, sides{{""}};
  t.left_aligned = {true};
  t.group_start = {false};
  std::vector<std::vector<Cell>> rows;
  for (const char* label :
       {"n", "K (eq. 16)", "std x", "std y", "std z", "mean x", "mean y", "mean z", "largest deviation"})
    rows.push_back({{label}});
  if (report.truth) rows.push_back({{"mean's error (truth)"}});
  for (const Verification& v : report.verifications) {
    const std::string on = v.target ? fmt::format(", on the {}", target_name(*v.target)) : "";
    names.push_back(
        {fmt::format("{}: {}{}", calibration_label(report, v.calibration), table_source(v.run, v.dir), on), 2,
         std::string(series_colour(v.calibration))});
    sides.push_back({"ours"});
    sides.push_back({"paper", 1, "", true});
    t.left_aligned.insert(t.left_aligned.end(), {false, false});
    t.group_start.insert(t.group_start.end(), {true, false});
    table3_add_column(report, v, rows);
  }
  t.header = {names, sides};
  t.rows = std::move(rows);
  t.notes.push_back(
      "std: per axis, n - 1; K = sqrt(sum |P_i - mean|^2 / (n - 1)); largest deviation: the largest |P_i - "
      "mean|");
  t.notes.push_back(
      "paper: Wu et al. 2023, Table 3, 16 poses; K as printed there (its \"standard deviation\"), the other "
      "figures computed from its rows");
  if (report.truth)
    t.notes.push_back(
        "mean's error: |mean - the true centre of the target verified on| (the truth's fixed_points_base[0] "
        "for the circle, T_base_sphere for the sphere)");
  return t;
}

Table table4(const Report& report) {
  Table t;
  t.title = "Table 4: sawtooth gauge: distances between crests (mm)";
  if (report.measurements.empty()) {
    t.notes.push_back("no sawtooth measurement (handeye-measure/1) among the directories given");
    return t;
  }
  std::vector<Cell> names{{""}}, sides{{""}}, columns{{""}};
  t.left_aligned = {true};
  t.group_start = {false};
  std::vector<std::vector<Cell>> rows = {{{"EF"}}, {{"CD"}}, {{"AB"}}, {{"all spacings"}}};
  for (const Measurement& m : report.measurements) {
    names.push_back(
        {fmt::format("{}: {}", calibration_label(report, m.calibration), table_source(m.run, m.dir)), 6,
         std::string(series_colour(m.calibration))});
    sides.push_back({"ours", 4});
    sides.push_back({"paper", 2, "", true});
    for (const char* c : {"nominal", "measured", "RMSE", "n"}) columns.push_back({c});
    for (const char* c : {"measured", "RMSE"}) columns.push_back({c, 1, "", true});
    t.left_aligned.insert(t.left_aligned.end(), 6, false);
    t.group_start.insert(t.group_start.end(), {true, false, false, false, false, false});
    table4_add_column(report, m, rows);
    if (!m.missing.empty())
      t.notes.push_back(fmt::format("{}: {}/result.json has no {}", calibration_label(report, m.calibration),
                                    m.dir.string(), fmt::join(m.missing, ", ")));
  }
  t.header = {names, sides, columns};
  t.rows = std::move(rows);
  t.notes.push_back(
      "measured: the mean over the rounds (n); RMSE against the nominal; all spacings: the document's "
      "rmse_mm "
      "over its n spacings");
  t.notes.push_back("paper: Wu et al. 2023, Table 4, 16 rounds, truth 20, 80 and 180 mm");
  return t;
}

}  // namespace handeye::report
