#include "daemon/access.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <utility>

#include "core/parse_number.hpp"

namespace handeye {
namespace {

// The address as 16 bytes (IPv4 as IPv4-mapped IPv6), and how many leading bits of it a prefix of an
// address of its own family covers.
std::array<unsigned char, 16> bytes16(const asio::ip::address& a) {
  return a.is_v4() ? asio::ip::make_address_v6(asio::ip::v4_mapped, a.to_v4()).to_bytes()
                   : a.to_v6().to_bytes();
}

int mapped_prefix(const asio::ip::address& a, int prefix) {
  return a.is_v4() ? 96 + prefix : prefix;
}

bool in_list(const std::vector<Network>& list, const asio::ip::address& peer) {
  return std::ranges::any_of(list, [&](const Network& n) { return n.contains(peer); });
}

}  // namespace

bool Network::contains(const asio::ip::address& address) const {
  const auto want = bytes16(base);
  const auto have = bytes16(address);
  const int bits = mapped_prefix(base, prefix);
  for (int i = 0; i < bits; ++i) {
    const int byte = i / 8, bit = 7 - i % 8;
    if (((want[byte] >> bit) & 1) != ((have[byte] >> bit) & 1)) return false;
  }
  return true;
}

Result<Network> parse_network(std::string_view text) {
  const size_t slash = text.find('/');
  asio::error_code ec;
  const auto base = asio::ip::make_address(std::string(text.substr(0, slash)), ec);
  if (ec)
    return fail(
        ErrorKind::invalid,
        fmt::format("\"{}\": expected a numeric address or network (10.0.0.5, 10.0.0.0/24, fd00::/8)", text));
  const int max = base.is_v4() ? 32 : 128;
  if (slash == std::string_view::npos) return Network{base, max};
  const auto prefix = parse_number<int>(text.substr(slash + 1));
  if (!prefix || *prefix < 0 || *prefix > max)
    return fail(ErrorKind::invalid, fmt::format("\"{}\": the prefix length must be 0..{}", text, max));
  return Network{base, *prefix};
}

bool AccessPolicy::may_connect(const asio::ip::address& peer) const {
  return allow.empty() || in_list(allow, peer);
}

bool AccessPolicy::may_control(const asio::ip::address& peer) const {
  return control_allow ? in_list(*control_allow, peer) : may_connect(peer);
}

std::optional<proto::Reply> refusal(const AccessPolicy& policy, const Caller& caller,
                                    const proto::Request& request) {
  if (!proto::is_control(request)) return std::nullopt;
  if (!caller.may_control)
    return proto::err_reply(proto::Code::forbidden, fmt::format("{}: {} may only read (daemon.control_allow)",
                                                                proto::name(request), caller.peer));
  if (!policy.token.empty() && !caller.authenticated)
    return proto::err_reply(proto::Code::unauthorized,
                            fmt::format("{}: send AUTH <token> first", proto::name(request)));
  return std::nullopt;
}

namespace {
Admission refuse(std::string why) {
  return {.admitted = false, .evict = std::nullopt, .refusal = std::move(why)};
}
}  // namespace

Admission admit(const ClientLimits& limits, const std::vector<ClientView>& clients,
                const asio::ip::address& host, bool may_control) {
  const auto from_host = std::ranges::count_if(clients, [&](const ClientView& c) { return c.host == host; });
  if (from_host >= limits.max_clients_per_host)
    return refuse(fmt::format("too many clients from {} (daemon.max_clients_per_host = {})", host.to_string(),
                              limits.max_clients_per_host));
  if (std::ssize(clients) < limits.max_clients)
    return {.admitted = true, .evict = std::nullopt, .refusal = {}};
  if (!may_control)
    return refuse(fmt::format("too many clients (daemon.max_clients = {})", limits.max_clients));
  // Only a reader makes room (a client that may control could be the PLC itself): one of the host that
  // holds the most places, the oldest request first.
  const auto rank = [&](const ClientView& v) {
    const auto places = std::ranges::count_if(clients, [&](const ClientView& c) { return c.host == v.host; });
    return std::pair(-places, v.last_request);
  };
  const ClientView* oldest = nullptr;
  for (const ClientView& c : clients)
    if (c.idle && !c.may_control && (!oldest || rank(c) < rank(*oldest))) oldest = &c;
  if (!oldest)
    return refuse(fmt::format("too many clients (daemon.max_clients = {}), no idle reader to close",
                              limits.max_clients));
  return {.admitted = true, .evict = oldest->id, .refusal = {}};
}

bool LogThrottle::allow(const std::string& source, std::chrono::steady_clock::time_point now,
                        int& suppressed) {
  // Many sources once each (a scan of addresses) must not grow the map for good either.
  if (windows_.size() > 1024)
    std::erase_if(windows_, [&](const auto& kv) { return now - kv.second.start >= period_; });
  Window& w = windows_[source];
  if (now - w.start >= period_) {
    suppressed = w.suppressed;
    w = Window{now, 0, 0};
  } else {
    suppressed = 0;
  }
  if (w.logged < burst_) {
    ++w.logged;
    return true;
  }
  ++w.suppressed;
  return false;
}

unsigned long new_caller_id() {
  static std::atomic<unsigned long> last{0};
  return ++last;
}

bool token_matches(std::string_view expected, std::string_view given) {
  if (expected.empty()) return false;  // no token configured is not a token of ""
  unsigned char diff = expected.size() == given.size() ? 0 : 1;
  for (size_t i = 0; i < given.size(); ++i)
    diff |= static_cast<unsigned char>(given[i] ^ expected[i % expected.size()]);
  return diff == 0;
}

}  // namespace handeye
