#pragma once
// The taught poses (DESIGN.md 12 and 14): for each target, the flange pose its runs start near, every move
// of them is checked against, and its plans are built around when the target's own pose is not
// configured. TEACH stores the flange's reading (pose and joints) in DATA_DIR/taught.json, which takes
// precedence over the configuration's *.taught_pose. This is the one place that says which pose is in
// force for a target and where it came from; nothing else reads the configuration's taught poses.
//
// taught.json ("handeye-taught/1"):
//   {"format": "handeye-taught/1",
//    "targets": {"circle": {"pose": [X, Y, Z, U, V, W], "joints": [q1, ..., q6]}, ...}}
// a target's "joints" only where the controller reported them. Written whole (temporary, fsync, rename), so
// a crash leaves the old file or the new one.
//
// Thread-safe for one writer (the device worker: teach()) and any number of readers.

#include <array>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "core/error.hpp"
#include "core/flange_reading.hpp"
#include "daemon/config.hpp"

namespace handeye {

enum class TaughtSource { config, file };
std::string_view to_string(TaughtSource source);  // "config", "file": TAUGHT's words

struct TaughtPose {
  FlangeReading flange;  // the pose, and the joints where TEACH read them (the configuration has none)
  TaughtSource source = TaughtSource::config;
  std::string key;  // names it in messages: "target.taught_pose", or "taught.json's circle"
};

class TaughtPoses {
 public:
  static constexpr std::string_view kFile = "taught.json";
  static constexpr std::string_view kFormat = "handeye-taught/1";

  // The configuration's taught poses, with data_dir/taught.json's over them.
  TaughtPoses(const DaemonConfig& config, std::filesystem::path data_dir);

  // The pose in force for `target`; none when neither taught nor configured.
  std::optional<TaughtPose> of(TaughtTarget target) const;
  // Why taught.json could not be read (the file, and what was expected in it), when it could not. Runs
  // and TEACH are refused while it stands: no run may fall back to the configuration's poses unnoticed,
  // and TEACH must not replace poses it could not read. Remove or mend the file and restart.
  std::optional<Error> problem() const;
  // The reading becomes the target's taught pose: on disk first, then in force.
  Result<TaughtPose> teach(TaughtTarget target, const FlangeReading& reading);

 private:
  using Taught = std::array<std::optional<FlangeReading>, kEveryTaughtTarget.size()>;
  Result<Taught> read() const;
  std::filesystem::path file() const { return data_dir_ / kFile; }

  std::filesystem::path data_dir_;
  std::array<ConfiguredPlace, kEveryTaughtTarget.size()> configured_;
  mutable std::mutex mutex_;  // guards taught_ and problem_
  Taught taught_;             // taught.json's
  std::optional<Error> problem_;
};

}  // namespace handeye
