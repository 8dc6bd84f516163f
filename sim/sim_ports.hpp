#pragma once
// Before a simulated cell starts: are the ports it will listen on free? `handeye sim` and `handeyed --sim`
// ask first and refuse to start, naming the port and address, rather than share them with another cell on
// the same machine.
//
// The simulated camera's GVCP port is the one that does not fail by itself: Aravis' fake camera reports
// itself running when UDP 3956 of its address is already taken (its discovery socket binds with
// SO_REUSEADDR; its control socket's failed bind is not an error), so a second cell starts and its daemon
// talks to the first cell's camera, grabbing that cell's frames. A UDP socket bound without SO_REUSEADDR
// is refused while any other socket holds the port, so that is the probe. TCP ports are probed as the
// servers bind them (with SO_REUSEADDR: a port in TIME_WAIT is free, a listener is not).

#include <cstdint>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "sim/sim_devices.hpp"

namespace handeye {

// A TCP port a program is about to listen on, and what for (for the message: "PLC").
struct TcpListen {
  std::string what;
  std::string address;     // numeric IPv4
  std::uint16_t port = 0;  // 0: any free port, never taken
};

// Ok when nothing else holds the simulated camera's GVCP port (UDP 3956 of options.camera_address), the
// robot's and the laser's TCP ports of `options` (those not 0), and the ports in `also`. Otherwise an
// error of kind refused naming the first port taken, its address and what it is for.
Result<void> check_sim_ports(const SimDevicesOptions& options, const std::vector<TcpListen>& also = {});

// The probes: bind a socket to address:port and release it at once.
Result<void> udp_port_free(const std::string& address, std::uint16_t port);  // without SO_REUSEADDR
Result<void> tcp_port_free(const std::string& address, std::uint16_t port);  // with SO_REUSEADDR

}  // namespace handeye
