#pragma once
// The summary of `handeye report` over many calibrations (say one per noise seed): per method, each
// quantity's mean, standard deviation and range over its calibrations beside the paper's figure, then one
// verdict per quantity: which method is better on average, and whether by more than the spread.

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
  std::array<std::vector<Value>, 2> values;  // per method (planar target, sphere): one per calibration
  std::array<double, 2> paper{kNotGiven, kNotGiven};

  Stats stats(Method m) const;
};

// Whether the summary leads the report: some method has more than one calibration.
bool wants_summary(const Report& report);
// The quantities some calibration has, in the summary's order. A calibration with several verifications
// of one target (or several measurements) counts once, with their mean.
std::vector<Quantity> summary_quantities(const Report& report);
Table summary_table(const Report& report, const std::vector<Quantity>& quantities);
// "Table 3 K, on the circle (mm): planar target better on average, ...; the difference ... exceeds the
// spread (pooled sd ...)": the pooled standard deviation of the two methods' calibrations.
std::string verdict(const Quantity& q);
// The colour of a method in the summary's table and plots.
std::string_view method_colour(Method m);

}  // namespace handeye::report
