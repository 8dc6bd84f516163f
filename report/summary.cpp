#include "report/summary.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace handeye::report {
namespace {

constexpr std::array<Method, 2> kMethods{Method::planar, Method::sphere};

size_t summary_index(Method m) {
  return static_cast<size_t>(m);
}

std::array<int, 2> summary_counts(const Report& report) {
  std::array<int, 2> n{0, 0};
  for (const Calibration& c : report.calibrations) ++n[summary_index(c.method)];
  return n;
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
  if (report.truth) notes.push_back("X error and mean's error: against the truth given (--truth)");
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

Stats Quantity::stats(Method m) const {
  const std::vector<Value>& v = values[summary_index(m)];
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

std::string_view method_colour(Method m) {
  return series_colour(static_cast<int>(summary_index(m)));
}

bool wants_summary(const Report& report) {
  const std::array<int, 2> n = summary_counts(report);
  return std::max(n[0], n[1]) > 1;
}

std::vector<Quantity> summary_quantities(const Report& r) {
  std::vector<Quantity> out;
  auto add = [&](std::string_view name, std::string_view unit, std::array<double, 2> paper, auto of) {
    Quantity q{fmt::format("{} ({})", name, unit), std::string(unit), {}, paper};
    for (size_t c = 0; c < r.calibrations.size(); ++c)
      if (const double v = of(static_cast<int>(c)); std::isfinite(v))
        q.values[summary_index(r.calibrations[c].method)].push_back({static_cast<int>(c), v});
    if (!q.values[0].empty() || !q.values[1].empty()) out.push_back(std::move(q));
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
  const std::array<int, 2> count = summary_counts(report);
  Table t;
  t.title = fmt::format("Summary over {} calibrations (mean, standard deviation and range)",
                        report.calibrations.size());
  std::vector<Cell> names{{""}}, columns{{""}};
  t.left_aligned = {true};
  t.group_start = {false};
  for (Method m : kMethods) {
    names.push_back({fmt::format("{}: {} calibrations", method_name(m), count[summary_index(m)]), 5,
                     std::string(method_colour(m))});
    for (const char* c : {"n", "mean", "sd", "min..max"}) columns.push_back({c});
    columns.push_back({"paper", 1, "", true});
    t.left_aligned.insert(t.left_aligned.end(), 5, false);
    t.group_start.insert(t.group_start.end(), {true, false, false, false, false});
  }
  t.header = {names, columns};
  for (const Quantity& q : quantities) {
    std::vector<Cell> row{{q.name}};
    for (Method m : kMethods) {
      const Stats s = q.stats(m);
      for (std::string v :
           {s.n > 0 ? std::to_string(s.n) : "-", format_mm(s.mean), format_mm(s.sd), summary_range(s)})
        row.push_back({std::move(v)});
      row.push_back({format_mm(q.paper[summary_index(m)]), 1, "", true});
    }
    t.rows.push_back(std::move(row));
  }
  t.notes = summary_notes(report, quantities);
  return t;
}

std::string verdict(const Quantity& q) {
  const Stats p = q.stats(Method::planar), s = q.stats(Method::sphere);
  std::string out = q.name + ": ";
  if (p.n == 0 || s.n == 0)
    return out + fmt::format("only the {}'s calibrations have it",
                             method_name(p.n > 0 ? Method::planar : Method::sphere));
  if (p.mean == s.mean) {
    out += fmt::format("the methods alike on average, {} {}", format_mm(p.mean), q.unit);
  } else {
    const Method better = p.mean < s.mean ? Method::planar : Method::sphere;
    const double low = std::min(p.mean, s.mean), high = std::max(p.mean, s.mean);
    out += fmt::format("{} better on average, {} against {} {}", method_name(better), format_mm(low),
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
  }
  if (std::isfinite(q.paper[0]) && std::isfinite(q.paper[1]))
    out +=
        fmt::format(" (the paper: {} better, {} against {})",
                    method_name(q.paper[0] <= q.paper[1] ? Method::planar : Method::sphere),
                    format_mm(std::min(q.paper[0], q.paper[1])), format_mm(std::max(q.paper[0], q.paper[1])));
  return out;
}

}  // namespace handeye::report
