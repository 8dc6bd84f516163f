#pragma once
// What handeyed publishes to the plant's broker (DESIGN.md 15, proto/MQTT.md), apart from the broker: the
// topics and their JSON made from the status, the run store and the alarms, which of them a change of the
// status changes, and the outbox where they wait for the broker. Pure: no sockets, no threads (the
// publisher, daemon/mqtt_publisher, sends what the outbox hands it).

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/calibrator.hpp"
#include "daemon/run_store.hpp"

namespace handeye {

struct MqttMessage {
  std::string topic;
  // On a retained topic an empty payload makes the broker forget the topic's message: what the daemon
  // publishes when there is nothing to say (no accepted result), so that a stale one does not stay.
  std::string payload;
  bool retained = false;
  bool operator==(const MqttMessage&) const = default;
};

// The topics under a prefix (mqtt.topic_prefix): `<prefix>/<name>`.
namespace mqtt_topic {
inline constexpr std::string_view kState = "state", kResult = "result", kSensor = "sensor", kRobot = "robot",
                                  kOnline = "online", kAlarm = "alarm";
}
std::string mqtt_topic_of(std::string_view prefix, std::string_view name);

// Each topic's message. state: {"state", "run", "progress", "error"}, the values of GET /api/v1/status;
// result: the active handeye-result/1; sensor and robot: SENSOR RESULT's and ROBOT RESULT's fields (the
// JSON of daemon/http_api); online: true or false; alarm (not retained): {"time", "kind", "message"},
// the time in UTC ("2024-05-01T12:00:00.250Z").
MqttMessage state_message(std::string_view prefix, const CalibStatus& status);
MqttMessage result_message(std::string_view prefix, const RunStore& store);
MqttMessage sensor_message(std::string_view prefix, const RunStore& store);
MqttMessage robot_message(std::string_view prefix, const RunStore& store);
MqttMessage online_message(std::string_view prefix, bool online);
std::string utc_text(std::chrono::system_clock::time_point time);  // alarm's "time"
MqttMessage alarm_message(std::string_view prefix, const Alarm& alarm);

// The retained topics the status and the store say, and which of them a change of the status changes:
// the state when one of its four values changes (not every pose read or phase), the result, the sensor
// or the robot when another run's is accepted.
class StatusTopics {
 public:
  StatusTopics(std::string prefix, const RunStore& store) : prefix_(std::move(prefix)), store_(store) {}
  // Those that changed since the last call; the first call gives them all.
  std::vector<MqttMessage> changed(const CalibStatus& status);

 private:
  std::string prefix_;
  const RunStore& store_;
  std::optional<std::string> state_;                    // the payload last given
  std::optional<std::string> result_, sensor_, robot_;  // the runs of those last given
};

// The messages waiting for the broker, bounded: a retained topic keeps only its latest value (so the
// retained never overflow), and at most max_events events wait, the oldest dropped first. Oldest first
// out, a retained topic in the place of its first change since it was last sent.
class MqttOutbox {
 public:
  explicit MqttOutbox(size_t max_events);  // at least 1
  // False when an event had to be dropped to make room.
  bool put(MqttMessage message);
  std::optional<MqttMessage> take();
  // What take() gave and could not be sent: first out again (a retained topic with its latest value; an
  // event only while there is room).
  void again(MqttMessage message);
  // On every (re)connect: each retained topic's latest value is to be sent again.
  void resend_retained();
  std::uint64_t dropped() const { return dropped_; }
  size_t waiting() const { return due_.size(); }

 private:
  bool is_due(std::string_view topic) const;
  struct Due {
    std::string topic;                 // a retained topic, whose latest payload goes
    std::optional<MqttMessage> event;  // or an event
  };
  size_t max_events_;
  std::map<std::string, std::string, std::less<>> retained_;  // each retained topic's latest payload
  std::deque<Due> due_;
  size_t events_ = 0;  // of due_
  std::uint64_t dropped_ = 0;
};

}  // namespace handeye
