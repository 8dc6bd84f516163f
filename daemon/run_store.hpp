#pragma once
// Every calibration run is a dataset directory (DESIGN.md section 5) under <data_dir>/runs/<id>/, plus
// run.json (its kind, state and plan) and, once solved, result.json. Nothing is lost on a crash: images
// are written first, then dataset.json is replaced whole (write-new, fsync, rename); a capture is
// acknowledged only after that. A run whose run.json still says "running" when the daemon starts was
// interrupted, and can be resumed. The accepted result is <data_dir>/active-result.json; a new result
// replaces it only once it is accepted. A sensor run's accepted model is <data_dir>/active-sensor.yaml,
// one file (one commit point) that also names its run in a comment; the run's result.json is its report.
// A robot run's accepted model is <data_dir>/active-robot.json, naming its run likewise (DESIGN.md 13).
// The store opens whatever it finds: a run it cannot read is broken, listed with the reason. A run is a
// directory under runs/ whose name is a run id the store makes (YYYYMMDD-HHMMSS[-N]); anything else there
// (an operator's backup, notes) is not listed, and retention never touches it.
// The store keeps an index of the runs (read once, by open(); kept by every write through it), so that
// RUNS costs a page, not a walk of every run. It keeps to its Retention: the oldest finished runs go
// first, before a new run or a capture would pass a limit.

#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "calib/dataset.hpp"
#include "calib/result_format.hpp"
#include "calib/robot_model.hpp"
#include "calib/run_state.hpp"
#include "calib/sensor_model.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"
#include "core/flange_reading.hpp"
#include "drivers/camera.hpp"

namespace handeye {

struct RunRecord {
  std::string id{};
  RunKind kind = RunKind::automatic;
  RunState state = RunState::running;
  std::vector<EpsonPose> plan{};  // automatic runs: the poses to visit, in order
  std::string sensor_run{};       // the sensor run whose model the run used; empty: the configured one
  std::string robot_run{};  // the robot run whose model mapped its flange poses; empty: the controller's
  std::string problem{};    // state broken: why (the file, and what is wrong with it)
};

class RunStore;

class RunDir {
 public:
  const std::filesystem::path& path() const { return dir_; }
  const RunRecord& record() const { return record_; }
  const Dataset& index() const { return index_; }
  bool has_capture(const std::string& id) const;

  // Writes both images, then the index that names them: on return the capture is on disk for good. An id
  // already in the run is replaced (its old images are removed once the new index names the new ones).
  // On failure (a full disk, the store's max_bytes reached) the run is as it was, in memory and on disk.
  // The index records the flange's pose, its joints where the reading has them, the board it shows
  // where the run has two, and where the capture's time went when given (its `write` measured here: the
  // images' writing).
  Result<void> add_capture(const std::string& id, const FlangeReading& flange, const Frame& laser_on,
                           const Frame& laser_off, std::optional<int> board = std::nullopt,
                           std::optional<CaptureTiming> timing = std::nullopt);
  // Applies the event to the run's state and writes it; an event the state does not allow is refused.
  Result<void> apply(RunEvent event);
  Result<void> write_result(const nlohmann::json& result);

 private:
  friend class RunStore;
  Result<void> write_record() const;
  std::string image_stem(const std::string& id) const;
  void changed() const;  // tells the store: the run's size is to be measured again
  const RunStore* store_ = nullptr;
  std::filesystem::path dir_;
  RunRecord record_;
  Dataset index_;
};

// What the store keeps (daemon.keep_runs, daemon.max_data_mb): at most keep_runs runs, of at most
// max_bytes together, as far as finished runs can be deleted to keep to it.
struct Retention {
  size_t keep_runs = std::numeric_limits<size_t>::max();
  std::uintmax_t max_bytes = std::numeric_limits<std::uintmax_t>::max();
};

// Thread-safe for one writer (the device worker: create, make_room, the RunDirs' writes) and any number of
// readers (list, latest_run, the active files).
class RunStore {
 public:
  explicit RunStore(std::filesystem::path data_dir, Retention retention = {})
      : data_dir_(std::move(data_dir)), retention_(retention) {}

  // Creates the directories (the one failure); runs left running or solving by a daemon that died are
  // marked interrupted. A run that cannot be read, or marked, is broken: logged, and listed with the reason.
  Result<void> open();
  // A run of `record`'s kind, plan and sensor_run (its id and state are the store's), whose index starts
  // as `index` (target, sensor key) with `sensor` as its sensor.yaml; after make_room. The disk must have
  // room for the run's first capture (two images of the sensor's size in `format`), or no_space: a run
  // that is started (START answers OK) has room to record.
  Result<RunDir> create(RunRecord record, Dataset index, const SensorModel& sensor,
                        PixelFormat format = PixelFormat::mono8);
  Result<RunDir> load(const std::string& id) const;  // a broken run: invalid, with the reason
  // An automatic run of `kind` that START resume=<id> may continue: not_found, or refused with the reason.
  Result<RunDir> load_resumable(const std::string& id, RunKind kind) const;
  std::vector<RunRecord> list() const;  // oldest first, broken ones too
  // At most `max` of them from the `from`-th on, and how many there are in all.
  struct Page {
    std::vector<RunRecord> runs;
    size_t total = 0;
  };
  Page list(size_t from, size_t max) const;
  // The newest run of `kind`, if any, and its result.json if it has one (a run that is running, or that
  // stopped before its evaluation, has none: an older run's result does not stand in for it).
  struct LatestRun {
    RunRecord record;
    std::optional<nlohmann::json> result;
  };
  std::optional<LatestRun> latest_run(RunKind kind) const;

  // The accepted result, if any: active-result.json as open() read it, or as accept() last wrote it (the
  // file is read once, never again per request).
  std::shared_ptr<const ResultSummary> active_result() const;
  // Why active-result.json was there at open() but could not be read (cut short, not a result); nullopt
  // when it read, or was not there. The daemon then goes on without an active result: open() logs it.
  std::optional<Error> active_result_problem() const;
  // A result document (with "run") becomes the active one: written, then kept. Invalid when it is not a
  // result the summary can read (nothing written then).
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
  // The accepted robot model (active-robot.json: a handeye-robot/1 document with "run", the robot run
  // that made it), if any; as active_sensor(), a file that cannot be read is an error.
  struct ActiveRobot {
    RobotModel model;
    std::string run;
  };
  Result<std::optional<ActiveRobot>> active_robot() const;
  // The result.json of the run that made the active robot model, if any.
  std::optional<nlohmann::json> active_robot_result() const;
  Result<void> accept_robot(const RobotModel& robot, const std::string& run);

  // Room for run `current` (one to come, when the store has none of that id) and its next capture: while
  // there are more than keep_runs runs, or they hold more than max_bytes, deletes the oldest finished run
  // (done, failed, error, aborted) that is neither `current` nor the active result's or sensor's. Unfinished
  // and broken runs are kept, over keep_runs too; over max_bytes with nothing left to delete: no_space.
  // Const as the writes of a loaded RunDir are: it keeps the runs on disk to the limits, as they grow.
  Result<void> make_room(const std::string& current) const;

  // How many runs ended in each outcome (done, failed, error, aborted, interrupted, broken): those on disk
  // when open() read them, and each end since (a resumed run that ends again counts again). A counter:
  // deleting a run does not lower it.
  std::map<RunState, std::uint64_t> outcomes() const;

  const std::filesystem::path& data_dir() const { return data_dir_; }

 private:
  friend class RunDir;
  struct Entry {
    RunRecord record;
    std::optional<std::uintmax_t> bytes;  // on disk; unknown until make_room measures, forgotten on a write
  };
  std::filesystem::path runs_dir() const { return data_dir_ / "runs"; }
  std::string new_id() const;
  Result<void> check_free_space(const SensorModel& sensor, PixelFormat format) const;
  std::optional<nlohmann::json> read_json(const std::filesystem::path& file) const;
  RunRecord record_in(const std::filesystem::path& dir) const;
  Result<void> recover(const RunRecord& r) const;
  void written_record(const RunRecord& record) const;  // its state changed
  void written_files(const std::string& id) const;     // its size changed
  std::uintmax_t measured_bytes() const;
  std::optional<std::string> deletable(const std::set<std::string>& kept) const;
  Result<void> remove_run(const std::string& id, const std::string& why) const;
  std::set<std::string> runs_in_use(const std::string& current) const;
  std::filesystem::path data_dir_;
  Retention retention_;
  void load_active_result();
  mutable std::mutex mutex_;                    // guards index_, outcomes_ and the active result
  mutable std::map<std::string, Entry> index_;  // what is on disk, kept by every write through the store
  mutable std::map<RunState, std::uint64_t> outcomes_;
  std::shared_ptr<const ResultSummary> active_result_;
  std::optional<Error> active_result_problem_;
};

}  // namespace handeye
