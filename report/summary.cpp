#include "report/summary.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace handeye::report {
namespace {

std::array<int, kGroups> summary_counts(const Report& report) {
  std::array<int, kGroups> n{};
  for (const Calibration& c : report.calibrations) ++n[static_cast<size_t>(c.group())];
  return n;
}

// "planar target 2 of 3": the group's calibrations whose X error is within twice their stated std, in
// translation and in rotation; empty when none has both figures.
std::string summary_coverage(const Report& report, int group) {
  int n = 0, translation = 0, rotation = 0;
  for (const Calibration& c : report.calibrations) {
    const Coverage cover = coverage(report, c);
    if (c.group() != group || !cover.translation || !cover.rotation) continue;
    ++n, translation += *cover.translation, rotation += *cover.rotation;
  }
  return n == 0 ? std::string()
                : fmt::format("{}: translation {} of {}, rotation {} of {}", group_name(group), translation,
                              n, rotation, n);
}

// The mean of pick(item) over the items tied to calibration c that have it; NaN when none has.
template <class Item, class Pick>
double summary_mean_over(const std::vector<Item>& items, int c, Pick pick) {
  double sum = 0.0;
  int n = 0;
  for (const Item& item : items)
    if (const double v = item.calibration == c ? pick(item) : kNotGiven; std::isfinite(v)) sum += v, ++n;
  return n > 0 ? sum / n : kNotGiven;
}

std::string summary_range(const Stats& s) {
  return s.n > 0 ? fmt::format("{}..{}", format_mm(s.min), format_mm(s.max)) : "-";
}

std::vector<std::string> summary_notes(const Report& report, const std::vector<Quantity>& quantities) {
  std::vector<std::string> notes;
  if (quantities.empty()) notes.push_back("no verification, measurement or truth: nothing to summarize");
  notes.push_back(
      "n: the calibrations that have the figure (one with several verifications of a target, or several "
      "measurements, counts once with their mean); sd: n - 1");
  notes.push_back(
      "paper: Wu et al. 2023, one calibration per method: Table 3's K (16 poses), Table 4's RMSE (16 "
      "rounds)");
  if (report.truth) {
    notes.push_back("X error and mean's error: against the truth given (--truth)");
    std::vector<std::string> covered;
    for (int g = 0; g < kGroups; ++g)
      if (std::string c = summary_coverage(report, g); !c.empty()) covered.push_back(std::move(c));
    if (!covered.empty())
      notes.push_back(fmt::format("X error within twice the stated |std| (result.json std): {}",
                                  fmt::join(covered, "; ")));
  }
  const std::array<int, kGroups> count = summary_counts(report);
  if (count[2] + count[3] > 0) {
    notes.push_back(
        "+ robot calib: flange poses through a robot run's corrected model (run.json robot_run); K and the "
        "gauge do not depend on the frames, but its X is relative to the corrected model's flange and its "
        "points to its base, which differ from the true ones by what a robot calibration cannot observe "
        "(the parameters it holds at nominal): no X error or mean's error for it");
  }
  std::vector<std::string> refused, untargeted;
  for (size_t i = 0; i < report.calibrations.size(); ++i)
    if (report.calibrations[i].accepted == false) refused.push_back(fmt::format("[{}]", i + 1));
  for (const Verification& v : report.verifications)
    if (!v.target) untargeted.push_back(v.dir.string());
  if (!refused.empty())
    notes.push_back(
        fmt::format("not accepted, yet counted: {} (--each shows why)", fmt::join(refused, ", ")));
  if (!untargeted.empty())
    notes.push_back(
        fmt::format("left out, naming no target (result.json target, dataset.json target.kind): {}",
                    fmt::join(untargeted, ", ")));
  return notes;
}

}  // namespace

Stats Quantity::stats(int group) const {
  const std::vector<Value>& v = values[static_cast<size_t>(group)];
  Stats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  s.mean = 0.0, s.min = v[0].value, s.max = v[0].value;
  for (const Value& x : v)
    s.mean += x.value / s.n, s.min = std::min(s.min, x.value), s.max = std::max(s.max, x.value);
  if (s.n < 2) return s;
  double sum_sq = 0.0;
  for (const Value& x : v) sum_sq += (x.value - s.mean) * (x.value - s.mean);
  s.sd = std::sqrt(sum_sq / (s.n - 1));
  return s;
}

std::string_view group_colour(int group) {
  return series_colour(group);
}

bool wants_summary(const Report& report) {
  const std::array<int, kGroups> n = summary_counts(report);
  return *std::max_element(n.begin(), n.end()) > 1;
}

std::vector<int> summary_groups(const Report& report) {
  const std::array<int, kGroups> n = summary_counts(report);
  if (n[2] + n[3] == 0) return {0, 1};
  return {0, 1, 2, 3};
}

std::vector<Quantity> summary_quantities(const Report& r) {
  std::vector<Quantity> out;
  auto add = [&](std::string_view name, std::string_view unit, std::array<double, 2> paper, auto of) {
    Quantity q{fmt::format("{} ({})", name, unit), std::string(unit), {}, paper};
    for (size_t c = 0; c < r.calibrations.size(); ++c)
      if (const double v = of(static_cast<int>(c)); std::isfinite(v))
        q.values[static_cast<size_t>(r.calibrations[c].group())].push_back({static_cast<int>(c), v});
    if (std::any_of(q.values.begin(), q.values.end(), [](const auto& v) { return !v.empty(); }))
      out.push_back(std::move(q));
  };
  const std::array<double, 2> none{kNotGiven, kNotGiven};
  add("X error, translation", "mm", none,
      [&](int c) { return x_error(r, r.calibrations[c]).translation_mm; });
  add("X error, rotation", "deg", none, [&](int c) { return x_error(r, r.calibrations[c]).rotation_deg; });
  const std::array<double, 2> paper_K{paper_table3(Method::planar).K_mm, paper_table3(Method::sphere).K_mm};
  for (Target t : {Target::circle, Target::sphere})
    add(fmt::format("Table 3 K, on the {}", target_name(t)), "mm", paper_K, [&](int c) {
      return summary_mean_over(r.verifications, c,
                               [t](const Verification& v) { return v.target == t ? v.K_mm : kNotGiven; });
    });
  for (Target t : {Target::circle, Target::sphere})
    add(fmt::format("mean's error, on the {}", target_name(t)), "mm", none, [&](int c) {
      return summary_mean_over(r.verifications, c, [&](const Verification& v) {
        return v.target == t ? mean_error_mm(r, v) : kNotGiven;
      });
    });
  const std::array<GaugeDistance, 3> planar = paper_table4(Method::planar),
                                     sphere = paper_table4(Method::sphere);
  for (size_t i = 0; i < planar.size(); ++i)
    add(fmt::format("Table 4 {} RMSE", planar[i].name), "mm", {planar[i].rmse_mm, sphere[i].rmse_mm},
        [&](int c) {
          return summary_mean_over(r.measurements, c,
                                   [i](const Measurement& m) { return m.table4[i].rmse_mm; });
        });
  add("all spacings rmse", "mm", none, [&](int c) {
    return summary_mean_over(r.measurements, c, [](const Measurement& m) { return m.rmse_mm; });
  });
  return out;
}

Table summary_table(const Report& report, const std::vector<Quantity>& quantities) {
  const std::array<int, kGroups> count = summary_counts(report);
  const std::vector<int> groups = summary_groups(report);
  Table t;
  t.title = fmt::format("Summary over {} calibrations (mean, standard deviation and range)",
                        report.calibrations.size());
  std::vector<Cell> names{{""}}, columns{{""}};
  t.left_aligned = {true};
  t.group_start = {false};
  for (int g : groups) {
    names.push_back({fmt::format("{}: {} calibrations", group_name(g), count[static_cast<size_t>(g)]), 5,
                     std::string(group_colour(g))});
    for (const char* c : {"n", "mean", "sd", "min..max"}) columns.push_back({c});
    columns.push_back({"paper", 1, "", true});
    t.left_aligned.insert(t.left_aligned.end(), 5, false);
    t.group_start.insert(t.group_start.end(), {true, false, false, false, false});
  }
  t.header = {names, columns};
  for (const Quantity& q : quantities) {
    std::vector<Cell> row{{q.name}};
    for (int g : groups) {
      const Stats s = q.stats(g);
      for (std::string v :
           {s.n > 0 ? std::to_string(s.n) : "-", format_mm(s.mean), format_mm(s.sd), summary_range(s)})
        row.push_back({std::move(v)});
      row.push_back({format_mm(q.paper[static_cast<size_t>(group_method(g))]), 1, "", true});
    }
    t.rows.push_back(std::move(row));
  }
  t.notes = summary_notes(report, quantities);
  return t;
}

namespace {

// "planar target better on average, 0.7 against 1.5 mm; the difference, ..., exceeds the spread (...)":
// group a against group b, both with the quantity.
std::string summary_compare(const Quantity& q, int a, int b) {
  const Stats p = q.stats(a), s = q.stats(b);
  if (p.mean == s.mean) return fmt::format("alike on average, {} {}", format_mm(p.mean), q.unit);
  const int better = p.mean < s.mean ? a : b;
  const double low = std::min(p.mean, s.mean), high = std::max(p.mean, s.mean);
  std::string out = fmt::format("{} better on average, {} against {} {}", group_name(better), format_mm(low),
                                format_mm(high), q.unit);
  auto sum_sq = [](const Stats& x) { return x.n > 1 ? (x.n - 1) * x.sd * x.sd : 0.0; };
  const int dof = p.n + s.n - 2;
  const double pooled = dof > 0 ? std::sqrt((sum_sq(p) + sum_sq(s)) / dof) : kNotGiven;
  const std::string diff = fmt::format("the difference, {} {},", format_mm(high - low), q.unit);
  if (!std::isfinite(pooled))
    out += "; the spread is unknown with one calibration each";
  else if (high - low > pooled)
    out += fmt::format("; {} exceeds the spread (pooled sd {} {}{})", diff, format_mm(pooled), q.unit,
                       pooled > 0 ? fmt::format(", {:.1f} times", (high - low) / pooled) : "");
  else
    out += fmt::format("; {} is within the spread (pooled sd {} {}): no clear difference", diff,
                       format_mm(pooled), q.unit);
  return out;
}

}  // namespace

std::string verdict(const Quantity& q) {
  const Stats p = q.stats(Method::planar), s = q.stats(Method::sphere);
  std::string out = q.name + ": ";
  if (p.n == 0 || s.n == 0)
    return out + fmt::format("only the {}'s calibrations have it",
                             method_name(p.n > 0 ? Method::planar : Method::sphere));
  out += p.mean == s.mean ? fmt::format("the methods alike on average, {} {}", format_mm(p.mean), q.unit)
                          : summary_compare(q, 0, 1);
  if (std::isfinite(q.paper[0]) && std::isfinite(q.paper[1]))
    out +=
        fmt::format(" (the paper: {} better, {} against {})",
                    method_name(q.paper[0] <= q.paper[1] ? Method::planar : Method::sphere),
                    format_mm(std::min(q.paper[0], q.paper[1])), format_mm(std::max(q.paper[0], q.paper[1])));
  return out;
}

std::vector<std::string> verdicts(const Quantity& q) {
  std::vector<std::string> out;
  if (q.stats(0).n + q.stats(1).n > 0) out.push_back(verdict(q));
  // The methods through the corrected model; then each method, with the robot calibration against without.
  for (auto [a, b] : {std::pair{2, 3}, {2, 0}, {3, 1}})
    if (q.stats(a).n > 0 && q.stats(b).n > 0)
      out.push_back(fmt::format("{}, {} against {}: {}", q.name, group_name(a), group_name(b),
                                summary_compare(q, a, b)));
  return out;
}

}  // namespace handeye::report
