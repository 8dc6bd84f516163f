#pragma once
// Who may connect, and who may command the robot (DESIGN.md 12): address lists from the configuration,
// the optional token of AUTH, and the one rule both PLC interfaces apply to every request. Pure: no
// sockets; addresses are asio's value types.

#include <asio/ip/address.hpp>
#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calib/error.hpp"
#include "proto/protocol.hpp"

namespace handeye {

// An address or a network: "192.168.10.5", "192.168.10.0/24", "::1", "fd00::/8". An IPv4 network also
// holds the same addresses written IPv4-mapped ("::ffff:192.168.10.5"), as a dual-stack socket reports
// them.
struct Network {
  asio::ip::address base;
  int prefix = 0;  // leading bits that must match
  bool contains(const asio::ip::address& address) const;
};
Result<Network> parse_network(std::string_view text);

struct AccessPolicy {
  std::vector<Network> allow;                         // empty: anyone who reaches the listen address
  std::optional<std::vector<Network>> control_allow;  // none: the same as allow
  std::string token;                                  // empty: no AUTH needed

  bool may_connect(const asio::ip::address& peer) const;
  bool may_control(const asio::ip::address& peer) const;
};

// How much the clients of one PLC interface may take: a connection over max_clients is closed at once, one
// that sends nothing for idle_timeout is closed. Together they bound the file handles clients can hold.
struct ClientLimits {
  int max_clients = 16;
  std::chrono::seconds idle_timeout{300};
};

// One client of a PLC interface, as the service sees it.
struct Caller {
  unsigned long id = 0;  // unique per connection: a client's own commands never count as another's
  std::string peer;      // "address:port", for the log
  bool may_control = true;
  bool authenticated = false;  // AUTH with the right token on this connection
};

// The id of a new connection, unique across both interfaces (thread-safe).
unsigned long new_caller_id();

// Why `caller` may not send `request` (the ERR line: 403 outside control_allow, 401 before AUTH), or
// nothing when it may. Reading commands are always allowed.
std::optional<std::string> refusal(const AccessPolicy& policy, const Caller& caller,
                                   const proto::Request& request);

// AUTH: compares in time independent of where the texts differ.
bool token_matches(std::string_view expected, std::string_view given);

}  // namespace handeye
