#pragma once
// The simulated laser: a Modbus server (libmodbus) whose coils and holding registers are the laser's
// switch, over TCP on 127.0.0.1 (a gateway: several masters, idle connections closed, one unit behind
// it) or RTU on a pseudo-terminal it owns. The camera simulator reads is_on(); faults delay or drop
// replies. Runs its own thread; public members are thread-safe.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

namespace handeye {

class LaserSim {
 public:
  // port 0: any free port (see port()). The laser is on when coil `address` is set, or when holding
  // register `address` equals on_value.
  explicit LaserSim(std::uint16_t port = 0, int address = 0, std::uint16_t on_value = 1);
  // RTU: the simulator opens a pty pair and serves on its master side; a client opens device() (the slave
  // tty, /dev/pts/N) as its serial port. Requests for another unit id are ignored, as on a shared RS-485
  // line, so the client times out.
  struct RtuOverPty {
    int unit_id = 1;
  };
  explicit LaserSim(RtuOverPty rtu, int address = 0, std::uint16_t on_value = 1);
  ~LaserSim();
  LaserSim(const LaserSim&) = delete;
  LaserSim& operator=(const LaserSim&) = delete;

  std::uint16_t port() const;         // TCP; 0 for RTU
  const std::string& device() const;  // RTU: the tty a client opens; empty for TCP
  bool is_on() const;
  int requests() const;  // requests answered

  // Every reply that much late, a write carried out only then (the request queued behind a busy link).
  void set_reply_delay(std::chrono::milliseconds delay);
  // A slow gateway: a write (coil or holding register) is carried out at once, but every reply comes that
  // much late, so a client that gave up on it finds the laser switched all the same.
  void set_late_reply(std::chrono::milliseconds delay);
  // The next n requests: TCP closes the connection instead of answering, RTU stays silent.
  void drop_next_requests(int n = 1);
  // TCP: a connection idle this long is closed, as Modbus gateways do (0: never).
  void set_idle_close(std::chrono::milliseconds after);
  // TCP: connections it closes (idle, or dropping a request) are reset (RST) rather than closed in order
  // (FIN), as a gateway that restarts its link, or runs out of connections, does.
  void set_reset_on_close(bool reset);
  // TCP: the unit behind the gateway; a request for another gets exception 0x0B (gateway target device
  // failed to respond). Default 1.
  void set_unit_id(int unit_id);
  int connections() const;  // TCP connections accepted

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
