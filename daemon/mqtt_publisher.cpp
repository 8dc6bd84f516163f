#include "daemon/mqtt_publisher.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>
#include <mosquitto.h>
#include <spdlog/spdlog.h>

#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include "daemon/access.hpp"
#include "daemon/metrics.hpp"

namespace handeye {
namespace {

using Clock = std::chrono::steady_clock;

// How long one turn of the MQTT thread waits on the socket: how late a message published meanwhile goes
// out, and how soon a stop is seen.
constexpr int kTurnMs = 50;

std::string reason(int rc) {
  if (rc == MOSQ_ERR_KEEPALIVE)  // libmosquitto 2.0.11 has no text for it
    return fmt::format("no answer within the keepalive ({} s)", MqttPublisher::kKeepalive.count());
  return rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc);
}

// libmosquitto's global set-up, once per process (it is not thread-safe).
void init_library() {
  static std::once_flag once;
  std::call_once(once, [] { mosquitto_lib_init(); });
}

}  // namespace

struct MqttPublisher::Impl {
  Options options;
  mosquitto* mosq = nullptr;
  std::thread thread;

  mutable std::mutex mutex;  // guards stopping, outbox, drop_log
  std::condition_variable wake;
  bool stopping = false;
  MqttOutbox outbox;
  LogThrottle drop_log{1, std::chrono::seconds(60)};

  // The MQTT thread's alone (libmosquitto's callbacks run on it, within mosquitto_loop).
  enum class Link { down, connecting, up };
  Link link = Link::down;
  bool leaving = false;  // farewell(): its disconnect is no loss
  std::chrono::milliseconds retry = kRetryFirst;
  Clock::time_point next_attempt = Clock::now();
  std::map<int, Clock::time_point> in_flight;  // message id: when it was handed to libmosquitto
  LogThrottle link_log{1, std::chrono::seconds(60)};

  explicit Impl(Options o) : options(std::move(o)), outbox(options.max_events) {}
  ~Impl() {
    if (mosq) mosquitto_destroy(mosq);
  }

  std::string where() const { return fmt::format("{}:{}", options.host, options.port); }
  Result<void> configure();
  void run();
  void connect();
  void connected(int rc);
  void lost(const std::string& why);
  void send_due();
  bool acks_overdue() const;
  void farewell();
  void log_link(spdlog::level::level_enum level, const std::string& text);
};

Result<void> MqttPublisher::Impl::configure() {
  const auto refused = [&](std::string_view what, int rc) {
    return fail(ErrorKind::invalid, fmt::format("MQTT: {}: {}", what, reason(rc)));
  };
  mosq = mosquitto_new(options.client_id.c_str(), true, this);
  if (!mosq)
    return fail(ErrorKind::invalid, fmt::format("MQTT: cannot make a client: {}", std::strerror(errno)));
  // Every call is the MQTT thread's, which also runs the loop: what is published goes out in the loop's
  // turn, never written from inside mosquitto_publish (so that its acknowledgement comes after its id is
  // kept).
  mosquitto_threaded_set(mosq, true);
  if (!options.username.empty())
    if (int rc = mosquitto_username_pw_set(mosq, options.username.c_str(),
                                           options.password.empty() ? nullptr : options.password.c_str()))
      return refused("username", rc);
  if (!options.ca_file.empty())
    if (int rc = mosquitto_tls_set(mosq, options.ca_file.c_str(), nullptr, nullptr, nullptr, nullptr))
      return refused(fmt::format("TLS with {}", options.ca_file.string()), rc);
  if (int rc = mosquitto_will_set(mosq, options.online_topic.c_str(), 5, "false", options.qos, true))
    return refused("last will", rc);
  mosquitto_connect_callback_set(
      mosq, [](mosquitto*, void* self, int rc) { static_cast<Impl*>(self)->connected(rc); });
  mosquitto_disconnect_callback_set(mosq, [](mosquitto*, void* self, int rc) {
    static_cast<Impl*>(self)->lost(rc == 0 ? "disconnected" : reason(rc));
  });
  mosquitto_publish_callback_set(
      mosq, [](mosquitto*, void* self, int mid) { static_cast<Impl*>(self)->in_flight.erase(mid); });
  return {};
}

// The MQTT thread: down, it waits for the next attempt (or the stop); else one turn of the loop, then what
// is due.
void MqttPublisher::Impl::run() {
  std::unique_lock lock(mutex);
  while (!stopping) {
    if (link == Link::down) {
      if (!wake.wait_until(lock, next_attempt, [&] { return stopping; })) {
        lock.unlock();
        connect();
        lock.lock();
      }
      continue;
    }
    lock.unlock();
    if (const int rc = mosquitto_loop(mosq, kTurnMs, 1); rc != MOSQ_ERR_SUCCESS)
      lost(reason(rc));
    else if (acks_overdue())
      lost("the broker acknowledges nothing");
    send_due();
    lock.lock();
  }
  lock.unlock();
  farewell();
}

// Non-blocking: the TCP connection and the TLS handshake go on in the loop's turns, and a broker that
// never answers is dropped after the keepalive.
void MqttPublisher::Impl::connect() {
  link = Link::connecting;
  const int rc =
      mosquitto_connect_async(mosq, options.host.c_str(), options.port, static_cast<int>(kKeepalive.count()));
  if (rc != MOSQ_ERR_SUCCESS) lost(reason(rc));
}

void MqttPublisher::Impl::connected(int rc) {
  if (rc != 0) return lost(fmt::format("refused: {}", mosquitto_connack_string(rc)));
  link = Link::up;
  retry = kRetryFirst;
  in_flight.clear();
  {
    std::lock_guard lock(mutex);
    outbox.put({options.online_topic, "true", true});
    outbox.resend_retained();
  }
  link_log = LogThrottle{1, std::chrono::seconds(60)};  // the next failure is news
  spdlog::info("MQTT: connected to {} as {}", where(), options.client_id);
}

// Down until the next attempt, each later than the last up to kRetryMost; said once a minute at most.
void MqttPublisher::Impl::lost(const std::string& why) {
  if (link == Link::down) return;
  const bool was_up = link == Link::up;
  link = Link::down;
  in_flight.clear();
  if (leaving) return;
  log_link(spdlog::level::warn,
           fmt::format("MQTT: {} {}: {}; trying again in {} ms (and on)",
                       was_up ? "lost the broker" : "cannot connect to", where(), why, retry.count()));
  next_attempt = Clock::now() + retry;
  retry = std::min(retry * 2, std::chrono::duration_cast<std::chrono::milliseconds>(kRetryMost));
}

void MqttPublisher::Impl::log_link(spdlog::level::level_enum level, const std::string& text) {
  int suppressed = 0;
  if (link_log.allow("link", Clock::now(), suppressed))
    spdlog::log(level, "{}{}", text, suppressed ? fmt::format(" ({} more not logged)", suppressed) : "");
}

// A broker that answers pings but acknowledges no message would hold the outbox for ever.
bool MqttPublisher::Impl::acks_overdue() const {
  const auto oldest = Clock::now() - 3 * kKeepalive;
  for (const auto& [mid, sent] : in_flight)
    if (sent < oldest) return true;
  return false;
}

void MqttPublisher::Impl::send_due() {
  while (link == Link::up && in_flight.size() < kMaxInFlight) {
    std::optional<MqttMessage> next;
    {
      std::lock_guard lock(mutex);
      next = outbox.take();
    }
    if (!next) return;
    int mid = 0;
    const int rc = mosquitto_publish(mosq, &mid, next->topic.c_str(), static_cast<int>(next->payload.size()),
                                     next->payload.data(), options.qos, next->retained);
    if (rc != MOSQ_ERR_SUCCESS) {
      {
        std::lock_guard lock(mutex);
        outbox.again(std::move(*next));
      }
      return lost(reason(rc));
    }
    in_flight.emplace(mid, Clock::now());
  }
}

// Online false, said while the broker answers (within kStopWithin), then a clean disconnect. A broker that
// is down or mute gets nothing: its last will says it.
void MqttPublisher::Impl::farewell() {
  if (link != Link::up) return;
  leaving = true;
  const auto deadline = Clock::now() + kStopWithin;
  int mid = 0;
  if (mosquitto_publish(mosq, &mid, options.online_topic.c_str(), 5, "false", options.qos, true) ==
      MOSQ_ERR_SUCCESS) {
    in_flight.emplace(mid, Clock::now());
    while (link == Link::up && in_flight.contains(mid) && Clock::now() < deadline)
      if (const int rc = mosquitto_loop(mosq, kTurnMs, 1); rc != MOSQ_ERR_SUCCESS) lost(reason(rc));
  }
  mosquitto_disconnect(mosq);
  while (link == Link::up && Clock::now() < deadline)
    if (mosquitto_loop(mosq, kTurnMs, 1) != MOSQ_ERR_SUCCESS) break;
}

MqttPublisher::MqttPublisher(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Result<std::unique_ptr<MqttPublisher>> MqttPublisher::start(Options options) {
  init_library();
  auto impl = std::make_unique<Impl>(std::move(options));
  if (auto ok = impl->configure(); !ok) return std::unexpected(ok.error());
  impl->thread = std::thread([p = impl.get()] { p->run(); });
  return std::unique_ptr<MqttPublisher>(new MqttPublisher(std::move(impl)));
}

MqttPublisher::~MqttPublisher() {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stopping = true;
  }
  impl_->wake.notify_one();
  impl_->thread.join();
}

void MqttPublisher::publish(MqttMessage message) {
  std::lock_guard lock(impl_->mutex);
  if (impl_->outbox.put(std::move(message))) return;
  mqtt_dropped_total().fetch_add(1);
  int suppressed = 0;
  if (impl_->drop_log.allow("drop", Clock::now(), suppressed))
    spdlog::warn("MQTT: the outbox is full ({} events wait for {}): the oldest event dropped{}",
                 impl_->options.max_events, impl_->where(),
                 suppressed ? fmt::format(" ({} more since)", suppressed) : "");
}

std::uint64_t MqttPublisher::dropped() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->outbox.dropped();
}

Result<std::unique_ptr<MqttReporter>> MqttReporter::start(const MqttConfig& config, Calibrator& calibrator,
                                                          const RunStore& store) {
  auto publisher =
      MqttPublisher::start({.host = config.host,
                            .port = config.port,
                            .client_id = "handeyed-" + config.cell,
                            .username = config.username,
                            .password = config.password,
                            .ca_file = config.ca_file,
                            .qos = config.qos,
                            .online_topic = mqtt_topic_of(config.prefix(), mqtt_topic::kOnline)});
  if (!publisher) return std::unexpected(publisher.error());
  auto reporter = std::unique_ptr<MqttReporter>(new MqttReporter(config, store, std::move(*publisher)));
  reporter->changed(calibrator.status());
  calibrator.set_listener({.on_change = [r = reporter.get()](const CalibStatus& s) { r->changed(s); },
                           .on_alarm = [r = reporter.get()](const Alarm& a) { r->alarm(a); }});
  return reporter;
}

MqttReporter::MqttReporter(const MqttConfig& config, const RunStore& store,
                           std::unique_ptr<MqttPublisher> publisher)
    : prefix_(config.prefix()), topics_(config.prefix(), store), publisher_(std::move(publisher)) {}

void MqttReporter::changed(const CalibStatus& status) {
  for (MqttMessage& m : topics_.changed(status)) publisher_->publish(std::move(m));
}

void MqttReporter::alarm(const Alarm& alarm) {
  spdlog::info("alarm {}: {}", alarm.kind, alarm.message);
  publisher_->publish(alarm_message(prefix_, alarm));
}

}  // namespace handeye
