#include "daemon/taught_poses.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "io/files.hpp"

namespace handeye {
namespace {

using nlohmann::json;

size_t index(TaughtTarget target) {
  return static_cast<size_t>(target);
}

// Six finite numbers, or why `value` is not: `expected` says what they are.
Result<std::array<double, 6>> six_numbers(const json& value, std::string_view expected,
                                          const std::string& where) {
  const auto finite = [](const json& x) { return x.is_number() && std::isfinite(x.get<double>()); };
  std::array<double, 6> v{};
  if (!value.is_array() || value.size() != v.size() || !std::all_of(value.begin(), value.end(), finite))
    return fail(ErrorKind::invalid,
                fmt::format("{}: expected {}, six finite numbers, got {}", where, expected,
                            value.is_primitive() ? value.dump()
                            : value.is_array()   ? fmt::format("an array of {}", value.size())
                                                 : std::string(value.type_name())));
  for (size_t i = 0; i < v.size(); ++i) v[i] = value[i].get<double>();
  return v;
}

// One target's entry of taught.json.
Result<FlangeReading> parse_entry(const json& entry, const std::string& where) {
  if (!entry.is_object() || !entry.contains("pose"))
    return fail(ErrorKind::invalid, fmt::format("{}: expected an object with \"pose\"", where));
  auto pose = six_numbers(entry["pose"], "[X, Y, Z, U, V, W] (mm, deg)", where + ".pose");
  if (!pose) return std::unexpected(pose.error());
  FlangeReading reading{.pose = {(*pose)[0], (*pose)[1], (*pose)[2], (*pose)[3], (*pose)[4], (*pose)[5]}};
  if (!entry.contains("joints")) return reading;
  auto joints = six_numbers(entry["joints"], "[q1, ..., q6] (deg)", where + ".joints");
  if (!joints) return std::unexpected(joints.error());
  reading.joints = *joints;
  return reading;
}

bool finite(const FlangeReading& r) {
  const EpsonPose& p = r.pose;
  const auto ok = [](double v) { return std::isfinite(v); };
  return std::ranges::all_of(std::array{p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg}, ok) &&
         (!r.joints || std::ranges::all_of(*r.joints, ok));
}

json entry_json(const FlangeReading& r) {
  const EpsonPose& p = r.pose;
  json entry = {{"pose", {p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg}}};
  if (r.joints) entry["joints"] = *r.joints;
  return entry;
}

}  // namespace

std::string_view to_string(TaughtSource source) {
  return source == TaughtSource::file ? "file" : "config";
}

TaughtPoses::TaughtPoses(const DaemonConfig& config, std::filesystem::path data_dir)
    : data_dir_(std::move(data_dir)) {
  for (const TaughtTarget t : kEveryTaughtTarget) configured_[index(t)] = configured_place(config, t);
  auto taught = read();
  if (taught) {
    taught_ = *taught;
    return;
  }
  problem_ = taught.error();
  spdlog::error("{}", problem_->message);
}

// taught.json as it is on disk; none taught when there is none.
Result<TaughtPoses::Taught> TaughtPoses::read() const {
  Taught taught;
  std::error_code ec;
  if (!std::filesystem::exists(file(), ec)) return taught;
  const std::string where = file().string();
  auto text = read_text_file(file());
  if (!text) return std::unexpected(text.error());
  const json doc = json::parse(*text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object() || doc.value("format", "") != kFormat ||
      !doc.contains("targets") || !doc["targets"].is_object())
    return fail(
        ErrorKind::io,
        fmt::format("{}: expected a JSON object with \"format\": \"{}\" and \"targets\": {{...}} (remove "
                    "the file to use the configuration's taught poses)",
                    where, kFormat));
  for (const auto& [name, entry] : doc["targets"].items()) {
    const auto target = parse_taught_target(name);
    if (!target)
      return fail(ErrorKind::io, fmt::format("{}: targets.{}: expected a target of {}", where, name,
                                             fmt::join(proto::kTaughtTargets, ", ")));
    auto reading = parse_entry(entry, fmt::format("{}: targets.{}", where, name));
    if (!reading) return fail(ErrorKind::io, reading.error().message);
    taught[index(*target)] = *reading;
  }
  return taught;
}

std::optional<TaughtPose> TaughtPoses::of(TaughtTarget target) const {
  const size_t i = index(target);
  {
    std::lock_guard lock(mutex_);
    if (taught_[i])
      return TaughtPose{*taught_[i], TaughtSource::file, fmt::format("{}'s {}", kFile, to_string(target))};
  }
  const ConfiguredPlace& c = configured_[i];
  if (!c.taught_pose) return std::nullopt;
  return TaughtPose{{.pose = *c.taught_pose}, TaughtSource::config, std::string(c.key)};
}

std::optional<Error> TaughtPoses::problem() const {
  std::lock_guard lock(mutex_);
  return problem_;
}

// The file is written outside the lock (the io thread's readers never wait on a disk); the one writer
// makes the taught poses it reads under the lock the ones it replaces.
Result<TaughtPose> TaughtPoses::teach(TaughtTarget target, const FlangeReading& reading) {
  if (!finite(reading))
    return fail(ErrorKind::device,
                fmt::format("the robot reported a flange pose or joints that are not finite numbers: nothing "
                            "taught for the {}",
                            to_string(target)));
  Taught taught;
  {
    std::lock_guard lock(mutex_);
    if (problem_) return std::unexpected(*problem_);
    taught = taught_;
  }
  taught[index(target)] = reading;
  json targets = json::object();
  for (const TaughtTarget t : kEveryTaughtTarget)
    if (taught[index(t)]) targets[std::string(to_string(t))] = entry_json(*taught[index(t)]);
  const json doc = {{"format", kFormat}, {"targets", targets}};
  if (auto ok = write_file_atomic(file(), doc.dump(2) + "\n"); !ok) return std::unexpected(ok.error());
  {
    std::lock_guard lock(mutex_);
    taught_ = taught;
  }
  return *of(target);
}

}  // namespace handeye
