#include "proto/modbus_map.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <span>
#include <vector>

namespace handeye::proto::modbus {
namespace {

// Rounded to the nearest unit, clamped to int32 (no real value comes near; a NaN is 0).
std::int32_t fixed(double value, double units_per_one) {
  const double v = std::round(value * units_per_one);
  if (!std::isfinite(v)) return 0;
  return static_cast<std::int32_t>(std::clamp(v, double(std::numeric_limits<std::int32_t>::min()),
                                              double(std::numeric_limits<std::int32_t>::max())));
}

void put_int32(Registers& r, int at, std::int32_t value) {
  const auto u = static_cast<std::uint32_t>(value);
  r[at] = static_cast<std::uint16_t>(u >> 16);
  r[at + 1] = static_cast<std::uint16_t>(u & 0xffff);
}

// Register 21 as the name of one of `targets` (kTaughtTargets' names, in its order).
std::expected<std::string, ProtoError> target_name(std::string_view command, std::uint16_t target,
                                                   std::span<const std::string_view> targets) {
  if (target < kTaughtTargets.size() && std::ranges::find(targets, kTaughtTargets[target]) != targets.end())
    return std::string(kTaughtTargets[target]);
  std::vector<std::string> known;
  for (const std::string_view t : targets)
    known.push_back(fmt::format("{} {}", std::ranges::find(kTaughtTargets, t) - kTaughtTargets.begin(), t));
  return std::unexpected(ProtoError{Code::bad_request, fmt::format("register 21 (target) = {}: {} takes {}",
                                                                   target, command, fmt::join(known, ", "))});
}

}  // namespace

std::int32_t int32_at(const Registers& r, int at) {
  return static_cast<std::int32_t>((std::uint32_t(r[at]) << 16) | r[at + 1]);
}

Registers encode(const Snapshot& s) {
  Registers r{};
  r[kState] = static_cast<std::uint16_t>(s.state);
  r[kProgressDone] = static_cast<std::uint16_t>(std::clamp(s.progress_done, 0, 65535));
  r[kProgressTotal] = static_cast<std::uint16_t>(std::clamp(s.progress_total, 0, 65535));
  r[kErrorCode] = static_cast<std::uint16_t>(std::clamp(s.error_code, 0, 65535));
  if (s.K_mm) put_int32(r, kK, fixed(*s.K_mm, 1000.0));
  if (s.tool)
    for (int i = 0; i < 6; ++i) put_int32(r, kTool + 2 * i, fixed((*s.tool)[i], 1000.0));  // um, mdeg
  r[kResultCounter] = s.result_counter;
  return r;
}

std::expected<std::optional<Request>, ProtoError> command_request(std::uint16_t command,
                                                                  std::uint16_t target) {
  const auto on_target = [&]<typename Command>(Command, std::span<const std::string_view> targets)
      -> std::expected<std::optional<Request>, ProtoError> {
    auto name = target_name(Command::kName, target, targets);
    if (!name) return std::unexpected(name.error());
    Command c;
    c.target = std::move(*name);
    return Request{std::move(c)};
  };
  switch (static_cast<Command>(command)) {
    case Command::none:
      return std::nullopt;
    case Command::calib_start:
      return Request{CalibStart{}};
    case Command::calib_abort:
      return Request{CalibAbort{}};
    case Command::laser_on:
      return Request{Laser{true}};
    case Command::laser_off:
      return Request{Laser{false}};
    case Command::sensor_start:
      return Request{SensorStart{}};
    case Command::verify_start:
      return on_target(VerifyStart{}, kVerifyTargets);
    case Command::robot_start:
      return Request{RobotStart{}};
    case Command::teach:
      return on_target(Teach{}, kTaughtTargets);
  }
  return std::unexpected(
      ProtoError{Code::bad_request, fmt::format("command {}: not in the register map", command)});
}

}  // namespace handeye::proto::modbus
