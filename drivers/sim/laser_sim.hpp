#pragma once
// The simulated laser: a Modbus TCP server (libmodbus) on 127.0.0.1 whose coils and holding registers
// are the laser's switch. The camera simulator reads is_on(); faults delay or drop replies. Runs its own
// thread; public members are thread-safe.

#include <chrono>
#include <cstdint>
#include <memory>

namespace handeye {

class LaserSim {
 public:
  // port 0: any free port (see port()). The laser is on when coil `address` is set, or when holding
  // register `address` equals on_value.
  explicit LaserSim(std::uint16_t port = 0, int address = 0, std::uint16_t on_value = 1);
  ~LaserSim();
  LaserSim(const LaserSim&) = delete;
  LaserSim& operator=(const LaserSim&) = delete;

  std::uint16_t port() const;
  bool is_on() const;
  int requests() const;  // requests answered

  void set_reply_delay(std::chrono::milliseconds delay);  // every reply that much late
  void drop_next_request();                               // close the connection instead of answering once

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
