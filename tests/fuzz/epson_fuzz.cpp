// What an Epson controller sends back, on both channels: a Remote Ethernet $GetStatus reply's fields, and
// the pose server's POSE reply (whole, and after "POSE "). A pose that parses is finite and maps to a
// rigid motion; joints that parse are finite.

#include <cmath>

#include "core/epson_pose.hpp"
#include "drivers/epson/epson_robot.hpp"
#include "tests/fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using handeye::fuzz::check;
  const std::string_view text = handeye::fuzz::text(data, size);
  (void)handeye::parse_epson_status(text);
  if (const auto pose = handeye::parse_epson_pose(text)) {
    const Eigen::Isometry3d T = pose->to_isometry();
    check(T.matrix().allFinite(), "a parsed pose maps to a finite transform");
    const Eigen::Isometry3d back = handeye::EpsonPose::from_isometry(T).to_isometry();
    check((back.matrix() - T.matrix()).cwiseAbs().maxCoeff() < 1e-6 * (1.0 + T.translation().norm()),
          "from_isometry(to_isometry(p)) is the same motion");
  }
  if (const auto reading = handeye::parse_pose_reply(text); reading && reading->joints)
    for (const double q : *reading->joints) check(std::isfinite(q), "a parsed joint angle is finite");
  return 0;
}
