// MQTT to the plant's broker (DESIGN.md 15, proto/MQTT.md): the [mqtt] section's reader, the messages and
// the outbox on their own, then the daemon binary on the simulated cell (handeyed --sim --config FILE with
// [mqtt]) against a real broker (Debian's mosquitto, in the test's network namespace), read with
// mosquitto_sub and compared with the line protocol's answers of the same daemon.

#include <fmt/format.h>
#include <pwd.h>
#include <sys/stat.h>

#include "daemon/config.hpp"
#include "daemon/http_api.hpp"
#include "daemon/mqtt_messages.hpp"
#include "daemon/service.hpp"
#include "tests/support/daemon_fixture.hpp"
#include "tests/support/result_document.hpp"

namespace handeye::testing {
namespace {

using nlohmann::json;

// A file of the test's, readable as `mode` says.
fs::path write_file(const fs::path& file, const std::string& text, mode_t mode = 0600) {
  std::ofstream(file) << text;
  ::chmod(file.c_str(), mode);
  return file;
}

class MqttSection : public Daemon {
 protected:
  // Over a configuration of defaults each time.
  Result<void> apply(const std::string& toml) {
    config_ = {};
    return apply_sim_sections(write_file(dir_ / "cell.toml", toml), config_);
  }
  static constexpr const char* kSimOnly = "\n(with --sim only [daemon], [validate], [mqtt] are read from it)";
  std::string error(const std::string& toml) {
    const auto ok = apply(toml);
    return ok ? std::string("(accepted)") : ok.error().message;
  }
  DaemonConfig config_;
};

TEST_F(MqttSection, OffUnlessAHostIsSetAndEveryKeyRead) {
  ASSERT_TRUE(apply("[daemon]\n"));
  EXPECT_TRUE(config_.mqtt.host.empty());
  write_file(dir_ / "password", "s3cret pass\n");
  write_file(dir_ / "ca.pem", "-----BEGIN CERTIFICATE-----\n");
  ASSERT_TRUE(
      apply("[mqtt]\nhost = \"broker.plant\"\nport = 8883\ncell = \"cell-7\"\nusername = \"cell7\"\n"
            "password_file = \"password\"\nca_file = \"ca.pem\"\nqos = 2\n"));
  const MqttConfig& m = config_.mqtt;
  EXPECT_EQ(m.host, "broker.plant");
  EXPECT_EQ(m.port, 8883);
  EXPECT_EQ(m.prefix(), "handeyed/cell-7");
  EXPECT_EQ(m.username, "cell7");
  EXPECT_EQ(m.password, "s3cret pass");   // the line, not its end
  EXPECT_EQ(m.ca_file, dir_ / "ca.pem");  // beside the file that names it
  EXPECT_EQ(m.qos, 2);
  EXPECT_FALSE(apply("[mqtt]\nhost = \"10.0.0.9\"\ncell = \"c\"\ntopic_prefix = \"plant/line 2\"\n"));
  ASSERT_TRUE(apply("[mqtt]\nhost = \"10.0.0.9\"\ncell = \"c\"\ntopic_prefix = \"plant/line2/c\"\n"));
  EXPECT_EQ(config_.mqtt.prefix(), "plant/line2/c");
  EXPECT_EQ(config_.mqtt.port, 1883);
  EXPECT_EQ(config_.mqtt.qos, 1);
}

// Each problem names the file, line and column, the key, what was expected and what was found.
TEST_F(MqttSection, ErrorsAreLocated) {
  const std::string file = (dir_ / "cell.toml").string();
  EXPECT_EQ(error("[mqtt]\nhost = \"b\"\ncell = \"c\"\nqos = 3\n"),
            file + ":4:7: mqtt.qos: 3 is outside 0..2" + kSimOnly);
  EXPECT_EQ(error("[mqtt]\nhost = \"b\"\ncell = \"c\"\nport = \"1883\"\n"),
            file + ":4:8: mqtt.port: expected an integer, got a string" + kSimOnly);
  EXPECT_EQ(error("[mqtt]\nhost = \"b\"\ncell = \"a/b\"\n"),
            file +
                ":3:8: mqtt.cell: expected a name of 1..128 printable characters without spaces, '/', '+' "
                "or '#', got \"a/b\"" +
                kSimOnly);
  EXPECT_EQ(error("[mqtt]\nhost = \"b\"\ntopic_prefix = \"plant/#\"\ncell = \"c\"\n"),
            file +
                ":3:16: mqtt.topic_prefix: expected topic levels without spaces, '+', '#' or a '/' at "
                "either end, got \"plant/#\"" +
                kSimOnly);
  EXPECT_EQ(error("[mqtt]\nhost = \"b\"\n"),
            file +
                ":2:8: mqtt.host: needs mqtt.cell too (the cell's name: its client id and topics "
                "handeyed/<cell>)" +
                kSimOnly);
  EXPECT_NE(error("[mqtt]\nhost = \"b\"\ncell = \"c\"\nhostname = \"x\"\n").find("mqtt.hostname"),
            std::string::npos);
  EXPECT_NE(
      error("[mqtt]\nhost = \"b\"\ncell = \"c\"\nca_file = \"missing.pem\"\n").find(":4:11: mqtt.ca_file:"),
      std::string::npos);
  // [check] is to come beside them; [robot] is not the simulated cell's to take.
  EXPECT_EQ(error("[robot]\nport = 1\n"), file + ":2:8: unknown key \"robot.port\"" + kSimOnly);
}

// The password is in plain text: a file others may read is refused, and says its mode.
TEST_F(MqttSection, APasswordFileOnlyItsOwnerMayRead) {
  const fs::path password = write_file(dir_ / "password", "s3cret\n", 0640);
  const std::string file = (dir_ / "cell.toml").string();
  const std::string toml =
      "[mqtt]\nhost = \"b\"\ncell = \"c\"\nusername = \"u\"\npassword_file = \"password\"\n";
  EXPECT_EQ(error(toml),
            fmt::format("{}:5:17: mqtt.password_file: {} may be read by others (mode 0640): expected "
                        "mode 0600 (chmod 600 it){}",
                        file, password.string(), kSimOnly));
  ::chmod(password.c_str(), 0604);
  EXPECT_NE(error(toml).find("(mode 0604)"), std::string::npos);
  ::chmod(password.c_str(), 0600);
  EXPECT_EQ(error(toml), "(accepted)");
  EXPECT_EQ(config_.mqtt.password, "s3cret");
  EXPECT_NE(error("[mqtt]\nhost = \"b\"\ncell = \"c\"\npassword_file = \"password\"\n")
                .find(":4:17: mqtt.password_file: needs mqtt.username too"),
            std::string::npos);
  write_file(dir_ / "empty", "\n");
  EXPECT_NE(error("[mqtt]\nhost = \"b\"\ncell = \"c\"\nusername = \"u\"\npassword_file = \"empty\"\n")
                .find("holds no password"),
            std::string::npos);
}

// Retained topics keep their latest value, however many changes wait; events are bounded, the oldest
// dropped first and counted; a reconnect sends every retained topic again.
TEST(MqttOutbox, RetainedKeepTheirLatestAndEventsDropTheOldest) {
  MqttOutbox box(3);
  for (int i = 0; i < 1000; ++i) EXPECT_TRUE(box.put({"p/state", std::to_string(i), true}));
  for (int i = 0; i < 5; ++i) EXPECT_EQ(box.put({"p/alarm", fmt::format("a{}", i), false}), i < 3);
  EXPECT_TRUE(box.put({"p/result", "r", true}));
  EXPECT_EQ(box.dropped(), 2u);
  EXPECT_EQ(box.waiting(), 5u);
  const std::vector<MqttMessage> expected = {{"p/state", "999", true},
                                             {"p/alarm", "a2", false},
                                             {"p/alarm", "a3", false},
                                             {"p/alarm", "a4", false},
                                             {"p/result", "r", true}};
  for (const MqttMessage& m : expected) EXPECT_EQ(box.take(), m);
  EXPECT_FALSE(box.take());
  box.resend_retained();
  box.resend_retained();  // once each
  EXPECT_EQ(box.take(), (MqttMessage{"p/result", "r", true}));
  EXPECT_TRUE(box.put({"p/result", "r2", true}));
  // What could not be sent goes first, with the latest value; a newer value is never replaced by it.
  box.again({"p/state", "999", true});
  EXPECT_EQ(box.take(), (MqttMessage{"p/state", "999", true}));
  box.put({"p/state", "1000", true});
  box.again({"p/state", "999", true});
  EXPECT_EQ(box.take(), (MqttMessage{"p/result", "r2", true}));
  EXPECT_EQ(box.take(), (MqttMessage{"p/state", "1000", true}));
  EXPECT_FALSE(box.take());
}

// The state's four values of GET /api/v1/status, published when one of them changes (not a pose read or
// a phase); a model's topic when another is accepted, from the store; nothing to say: an empty payload.
class MqttTopics : public Daemon {};  // a directory of the test's for the store

TEST_F(MqttTopics, FollowTheStatusAndTheStore) {
  RunStore store(dir_ / "data");
  ASSERT_TRUE(store.open());
  StatusTopics topics("handeyed/c7", store);
  CalibStatus s;
  const std::vector<MqttMessage> first = topics.changed(s);
  ASSERT_EQ(first.size(), 4u);
  EXPECT_EQ(first[0], (MqttMessage{"handeyed/c7/state",
                                   R"({"state":"idle","run":null,"progress":[0,0],"error":null})", true}));
  for (size_t i = 1; i < 4; ++i) EXPECT_EQ(first[i].payload, "") << first[i].topic;
  EXPECT_EQ(first[1].topic, "handeyed/c7/result");
  EXPECT_EQ(first[2].topic, "handeyed/c7/sensor");
  EXPECT_EQ(first[3].topic, "handeyed/c7/robot");
  s.phase = RunPhase::moving;
  s.pose = EpsonPose{1, 2, 3, 4, 5, 6};
  s.captures = 3;
  EXPECT_TRUE(topics.changed(s).empty());
  s.state = RunState::running;
  s.run = "20240101-120000";
  s.total = 6;
  s.progress = 2;
  s.error = Error{ErrorKind::device, "the camera \"cam0\" timed out"};
  auto changed = topics.changed(s);
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_EQ(json::parse(changed[0].payload), (json{{"state", "running"},
                                                   {"run", "20240101-120000"},
                                                   {"progress", {2, 6}},
                                                   {"error", "the camera \"cam0\" timed out"}}));
  // The same values as the HTTP API's, made from the same STATUS fields.
  const http::Json api = http::status_json(status_fields(s));
  for (const char* key : {"state", "run", "progress", "error"})
    EXPECT_EQ(json::parse(changed[0].payload)[key], json::parse(api[key].dump())) << key;

  ASSERT_TRUE(store.accept(result_document("20240101-120000")));
  s.result = "20240101-120000";
  changed = topics.changed(s);
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_EQ(changed[0].topic, "handeyed/c7/result");
  EXPECT_EQ(json::parse(changed[0].payload), store.active_result()->document);
  EXPECT_TRUE(topics.changed(s).empty());
}

TEST(MqttMessages, AnAlarmSaysWhenInUtcWhatAndWhy) {
  const Alarm alarm{std::chrono::system_clock::time_point(std::chrono::milliseconds(1714564800250)),
                    std::string(kRunFailed), "result not accepted: K 0.4 mm > 0.1 mm"};
  const MqttMessage m = alarm_message("plant/c1", alarm);
  EXPECT_EQ(m.topic, "plant/c1/alarm");
  EXPECT_FALSE(m.retained);
  EXPECT_EQ(json::parse(m.payload), (json{{"time", "2024-05-01T12:00:00.250Z"},
                                          {"kind", "run_failed"},
                                          {"message", "result not accepted: K 0.4 mm > 0.1 mm"}}));
  EXPECT_EQ(online_message("plant/c1", false), (MqttMessage{"plant/c1/online", "false", true}));
}

// A mosquitto broker of the test's, on a free port of the namespace's 127.0.0.1; stopped, killed and
// started again on the same port. With TLS: a CA and the broker's certificate for 127.0.0.1 made with
// openssl, and a password file.
class Broker {
 public:
  struct Tls {
    fs::path ca, cert, key, passwords;
  };
  Broker(fs::path dir, std::optional<Tls> tls = std::nullopt)
      : dir_(std::move(dir)), port_(static_cast<std::uint16_t>(free_tcp_port())), tls_(std::move(tls)) {
    std::ofstream conf(dir_ / "broker.conf");
    // As root it would become user mosquitto, who may not read the test's files.
    conf << fmt::format("per_listener_settings false\npersistence false\nuser {}\nlistener {} 127.0.0.1\n",
                        ::getpwuid(::geteuid())->pw_name, port_);
    if (tls_)
      conf << fmt::format("cafile {}\ncertfile {}\nkeyfile {}\npassword_file {}\nallow_anonymous false\n",
                          tls_->ca.string(), tls_->cert.string(), tls_->key.string(),
                          tls_->passwords.string());
    else
      conf << "allow_anonymous true\n";
  }
  void start() {
    process_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{"/usr/sbin/mosquitto", "-c", (dir_ / "broker.conf").string()},
        (dir_ / "broker.log").string());
    for (int i = 0; i < 100 && !listening(); ++i) std::this_thread::sleep_for(50ms);
    ASSERT_TRUE(listening()) << "mosquitto did not listen on " << port_;
  }
  void kill() {
    process_->signal(SIGKILL);
    process_->wait(5s);
    process_.reset();
  }
  std::uint16_t port() const { return port_; }
  // mosquitto_sub's options to reach it (as user `user`, with `password`).
  std::string client_options(const std::string& user = "", const std::string& password = "") const {
    std::string options = fmt::format("-h 127.0.0.1 -p {}", port_);
    if (tls_) options += fmt::format(" --cafile {}", tls_->ca.string());
    if (!user.empty()) options += fmt::format(" -u {} -P {}", user, password);
    return options;
  }

 private:
  bool listening() const { return RawPlc(port_, 1).connected(); }
  fs::path dir_;
  std::uint16_t port_;
  std::optional<Tls> tls_;
  std::unique_ptr<ChildProcess> process_;
};

constexpr const char* kPrefix = "handeyed/cell7";

// A payload as JSON; what is no JSON (nothing, say) as a discarded value that equals no other.
json parsed(const std::string& payload) {
  return json::parse(payload, nullptr, false);
}

class Mqtt : public Daemon {
 protected:
  // The daemon on the simulated cell with [mqtt] (and `more`, other sections of --config FILE).
  std::unique_ptr<ChildProcess> start(const std::string& mqtt, const std::string& more = kShortRun) {
    std::ofstream(dir_ / "handeyed.toml")
        << (mqtt.empty() ? "" : "[mqtt]\ncell = \"cell7\"\n" + mqtt) << more;
    return start_sim_daemon_in(kCalibratedSensorIdealArm, {"--config", (dir_ / "handeyed.toml").string()});
  }
  static std::string mqtt_to(const Broker& broker) {
    return fmt::format("host = \"127.0.0.1\"\nport = {}\n", broker.port());
  }
  // Six poses are enough for the path under test, not for the shipped limits.
  static constexpr const char* kShortRun = "[validate]\nmin_used = 6\nmax_std_mm = 5\nmax_std_deg = 5\n";

  // The retained messages under the prefix as a subscriber gets them on subscribing: topic to payload.
  std::map<std::string, std::string> retained(const Broker& broker, const std::string& options = "") {
    const CommandRun sub =
        run_command(fmt::format("mosquitto_sub {} {} -v --retained-only -W 2 -t '{}/#' 2>/dev/null",
                                broker.client_options(), options, kPrefix));
    std::map<std::string, std::string> topics;
    std::istringstream lines(sub.output);
    for (std::string line; std::getline(lines, line);)
      if (const size_t space = line.find(' '); space != std::string::npos)
        topics[line.substr(0, space)] = line.substr(space + 1);
    return topics;
  }
  // Until the retained topic says `payload`, as JSON (within `within`): the last retained messages.
  std::map<std::string, std::string> retained_until(const Broker& broker, const std::string& topic,
                                                    const std::string& payload, std::chrono::seconds within,
                                                    const std::string& options = "") {
    const auto deadline = std::chrono::steady_clock::now() + within;
    std::map<std::string, std::string> now;
    do {
      now = retained(broker, options);
      if (parsed(now[topic]) == parsed(payload)) break;
    } while (std::chrono::steady_clock::now() < deadline);
    return now;
  }
  // A subscriber that stays: each line "topic payload" as it arrives.
  std::unique_ptr<ChildProcess> subscribe(const Broker& broker, const std::string& topic,
                                          const std::string& options = "") {
    auto sub = std::make_unique<ChildProcess>(
        std::vector<std::string>{
            "/bin/sh", "-c",
            fmt::format("exec mosquitto_sub {} {} -v -t '{}'", broker.client_options(), options, topic)},
        (dir_ / "sub.err").string());
    std::this_thread::sleep_for(500ms);  // subscribed
    return sub;
  }
  // CALIB START poses=6 to its end: the run's id and how long it took.
  std::pair<std::string, std::chrono::duration<double>> run(Plc& plc) {
    const auto begun = std::chrono::steady_clock::now();
    const proto::Reply started = plc.ask("CALIB START poses=6");
    EXPECT_TRUE(started.ok) << started.message;
    const proto::Reply end = plc.wait_run();
    EXPECT_EQ(end.get("state"), "done") << end.get("error").value_or("");
    return {std::string(started.get("run").value_or("")), std::chrono::steady_clock::now() - begun};
  }
  // STATUS's four values as the state topic gives them.
  static json state_of(const proto::Reply& status) {
    const http::Json all = http::status_json(status.fields);
    json state;
    for (const char* key : {"state", "run", "progress", "error"}) state[key] = json::parse(all[key].dump());
    return state;
  }
  bool log_has(const std::string& text) {
    std::ifstream in(dir_ / "handeyed.log");
    return std::string((std::istreambuf_iterator<char>(in)), {}).find(text) != std::string::npos;
  }
};

std::string topic(const char* name) {
  return fmt::format("{}/{}", kPrefix, name);
}

// (a) state, result and online arrive retained and say what the line protocol says; the state on every
// change of progress.
TEST_F(Mqtt, StateResultAndOnlineArriveRetainedAndAgreeWithTheLineProtocol) {
  Broker broker(dir_);
  broker.start();
  auto daemon = start(mqtt_to(broker));
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  auto before = retained_until(broker, topic("online"), "true", 20s);
  EXPECT_EQ(before[topic("online")], "true");
  EXPECT_EQ(json::parse(before[topic("state")]), state_of(plc.ask("STATUS")));
  EXPECT_FALSE(before.contains(topic("result"))) << "no result yet";
  EXPECT_FALSE(before.contains(topic("sensor")));
  EXPECT_FALSE(before.contains(topic("robot")));

  auto states = subscribe(broker, topic("state"));
  const auto [id, took] = run(plc);
  const proto::Reply status = plc.ask("STATUS");
  const auto after = retained_until(broker, topic("state"), state_of(status).dump(), 10s);
  EXPECT_EQ(json::parse(after.at(topic("state"))), state_of(status));
  EXPECT_EQ(json::parse(after.at(topic("state")))["state"], "done");
  const json result = json::parse(after.at(topic("result")));
  EXPECT_EQ(result, read_json(dir_ / "data" / "runs" / id / "result.json"));
  const proto::Reply line_result = plc.ask("CALIB RESULT");
  EXPECT_EQ(result.value("run", ""), line_result.get("run"));
  EXPECT_EQ(proto::format_number(result["K_mm"].get<double>(), proto::kFitDecimals), line_result.get("K"));
  EXPECT_EQ(after.at(topic("online")), "true");

  // Every pose of the run moved the state on: each progress in turn, then solving, then done (changes
  // closer together than a message's way out may come as the latest of them: the last pose's progress
  // with solving).
  std::vector<json> seen;
  while (auto line = states->read_line(2s)) seen.push_back(json::parse(line->substr(line->find(' ') + 1)));
  std::vector<int> progress;
  std::vector<std::string> states_of_run;
  for (const json& s : seen) {
    if (s["run"] != id) continue;
    if (progress.empty() || progress.back() != s["progress"][0]) progress.push_back(s["progress"][0]);
    if (states_of_run.empty() || states_of_run.back() != s["state"]) states_of_run.push_back(s["state"]);
  }
  EXPECT_EQ(progress, (std::vector<int>{0, 1, 2, 3, 4, 5, 6})) << json(seen).dump();
  EXPECT_EQ(states_of_run, (std::vector<std::string>{"running", "solving", "done"})) << json(seen).dump();
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back(), state_of(status));

  // A daemon that stops says so itself.
  daemon->signal(SIGTERM);
  EXPECT_TRUE(daemon->wait(20s));
  EXPECT_EQ(retained(broker)[topic("online")], "false");
}

// (b) A broker killed during a run and brought back: the run takes as long as one with no broker at all,
// the retained topics are there again with the latest values, and a daemon SIGKILLed leaves its last
// will.
TEST_F(Mqtt, ABrokerKilledDuringARunDelaysNothingAndGetsTheLatestAgain) {
  std::chrono::duration<double> alone{};
  {
    auto daemon = start("");
    Plc plc(port_);
    ASSERT_TRUE(plc.connect());
    alone = run(plc).second;
    daemon->signal(SIGTERM);
    daemon->wait(20s);
  }
  Broker broker(dir_);
  broker.start();
  auto daemon = start(mqtt_to(broker));
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_EQ(retained_until(broker, topic("online"), "true", 20s)[topic("online")], "true");
  std::thread killer([&] {
    std::this_thread::sleep_for(1s);
    broker.kill();
    std::this_thread::sleep_for(4s);
    broker.start();  // while the run goes on (it takes some 8 s)
  });
  const auto [id, took] = run(plc);
  killer.join();
  std::cout << fmt::format("a run alone {:.1f} s, with the broker killed and back {:.1f} s\n", alone.count(),
                           took.count());
  EXPECT_LT(took.count(), alone.count() * 1.1 + 1.0);
  const proto::Reply status = plc.ask("STATUS");
  const auto expect_the_latest = [&] {
    auto after = retained_until(broker, topic("state"), state_of(status).dump(), 30s);
    EXPECT_EQ(parsed(after[topic("state")]), state_of(status));
    EXPECT_EQ(parsed(after[topic("result")]), read_json(dir_ / "data" / "runs" / id / "result.json"));
    EXPECT_EQ(after[topic("online")], "true");
  };
  expect_the_latest();
  EXPECT_TRUE(log_has("MQTT: lost the broker"));
  // Once more with nothing changing meanwhile: the broker comes back empty (no persistence), and what it
  // holds again is what the daemon sent again on reconnecting.
  broker.kill();
  broker.start();
  expect_the_latest();

  auto online = subscribe(broker, topic("online"));
  EXPECT_EQ(online->read_line(5s), topic("online") + " true");
  daemon->signal(SIGKILL);
  daemon->wait(5s);
  // The broker sees the connection die at once (the socket closes with the process).
  EXPECT_EQ(online->read_line(30s), topic("online") + " false");
}

// (c) TLS and a password work, and a run's failure arrives as an alarm; a wrong password is retried
// without harming the daemon: STATUS answers, a run runs.
TEST_F(Mqtt, TlsAndAPasswordWorkAndAWrongOneHarmsNothing) {
  const auto sh = [&](const std::string& command) {
    const CommandRun r = run_command("cd " + dir_.string() + " && " + command + " 2>&1");
    ASSERT_EQ(r.exit_code, 0) << command << "\n" << r.output;
  };
  sh("openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=test-ca -keyout ca.key -out ca.pem");
  sh("openssl req -newkey rsa:2048 -nodes -subj /CN=127.0.0.1 -keyout broker.key -out broker.csr");
  sh("printf 'subjectAltName=IP:127.0.0.1\\n' > san.ext && openssl x509 -req -in broker.csr -CA ca.pem "
     "-CAkey ca.key -CAcreateserial -days 2 -extfile san.ext -out broker.pem");
  sh("touch passwords && chmod 600 passwords && mosquitto_passwd -b passwords cell7 right-password && "
     "mosquitto_passwd -b passwords reader reader-password");
  Broker broker(dir_,
                Broker::Tls{dir_ / "ca.pem", dir_ / "broker.pem", dir_ / "broker.key", dir_ / "passwords"});
  broker.start();
  const std::string reader = "-u reader -P reader-password";
  write_file(dir_ / "wrong", "wrong-password\n");
  write_file(dir_ / "right", "right-password\n");
  const std::string tls = mqtt_to(broker) + "ca_file = \"ca.pem\"\nusername = \"cell7\"\n";
  {
    auto daemon = start(tls + "password_file = \"wrong\"\n");
    Plc plc(port_);
    ASSERT_TRUE(plc.connect());
    const auto took = run(plc).second;
    EXPECT_EQ(plc.get("STATUS", "state"), "done");
    EXPECT_LT(took.count(), 120.0);
    EXPECT_TRUE(retained(broker, reader).empty());
    EXPECT_TRUE(log_has("MQTT: cannot connect to 127.0.0.1:" + std::to_string(broker.port()) + ": refused"))
        << "the refusal is logged";
    std::ifstream log(dir_ / "broker.log");
    const std::string broker_log((std::istreambuf_iterator<char>(log)), {});
    size_t refusals = 0;
    for (size_t at = 0; (at = broker_log.find("disconnected, not authorised", at)) != std::string::npos; ++at)
      ++refusals;
    EXPECT_GE(refusals, 3u) << "retried in the background:\n" << broker_log;
    const auto stopping = std::chrono::steady_clock::now();
    daemon->signal(SIGTERM);
    EXPECT_TRUE(daemon->wait(20s));
    EXPECT_LT(std::chrono::steady_clock::now() - stopping, 5s) << "a stop does not wait on the broker";
  }
  // A run the limits refuse: failed, and the alarm says why.
  auto daemon = start(tls + "password_file = \"right\"\n", std::string(kShortRun) + "max_K_mm = 0.000001\n");
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  EXPECT_EQ(retained_until(broker, topic("online"), "true", 20s, reader)[topic("online")], "true");
  auto alarms = subscribe(broker, topic("alarm"), reader);
  ASSERT_TRUE(plc.ask("CALIB START poses=6").ok);
  const proto::Reply end = plc.wait_run();
  ASSERT_EQ(end.get("state"), "done");  // solved, not accepted
  const auto line = alarms->read_line(10s);
  ASSERT_TRUE(line);
  ASSERT_TRUE(line->starts_with(topic("alarm") + " ")) << *line;
  const json alarm = json::parse(line->substr(line->find(' ') + 1));
  EXPECT_EQ(alarm["kind"], "run_failed");
  EXPECT_EQ(alarm["message"], end.get("error").value_or(""));
  EXPECT_TRUE(alarm["message"].get<std::string>().starts_with("result not accepted")) << alarm;
  EXPECT_EQ(json::parse(retained(broker, reader)[topic("state")]), state_of(end));
}

}  // namespace
}  // namespace handeye::testing
