// ConfigFile, the TOML reader under handeyed's configuration: what it reports for values no range check
// catches (TOML's nan and inf), with file, line, column and key.

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "io/config_file.hpp"

namespace handeye {
namespace {

// The problems finish() reports for `text`, after `read` asked for its keys.
template <typename Read>
std::string problems(std::string_view text, Read read) {
  auto f = ConfigFile::parse(text, "cell.toml");
  EXPECT_TRUE(f) << f.error().message;
  if (!f) return "";
  read(*f);
  auto ok = f->finish();
  return ok ? "" : ok.error().message;
}

TEST(ConfigFile, ANumberThatIsNotFiniteIsAnErrorNotTheValue) {
  for (const std::string_view value : {"nan", "+inf", "-inf"}) {
    double got = 0.0;
    const std::string message =
        problems(fmt::format("[plan]\nmax_approach_mm = {}\n", value),
                 [&](ConfigFile& f) { got = f.number("plan.max_approach_mm", 250.0, 0.0, 1e6); });
    EXPECT_EQ(got, 250.0) << value;
    EXPECT_EQ(message, fmt::format("cell.toml:2:19: plan.max_approach_mm: expected a finite number, got {}",
                                   value == "nan"    ? "nan"
                                   : value == "+inf" ? "inf"
                                                     : "-inf"));
  }
}

TEST(ConfigFile, ANonFiniteDurationIsAnError) {
  const std::string message = problems("settle_s = nan\n", [](ConfigFile& f) {
    EXPECT_EQ(f.seconds("settle_s", std::chrono::milliseconds(200), 60.0), std::chrono::milliseconds(200));
  });
  EXPECT_EQ(message, "cell.toml:1:12: settle_s: expected a finite number, got nan");
}

TEST(ConfigFile, APoseWithANaNIsAnErrorNamingTheElement) {
  std::optional<EpsonPose> pose = EpsonPose{};
  const std::string message = problems("[target]\npose = [100, 200, nan, 0, 0, 180]\n",
                                       [&](ConfigFile& f) { pose = f.pose("target.pose"); });
  EXPECT_FALSE(pose);
  EXPECT_EQ(message, "cell.toml:2:19: target.pose[2]: expected a finite number, got nan");
}

TEST(ConfigFile, FiniteNumbersAreRead) {
  std::optional<EpsonPose> pose;
  double n = 0.0;
  const std::string message = problems("pose = [1, 2.5, -3, 0, 0, 180]\nn = 1e300\n", [&](ConfigFile& f) {
    pose = f.pose("pose");
    n = f.number("n", 0.0, 0.0, 1e308);
  });
  EXPECT_EQ(message, "");
  ASSERT_TRUE(pose);
  EXPECT_EQ(pose->y_mm, 2.5);
  EXPECT_EQ(pose->w_deg, 180.0);
  EXPECT_EQ(n, 1e300);
}

}  // namespace
}  // namespace handeye
