#include "daemon/run_store.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <iterator>

#include "io/dataset_io.hpp"
#include "io/files.hpp"

namespace handeye {
namespace {

namespace fs = std::filesystem;
constexpr std::string_view kRunFormat = "handeyed-run/1";
// The line of active-sensor.yaml that names the sensor run it came from (a YAML comment: any reader of
// sensor.yaml skips it).
constexpr std::string_view kSensorRunComment = "# handeyed: the model of sensor run ";

nlohmann::json record_json(const RunRecord& r) {
  nlohmann::json plan = nlohmann::json::array();
  for (const EpsonPose& p : r.plan) plan.push_back({p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg});
  nlohmann::json j = {{"format", kRunFormat},
                      {"id", r.id},
                      {"kind", to_string(r.kind)},
                      {"state", to_string(r.state)},
                      {"plan", plan}};
  if (!r.sensor_run.empty()) j["sensor_run"] = r.sensor_run;
  if (!r.robot_run.empty()) j["robot_run"] = r.robot_run;
  return j;
}

// A pose of the plan: x, y, z in mm and u, v, w in degrees.
Result<EpsonPose> plan_pose(const nlohmann::json& p) {
  if (!p.is_array() || p.size() != 6 ||
      !std::all_of(p.begin(), p.end(), [](const nlohmann::json& v) { return v.is_number(); }))
    return fail(ErrorKind::invalid,
                fmt::format("expected 6 numbers [x, y, z, u, v, w], got {:.60}", p.dump()));
  return EpsonPose{p[0].get<double>(), p[1].get<double>(), p[2].get<double>(),
                   p[3].get<double>(), p[4].get<double>(), p[5].get<double>()};
}

Result<RunRecord> parse_record(const fs::path& file) {
  auto text = read_text_file(file);
  if (!text) return std::unexpected(text.error());
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  RunRecord r;
  try {
    if (!j.is_object() || j.value("format", "") != kRunFormat)
      return fail(ErrorKind::invalid, fmt::format("{}: not a {} document", file.string(), kRunFormat));
    r.id = j.at("id").get<std::string>();
    const std::string kind = j.at("kind").get<std::string>();
    const auto parsed_kind = parse_run_kind(kind);
    if (!parsed_kind)
      return fail(ErrorKind::invalid, fmt::format("{}: unknown run kind \"{}\"", file.string(), kind));
    r.kind = *parsed_kind;
    const std::string state = j.at("state").get<std::string>();
    const auto parsed = parse_run_state(state);
    if (!parsed || *parsed == RunState::broken)
      return fail(ErrorKind::invalid, fmt::format("{}: unknown run state \"{}\"", file.string(), state));
    r.state = *parsed;
    const nlohmann::json& plan = j.at("plan");
    if (!plan.is_array())
      return fail(ErrorKind::invalid, fmt::format("{}: plan: expected an array of poses", file.string()));
    for (size_t i = 0; i < plan.size(); ++i) {
      auto pose = plan_pose(plan[i]);
      if (!pose) return fail(pose.error(), fmt::format("{}: plan[{}]: ", file.string(), i));
      r.plan.push_back(*pose);
    }
    r.sensor_run = j.value("sensor_run", "");
    r.robot_run = j.value("robot_run", "");
  } catch (const nlohmann::json::exception& e) {
    return fail(ErrorKind::invalid, fmt::format("{}: {}", file.string(), e.what()));
  }
  return r;
}

// A finished run: nothing more happens to it unless an operator takes it up again; retention may delete
// it. Not a broken one: what the daemon cannot read may not be its own (an operator's copy, a backup), and
// what is in it is for a person to look at.
bool finished(RunState state) {
  switch (state) {
    case RunState::done:
    case RunState::failed:
    case RunState::error:
    case RunState::aborted:
      return true;
    default:
      return false;
  }
}

// An outcome of the metrics' count (outcomes()): a finished run, or one the daemon's stop interrupted.
bool ended(RunState state) {
  return finished(state) || state == RunState::interrupted;
}

bool digits(std::string_view text) {
  return !text.empty() && std::ranges::all_of(text, [](char c) { return c >= '0' && c <= '9'; });
}

// A name new_id() makes: the run's start, YYYYMMDD-HHMMSS, then -N (N from 2) for another in that second.
bool is_run_id(std::string_view name) {
  if (name.size() < 15 || !digits(name.substr(0, 8)) || name[8] != '-' || !digits(name.substr(9, 6)))
    return false;
  const std::string_view n = name.substr(15);
  return n.empty() || (n.size() >= 2 && n[0] == '-' && n[1] != '0' && digits(n.substr(1)));
}

std::uintmax_t bytes_in(const fs::path& dir) {
  std::uintmax_t bytes = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    if (it->is_regular_file(ec)) bytes += it->file_size(ec);
  return bytes;
}

// A JSON document that is an object, or why the file is not one (missing, cut short, another document).
Result<nlohmann::json> json_object(const fs::path& file) {
  auto text = read_text_file(file);
  if (!text) return std::unexpected(text.error());
  try {
    nlohmann::json j = nlohmann::json::parse(*text);
    if (j.is_object()) return j;
    return fail(ErrorKind::invalid,
                fmt::format("{}: a JSON {}, not an object", file.string(), j.type_name()));
  } catch (const nlohmann::json::exception& e) {
    return fail(ErrorKind::invalid, fmt::format("{}: {}", file.string(), e.what()));
  }
}

double megabytes(std::uintmax_t bytes) {
  return static_cast<double>(bytes) / (1 << 20);
}

}  // namespace

bool RunDir::has_capture(const std::string& id) const {
  return std::ranges::any_of(index_.captures, [&](const DatasetCapture& c) { return c.id == id; });
}

// A capture taken again (a re-centring move, a manual retake) gets image names of its own: the index
// names one consistent pair at every moment, and the new index is the commit point.
std::string RunDir::image_stem(const std::string& id) const {
  std::string stem = "images/" + id;
  for (int take = 2; fs::exists(dir_ / (stem + "-on.png")); ++take)
    stem = fmt::format("images/{}-{}", id, take);
  return stem;
}

Result<void> RunDir::add_capture(const std::string& id, const FlangeReading& flange, const Frame& laser_on,
                                 const Frame& laser_off, std::optional<int> board,
                                 std::optional<CaptureTiming> timing) {
  if (store_)
    if (auto room = store_->make_room(record_.id); !room) return room;
  const std::string stem = image_stem(id);
  DatasetCapture c{id, flange.pose, stem + "-on.png", stem + "-off.png", flange.joints, board, timing};
  const auto started = std::chrono::steady_clock::now();
  std::error_code ec;
  const auto remove_pair = [&](const DatasetCapture& pair) {
    fs::remove(dir_ / pair.laser_on, ec);
    fs::remove(dir_ / pair.laser_off, ec);
  };
  auto written = write_image(dir_ / c.laser_on, laser_on.image);
  if (written) written = write_image(dir_ / c.laser_off, laser_off.image);
  if (!written) {
    remove_pair(c);  // named by no index: the space back, on a full disk too
    return written;
  }
  if (c.timing)
    c.timing->write =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
  Dataset next = index_;
  std::vector<DatasetCapture> replaced;
  std::erase_if(next.captures, [&](const DatasetCapture& old) {
    if (old.id == id) replaced.push_back(old);
    return old.id == id;
  });
  next.captures.push_back(std::move(c));
  // On failure the new pair stays: the index may name it (only the directory's fsync after the rename
  // failed), and a stray pair costs less than a run whose index names images that are gone.
  auto indexed = write_file_atomic(dir_ / "dataset.json", dataset_json(next));
  changed();  // a failed one too: its pair stays
  if (!indexed) return indexed;
  index_ = std::move(next);
  for (const DatasetCapture& old : replaced) remove_pair(old);  // no longer named anywhere
  return {};
}

Result<void> RunDir::apply(RunEvent event) {
  const auto next = next_state(record_.state, event);
  if (!next)
    return fail(ErrorKind::refused,
                fmt::format("run {} is {}: not possible now", record_.id, to_string(record_.state)));
  record_.state = *next;
  return write_record();
}

Result<void> RunDir::write_result(const nlohmann::json& result) {
  auto ok = write_file_atomic(dir_ / "result.json", result.dump(2) + "\n");
  changed();
  return ok;
}

// The listing shows the state the daemon knows even when run.json cannot say it (no handles, a full disk):
// RUNS said `running` for a run that had failed. A restart finds the older state and marks it interrupted.
Result<void> RunDir::write_record() const {
  auto ok = write_file_atomic(dir_ / "run.json", record_json(record_).dump(2) + "\n");
  if (!ok)
    spdlog::error("run {} is {}, but its run.json was not written: {}", record_.id, to_string(record_.state),
                  ok.error().message);
  if (store_) store_->written_record(record_);
  return ok;
}

void RunDir::changed() const {
  if (store_) store_->written_files(record_.id);
}

Result<void> RunStore::open() {
  std::error_code ec;
  fs::create_directories(runs_dir(), ec);
  if (ec) return fail(ErrorKind::io, fmt::format("data directory {}: {}", runs_dir().string(), ec.message()));
  std::map<std::string, Entry> found;
  for (auto it = fs::directory_iterator(runs_dir(), ec); !ec && it != fs::directory_iterator();
       it.increment(ec)) {
    if (!it->is_directory(ec)) continue;
    const std::string name = it->path().filename().string();
    if (is_run_id(name))
      found.emplace(name, Entry{record_in(it->path()), {}});
    else
      spdlog::info("{}: not a run (its name is no run id): not listed, never deleted", it->path().string());
  }
  {
    std::lock_guard lock(mutex_);
    index_ = std::move(found);
  }
  for (const RunRecord& r : list()) {
    auto ok = r.state == RunState::broken ? fail(ErrorKind::invalid, r.problem) : recover(r);
    if (ok) continue;
    std::lock_guard lock(mutex_);
    RunRecord& broken = index_[r.id].record = r;
    broken.state = RunState::broken;
    broken.problem = ok.error().message;
    spdlog::warn("run {} is broken: {}", r.id, broken.problem);
  }
  {
    std::lock_guard lock(mutex_);
    outcomes_.clear();
    for (const auto& [id, e] : index_)
      if (ended(e.record.state) || e.record.state == RunState::broken) ++outcomes_[e.record.state];
  }
  load_active_result();
  // Not a reason to stay down (DESIGN.md 12), nor one to keep quiet: the PLC would find no result.
  if (const auto problem = active_result_problem())
    spdlog::error("{}: there is no active result until a run is accepted (restore the file, or remove it)",
                  problem->message);
  return {};
}

void RunStore::load_active_result() {
  const fs::path file = data_dir_ / "active-result.json";
  std::error_code ec;
  if (!fs::exists(file, ec) && !ec) return;
  auto j = json_object(file);
  auto summary = j ? read_result_summary(std::move(*j), file.string()) : std::unexpected(j.error());
  std::lock_guard lock(mutex_);
  if (summary)
    active_result_ = std::make_shared<const ResultSummary>(std::move(*summary));
  else
    active_result_problem_ = summary.error();
}

// A run as the last daemon left it: readable, and interrupted if it was running or solving.
Result<void> RunStore::recover(const RunRecord& r) const {
  auto run = load(r.id);
  if (!run) return std::unexpected(run.error());
  if (!next_state(r.state, RunEvent::stop)) return {};
  if (auto ok = run->apply(RunEvent::stop); !ok)
    return fail(ok.error(), fmt::format("found {}, and cannot mark it interrupted (make room, then restart "
                                        "to resume it): ",
                                        to_string(r.state)));
  return {};
}

std::string RunStore::new_id() const {
  const auto now = std::chrono::floor<std::chrono::seconds>(std::chrono::system_clock::now());
  const std::string base = fmt::format("{:%Y%m%d-%H%M%S}", now);
  std::string id = base;
  std::error_code ec;
  for (int n = 2; fs::exists(runs_dir() / id, ec); ++n) id = fmt::format("{}-{}", base, n);
  return id;
}

// Room for the run's first capture: two images as PNG (which stores noise no smaller than its pixels),
// and the run's own files (sensor.yaml, dataset.json, run.json with its plan, their temporaries).
Result<void> RunStore::check_free_space(const SensorModel& sensor, PixelFormat format) const {
  constexpr std::uintmax_t kRunFilesBytes = 64 << 10;
  const std::uintmax_t pixel_bytes = format == PixelFormat::mono16 ? 2 : 1;
  const std::uintmax_t need =
      2 * pixel_bytes * std::max(0, sensor.image_width) * std::max(0, sensor.image_height) + kRunFilesBytes;
  std::error_code ec;
  const fs::space_info space = fs::space(runs_dir(), ec);
  if (ec) return fail(ErrorKind::io, fmt::format("data directory {}: {}", runs_dir().string(), ec.message()));
  if (space.available >= need) return {};
  return fail(ErrorKind::no_space,
              fmt::format("data directory {}: {:.1f} MB free, and a capture of {}x{} images needs up to "
                          "{:.1f} MB: make room (delete runs) before a run",
                          data_dir_.string(), megabytes(space.available), sensor.image_width,
                          sensor.image_height, megabytes(need)));
}

Result<RunDir> RunStore::create(RunRecord record, Dataset index, const SensorModel& sensor,
                                PixelFormat format) {
  RunDir run;
  run.store_ = this;
  run.record_ = std::move(record);
  run.record_.id = new_id();
  if (auto room = make_room(run.record_.id); !room) return std::unexpected(room.error());
  if (auto free = check_free_space(sensor, format); !free) return std::unexpected(free.error());
  run.record_.state = run.record_.kind == RunKind::manual ? RunState::manual : RunState::running;
  run.dir_ = runs_dir() / run.record_.id;
  run.index_ = std::move(index);
  std::error_code ec;
  fs::create_directories(run.dir_ / "images", ec);
  auto written = ec ? fail(ErrorKind::io, fmt::format("{}: {}", run.dir_.string(), ec.message()))
                    : write_dataset_index(run.dir_, run.index_, sensor);
  if (written) written = write_file_atomic(run.dir_ / "run.json", record_json(run.record_).dump(2) + "\n");
  if (written) written_record(run.record_);
  if (!written) {
    fs::remove_all(run.dir_, ec);  // a run never started (a full disk): not left broken
    return std::unexpected(written.error());
  }
  return run;
}

Result<RunDir> RunStore::load(const std::string& id) const {
  {
    std::lock_guard lock(mutex_);
    if (const auto e = index_.find(id); e != index_.end() && e->second.record.state == RunState::broken)
      return fail(ErrorKind::invalid, fmt::format("run {} is broken: {}", id, e->second.record.problem));
  }
  RunDir run;
  run.store_ = this;
  run.dir_ = runs_dir() / id;
  std::error_code ec;
  if (!is_run_id(id) || !fs::is_directory(run.dir_, ec))
    return fail(ErrorKind::not_found, fmt::format("no run \"{}\" in {}", id, runs_dir().string()));
  auto record = parse_record(run.dir_ / "run.json");
  if (!record) return std::unexpected(record.error());
  run.record_ = std::move(*record);
  auto text = read_text_file(run.dir_ / "dataset.json");
  auto index =
      text ? parse_dataset_json(*text, (run.dir_ / "dataset.json").string()) : std::unexpected(text.error());
  if (!index) return std::unexpected(index.error());
  run.index_ = std::move(*index);
  return run;
}

Result<RunDir> RunStore::load_resumable(const std::string& id, RunKind kind) const {
  auto run = load(id);
  if (!run) return run;
  const RunRecord& r = run->record();
  if (r.kind == RunKind::manual || !next_state(r.state, RunEvent::resume))
    return fail(ErrorKind::refused,
                fmt::format("run {} is a {} run in state {}: only unfinished automatic runs resume", r.id,
                            to_string(r.kind), to_string(r.state)));
  if (r.kind != kind)
    return fail(ErrorKind::refused, fmt::format("run {} is a {} run: {} resume={} continues it", r.id,
                                                to_string(r.kind), resume_command(r.kind), r.id));
  return run;
}

// The run in `dir` as open() indexes it: broken, with the reason, when it cannot be read, or when its
// run.json is not the one the daemon wrote there (a copy of another run's).
RunRecord RunStore::record_in(const fs::path& dir) const {
  const std::string id = dir.filename().string();
  auto r = parse_record(dir / "run.json");
  if (r && r->id == id) return std::move(*r);
  const std::string problem =
      r ? fmt::format("{}: names run {}, not this one", (dir / "run.json").string(), r->id)
        : r.error().message;
  return {.id = id, .state = RunState::broken, .problem = problem};
}

std::vector<RunRecord> RunStore::list() const {
  return list(0, std::numeric_limits<size_t>::max()).runs;
}

RunStore::Page RunStore::list(size_t from, size_t max) const {
  std::lock_guard lock(mutex_);
  Page page{{}, index_.size()};
  auto e = index_.begin();
  std::advance(e, std::min(from, index_.size()));
  for (; e != index_.end() && page.runs.size() < max; ++e) page.runs.push_back(e->second.record);
  return page;
}

// A run's state changed: the listing shows it at once.
void RunStore::written_record(const RunRecord& record) const {
  std::lock_guard lock(mutex_);
  Entry& e = index_[record.id];
  if (ended(record.state) && e.record.state != record.state) ++outcomes_[record.state];
  e.record = record;
  e.bytes.reset();
}

std::map<RunState, std::uint64_t> RunStore::outcomes() const {
  std::lock_guard lock(mutex_);
  return outcomes_;
}

// A run's files changed: its size is to be measured again.
void RunStore::written_files(const std::string& id) const {
  std::lock_guard lock(mutex_);
  if (const auto e = index_.find(id); e != index_.end()) e->second.bytes.reset();
}

Result<void> RunStore::make_room(const std::string& current) const {
  std::optional<std::set<std::string>> kept;  // read only when something must go (not on every capture)
  for (;;) {
    const std::uintmax_t bytes = measured_bytes();
    size_t runs = 0;
    {
      std::lock_guard lock(mutex_);
      runs = index_.size() + (index_.contains(current) ? 0 : 1);
    }
    const bool too_many = runs > retention_.keep_runs, too_big = bytes > retention_.max_bytes;
    if (!too_many && !too_big) return {};
    if (!kept) kept = runs_in_use(current);
    const auto oldest = deletable(*kept);
    if (oldest) {
      const std::string why = too_many
                                  ? fmt::format("more than daemon.keep_runs = {} runs", retention_.keep_runs)
                                  : fmt::format("the runs hold {:.1f} MB, over daemon.max_data_mb = {:.0f}",
                                                megabytes(bytes), megabytes(retention_.max_bytes));
      if (auto ok = remove_run(*oldest, why); !ok) return ok;
    } else if (too_big) {
      return fail(
          ErrorKind::no_space,
          fmt::format("data directory {} holds {:.1f} MB, over daemon.max_data_mb = {:.0f}: every run "
                      "left is unfinished or in use (the active result's or sensor's, or this one); "
                      "delete runs, or raise the limit",
                      data_dir_.string(), megabytes(bytes), megabytes(retention_.max_bytes)));
    } else {
      return {};  // over keep_runs with unfinished runs only: they are kept
    }
  }
}

// The runs retention must not delete: `current`, and those of the active result, sensor and robot model.
std::set<std::string> RunStore::runs_in_use(const std::string& current) const {
  std::set<std::string> in_use{current};
  if (const auto result = active_result()) in_use.insert(result->run);
  if (const auto sensor = active_sensor(); sensor && *sensor) in_use.insert((*sensor)->run);
  if (const auto robot = active_robot(); robot && *robot) in_use.insert((*robot)->run);
  return in_use;
}

// The size of all runs; those not measured since they were last written are measured now, outside the
// lock (the one writer is the caller's thread: nothing writes them meanwhile).
std::uintmax_t RunStore::measured_bytes() const {
  std::vector<std::string> unknown;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, e] : index_)
      if (!e.bytes) unknown.push_back(id);
  }
  std::vector<std::uintmax_t> sizes;
  for (const std::string& id : unknown) sizes.push_back(bytes_in(runs_dir() / id));
  std::lock_guard lock(mutex_);
  for (size_t i = 0; i < unknown.size(); ++i)
    if (const auto e = index_.find(unknown[i]); e != index_.end()) e->second.bytes = sizes[i];
  std::uintmax_t total = 0;
  for (const auto& [id, e] : index_) total += e.bytes.value_or(0);
  return total;
}

std::optional<std::string> RunStore::deletable(const std::set<std::string>& kept) const {
  std::lock_guard lock(mutex_);
  for (const auto& [id, e] : index_)
    if (finished(e.record.state) && !kept.contains(id)) return id;
  return std::nullopt;
}

Result<void> RunStore::remove_run(const std::string& id, const std::string& why) const {
  std::error_code ec;
  fs::remove_all(runs_dir() / id, ec);
  std::lock_guard lock(mutex_);
  if (ec) {
    index_[id].bytes.reset();  // some of it may be gone
    return fail(ErrorKind::io,
                fmt::format("cannot delete run {} to keep to the data directory's limits ({}): {}",
                            (runs_dir() / id).string(), why, ec.message()));
  }
  index_.erase(id);
  spdlog::info("run {} deleted: {}", id, why);
  return {};
}

std::optional<nlohmann::json> RunStore::read_json(const fs::path& file) const {
  auto j = json_object(file);
  return j ? std::optional(std::move(*j)) : std::nullopt;
}

std::optional<RunStore::LatestRun> RunStore::latest_run(RunKind kind) const {
  std::optional<RunRecord> latest;
  {
    std::lock_guard lock(mutex_);
    const auto e = std::find_if(index_.rbegin(), index_.rend(),
                                [&](const auto& entry) { return entry.second.record.kind == kind; });
    if (e == index_.rend()) return std::nullopt;
    latest = e->second.record;
  }
  return LatestRun{*latest, read_json(runs_dir() / latest->id / "result.json")};
}

std::shared_ptr<const ResultSummary> RunStore::active_result() const {
  std::lock_guard lock(mutex_);
  return active_result_;
}

std::optional<Error> RunStore::active_result_problem() const {
  std::lock_guard lock(mutex_);
  return active_result_problem_;
}

Result<void> RunStore::accept(const nlohmann::json& result) {
  const fs::path file = data_dir_ / "active-result.json";
  auto summary = read_result_summary(result, file.string());
  if (!summary) return std::unexpected(summary.error());
  if (auto ok = write_file_atomic(file, result.dump(2) + "\n"); !ok) return ok;
  std::lock_guard lock(mutex_);
  active_result_ = std::make_shared<const ResultSummary>(std::move(*summary));
  active_result_problem_.reset();
  return {};
}

namespace {
// The text of an active-* file, nothing when there is none; a file that cannot be read is an error.
Result<std::optional<std::string>> read_active_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) {
    if (ec) return fail(ErrorKind::io, fmt::format("{}: {}", file.string(), ec.message()));
    return std::nullopt;
  }
  auto text = read_text_file(file);
  if (!text) return std::unexpected(text.error());
  return *text;
}
}  // namespace

Result<std::optional<RunStore::ActiveSensor>> RunStore::active_sensor() const {
  const fs::path file = data_dir_ / "active-sensor.yaml";
  auto read = read_active_file(file);
  if (!read) return std::unexpected(read.error());
  if (!*read) return std::nullopt;
  const std::string& text = **read;
  auto sensor = SensorModel::parse_yaml(text, file.string());
  if (!sensor) return std::unexpected(sensor.error());
  ActiveSensor active{*sensor, {}};
  if (const size_t at = text.find(kSensorRunComment); at != std::string::npos) {
    const size_t from = at + kSensorRunComment.size();
    active.run = text.substr(from, text.find('\n', from) - from);
  }
  return active;
}

std::optional<nlohmann::json> RunStore::active_sensor_result() const {
  auto active = active_sensor();
  if (!active || !*active || (*active)->run.empty()) return std::nullopt;
  return read_json(runs_dir() / (*active)->run / "result.json");
}

Result<void> RunStore::accept_sensor(const SensorModel& sensor, const std::string& run) {
  return write_file_atomic(data_dir_ / "active-sensor.yaml",
                           fmt::format("{}{}{}\n", sensor.to_yaml(), kSensorRunComment, run));
}

Result<std::optional<RunStore::ActiveRobot>> RunStore::active_robot() const {
  const fs::path file = data_dir_ / "active-robot.json";
  auto read = read_active_file(file);
  if (!read) return std::unexpected(read.error());
  if (!*read) return std::nullopt;
  auto model = parse_robot_model(**read, file.string());
  if (!model) return std::unexpected(model.error());
  const nlohmann::json doc = nlohmann::json::parse(**read);  // parse_robot_model read it
  const auto run = doc.find("run");
  return ActiveRobot{*model, run != doc.end() && run->is_string() ? run->get<std::string>() : ""};
}

std::optional<nlohmann::json> RunStore::active_robot_result() const {
  auto active = active_robot();
  if (!active || !*active || (*active)->run.empty()) return std::nullopt;
  return read_json(runs_dir() / (*active)->run / "result.json");
}

Result<void> RunStore::accept_robot(const RobotModel& robot, const std::string& run) {
  nlohmann::json doc = robot_model_json(robot);
  doc["run"] = run;
  return write_file_atomic(data_dir_ / "active-robot.json", doc.dump(2) + "\n");
}

}  // namespace handeye
