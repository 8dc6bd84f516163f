#include "daemon/run_store.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>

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
  nlohmann::json j = {
      {"format", kRunFormat}, {"id", r.id}, {"kind", r.kind}, {"state", to_string(r.state)}, {"plan", plan}};
  if (!r.sensor_run.empty()) j["sensor_run"] = r.sensor_run;
  return j;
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
    r.kind = j.at("kind").get<std::string>();
    const std::string state = j.at("state").get<std::string>();
    const auto parsed = parse_run_state(state);
    if (!parsed)
      return fail(ErrorKind::invalid, fmt::format("{}: unknown run state \"{}\"", file.string(), state));
    r.state = *parsed;
    for (const auto& p : j.at("plan")) r.plan.push_back({p[0], p[1], p[2], p[3], p[4], p[5]});
    r.sensor_run = j.value("sensor_run", "");
  } catch (const nlohmann::json::exception& e) {
    return fail(ErrorKind::invalid, fmt::format("{}: {}", file.string(), e.what()));
  }
  return r;
}

}  // namespace

std::string_view resume_command(std::string_view kind) {
  return kind == kSensorRun ? "SENSOR START" : kind == kVerifyRun ? "VERIFY START" : "CALIB START";
}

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

Result<void> RunDir::add_capture(const std::string& id, const EpsonPose& pose, const Frame& laser_on,
                                 const Frame& laser_off) {
  const std::string stem = image_stem(id);
  DatasetCapture c{id, pose, stem + "-on.png", stem + "-off.png"};
  if (auto ok = write_image(dir_ / c.laser_on, laser_on.image); !ok) return ok;
  if (auto ok = write_image(dir_ / c.laser_off, laser_off.image); !ok) return ok;
  std::vector<DatasetCapture> replaced;
  std::erase_if(index_.captures, [&](const DatasetCapture& old) {
    if (old.id == id) replaced.push_back(old);
    return old.id == id;
  });
  index_.captures.push_back(std::move(c));
  if (auto ok = write_file_atomic(dir_ / "dataset.json", dataset_json(index_)); !ok) return ok;
  std::error_code ec;  // the superseded pair: no longer named anywhere
  for (const DatasetCapture& old : replaced) {
    fs::remove(dir_ / old.laser_on, ec);
    fs::remove(dir_ / old.laser_off, ec);
  }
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
  return write_file_atomic(dir_ / "result.json", result.dump(2) + "\n");
}

Result<void> RunDir::write_record() const {
  return write_file_atomic(dir_ / "run.json", record_json(record_).dump(2) + "\n");
}

Result<void> RunStore::open() {
  std::error_code ec;
  fs::create_directories(runs_dir(), ec);
  if (ec) return fail(ErrorKind::io, fmt::format("data directory {}: {}", runs_dir().string(), ec.message()));
  for (const RunRecord& r : list()) {
    if (!next_state(r.state, RunEvent::stop)) continue;
    auto run = load(r.id);
    if (auto ok = run ? run->apply(RunEvent::stop) : std::unexpected(run.error()); !ok) return ok;
  }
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

Result<RunDir> RunStore::create(RunRecord record, Dataset index, const SensorModel& sensor) {
  RunDir run;
  run.record_ = std::move(record);
  run.record_.id = new_id();
  run.record_.state = run.record_.kind == kManualRun ? RunState::manual : RunState::running;
  run.dir_ = runs_dir() / run.record_.id;
  run.index_ = std::move(index);
  std::error_code ec;
  fs::create_directories(run.dir_ / "images", ec);
  if (ec) return fail(ErrorKind::io, fmt::format("{}: {}", run.dir_.string(), ec.message()));
  if (auto ok = write_dataset_index(run.dir_, run.index_, sensor); !ok) return std::unexpected(ok.error());
  if (auto ok = run.write_record(); !ok) return std::unexpected(ok.error());
  return run;
}

Result<RunDir> RunStore::load(const std::string& id) const {
  RunDir run;
  run.dir_ = runs_dir() / id;
  std::error_code ec;
  if (!fs::is_directory(run.dir_, ec))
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

Result<RunDir> RunStore::load_resumable(const std::string& id, std::string_view kind) const {
  auto run = load(id);
  if (!run) return run;
  const RunRecord& r = run->record();
  if (r.kind == kManualRun || !next_state(r.state, RunEvent::resume))
    return fail(ErrorKind::refused,
                fmt::format("run {} is a {} run in state {}: only unfinished automatic runs resume", r.id,
                            r.kind, to_string(r.state)));
  if (r.kind != kind)
    return fail(ErrorKind::refused, fmt::format("run {} is a {} run: {} resume={} continues it", r.id, r.kind,
                                                resume_command(r.kind), r.id));
  return run;
}

std::vector<RunRecord> RunStore::list() const {
  std::vector<RunRecord> runs;
  std::error_code ec;
  for (auto it = fs::directory_iterator(runs_dir(), ec); !ec && it != fs::directory_iterator();
       it.increment(ec))
    if (auto r = parse_record(it->path() / "run.json")) runs.push_back(std::move(*r));
  std::ranges::sort(runs, {}, &RunRecord::id);
  return runs;
}

std::optional<nlohmann::json> RunStore::read_json(const fs::path& file) const {
  auto text = read_text_file(file);
  if (!text) return std::nullopt;
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (!j.is_object()) return std::nullopt;
  return j;
}

std::optional<RunStore::LatestRun> RunStore::latest_run(std::string_view kind) const {
  const std::vector<RunRecord> runs = list();
  for (auto r = runs.rbegin(); r != runs.rend(); ++r)
    if (r->kind == kind) return LatestRun{*r, read_json(runs_dir() / r->id / "result.json")};
  return std::nullopt;
}

std::optional<nlohmann::json> RunStore::active_result() const {
  return read_json(data_dir_ / "active-result.json");
}

Result<void> RunStore::accept(const nlohmann::json& result) {
  return write_file_atomic(data_dir_ / "active-result.json", result.dump(2) + "\n");
}

Result<std::optional<RunStore::ActiveSensor>> RunStore::active_sensor() const {
  const fs::path file = data_dir_ / "active-sensor.yaml";
  std::error_code ec;
  if (!fs::exists(file, ec)) {
    if (ec) return fail(ErrorKind::io, fmt::format("{}: {}", file.string(), ec.message()));
    return std::nullopt;
  }
  auto text = read_text_file(file);
  auto sensor = text ? SensorModel::parse_yaml(*text, file.string()) : std::unexpected(text.error());
  if (!sensor) return std::unexpected(sensor.error());
  ActiveSensor active{*sensor, {}};
  if (const size_t at = text->find(kSensorRunComment); at != std::string::npos) {
    const size_t from = at + kSensorRunComment.size();
    active.run = text->substr(from, text->find('\n', from) - from);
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

}  // namespace handeye
