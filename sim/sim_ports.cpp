#include "sim/sim_ports.hpp"

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "sim/camera_sim.hpp"

namespace handeye {
namespace {

Result<void> port_free(int type, const std::string& address, std::uint16_t port) {
  const char* protocol = type == SOCK_DGRAM ? "UDP" : "TCP";
  sockaddr_in where{};
  where.sin_family = AF_INET;
  where.sin_port = htons(port);
  if (inet_pton(AF_INET, address.c_str(), &where.sin_addr) != 1)
    return fail(ErrorKind::invalid, fmt::format("'{}' is not a numeric IPv4 address", address));
  const int fd = ::socket(AF_INET, type | SOCK_CLOEXEC, 0);
  if (fd < 0) return fail(ErrorKind::unavailable, fmt::format("socket: {}", std::strerror(errno)));
  const int on = 1;
  if (type == SOCK_STREAM) ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  const int bound = ::bind(fd, reinterpret_cast<const sockaddr*>(&where), sizeof where);
  const int error = errno;
  ::close(fd);
  if (bound == 0) return {};
  if (error == EADDRINUSE)
    return fail(ErrorKind::refused,
                fmt::format("{} {}:{} is in use by another program", protocol, address, port));
  return fail(ErrorKind::unavailable,
              fmt::format("{} {}:{}: cannot bind: {}", protocol, address, port, std::strerror(error)));
}

}  // namespace

Result<void> udp_port_free(const std::string& address, std::uint16_t port) {
  return port_free(SOCK_DGRAM, address, port);
}

Result<void> tcp_port_free(const std::string& address, std::uint16_t port) {
  return port_free(SOCK_STREAM, address, port);
}

Result<void> check_sim_ports(const SimDevicesOptions& options, const std::vector<TcpListen>& also) {
  if (auto ok = udp_port_free(options.camera_address, kGvcpPort); !ok) {
    const bool taken = ok.error().kind == ErrorKind::refused;
    return fail(ok.error().kind,
                fmt::format("simulated camera (GigE Vision GVCP): {}{}", ok.error().message,
                            taken ? " (another simulated cell?); stop it, or run this one in a network "
                                    "namespace of its own (unshare -n)"
                                  : ""));
  }
  std::vector<TcpListen> tcp{{"robot (Remote Ethernet)", "127.0.0.1", options.robot.remote_port},
                             {"robot (pose server)", "127.0.0.1", options.robot.server_port},
                             {"laser (Modbus TCP)", "127.0.0.1", options.laser_port}};
  tcp.insert(tcp.end(), also.begin(), also.end());
  for (const TcpListen& t : tcp) {
    if (t.port == 0) continue;
    if (auto ok = tcp_port_free(t.address, t.port); !ok) return fail(ok.error(), t.what + ": ");
  }
  return {};
}

}  // namespace handeye
