#include "daemon/run_downloads.hpp"

#include <fmt/format.h>

#include <array>
#include <filesystem>
#include <utility>

#include "daemon/codes.hpp"
#include "io/files.hpp"
#include "io/tar_archive.hpp"
#include "report/html.hpp"
#include "report/model.hpp"

namespace handeye::http {
namespace fs = std::filesystem;
namespace {

constexpr std::string_view kRunsPrefix = "/api/v1/runs/";

constexpr std::array<std::pair<std::string_view, RunItem>, 5> kItems{{
    {"report", RunItem::report},
    {"result.json", RunItem::result},
    {"ros.yaml", RunItem::ros_yaml},
    {"tlset.txt", RunItem::tlset},
    {"run.tar", RunItem::tar},
}};

Response failed(const Error& e) {
  return error_response(static_cast<int>(protocol_code(e.kind)), e.message);
}

Response not_found(std::string_view message) {
  return error_response(static_cast<int>(proto::Code::not_found), message);
}

// A download: saved under a name of the run's, not shown in the console's tab.
Response attachment(std::string content_type, std::string body, const std::string& file_name) {
  return {.status = 200,
          .content_type = std::move(content_type),
          .body = std::move(body),
          .headers = {{"Content-Disposition", fmt::format("attachment; filename=\"{}\"", file_name)}},
          .stream = nullptr};
}

// The run's result.json, read whole; not_found while it has none (a run still capturing, one that
// failed before its evaluation).
Result<std::string> result_text(const RunDir& run) {
  const fs::path file = run.path() / "result.json";
  std::error_code ec;
  if (!fs::is_regular_file(file, ec))
    return fail(ErrorKind::not_found, fmt::format("run {} ({}) has no result.json", run.record().id,
                                                  to_string(run.record().state)));
  return read_text_file(file);
}

// X of a hand-eye run's result, as its summary reads it (the TLSet's tool and the ROS YAML's frame).
Result<ResultSummary> hand_eye_result(const RunDir& run) {
  if (!is_hand_eye(run.record().kind))
    return fail(ErrorKind::not_found, fmt::format("run {} is a {} run: only a hand-eye run has an X",
                                                  run.record().id, to_string(run.record().kind)));
  auto text = result_text(run);
  if (!text) return std::unexpected(text.error());
  const auto document = nlohmann::json::parse(*text, nullptr, false);
  return read_result_summary(document, (run.path() / "result.json").string());
}

// The report of `handeye report`: the run, and for a verification or a measurement the calibration it
// used (result.json result_run), which the report needs to tie it to.
Response report_page(const RunStore& store, const RunDir& run) {
  if (run.record().kind == RunKind::sensor)
    return not_found(
        fmt::format("run {} is a sensor run: its result.json is the sensor calibration's, "
                    "which handeye report does not tabulate",
                    run.record().id));
  auto text = result_text(run);
  if (!text) return failed(text.error());
  std::vector<fs::path> dirs{run.path()};
  const auto document = nlohmann::json::parse(*text, nullptr, false);
  const std::string used = document.is_object() ? document.value("result_run", "") : "";
  if (!used.empty() && used != run.record().id) {
    auto calibration = store.load(used);
    if (!calibration) return failed(calibration.error());
    dirs.push_back(calibration->path());
  }
  auto report = report::load_report(dirs);
  if (!report) return failed(report.error());
  // A page of tables and inline SVG: no script, nothing fetched, framed by no other site.
  return {.status = 200,
          .content_type = "text/html; charset=utf-8",
          .body = report::html_page(*report, true),
          .headers = {{"Content-Security-Policy", "default-src 'none'; style-src 'unsafe-inline'"},
                      {"X-Frame-Options", "DENY"}},
          .stream = nullptr};
}

Response hand_eye_item(const RunDir& run, RunItem item) {
  auto result = hand_eye_result(run);
  if (!result) return failed(result.error());
  const std::string& id = run.record().id;
  if (item == RunItem::ros_yaml)
    return attachment("application/yaml", ros_yaml(result->method, result->tool().to_isometry()),
                      id + "-ros.yaml");
  return attachment("text/plain; charset=utf-8", tlset_line(result->tool(), 1) + "\n", id + "-tlset.txt");
}

// The run directory as <id>/..., streamed.
Response run_archive(const RunDir& run) {
  Response r = attachment("application/x-tar", "", run.record().id + ".tar");
  r.stream = [dir = run.path(), id = run.record().id](const ByteSink& sink) {
    return write_tar(dir, id, sink);
  };
  return r;
}

}  // namespace

std::optional<RunItemRequest> parse_run_item(std::string_view path) {
  if (!path.starts_with(kRunsPrefix)) return std::nullopt;
  path.remove_prefix(kRunsPrefix.size());
  const size_t slash = path.find('/');
  if (slash == 0 || slash == std::string_view::npos) return std::nullopt;
  const std::string_view name = path.substr(slash + 1);
  for (const auto& [item_name, item] : kItems)
    if (name == item_name) return RunItemRequest{std::string(path.substr(0, slash)), item};
  return std::nullopt;
}

Response run_item(const RunStore& store, const RunItemRequest& request) {
  auto run = store.load(request.run);
  if (!run) return failed(run.error());
  switch (request.item) {
    case RunItem::report:
      return report_page(store, *run);
    case RunItem::result: {
      auto text = result_text(*run);
      if (!text) return failed(text.error());
      return attachment("application/json", std::move(*text), request.run + "-result.json");
    }
    case RunItem::ros_yaml:
    case RunItem::tlset:
      return hand_eye_item(*run, request.item);
    case RunItem::tar:
      return run_archive(*run);
  }
  return not_found("no such item");
}

}  // namespace handeye::http
