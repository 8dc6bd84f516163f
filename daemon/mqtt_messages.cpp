#include "daemon/mqtt_messages.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <ctime>

#include "daemon/http_api.hpp"
#include "daemon/service.hpp"

namespace handeye {
namespace {

MqttMessage retained(std::string_view prefix, std::string_view name, std::string payload) {
  return {mqtt_topic_of(prefix, name), std::move(payload), true};
}

// A read command's reply as its topic's JSON; nothing to say (ERR: none accepted) as an empty payload.
MqttMessage reply_message(std::string_view prefix, std::string_view name, const proto::Reply& reply,
                          http::Json (*answer)(const proto::Fields&)) {
  return retained(prefix, name, reply.ok ? answer(reply.fields).dump() : std::string());
}

}  // namespace

std::string mqtt_topic_of(std::string_view prefix, std::string_view name) {
  return fmt::format("{}/{}", prefix, name);
}

MqttMessage state_message(std::string_view prefix, const CalibStatus& status) {
  const http::Json all = http::status_json(status_fields(status));
  http::Json state;
  for (const char* key : {"state", "run", "progress", "error"}) state[key] = all.at(key);
  return retained(prefix, mqtt_topic::kState, state.dump());
}

MqttMessage result_message(std::string_view prefix, const RunStore& store) {
  const auto active = store.active_result();
  return retained(prefix, mqtt_topic::kResult, active ? active->document.dump() : std::string());
}

MqttMessage sensor_message(std::string_view prefix, const RunStore& store) {
  return reply_message(prefix, mqtt_topic::kSensor, sensor_result_reply(store), http::sensor_result_json);
}

MqttMessage robot_message(std::string_view prefix, const RunStore& store) {
  return reply_message(prefix, mqtt_topic::kRobot, robot_result_reply(store), http::robot_result_json);
}

MqttMessage online_message(std::string_view prefix, bool online) {
  return retained(prefix, mqtt_topic::kOnline, online ? "true" : "false");
}

// ISO 8601 in UTC to the millisecond: what a plant's tools parse without knowing the cell's time zone.
std::string utc_text(std::chrono::system_clock::time_point time) {
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(time.time_since_epoch()).count();
  const std::time_t seconds = static_cast<std::time_t>(ms / 1000 - (ms % 1000 < 0 ? 1 : 0));
  std::tm utc{};
  ::gmtime_r(&seconds, &utc);
  return fmt::format("{:%Y-%m-%dT%H:%M:%S}.{:03}Z", utc, (ms % 1000 + 1000) % 1000);
}

MqttMessage alarm_message(std::string_view prefix, const Alarm& alarm) {
  const http::Json body = {{"time", utc_text(alarm.time)}, {"kind", alarm.kind}, {"message", alarm.message}};
  return {mqtt_topic_of(prefix, mqtt_topic::kAlarm), body.dump(), false};
}

std::vector<MqttMessage> StatusTopics::changed(const CalibStatus& status) {
  std::vector<MqttMessage> out;
  if (MqttMessage state = state_message(prefix_, status); state.payload != state_) {
    state_ = state.payload;
    out.push_back(std::move(state));
  }
  // Each model's topic when another run's is accepted (the status names the run, the store has it).
  const auto follow = [&](std::optional<std::string>& last, const std::string& run,
                          MqttMessage (*message)(std::string_view, const RunStore&)) {
    if (last == run) return;
    last = run;
    out.push_back(message(prefix_, store_));
  };
  follow(result_, status.result, result_message);
  follow(sensor_, status.sensor, sensor_message);
  follow(robot_, status.robot, robot_message);
  return out;
}

MqttOutbox::MqttOutbox(size_t max_events) : max_events_(max_events) {
  assert(max_events_ > 0);
}

bool MqttOutbox::put(MqttMessage message) {
  if (message.retained) {
    const bool due = is_due(message.topic);
    retained_[message.topic] = std::move(message.payload);
    if (!due) due_.push_back({std::move(message.topic), std::nullopt});
    return true;
  }
  bool room = true;
  if (events_ == max_events_) {
    due_.erase(std::ranges::find_if(due_, [](const Due& d) { return d.event.has_value(); }));
    --events_;
    ++dropped_;
    room = false;
  }
  due_.push_back({{}, std::move(message)});
  ++events_;
  return room;
}

std::optional<MqttMessage> MqttOutbox::take() {
  if (due_.empty()) return std::nullopt;
  Due next = std::move(due_.front());
  due_.pop_front();
  if (!next.event) return MqttMessage{next.topic, retained_.at(next.topic), true};
  --events_;
  return std::move(next.event);
}

void MqttOutbox::again(MqttMessage message) {
  if (message.retained) {
    if (!is_due(message.topic)) due_.push_front({std::move(message.topic), std::nullopt});
  } else if (events_ == max_events_) {
    ++dropped_;
  } else {
    due_.push_front({{}, std::move(message)});
    ++events_;
  }
}

void MqttOutbox::resend_retained() {
  for (const auto& [topic, payload] : retained_)
    if (!is_due(topic)) due_.push_back({topic, std::nullopt});
}

bool MqttOutbox::is_due(std::string_view topic) const {
  return std::ranges::any_of(due_, [&](const Due& d) { return !d.event && d.topic == topic; });
}

}  // namespace handeye
