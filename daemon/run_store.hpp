#pragma once
// Every calibration run is a dataset directory (DESIGN.md section 5) under <data_dir>/runs/<id>/, plus
// run.json (its kind, state and plan) and, once solved, result.json. Nothing is lost on a crash: images
// are written first, then dataset.json is replaced whole (write-new, fsync, rename); a capture is
// acknowledged only after that. A run whose run.json still says "running" when the daemon starts was
// interrupted, and can be resumed. The accepted result is <data_dir>/active-result.json; a new result
// replaces it only once it is accepted. A sensor run's accepted model is <data_dir>/active-sensor.yaml,
// one file (one commit point) that also names its run in a comment; the run's result.json is its report.

#include <filesystem>
#include <nlohmann/json.hpp>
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

// The kinds of run: an automatic or a manual hand-eye run (circle target), an automatic sensor run
// (chessboard), a verification run (new poses measured with the active result's X).
inline constexpr std::string_view kAutoRun = "auto", kManualRun = "manual", kSensorRun = "sensor",
                                  kVerifyRun = "verify";

// The command that starts and resumes runs of this kind: CALIB START, SENSOR START, VERIFY START.
std::string_view resume_command(std::string_view kind);

struct RunRecord {
  std::string id{};
  std::string kind{kAutoRun};
  RunState state = RunState::running;
  std::vector<EpsonPose> plan{};  // automatic runs: the poses to visit, in order
  std::string sensor_run{};       // the sensor run whose model the run used; empty: the configured one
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
  // A run of `record`'s kind, plan and sensor_run (its id and state are the store's), whose index starts
  // as `index` (target, sensor key) with `sensor` as its sensor.yaml.
  Result<RunDir> create(RunRecord record, Dataset index, const SensorModel& sensor);
  Result<RunDir> load(const std::string& id) const;
  // An automatic run of `kind` that START resume=<id> may continue: not_found, or refused with the reason.
  Result<RunDir> load_resumable(const std::string& id, std::string_view kind) const;
  std::vector<RunRecord> list() const;  // oldest first
  // The newest run of `kind`, if any, and its result.json if it has one (a run that is running, or that
  // stopped before its evaluation, has none: an older run's result does not stand in for it).
  struct LatestRun {
    RunRecord record;
    std::optional<nlohmann::json> result;
  };
  std::optional<LatestRun> latest_run(std::string_view kind) const;

  // The accepted result (result JSON with "run"), if any.
  std::optional<nlohmann::json> active_result() const;
  Result<void> accept(const nlohmann::json& result);
  // The accepted sensor model and the run that made it (empty when the file names none: put there by
  // hand), if any; an active-sensor.yaml that cannot be read is an error, not an absence: later runs
  // must not quietly fall back to another model.
  struct ActiveSensor {
    SensorModel model;
    std::string run;
  };
  Result<std::optional<ActiveSensor>> active_sensor() const;
  // The result.json of the run that made the active sensor model, if any.
  std::optional<nlohmann::json> active_sensor_result() const;
  Result<void> accept_sensor(const SensorModel& sensor, const std::string& run);

  const std::filesystem::path& data_dir() const { return data_dir_; }

 private:
  std::filesystem::path runs_dir() const { return data_dir_ / "runs"; }
  std::string new_id() const;
  std::optional<nlohmann::json> read_json(const std::filesystem::path& file) const;
  std::filesystem::path data_dir_;
};

}  // namespace handeye
