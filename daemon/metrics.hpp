#pragma once
// GET /metrics: the daemon's figures in the Prometheus text exposition format (version 0.0.4), each name
// prefixed handeyed_ and documented in proto/HTTP.md. Pure: it formats what it is given.

#include <atomic>
#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "calib/run_state.hpp"
#include "daemon/calibrator.hpp"

namespace handeye {

inline constexpr const char* kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

struct MetricsInput {
  CalibStatus status;
  std::map<RunState, std::uint64_t> outcomes;  // RunStore::outcomes()
  std::optional<double> K_mm;                  // of the active result, if any
};
std::string metrics_text(const MetricsInput& in);

// Events the MQTT publisher dropped from its full outbox (handeyed_mqtt_dropped_total): counted where they
// are dropped, read by metrics_text, so that the HTTP server needs no handle on the publisher.
std::atomic<std::uint64_t>& mqtt_dropped_total();

}  // namespace handeye
