#include "sim/laser_sim.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus.h>
#include <netinet/in.h>
#include <pty.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <utility>

namespace handeye {

struct LaserSim::Impl {
  modbus_t* ctx = nullptr;
  modbus_mapping_t* map = nullptr;
  bool rtu = false;
  int listen_fd = -1;                 // TCP
  std::atomic<int> client_fd{-1};     // TCP
  int master_fd = -1, slave_fd = -1;  // RTU: served on the master; the slave is held open so that the pty
                                      // keeps its settings and never hangs up between client connections
  std::string device;
  std::uint16_t port = 0;
  int address;
  std::uint16_t on_value;
  std::atomic<bool> stopping{false};
  std::thread thread;

  mutable std::mutex mutex;  // guards map, delay, drop, requests
  std::chrono::milliseconds delay{0};
  bool drop = false;
  int requests = 0;

  Impl(std::uint16_t p, int a, std::uint16_t on) : address(a), on_value(on) {
    ctx = modbus_new_tcp("127.0.0.1", p);
    map = modbus_mapping_new(a + 1, 0, a + 1, 0);
    listen_fd = ctx && map ? modbus_tcp_listen(ctx, 1) : -1;
    if (listen_fd < 0) throw std::runtime_error("laser simulator: cannot listen on 127.0.0.1");
    sockaddr_in bound{};
    socklen_t len = sizeof bound;
    getsockname(listen_fd, reinterpret_cast<sockaddr*>(&bound), &len);
    port = ntohs(bound.sin_port);
    thread = std::thread([this] { serve(); });
  }

  Impl(RtuOverPty r, int a, std::uint16_t on) : rtu(true), address(a), on_value(on) {
    char name[64] = {};
    termios raw{};
    cfmakeraw(&raw);  // no echo: a reply written to the master must not come back as a request
    if (openpty(&master_fd, &slave_fd, name, &raw, nullptr) != 0)
      throw std::runtime_error("laser simulator: cannot open a pseudo-terminal");
    device = name;
    ::fcntl(master_fd, F_SETFD, FD_CLOEXEC);
    ::fcntl(slave_fd, F_SETFD, FD_CLOEXEC);
    // An RTU context that is never connected: it serves the master side of the pty it is handed.
    ctx = modbus_new_rtu(device.c_str(), 19200, 'N', 8, 1);
    map = modbus_mapping_new(a + 1, 0, a + 1, 0);
    if (!ctx || !map || modbus_set_slave(ctx, r.unit_id) != 0 || modbus_set_socket(ctx, master_fd) != 0)
      throw std::runtime_error("laser simulator: cannot create the Modbus RTU server");
    modbus_set_indication_timeout(ctx, 0, 100000);  // wakes the loop to see `stopping`
    thread = std::thread([this] { serve(); });
  }

  ~Impl() {
    stopping = true;
    if (!rtu) {
      ::shutdown(listen_fd, SHUT_RDWR);                                         // wakes accept
      if (const int fd = client_fd.load(); fd >= 0) ::shutdown(fd, SHUT_RDWR);  // wakes receive
    }
    thread.join();
    if (rtu) {
      ::close(master_fd);
      ::close(slave_fd);
    } else {
      ::close(listen_fd);
    }
    modbus_mapping_free(map);
    modbus_free(ctx);  // not modbus_close: the RTU context never opened (or configured) a port
  }

  void serve() {
    while (!stopping) {
      if (!rtu) {
        int fd = listen_fd;
        if (modbus_tcp_accept(ctx, &fd) < 0) return;  // the listening socket was shut down
        client_fd = modbus_get_socket(ctx);
      }
      answer_requests();
      if (!rtu) {
        ::close(client_fd.exchange(-1));
        modbus_set_socket(ctx, -1);
      }
    }
  }

  // Until the TCP client goes away or the simulator stops.
  void answer_requests() {
    uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
    while (!stopping) {
      const int n = modbus_receive(ctx, query);
      if (n < 0 && rtu && errno == ETIMEDOUT) continue;  // the indication timeout: nothing asked
      if (n < 0) break;                                  // the client went away
      if (n == 0) continue;                              // RTU: a request for another unit
      std::chrono::milliseconds wait;
      bool drop_now;
      {
        std::lock_guard lock(mutex);
        wait = delay;
        drop_now = std::exchange(drop, false);
      }
      if (drop_now && rtu) continue;
      if (drop_now) break;
      std::this_thread::sleep_for(wait);
      std::lock_guard lock(mutex);
      modbus_reply(ctx, query, n, map);
      ++requests;
    }
  }
};

LaserSim::LaserSim(std::uint16_t port, int address, std::uint16_t on_value)
    : impl_(std::make_unique<Impl>(port, address, on_value)) {}
LaserSim::LaserSim(RtuOverPty rtu, int address, std::uint16_t on_value)
    : impl_(std::make_unique<Impl>(rtu, address, on_value)) {}
LaserSim::~LaserSim() = default;

std::uint16_t LaserSim::port() const {
  return impl_->port;
}

const std::string& LaserSim::device() const {
  return impl_->device;
}

bool LaserSim::is_on() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->map->tab_bits[impl_->address] != 0 ||
         impl_->map->tab_registers[impl_->address] == impl_->on_value;
}

int LaserSim::requests() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->requests;
}

void LaserSim::set_reply_delay(std::chrono::milliseconds delay) {
  std::lock_guard lock(impl_->mutex);
  impl_->delay = delay;
}

void LaserSim::drop_next_request() {
  std::lock_guard lock(impl_->mutex);
  impl_->drop = true;
}

}  // namespace handeye
