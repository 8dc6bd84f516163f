#pragma once
// systemd's notify protocol (Type=notify): READY, STATUS text, WATCHDOG keep-alives, STOPPING. Without
// NOTIFY_SOCKET (not under systemd) every call does nothing.

#include <chrono>
#include <optional>
#include <string_view>

namespace handeye::notify {

void ready(std::string_view status);
void status(std::string_view status);
void watchdog();
void stopping();
// The interval at which to send WATCHDOG=1 (half of WatchdogSec), if the service manager wants it.
std::optional<std::chrono::microseconds> watchdog_interval();

}  // namespace handeye::notify
