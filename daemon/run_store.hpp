#pragma once
// Every calibration run is a dataset directory (DESIGN.md section 5) under <data_dir>/runs/<id>/, plus
// run.json (its kind, state and plan) and, once solved, result.json. Nothing is lost on a crash: images
// are written first, then dataset.json is replaced whole (write-new, fsync, rename); a capture is
// acknowledged only after that. A run whose run.json still says "running" when the daemon starts was
// interrupted, and can be resumed. The accepted result is <data_dir>/active-result.json; a new result
// replaces it only once it is accepted.

#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/dataset.hpp"
#include "calib/epson_pose.hpp"
#include "calib/error.hpp"
#include "calib/run_state.hpp"
#include "calib/sensor_model.hpp"
#include "drivers/camera.hpp"

namespace handeye {

struct RunRecord {
  std::string id;
  std::string kind = "auto";  // auto | manual
  RunState state = RunState::running;
  std::vector<EpsonPose> plan;  // automatic runs: the poses to visit, in order
};

class RunDir {
 public:
  const std::filesystem::path& path() const { return dir_; }
  const RunRecord& record() const { return record_; }
  const Dataset& index() const { return index_; }
  bool has_capture(const std::string& id) const;

  // Writes both images, then the index that names them: on return the capture is on disk for good. An id
  // already in the run is replaced (its old images are removed once the new index names the new ones).
  Result<void> add_capture(const std::string& id, const EpsonPose& pose, const Frame& laser_on,
                           const Frame& laser_off);
  // Applies the event to the run's state and writes it; an event the state does not allow is refused.
  Result<void> apply(RunEvent event);
  Result<void> write_result(const nlohmann::json& result);

 private:
  friend class RunStore;
  Result<void> write_record() const;
  std::string image_stem(const std::string& id) const;
  std::filesystem::path dir_;
  RunRecord record_;
  Dataset index_;
};

class RunStore {
 public:
  explicit RunStore(std::filesystem::path data_dir) : data_dir_(std::move(data_dir)) {}

  // Creates the directories; runs left running or solving by a daemon that died are marked interrupted.
  Result<void> open();
  Result<RunDir> create(const std::string& kind, std::vector<EpsonPose> plan, const SensorModel& sensor,
                        const TargetSpec& target);
  Result<RunDir> load(const std::string& id) const;
  // An automatic run that CALIB START resume=<id> may continue: not_found, or refused with the reason.
  Result<RunDir> load_resumable(const std::string& id) const;
  std::vector<RunRecord> list() const;  // oldest first

  // The accepted result (result JSON with "run"), if any.
  std::optional<nlohmann::json> active_result() const;
  Result<void> accept(const nlohmann::json& result);

  const std::filesystem::path& data_dir() const { return data_dir_; }

 private:
  std::filesystem::path runs_dir() const { return data_dir_ / "runs"; }
  std::string new_id() const;
  std::filesystem::path data_dir_;
};

}  // namespace handeye
