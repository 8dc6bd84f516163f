// The points CSV (handeye solve's input): whatever parses has captures with finite numbers and targets in
// range, as the solver expects of them.

#include <cmath>

#include "calib/points_csv.hpp"
#include "tests/fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using handeye::fuzz::check;
  const auto observations = handeye::parse_points_csv(handeye::fuzz::text(data, size), "fuzz.csv");
  if (!observations) return 0;
  check(!observations->empty(), "a parsed CSV has captures");
  for (const handeye::Observation& o : *observations) {
    check(!o.id.empty(), "every capture has an id");
    check(o.p_sensor.allFinite() && std::isfinite(o.pose.x_mm) && std::isfinite(o.pose.w_deg),
          "every number is finite");
    check(o.target >= 0 && o.target < 100, "targets are in range");
  }
  return 0;
}
