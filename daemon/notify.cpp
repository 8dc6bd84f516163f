#include "daemon/notify.hpp"

#include <systemd/sd-daemon.h>

#include <string>

namespace handeye::notify {
namespace {

void send(const std::string& state) {
  sd_notify(0, state.c_str());
}

}  // namespace

void ready(std::string_view s) {
  send("READY=1\nSTATUS=" + std::string(s));
}

void status(std::string_view s) {
  send("STATUS=" + std::string(s));
}

void watchdog() {
  send("WATCHDOG=1");
}

void stopping() {
  send("STOPPING=1\nSTATUS=stopping");
}

std::optional<std::chrono::microseconds> watchdog_interval() {
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) <= 0 || usec == 0) return std::nullopt;
  return std::chrono::microseconds(usec / 2);
}

}  // namespace handeye::notify
