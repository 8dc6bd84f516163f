#include "tests/support/cdp.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <string_view>
#include <vector>

extern char** environ;

namespace handeye::testing {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

// Chromium's flags: headless, no first-run work, nothing fetched but what the page asks for, one device
// pixel a CSS pixel (screenshots measured in CSS pixels). Root (this suite's containers) needs
// --no-sandbox.
std::vector<std::string> chromium_args(const fs::path& dir, int width, int height) {
  std::vector<std::string> args = {"/usr/bin/chromium",
                                   "--headless",
                                   "--disable-gpu",
                                   "--hide-scrollbars",
                                   "--force-device-scale-factor=1",
                                   "--no-first-run",
                                   "--disable-background-networking",
                                   "--disable-extensions",
                                   "--remote-debugging-pipe",
                                   "--user-data-dir=" + (dir / "chromium-profile").string(),
                                   "--window-size=" + std::to_string(width) + "," + std::to_string(height)};
  if (::geteuid() == 0) args.push_back("--no-sandbox");
  args.push_back("about:blank");
  return args;
}

std::vector<std::string> environment_with_home(const fs::path& home) {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e)
    if (std::strncmp(*e, "HOME=", 5) != 0) env.emplace_back(*e);
  env.push_back("HOME=" + home.string());
  return env;
}

std::vector<char*> pointers(std::vector<std::string>& strings) {
  std::vector<char*> p;
  for (std::string& s : strings) p.push_back(s.data());
  p.push_back(nullptr);
  return p;
}

// The protocol's binary data: base64 (RFC 4648), padding and all else outside the alphabet skipped.
std::vector<unsigned char> base64_decode(const std::string& text) {
  static constexpr std::string_view kAlphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::vector<unsigned char> bytes;
  unsigned bits = 0;
  int count = 0;
  for (const char c : text) {
    const size_t value = kAlphabet.find(c);
    if (value == std::string_view::npos) continue;
    bits = (bits << 6 | static_cast<unsigned>(value)) & 0xffffff;
    if ((count += 6) >= 8) bytes.push_back(static_cast<unsigned char>(bits >> (count -= 8)));
  }
  return bytes;
}

}  // namespace

Browser::Browser(const fs::path& dir, int width, int height) {
  launch(dir, width, height);
  if (pid_ > 0) attach(width, height);
}

void Browser::launch(const fs::path& dir, int width, int height) {
  // A Chromium that dies mid-test must fail the test, not end it with SIGPIPE on our next write.
  ::signal(SIGPIPE, SIG_IGN);
  std::vector<std::string> args = chromium_args(dir, width, height), env = environment_with_home(dir);
  const std::vector<char*> argv = pointers(args), envp = pointers(env);
  int to[2], from[2];
  const int log = ::open((dir / "chromium.log").c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log < 0 || ::pipe2(to, O_CLOEXEC) != 0 || ::pipe2(from, O_CLOEXEC) != 0) {
    ADD_FAILURE() << "no pipes for Chromium: " << std::strerror(errno);
    return;
  }
  pid_ = ::fork();
  if (pid_ == 0) {
    // Its own process group, so that the destructor ends its renderers with it. The files are moved
    // above 4 first: one of them may itself be fd 3 or 4.
    ::setpgid(0, 0);
    const int in = ::fcntl(to[0], F_DUPFD_CLOEXEC, 10), out = ::fcntl(from[1], F_DUPFD_CLOEXEC, 10),
              log_file = ::fcntl(log, F_DUPFD_CLOEXEC, 10);
    ::dup2(in, 3);
    ::dup2(out, 4);
    ::dup2(log_file, STDOUT_FILENO);
    ::dup2(log_file, STDERR_FILENO);
    ::execve(argv[0], argv.data(), envp.data());
    ::_exit(127);
  }
  if (pid_ < 0)
    ADD_FAILURE() << "cannot fork Chromium: " << std::strerror(errno);
  else
    ::setpgid(pid_, pid_);  // here too: the destructor may come before the child has run
  ::close(to[0]);
  ::close(from[1]);
  ::close(log);
  to_browser_ = to[1];
  from_browser_ = from[0];
}

void Browser::attach(int width, int height) {
  // The page Chromium opened, in flat mode: its commands and events carry its session id.
  const json targets = call("Target.getTargets");
  for (const json& t : targets.value("targetInfos", json::array()))
    if (t.value("type", "") == "page") {
      session_ = call("Target.attachToTarget", {{"targetId", t["targetId"]}, {"flatten", true}})
                     .value("sessionId", "");
      break;
    }
  ASSERT_FALSE(session_.empty()) << "no page in " << targets;
  for (const char* domain : {"Page.enable", "Runtime.enable", "Log.enable"}) call(domain);
  call("Emulation.setDeviceMetricsOverride",
       {{"width", width}, {"height", height}, {"deviceScaleFactor", 1}, {"mobile", false}});
}

Browser::~Browser() {
  if (pid_ > 0) {
    ::kill(-pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  if (to_browser_ >= 0) ::close(to_browser_);
  if (from_browser_ >= 0) ::close(from_browser_);
}

void Browser::write_message(const json& message) {
  const std::string text = message.dump() + '\0';
  for (size_t at = 0; at < text.size();) {
    const ssize_t n = ::write(to_browser_, text.data() + at, text.size() - at);
    if (n <= 0) {
      ADD_FAILURE() << "Chromium does not read its pipe: " << std::strerror(errno);
      return;
    }
    at += static_cast<size_t>(n);
  }
}

int Browser::send(const std::string& method, const json& params) {
  json message = {{"id", next_id_}, {"method", method}, {"params", params}};
  if (!session_.empty()) message["sessionId"] = session_;
  write_message(message);
  return next_id_++;
}

bool Browser::read_message(std::chrono::steady_clock::time_point deadline) {
  size_t end;
  while ((end = received_.find('\0')) == std::string::npos) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    pollfd p{from_browser_, POLLIN, 0};
    if (left <= 0ms || ::poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
    char chunk[65536];
    const ssize_t n = ::read(from_browser_, chunk, sizeof chunk);
    if (n <= 0) {
      closed_ = true;
      return false;
    }
    received_.append(chunk, static_cast<size_t>(n));
  }
  json message = json::parse(received_.substr(0, end), nullptr, false);
  received_.erase(0, end + 1);
  if (message.contains("id")) {
    const int id = message["id"].get<int>();
    replies_[id] = std::move(message);
  } else {
    events_.push_back(std::move(message));
  }
  return true;
}

json Browser::reply(int id, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!replies_.contains(id))
    if (!read_message(deadline)) {
      ADD_FAILURE() << "no reply to command " << id << " within " << timeout.count() << " ms";
      return json::object();
    }
  const json message = std::move(replies_[id]);
  replies_.erase(id);
  if (message.contains("error")) {
    ADD_FAILURE() << "command " << id << ": " << message["error"];
    return json::object();
  }
  return message.value("result", json::object());
}

std::optional<json> Browser::take(const std::string& method, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (size_t looked = 0;;) {
    for (; looked < events_.size(); ++looked)
      if (events_[looked].value("method", "") == method) {
        json event = std::move(events_[looked]);
        events_.erase(events_.begin() + static_cast<std::ptrdiff_t>(looked));
        return event;
      }
    if (!read_message(deadline)) return std::nullopt;
  }
}

void Browser::run_for(std::chrono::milliseconds time) {
  const auto until = std::chrono::steady_clock::now() + time;
  while (read_message(until)) continue;
}

json Browser::evaluate(const std::string& expression) {
  const json result =
      call("Runtime.evaluate", {{"expression", expression}, {"awaitPromise", true}, {"returnByValue", true}});
  if (result.contains("exceptionDetails")) {
    const json& details = result["exceptionDetails"];
    ADD_FAILURE()
        << expression << ": "
        << details.value("exception", json::object()).value("description", details.value("text", ""));
    return nullptr;
  }
  return result.contains("result") ? result["result"].value("value", json()) : json();
}

void Browser::navigate(const std::string& url) {
  std::erase_if(events_, [](const json& e) { return e.value("method", "") == "Page.loadEventFired"; });
  const json navigated = call("Page.navigate", {{"url", url}});
  EXPECT_EQ(navigated.value("errorText", ""), "") << url;
  EXPECT_TRUE(take("Page.loadEventFired")) << url << " did not load";
}

std::vector<unsigned char> Browser::screenshot() {
  return base64_decode(call("Page.captureScreenshot", {{"format", "png"}}).value("data", ""));
}

}  // namespace handeye::testing
