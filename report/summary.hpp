#pragma once
// The summary of `handeye report` over many calibrations (say one per noise seed): per method (and, where
// some calibration was made through a robot run's corrected model, per method + robot calib: the groups of
// report/model.hpp), each quantity's mean, standard deviation and range over its calibrations beside the
// paper's figure, then verdicts per quantity: which method is better on average, and whether by more than
// the spread; with corrected calibrations also the methods compared through the corrected model, and each
// method with against without it.

#include <array>
#include <string>
#include <vector>

#include "report/model.hpp"
#include "report/tables.hpp"

namespace handeye::report {

struct Stats {
  int n = 0;
  double mean = kNotGiven, sd = kNotGiven, min = kNotGiven, max = kNotGiven;  // sd: n - 1, NaN for n < 2
};

// One row of the summary. Every quantity is an error or a scatter: lower is better.
struct Quantity {
  struct Value {
    int calibration;  // index into Report::calibrations
    double value;
  };
  std::string name;  // with its unit: "Table 3 K, on the circle (mm)"
  std::string unit;
  std::array<std::vector<Value>, kGroups> values;     // per group (Calibration::group()): one per calibration
  std::array<double, 2> paper{kNotGiven, kNotGiven};  // per method (planar target, sphere)

  Stats stats(int group) const;
  Stats stats(Method m) const { return stats(static_cast<int>(m)); }
};

// Whether the summary leads the report: some group has more than one calibration.
bool wants_summary(const Report& report);
// The groups the summary shows: both methods, then both + robot calib when some calibration is corrected.
std::vector<int> summary_groups(const Report& report);
// The quantities some calibration has, in the summary's order. A calibration with several verifications
// of one target (or several measurements) counts once, with their mean.
std::vector<Quantity> summary_quantities(const Report& report);
Table summary_table(const Report& report, const std::vector<Quantity>& quantities);
// "Table 3 K, on the circle (mm): planar target better on average, ...; the difference ... exceeds the
// spread (pooled sd ...)": the pooled standard deviation of the two methods' calibrations.
std::string verdict(const Quantity& q);
// verdict(q), then, where the quantity has corrected calibrations, "..., planar target + robot calib
// against sphere + robot calib: ..." and each method with against without the robot calibration.
std::vector<std::string> verdicts(const Quantity& q);
// The colour of a group in the summary's table and plots.
std::string_view group_colour(int group);
inline std::string_view method_colour(Method m) {
  return group_colour(static_cast<int>(m));
}

}  // namespace handeye::report
