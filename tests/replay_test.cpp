// Replay tests (issue 20; STYLE.md, point 4): exchanges recorded in tests/replay/, each file with a
// provenance header, replayed against the production code, and what it did diffed against the recording.
//  - tests/replay/plc/: PLC sessions sent to the real `handeyed --sim` over its PLC port, its replies
//    diffed against the recorded ones.
//  - tests/replay/epson/: Remote Ethernet sessions. A scripted controller (support/scripted_peer.hpp)
//    serves the recorded replies to drivers/epson/EpsonRobot and checks that the driver sends the recorded
//    requests; the file also records what the driver concludes from them.
// tests/replay/README.md describes the format.
//
// Regenerate the expected replies of the PLC sessions from the current daemon:
//   HANDEYE_REPLAY_REGENERATE=1 sh tests/support/netns.sh build/bin/replay_test --gtest_filter='Plc*'
// Each file's '<' and '~' lines are rewritten with what the daemon did; a recorded line that still matches
// is kept as written (with its {*}). Review the diff: a commit that changes the expected replies says why.
// The Epson sessions are not regenerated: their controller replies and the driver's requests are the
// reference's, not a program's output.

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <iostream>

#include "drivers/epson/epson_robot.hpp"
#include "tests/support/daemon_fixture.hpp"
#include "tests/support/replay_file.hpp"
#include "tests/support/scripted_peer.hpp"

namespace handeye::testing {
namespace {

fs::path replay_dir(const char* kind) {
  return fs::path(kTestData).parent_path() / "replay" / kind;
}

std::string param_name(const ::testing::TestParamInfo<fs::path>& info) {
  std::string name = info.param.stem().string();
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

// Every recording says where it comes from: what it models, from what document, how its bytes were made.
void expect_provenance(const ReplayFile& f) {
  for (const char* field : {"# Models:", "# From:", "# Bytes:"})
    EXPECT_TRUE(std::ranges::any_of(f.header, [&](const std::string& h) { return h.starts_with(field); }))
        << "no '" << field << "' line in the header";
}

// --- PLC sessions against handeyed ---------------------------------------------------------------------

// The daemon's bytes as reply lines (each to its LF, with it), read with the PLC socket's timeout.
class ReplyReader {
 public:
  explicit ReplyReader(int fd) : fd_(fd) {}
  // The next line; what came before a timeout or the end of the stream, if it did not end a line.
  std::string line() {
    while (buffer_.find('\n') == std::string::npos && receive()) continue;
    const size_t end = std::min(buffer_.find('\n'), buffer_.size() - 1) + 1;
    std::string l = buffer_.substr(0, end);
    buffer_.erase(0, end);
    return l;
  }
  // Whether the daemon closes the connection before the timeout; the lines it sends before are kept.
  bool closes() {
    while (receive()) continue;
    return at_end_;
  }
  bool empty() const { return buffer_.empty(); }

 private:
  bool receive() {
    char b[512];
    const ssize_t n = ::recv(fd_, b, sizeof b, 0);
    if (n > 0) buffer_.append(b, n);
    at_end_ = n == 0 || (n < 0 && errno == ECONNRESET);
    return n > 0;
  }
  int fd_;
  std::string buffer_;
  bool at_end_ = false;
};

// Long enough that the daemon reads the segments apart; well under its request_timeout_s.
constexpr auto kSegmentPause = 200ms;

class PlcReplay : public Daemon, public ::testing::WithParamInterface<fs::path> {
 protected:
  void TearDown() override {
    Daemon::TearDown();
    std::error_code ignored;
    fs::remove(dir_.parent_path(), ignored);  // the test's name holds a '/': a directory of its own, if empty
  }

  // handeyed --sim with the file's daemon.* settings as its [daemon] section.
  std::unique_ptr<ChildProcess> start(const ReplayFile& f) {
    std::string section;
    for (const auto& [key, value] : f.settings) {
      EXPECT_TRUE(key.starts_with("daemon.")) << "a PLC session's settings are daemon.*: " << key;
      section += key.substr(key.find('.') + 1) + " = " + value + "\n";
    }
    if (section.empty()) return start_sim_daemon();
    const fs::path file = dir_ / "handeyed.toml";
    std::ofstream(file) << "[daemon]\n" << section;
    return start_sim_daemon({}, {"--config", file.string()});
  }

  // The session as the daemon answered it: the recording with each '<' and '~' line replaced by what came.
  ReplayFile replay(const ReplayFile& recorded) {
    RawPlc plc(port_);
    ReplyReader replies(plc.fd());
    ReplayFile out{recorded.header, recorded.settings, {}};
    for (const ReplayEntry& e : recorded.body) {
      if (e.mark == '>') {
        send(plc, e.text);
        out.body.push_back(e);
      } else if (e.mark == '<') {
        const std::string line = replies.line();
        out.body.push_back(line.empty() ? ReplayEntry{'<', "(no reply)"} : seen(e, line));
      } else if (e.mark == '~' && e.text == "closed") {
        const bool closed = replies.closes();
        while (!replies.empty()) out.body.push_back({'<', escape(replies.line())});
        out.body.push_back({'~', closed ? "closed" : "still open"});
      } else {
        out.body.push_back({'?', e.text + " (not a PLC session's line)"});
      }
    }
    return out;
  }

  static void send(RawPlc& plc, std::string_view text) {
    const auto segments = unescape_segments(text, true);
    for (size_t i = 0; i < segments.size(); ++i) {
      if (i > 0) std::this_thread::sleep_for(kSegmentPause);
      plc.send(segments[i]);
    }
  }
};

TEST_P(PlcReplay, DaemonAnswersAsRecorded) {
  const ReplayFile recorded = read_replay(GetParam());
  expect_provenance(recorded);
  auto daemon = start(recorded);
  Plc up(port_);
  ASSERT_TRUE(up.connect()) << "handeyed did not listen";
  up.line().close();  // a connection only to know the daemon is up: S7 framing would not read its lines
  const ReplayFile replayed = replay(recorded);
  if (std::getenv("HANDEYE_REPLAY_REGENERATE")) {
    std::ofstream(GetParam()) << replay_text(replayed);
    std::cout << "regenerated " << GetParam().string() << "\n";
    return;
  }
  EXPECT_EQ(replay_text(recorded), replay_text(replayed)) << GetParam().string();
}

INSTANTIATE_TEST_SUITE_P(Plc, PlcReplay, ::testing::ValuesIn(replay_files(replay_dir("plc"))), param_name);

// --- Remote Ethernet sessions against the Epson driver ----------------------------------------------------

// The controller's side of the recording: '~ connect' (accept), '~ close', '>' (what the driver must send),
// '<' (the reply); the driver's calls ('*') and conclusions ('=') are the test's.
std::vector<ScriptedPeer::Step> controller_script(const ReplayFile& f) {
  std::vector<ScriptedPeer::Step> script;
  for (const ReplayEntry& e : f.body) {
    if (e.mark == '~')
      script.push_back({e.text == "close" ? ScriptedPeer::Step::close : ScriptedPeer::Step::accept, {}});
    if (e.mark == '>') script.push_back({ScriptedPeer::Step::expect, unescape(e.text)});
    if (e.mark == '<') script.push_back({ScriptedPeer::Step::send, unescape(e.text)});
  }
  return script;
}

std::string conclusion(const Error& e) {
  return fmt::format("{}: {}", to_string(e.kind), e.message);
}

std::string conclusion(const Result<void>& r) {
  return r ? "ok" : conclusion(r.error());
}

// The flags that are set, in RobotStatus's order, and the code.
std::string conclusion(const Result<RobotStatus>& r) {
  if (!r) return conclusion(r.error());
  std::string out = "ok";
  const std::pair<bool, const char*> flags[] = {
      {r->ready, "ready"}, {r->automatic, "automatic"}, {r->running, "running"}, {r->motors_on, "motors_on"},
      {r->estop, "estop"}, {r->safeguard, "safeguard"}, {r->error, "error"}};
  for (const auto& [set, name] : flags)
    if (set) out += std::string(" ") + name;
  return out + " code=" + std::to_string(r->code);
}

// One of the driver's calls; keep_alive_when_due first lets the keep-alive interval pass in silence.
std::string call(EpsonRobot& robot, const EpsonConfig& config, const std::string& name) {
  if (name == "connect") return conclusion(robot.connect());
  if (name == "status") return conclusion(robot.status());
  if (name == "stop") return conclusion(robot.stop());
  if (name == "keep_alive_when_due") {
    std::this_thread::sleep_for(config.keepalive);
    return conclusion(robot.keep_alive());
  }
  return "no such call: " + name;
}

EpsonConfig driver_config(const ReplayFile& f, std::uint16_t remote_port, std::uint16_t server_port) {
  EpsonConfig c;
  c.remote_port = remote_port;
  c.server_port = server_port;
  c.timeout = 500ms;
  c.start_timeout = 1000ms;
  c.server_accept_timeout = 300ms;
  const auto setting = [&](const std::string& key) -> std::optional<std::string> {
    const auto it = f.settings.find("robot." + key);
    return it == f.settings.end() ? std::nullopt : std::optional(unescape(it->second));
  };
  c.terminator = setting("terminator").value_or(c.terminator);
  c.password = setting("password").value_or(c.password);
  c.program = std::stoi(setting("program").value_or("0"));
  c.keepalive = std::chrono::milliseconds(std::stoi(setting("keepalive_ms").value_or("20000")));
  return c;
}

// The session as it went: the recording with what the driver sent and concluded in place of the recorded
// lines where they differ, and the controller's steps that were not reached marked so.
ReplayFile as_played(const ReplayFile& recorded, const ScriptedPeer::Seen& seen_steps,
                     const std::vector<std::string>& conclusions) {
  ReplayFile out{recorded.header, recorded.settings, {}};
  size_t step = 0, next_conclusion = 0;
  for (const ReplayEntry& e : recorded.body) {
    if (e.mark == '=') {
      out.body.push_back(next_conclusion < conclusions.size() ? seen(e, conclusions[next_conclusion++]) : e);
    } else if (e.mark == '~' || e.mark == '>' || e.mark == '<') {
      const auto& s = seen_steps[step++];
      if (!s)
        out.body.push_back({e.mark, "(not reached) " + e.text});
      else
        out.body.push_back(e.mark == '>' ? seen(e, s->empty() ? "(nothing)" : *s) : e);
    } else {
      out.body.push_back(e);
    }
  }
  return out;
}

class EpsonReplay : public ::testing::TestWithParam<fs::path> {};

TEST_P(EpsonReplay, DriverSendsAndConcludesAsRecorded) {
  const ReplayFile recorded = read_replay(GetParam());
  expect_provenance(recorded);
  ScriptedPeer controller(controller_script(recorded));
  // The pose server's port: its handshake completes in the backlog, and it is not replayed here.
  LoopbackListener pose_server;
  const EpsonConfig config = driver_config(recorded, controller.port(), pose_server.port());
  EpsonRobot robot(config);
  std::vector<std::string> conclusions;
  for (const ReplayEntry& e : recorded.body)
    if (e.mark == '*') conclusions.push_back(call(robot, config, e.text));
  const ReplayFile played = as_played(recorded, controller.finish(), conclusions);
  EXPECT_EQ(replay_text(recorded), replay_text(played)) << GetParam().string();
}

INSTANTIATE_TEST_SUITE_P(Epson, EpsonReplay, ::testing::ValuesIn(replay_files(replay_dir("epson"))),
                         param_name);

}  // namespace
}  // namespace handeye::testing
