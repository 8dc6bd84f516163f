#pragma once
// The operator's console (DESIGN.md 14): daemon/web/index.html, built into the daemon.

#include <string_view>

namespace handeye::http {

extern const std::string_view kConsolePage;

}  // namespace handeye::http
