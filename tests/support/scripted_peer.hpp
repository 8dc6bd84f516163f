#pragma once
// A scripted device on 127.0.0.1 for replay tests: it plays the device's side of a recorded exchange in
// order (accept, read what the client must send, reply, close) and records what the client really sent,
// so that the test diffs it against the recording. It knows no protocol: a simulator would answer what
// it is asked, whereas this answers only the recording, and stops at the first difference.

#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace handeye::testing {

// A socket listening on 127.0.0.1 at a free port; closed with the object.
class LoopbackListener {
 public:
  LoopbackListener() : fd_(::socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::listen(fd_, 4);
    socklen_t n = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
  }
  ~LoopbackListener() { ::close(fd_); }
  LoopbackListener(const LoopbackListener&) = delete;
  LoopbackListener& operator=(const LoopbackListener&) = delete;
  int fd() const { return fd_; }
  std::uint16_t port() const { return port_; }

 private:
  int fd_;
  std::uint16_t port_ = 0;
};

class ScriptedPeer {
 public:
  struct Step {
    enum Kind { accept, expect, send, close } kind;
    std::string bytes;  // expect: what the client must send; send: the reply
  };
  // What the client did at each step: accept "connected" or nullopt, expect the bytes it sent; nullopt
  // for the steps not reached (the script stops at the first difference).
  using Seen = std::vector<std::optional<std::string>>;

  explicit ScriptedPeer(std::vector<Step> script, std::chrono::milliseconds wait = std::chrono::seconds(2))
      : script_(std::move(script)), wait_(wait), seen_(script_.size()), thread_([this] { play(); }) {}
  ~ScriptedPeer() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (client_ >= 0) ::close(client_);
  }
  ScriptedPeer(const ScriptedPeer&) = delete;
  ScriptedPeer& operator=(const ScriptedPeer&) = delete;

  std::uint16_t port() const { return listener_.port(); }
  // Waits for the script to end: played to its end, or stopped at a difference or a silence of `wait`.
  Seen finish() {
    thread_.join();
    return seen_;
  }

 private:
  void play() {
    for (size_t i = 0; i < script_.size() && !stop_; ++i) {
      seen_[i] = step(script_[i]);
      if (script_[i].kind == Step::expect ? seen_[i] != script_[i].bytes : !seen_[i]) return;
    }
  }

  std::optional<std::string> step(const Step& s) {
    switch (s.kind) {
      case Step::accept:
        if (client_ >= 0) ::close(client_);
        client_ = readable(listener_.fd()) ? ::accept(listener_.fd(), nullptr, nullptr) : -1;
        return client_ >= 0 ? std::optional<std::string>("connected") : std::nullopt;
      case Step::expect:
        return receive(s.bytes.size());
      case Step::send:
        return ::send(client_, s.bytes.data(), s.bytes.size(), MSG_NOSIGNAL) == ssize_t(s.bytes.size())
                   ? std::optional<std::string>("sent")
                   : std::nullopt;
      case Step::close:
        ::close(std::exchange(client_, -1));
        return "closed";
    }
    return std::nullopt;
  }

  // Up to n bytes: fewer when the client goes quiet for `wait` or closes.
  std::string receive(size_t n) {
    std::string got;
    char b[256];
    while (got.size() < n && readable(client_)) {
      const ssize_t r = ::recv(client_, b, std::min(sizeof b, n - got.size()), 0);
      if (r <= 0) break;
      got.append(b, r);
    }
    return got;
  }

  // Polls in short slices, so that the destructor need not wait out a silence.
  bool readable(int fd) {
    const auto deadline = std::chrono::steady_clock::now() + wait_;
    while (!stop_ && std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) > 0) return true;
    }
    return false;
  }

  LoopbackListener listener_;
  std::vector<Step> script_;
  std::chrono::milliseconds wait_;
  Seen seen_;
  int client_ = -1;
  std::atomic<bool> stop_ = false;
  std::thread thread_;  // last: it starts once the members it uses are made
};

}  // namespace handeye::testing
