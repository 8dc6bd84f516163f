#pragma once
// handeyed on the simulated cell with its HTTP port (DESIGN.md 14), for the tests of the console's API
// and of its page: a [daemon] section of the test's, curl as the client, the laser as the simulated
// laser holds it.

#include <fmt/format.h>
#include <modbus.h>

#include "tests/support/daemon_fixture.hpp"
#include "tests/support/http_client.hpp"

namespace handeye::testing {

// The daemon with an HTTP port and a [daemon] section of the test's; the laser's coil as the simulated
// laser holds it.
class HttpDaemon : public Daemon {
 protected:
  void SetUp() override {
    Daemon::SetUp();
    http_port_ = static_cast<std::uint16_t>(free_tcp_port());
  }
  // The port by --http-port (the daemon holds it while the simulated devices take free ports), or by the
  // [daemon] section of --config FILE.
  enum class PortFrom { option, file };
  std::unique_ptr<ChildProcess> start(const std::string& config = "", const std::string& world = "",
                                      PortFrom port = PortFrom::option) {
    std::ofstream file(dir_ / "handeyed.toml");
    file << "[daemon]\n"
         << (port == PortFrom::file ? fmt::format("http_port = {}\n", http_port_) : "") << config;
    file.close();
    std::vector<std::string> args = {"--config", (dir_ / "handeyed.toml").string()};
    if (port == PortFrom::option) args.insert(args.end(), {"--http-port", std::to_string(http_port_)});
    if (!world.empty()) return start_sim_daemon_in(world, args);
    return start_sim_daemon({}, args);
  }
  HttpClient client() const { return HttpClient(http_port_, dir_); }
  bool log_has(const std::string& text) {
    std::ifstream in(dir_ / "handeyed.log");
    return std::string((std::istreambuf_iterator<char>(in)), {}).find(text) != std::string::npos;
  }
  // How many lines of the daemon's log hold `text`.
  int log_count(const std::string& text) {
    std::ifstream in(dir_ / "handeyed.log");
    int n = 0;
    for (std::string line; std::getline(in, line);) n += line.find(text) != std::string::npos;
    return n;
  }
  // The simulated laser's state, read from it as a second Modbus master (it is a gateway) where the
  // generated configuration says it is.
  bool laser_on() {
    std::ifstream in(dir_ / "data" / "sim" / "handeyed.toml");
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    const size_t laser = text.find("\n[laser]\n");
    const auto value = [&](const std::string& key) {
      const size_t at = text.find("\n" + key + " = ", laser);
      EXPECT_NE(at, std::string::npos) << key;
      return at == std::string::npos ? 0 : std::stoi(text.substr(at + key.size() + 4));
    };
    modbus_t* ctx = modbus_new_tcp("127.0.0.1", value("port"));
    modbus_set_slave(ctx, value("unit_id"));  // the unit behind the gateway
    std::uint8_t coil = 0;
    std::uint16_t word = 0;
    EXPECT_EQ(modbus_connect(ctx), 0);
    modbus_read_bits(ctx, value("address"), 1, &coil);
    modbus_read_registers(ctx, value("address"), 1, &word);
    modbus_close(ctx);
    modbus_free(ctx);
    return coil || word == 1;
  }

  std::uint16_t http_port_ = 0;
};

}  // namespace handeye::testing
