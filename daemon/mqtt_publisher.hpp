#pragma once
// The plant's MQTT broker (DESIGN.md 15, proto/MQTT.md), through libmosquitto (Debian's libmosquitto).
//
// MqttPublisher is the broker's side: publish() hands a message to a bounded outbox (daemon/mqtt_messages)
// and returns; it never waits on the broker, so that no run is ever delayed by one that is down, slow or
// refusing. One thread of its own (the MQTT thread) makes every libmosquitto call: it connects without
// blocking (mosquitto_connect_async; the host's name, when it is one, is looked up there), retries a
// broker that is down or refuses with a backoff (kRetry*), keeps the connection alive (kKeepalive: a broker
// that stops answering is dropped and retried), sends what the outbox hands it with at most kMaxInFlight
// messages unacknowledged, and on every (re)connect sends every retained topic's latest value again. The
// last will is `false` on the online topic (retained), `true` once connected; a stop says `false` itself
// and disconnects within kStopWithin, whatever the broker does.
//
// MqttReporter is the cell on the broker: the retained topics from the calibrator's status and the store,
// on start and on every change (the calibrator's StatusListener), and the calibrator's alarms.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "core/error.hpp"
#include "daemon/calibrator.hpp"
#include "daemon/config.hpp"
#include "daemon/mqtt_messages.hpp"
#include "daemon/run_store.hpp"

namespace handeye {

class MqttPublisher {
 public:
  struct Options {
    std::string host;  // a name or a numeric address
    std::uint16_t port = 1883;
    std::string client_id;
    std::string username;  // empty: anonymous
    std::string password;
    std::filesystem::path ca_file;  // set: TLS, the broker's certificate checked against it and the host
    int qos = 1;
    std::string online_topic;  // the last will's topic
    size_t max_events = 100;   // events waiting, beyond which the oldest are dropped
  };
  static constexpr std::chrono::seconds kKeepalive{10};
  static constexpr std::chrono::milliseconds kRetryFirst{500}, kRetryMost{8000};
  static constexpr size_t kMaxInFlight = 16;
  static constexpr std::chrono::milliseconds kStopWithin{1500};

  // Fails only when libmosquitto refuses the options (a CA file it cannot use); a broker that cannot be
  // reached is retried, never an error.
  static Result<std::unique_ptr<MqttPublisher>> start(Options options);
  ~MqttPublisher();
  MqttPublisher(const MqttPublisher&) = delete;
  MqttPublisher& operator=(const MqttPublisher&) = delete;

  // From any thread; never blocks on the broker.
  void publish(MqttMessage message);
  std::uint64_t dropped() const;  // events dropped from a full outbox

 private:
  struct Impl;
  explicit MqttPublisher(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

class MqttReporter {
 public:
  // Publishes the retained topics as they are now, then listens to `calibrator`: made before the Service
  // (whose worker changes the calibrator) and destroyed after it.
  static Result<std::unique_ptr<MqttReporter>> start(const MqttConfig& config, Calibrator& calibrator,
                                                     const RunStore& store);
  void alarm(const Alarm& alarm);

 private:
  MqttReporter(const MqttConfig& config, const RunStore& store, std::unique_ptr<MqttPublisher> publisher);
  void changed(const CalibStatus& status);
  std::string prefix_;
  StatusTopics topics_;  // the listener's calls come one at a time
  std::unique_ptr<MqttPublisher> publisher_;
};

}  // namespace handeye
