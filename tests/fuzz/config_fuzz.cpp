// The TOML configuration through io/config_file, read as handeyed reads it: every kind of getter on keys
// of the shipped handeyed.toml, then finish(). A value that is read is in the range asked for.

#include <cmath>

#include "io/config_file.hpp"
#include "tests/fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using handeye::fuzz::check;
  auto config = handeye::ConfigFile::parse(handeye::fuzz::text(data, size), "handeyed.toml");
  if (!config) return 0;
  handeye::ConfigFile& f = *config;
  (void)f.has("daemon");
  (void)f.string("daemon.listen", "127.0.0.1");
  const int port = f.integer("daemon.port", 5020, 1, 65535);
  check(port >= 1 && port <= 65535, "integer() within its range");
  (void)f.choice("daemon.line_end", "any", {"any", "lf", "cr"});
  (void)f.strings("daemon.allow", "addresses");
  (void)f.boolean("robot.no_motion", false);
  (void)f.terminator("robot.terminator", "\r\n");
  const auto keepalive = f.seconds("robot.keepalive_s", std::chrono::milliseconds(20000), 3600);
  check(keepalive.count() >= 0 && keepalive.count() <= 3600 * 1000, "seconds() within its range");
  const double exposure = f.number("camera.exposure_us", 5000, 1, 1e7);
  check(exposure >= 1 && exposure <= 1e7, "number() within its range");
  if (const auto pose = f.pose("target.taught_pose"))
    check(std::isfinite(pose->x_mm) && std::isfinite(pose->w_deg), "pose() is finite");
  if (const auto xs = f.numbers("plan.offsets_mm", 3, "offsets"))
    for (const double x : *xs) check(std::isfinite(x), "numbers() are finite");
  f.reject("laser.address", "a cross-field check");
  check(!f.finish().has_value(), "a rejected key makes finish() fail");
  return 0;
}
