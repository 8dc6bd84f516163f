#pragma once
// A PLC on the Modbus TCP interface, two ways: the real libmodbus client, and mbpoll (Debian's Modbus
// master, an independent peer) run as a process.

#include <gtest/gtest.h>
#include <modbus.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <map>
#include <string>
#include <thread>

#include "proto/modbus_map.hpp"

namespace handeye::testing {

class ModbusPlc {
 public:
  explicit ModbusPlc(std::uint16_t port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_response_timeout(ctx_, 2, 0);
  }
  ~ModbusPlc() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  ModbusPlc(const ModbusPlc&) = delete;
  ModbusPlc& operator=(const ModbusPlc&) = delete;

  // Connects, retrying while the daemon starts.
  bool connect(std::chrono::seconds within = std::chrono::seconds(60)) {
    const auto deadline = std::chrono::steady_clock::now() + within;
    while (std::chrono::steady_clock::now() < deadline) {
      if (modbus_connect(ctx_) == 0) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }
  // The map as holding registers (function 3), or as input registers (function 4).
  proto::modbus::Registers read(bool input = false) {
    proto::modbus::Registers r{};
    const auto reader = input ? modbus_read_input_registers : modbus_read_registers;
    EXPECT_EQ(reader(ctx_, 0, proto::modbus::kRegisterCount, r.data()), proto::modbus::kRegisterCount)
        << modbus_strerror(errno);
    return r;
  }
  // 0, or the errno of a refused write (EMBXILADD for a read-only register).
  int write(int address, std::uint16_t value) {
    return modbus_write_register(ctx_, address, value) == 1 ? 0 : errno;
  }
  // Writes a command to register 0 and waits until it is answered (register 0 back to 0): register 4, the
  // answer's code.
  int command(std::uint16_t c, std::chrono::seconds within = std::chrono::seconds(20)) {
    EXPECT_EQ(write(proto::modbus::kCommand, c), 0);
    const auto r = wait_for([](const auto& x) { return x[proto::modbus::kCommand] == 0; }, within);
    EXPECT_EQ(r[proto::modbus::kCommand], 0) << "command " << c << " not answered";
    return r[proto::modbus::kErrorCode];
  }
  // Polls until register `r` satisfies `done`; the last registers read.
  template <typename Done>
  proto::modbus::Registers wait_for(Done done, std::chrono::seconds within) {
    const auto deadline = std::chrono::steady_clock::now() + within;
    proto::modbus::Registers r = read();
    while (!done(r) && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      r = read();
    }
    return r;
  }

 private:
  modbus_t* ctx_;
};

// mbpoll once, PDU addressing (-0): the values it prints as "[ref]: value", by reference.
inline std::map<int, long> mbpoll(std::uint16_t port, const std::string& args) {
  const std::string cmd = "mbpoll -m tcp -p " + std::to_string(port) + " -0 -1 " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::map<int, long> values;
  char line[512];
  std::string out;
  while (pipe && std::fgets(line, sizeof line, pipe)) {
    out += line;
    int address = 0;
    long v = 0;
    if (std::sscanf(line, "[%d]: %ld", &address, &v) == 2) values[address] = v;  // "[5]:  63"
  }
  const int status = pipe ? pclose(pipe) : -1;
  EXPECT_EQ(status, 0) << cmd << "\n" << out;
  return values;
}

}  // namespace handeye::testing
