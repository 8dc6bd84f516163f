#pragma once
// GET /api/v1/runs/<id>/<item> (proto/HTTP.md): a run's report, the `handeye report` page of the run
// (with the calibration a verification checked), and its downloads: result.json as it is, X as ROS YAML
// and as the TLSet line of a hand-eye run, the run directory as a tar. Read from the store's files on the
// HTTP server's thread; no device, no service state.

#include <optional>
#include <string>
#include <string_view>

#include "daemon/http_api.hpp"
#include "daemon/run_store.hpp"

namespace handeye::http {

enum class RunItem { report, result, ros_yaml, tlset, tar };

struct RunItemRequest {
  std::string run;
  RunItem item = RunItem::report;
};

// The run and item of /api/v1/runs/<id>/{report,result.json,ros.yaml,tlset.txt,run.tar}; nullopt for any
// other path. The id is checked by the store, not here.
std::optional<RunItemRequest> parse_run_item(std::string_view path);

// The item's response: the run's file, or what is made of it; 404 for a run the store does not have or an
// item the run has none of (a sensor run's ROS YAML, the result of a run still capturing), with why. The
// tar streams (Response::stream).
Response run_item(const RunStore& store, const RunItemRequest& request);

}  // namespace handeye::http
