#pragma once
// The Modbus TCP interface for PLCs (register map: proto/modbus_map.hpp, DESIGN.md section 11). A command
// written to register 0 becomes the line protocol's request and goes through the same Service (same
// state, same busy rules); the registers show the same STATUS and the active result. Register 4 holds the
// code of the last error: a command's refusal (its ERR code; an OK clears it), or the current run's fault.
//
// libmodbus answers on its own thread (it blocks on sockets): it reads the daemon's state through the
// thread-safe Calibrator::status() and RunStore, and hands commands to the io thread.

#include <asio/io_context.hpp>
#include <memory>
#include <string>

#include "core/error.hpp"
#include "daemon/access.hpp"
#include "daemon/calibrator.hpp"
#include "daemon/run_store.hpp"
#include "daemon/service.hpp"

namespace handeye {

class ModbusServer {
 public:
  using Parts = InterfaceParts;
  struct Options {
    std::string address;     // numeric IPv4
    std::uint16_t port = 0;  // 0: any free one
    ClientLimits limits;
  };
  // Listens and serves until destroyed. Who may connect and write commands is the service's AccessPolicy
  // (with daemon.token set, commands need AUTH, which Modbus cannot send: a write gets exception 1).
  static Result<std::unique_ptr<ModbusServer>> start(Parts parts, const Options& options);
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  std::uint16_t port() const;

 private:
  struct Impl;
  explicit ModbusServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
