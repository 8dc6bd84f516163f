#pragma once
// Headless Chromium driven over the Chrome DevTools Protocol, as the tests of a page drive it: chromium
// --remote-debugging-pipe reads the protocol's JSON messages, each ending in a NUL byte, on its fd 3 and
// writes its own on fd 4. One page, attached in flat mode: every command goes to it and is answered by
// its id; the events are kept for the test to wait for or to look through.

#include <sys/types.h>

#include <chrono>
#include <deque>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handeye::testing {

class Browser {
 public:
  // Chromium with its profile, HOME and log in `dir`, one page of width x height CSS pixels (at one
  // device pixel each). Fails the test when it does not start.
  Browser(const std::filesystem::path& dir, int width, int height);
  ~Browser();
  Browser(const Browser&) = delete;
  Browser& operator=(const Browser&) = delete;

  // False once Chromium has closed its end (it exited, or crashed).
  bool running() const { return pid_ > 0 && !closed_; }

  // A command to the page; its id, for reply(). Send and reply apart where the command blocks until
  // something else happens (a click that opens a dialog is answered once the dialog is).
  int send(const std::string& method, const nlohmann::json& params = nlohmann::json::object());
  // Command id's result; fails the test and returns {} on an error reply or none within the timeout.
  nlohmann::json reply(int id, std::chrono::milliseconds timeout = std::chrono::seconds(60));
  nlohmann::json call(const std::string& method, const nlohmann::json& params = nlohmann::json::object(),
                      std::chrono::milliseconds timeout = std::chrono::seconds(60)) {
    return reply(send(method, params), timeout);
  }
  // The oldest kept event of `method`, taken from those kept: waits for it up to the timeout.
  std::optional<nlohmann::json> take(const std::string& method,
                                     std::chrono::milliseconds timeout = std::chrono::seconds(60));
  // Lets the page run for `time`, keeping what it sends.
  void run_for(std::chrono::milliseconds time);
  // The events kept (those not taken), oldest first: {"method", "params"} each.
  const std::deque<nlohmann::json>& events() const { return events_; }

  // JavaScript in the page, its promise awaited: the value (JSON), or null and a test failure when it
  // throws.
  nlohmann::json evaluate(const std::string& expression);
  // Opens `url` and waits for its load event.
  void navigate(const std::string& url);
  // The viewport as a PNG file's bytes.
  std::vector<unsigned char> screenshot();

 private:
  // Chromium started, its ends of the pipes at its fds 3 and 4.
  void launch(const std::filesystem::path& dir, int width, int height);
  // The page it opened, attached, with the domains the tests read and the viewport's size.
  void attach(int width, int height);
  // The next message from Chromium: replies filed by id, events kept. False on timeout or end.
  bool read_message(std::chrono::steady_clock::time_point deadline);
  void write_message(const nlohmann::json& message);

  pid_t pid_ = -1;
  int to_browser_ = -1, from_browser_ = -1;
  std::string received_;
  bool closed_ = false;
  int next_id_ = 1;
  std::string session_;  // the page's, once attached
  std::map<int, nlohmann::json> replies_;
  std::deque<nlohmann::json> events_;
};

}  // namespace handeye::testing
