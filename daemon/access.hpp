#pragma once
// Who may connect, and who may command the robot (DESIGN.md 12): address lists from the configuration,
// the optional token of AUTH, and the one rule both PLC interfaces apply to every request. Pure: no
// sockets; addresses are asio's value types.

#include <asio/ip/address.hpp>
#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.hpp"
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

// How much the clients of one PLC interface may take (DESIGN.md 12). Together they bound the file handles
// clients can hold, and no one host can take every place.
struct ClientLimits {
  int max_clients = 16;          // a connection over it is closed (but see admit())
  int max_clients_per_host = 4;  // so that one host cannot keep the PLC out
  // Closed after this long without a complete request: bytes that end no request do not count, so
  // trickling one byte a second holds a place no longer than sending nothing.
  std::chrono::seconds idle_timeout{300};
  // A request begun must be complete within this (a line, a Modbus frame): at least a TCP retransmission
  // or two, and short enough that a trickle is closed long before idle_timeout.
  std::chrono::seconds request_timeout{10};
};

// A client already connected, as admission sees it.
struct ClientView {
  unsigned long id = 0;
  asio::ip::address host;
  bool may_control = false;
  bool idle = true;  // no request of it in hand (read, served or being answered)
  std::chrono::steady_clock::time_point last_request;  // its last complete request, or its connection
};

struct Admission {
  bool admitted = false;
  std::optional<unsigned long> evict;  // the client that makes room, when admitted
  std::string refusal;                 // why not, when not admitted
};

// Whether a client from `host` gets a place among `clients`: at most max_clients_per_host from one host,
// max_clients in all; when every place is taken, a client that may control (the PLC, come to send CALIB
// ABORT) gets in by closing an idle client that may only read: one of the host that holds the most
// places, the one whose last request is oldest. Clients that may control are never closed for another.
Admission admit(const ClientLimits& limits, const std::vector<ClientView>& clients,
                const asio::ip::address& host, bool may_control);

// One client of a PLC interface, as the service sees it.
struct Caller {
  unsigned long id = 0;  // unique per connection: a client's own commands never count as another's
  std::string peer;      // "address:port", for the log
  bool may_control = true;
  bool authenticated = false;  // AUTH with the right token on this connection
};

// The id of a new connection, unique across both interfaces (thread-safe).
unsigned long new_caller_id();

// Why `caller` may not send `request` (the ERR reply: 403 outside control_allow, 401 before AUTH), or
// nothing when it may. Reading commands are always allowed.
std::optional<proto::Reply> refusal(const AccessPolicy& policy, const Caller& caller,
                                    const proto::Request& request);

// Log lines of one kind from one source (a refused host, say) at most `burst` per `period`, then one line
// saying how many were left out: a host retrying a thousand times a second must not flood the journal,
// which would then drop the errors that matter.
class LogThrottle {
 public:
  explicit LogThrottle(int burst = 5, std::chrono::seconds period = std::chrono::seconds(10))
      : burst_(burst), period_(period) {}
  // Whether to log now; `suppressed` becomes the count left out since the last line logged for `source`.
  bool allow(const std::string& source, std::chrono::steady_clock::time_point now, int& suppressed);

 private:
  struct Window {
    std::chrono::steady_clock::time_point start;
    int logged = 0, suppressed = 0;
  };
  int burst_;
  std::chrono::seconds period_;
  std::map<std::string, Window> windows_;
};

// AUTH: compares in time independent of where the texts differ.
bool token_matches(std::string_view expected, std::string_view given);

}  // namespace handeye
