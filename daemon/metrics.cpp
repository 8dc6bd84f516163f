#include "daemon/metrics.hpp"

#include <fmt/format.h>

#include <cmath>

namespace handeye {
namespace {

// A sample's value as the format writes it: Go's float syntax, NaN for a value not measured.
std::string value(double v) {
  return std::isnan(v) ? "NaN" : fmt::format("{}", v);
}

void family(std::string& out, std::string_view name, std::string_view type, std::string_view help) {
  out += fmt::format("# HELP {} {}\n# TYPE {} {}\n", name, help, name, type);
}

}  // namespace

std::string metrics_text(const MetricsInput& in) {
  std::string out;
  family(out, "handeyed_state", "gauge", "The daemon's state (STATUS state=): 1 for the current one.");
  const StatusState now = status_state(in.status.state);
  for (StatusState s : {StatusState::idle, StatusState::running, StatusState::solving, StatusState::done,
                        StatusState::error, StatusState::aborted})
    out += fmt::format("handeyed_state{{state=\"{}\"}} {}\n", to_string(s), s == now ? 1 : 0);

  family(out, "handeyed_runs_total", "counter",
         "Runs that ended, by outcome (RUNS states): those on disk at start and each end since.");
  for (RunState s : {RunState::done, RunState::failed, RunState::error, RunState::aborted,
                     RunState::interrupted, RunState::broken}) {
    const auto n = in.outcomes.find(s);
    out += fmt::format("handeyed_runs_total{{outcome=\"{}\"}} {}\n", to_string(s),
                       n == in.outcomes.end() ? 0 : n->second);
  }

  family(out, "handeyed_result_k_mm", "gauge",
         "K of the active result (CALIB RESULT K=), mm; NaN without one.");
  out += fmt::format("handeyed_result_k_mm {}\n", value(in.K_mm.value_or(std::nan(""))));

  family(
      out, "handeyed_capture_seconds", "summary",
      "Each recorded capture, from the move to its pose to its images written (since the daemon started).");
  out += fmt::format("handeyed_capture_seconds_sum {}\nhandeyed_capture_seconds_count {}\n",
                     value(in.status.capture_s_total), in.status.captures_taken);

  family(out, "handeyed_device_errors_total", "counter",
         "Failed calls of the robot, the laser or the camera since the daemon started.");
  out += fmt::format("handeyed_device_errors_total {}\n", in.status.device_errors);

  family(out, "handeyed_mqtt_dropped_total", "counter",
         "MQTT events (alarms) dropped from the publisher's full outbox since the daemon started.");
  out += fmt::format("handeyed_mqtt_dropped_total {}\n", mqtt_dropped_total().load());
  return out;
}

std::atomic<std::uint64_t>& mqtt_dropped_total() {
  static std::atomic<std::uint64_t> dropped{0};
  return dropped;
}

}  // namespace handeye
