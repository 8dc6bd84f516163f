// The soak test of DESIGN.md 12: several clients send a mix of every command (captures, runs started and
// aborted, laser, teaching, polling, listings, garbage) while the daemon is killed with SIGKILL at random
// moments and restarted on the same data directory. Every capture the daemon acknowledged must be on disk
// afterwards, with both images; the daemon must come back up every time, with taught.json readable.
//
// HANDEYE_SOAK_S sets how long it runs (default 20 s); the figures are printed at the end.

#include <fmt/format.h>
#include <sys/wait.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <random>
#include <set>

#include "tests/support/daemon_fixture.hpp"

namespace handeye::testing {
namespace {

std::chrono::seconds soak_duration() {
  const char* s = std::getenv("HANDEYE_SOAK_S");
  return std::chrono::seconds(s ? std::max(1, std::atoi(s)) : 20);
}

struct Tally {
  std::mutex mutex;
  std::set<std::string> acknowledged;  // capture ids the daemon answered as recorded
  std::atomic<int> requests{0}, replies{0}, failures{0}, runs_started{0};
};

// One client: a random command at a time, reconnecting whenever the daemon is gone.
void client(int number, std::uint16_t port, const std::atomic<bool>& done, Tally& tally) {
  std::mt19937 random(static_cast<unsigned>(number) * 7919u + 1u);
  LineClient line("127.0.0.1", port);
  int captures = 0;
  while (!done) {
    if (!line.is_open() && !line.connect(1s)) {
      std::this_thread::sleep_for(100ms);
      continue;
    }
    const int pick = static_cast<int>(random() % 100);
    std::string request, id;
    if (pick < 30) {
      id = fmt::format("c{}-{}", number, ++captures);
      request = "CAPTURE id=" + id;
    } else if (pick < 45) {
      request = pick % 2 ? "LASER ON" : "LASER OFF";
    } else if (pick < 65) {
      request = "POSE";
    } else if (pick < 75) {
      request = "STATUS";
    } else if (pick < 82) {
      request = "RUNS from=" + std::to_string(random() % 5);
    } else if (pick < 86) {
      request = "CALIB START poses=6";
    } else if (pick < 90) {
      request = "CALIB ABORT";
    } else if (pick < 93) {
      request = "VERIFY RESULT";
    } else if (pick < 95) {
      request = "TEACH target=sphere";
    } else {
      request = "FROB \x01 nonsense=\"";
    }
    ++tally.requests;
    auto text = line.request(request, 30s);
    if (!text) {  // killed under us
      ++tally.failures;
      line.close();
      continue;
    }
    ++tally.replies;
    const auto reply = proto::parse_reply(*text);
    if (!reply) {
      ADD_FAILURE() << request << " -> unparsable " << *text;
      continue;
    }
    // A CAPTURE is recorded when it is answered OK or 422 (measured nothing, but its images are kept).
    if (!id.empty() && (reply->ok || reply->code == proto::Code::rejected)) {
      std::lock_guard lock(tally.mutex);
      tally.acknowledged.insert(id);
    }
    if (request.starts_with("CALIB START") && reply->ok) ++tally.runs_started;
  }
}

// The capture ids recorded in every run's dataset.json whose two images are on disk.
std::set<std::string> recorded_captures(const fs::path& runs) {
  std::set<std::string> ids;
  for (const auto& run : fs::directory_iterator(runs)) {
    std::ifstream in(run.path() / "dataset.json");
    const auto dataset = nlohmann::json::parse(in, nullptr, false);
    if (!dataset.is_object() || !dataset.contains("captures")) continue;
    for (const auto& c : dataset.at("captures")) {
      const auto image = [&](const char* key) {
        std::error_code ec;
        return fs::file_size(run.path() / c.at(key).get<std::string>(), ec) > 0 && !ec;
      };
      if (image("laser_on") && image("laser_off")) ids.insert(c.at("id").get<std::string>());
    }
  }
  return ids;
}

class Soak : public Daemon {
 protected:
  // Five clients of this one host (four and the probe): more than a host's share by default.
  std::unique_ptr<ChildProcess> start_daemon(int generation) {
    const fs::path config = dir_ / "handeyed.toml";
    std::ofstream(config) << "[daemon]\nmax_clients_per_host = 8\n";
    return std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/handeyed", "--sim", "--data-dir", (dir_ / "data").string(),
                                 "--port", std::to_string(port_), "--config", config.string()},
        (dir_ / fmt::format("handeyed-{}.log", generation)).string());
  }
};

TEST_F(Soak, NoAcknowledgedCaptureIsLostOverRandomKills) {
  const auto duration = soak_duration();
  std::mt19937 random(20261215u);
  int generation = 0;
  auto daemon = start_daemon(generation);
  Plc probe(port_);
  ASSERT_TRUE(probe.connect());
  Tally tally;
  std::atomic<bool> done{false};
  std::vector<std::thread> clients;
  for (int i = 0; i < 4; ++i) clients.emplace_back(client, i, port_, std::cref(done), std::ref(tally));
  int kills = 0, restarts_ms_max = 0;
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(500 + random() % 3000));
    daemon->signal(SIGKILL);
    ASSERT_TRUE(daemon->wait(10s));
    ++kills;
    const auto restarted = std::chrono::steady_clock::now();
    daemon = start_daemon(++generation);
    Plc up(port_);
    ASSERT_TRUE(up.connect(60s)) << "the daemon did not come back after kill " << kills;
    ASSERT_TRUE(up.ask("PING").ok);
    const proto::Reply taught = up.ask("TAUGHT");  // taught.json is never left torn by a kill
    ASSERT_TRUE(taught.ok) << "after kill " << kills << ": " << taught.message;
    restarts_ms_max =
        std::max(restarts_ms_max, static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                                       std::chrono::steady_clock::now() - restarted)
                                                       .count()));
  }
  done = true;
  for (auto& t : clients) t.join();
  daemon->signal(SIGTERM);
  ASSERT_TRUE(daemon->wait(30s));
  const std::set<std::string> recorded = recorded_captures(dir_ / "data" / "runs");
  std::vector<std::string> lost;
  for (const std::string& id : tally.acknowledged)
    if (!recorded.contains(id)) lost.push_back(id);
  EXPECT_TRUE(lost.empty()) << lost.size() << " acknowledged captures lost, the first " << lost.front();
  EXPECT_GT(kills, 0);
  EXPECT_GT(tally.acknowledged.size(), 0u);
  std::printf(
      "soak: %lld s, %d SIGKILLs (back up within %d ms at most), %d requests, %d replies, %d cut by a kill, "
      "%d runs started, %zu captures acknowledged, %zu recorded, %zu lost\n",
      static_cast<long long>(duration.count()), kills, restarts_ms_max, tally.requests.load(),
      tally.replies.load(), tally.failures.load(), tally.runs_started.load(), tally.acknowledged.size(),
      recorded.size(), lost.size());
}

}  // namespace
}  // namespace handeye::testing
