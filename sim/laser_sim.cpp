#include "sim/laser_sim.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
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
#include <vector>

namespace handeye {

struct LaserSim::Impl {
  modbus_t* ctx = nullptr;
  modbus_mapping_t* map = nullptr;
  bool rtu = false;
  int listen_fd = -1;                 // TCP
  int master_fd = -1, slave_fd = -1;  // RTU: served on the master; the slave is held open so that the pty
                                      // keeps its settings and never hangs up between client connections
  std::string device;
  std::uint16_t port = 0;
  int address;
  std::uint16_t on_value;
  std::atomic<bool> stopping{false};
  std::thread thread;

  mutable std::mutex mutex;  // guards map, delay, acts_first, drops, requests, unit_id, connections
  std::chrono::milliseconds delay{0};
  bool acts_first = false;  // a write is carried out before the delay, not after it
  int drops = 0;
  int requests = 0;
  int unit_id = 1;  // TCP: the unit behind the gateway (RTU: the context's slave id)
  int connections = 0;
  std::atomic<std::chrono::milliseconds> idle_close{std::chrono::milliseconds(0)};
  std::atomic<bool> reset_on_close{false};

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
      ::shutdown(listen_fd, SHUT_RDWR);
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
    if (rtu)
      while (!stopping) answer_rtu();
    else
      serve_tcp();
  }

  // The fault settings for the request in hand: how late to answer, and whether to drop it.
  std::pair<std::chrono::milliseconds, bool> faults() {
    std::lock_guard lock(mutex);
    const bool drop_now = drops > 0;
    if (drop_now) --drops;
    return {delay, drop_now};
  }

  // Waits `wait` before the reply; a slow gateway (acts_first) has carried out a write before that. The
  // write is taken from the request as modbus_reply() takes it (which then does it again, to the same value).
  // TCP: only for the unit behind the gateway (RTU: modbus_receive() kept this unit's requests only).
  void delay_reply(const uint8_t* query, std::chrono::milliseconds wait) {
    {
      std::lock_guard lock(mutex);
      if (acts_first && (rtu || query[6] == unit_id)) carry_out_write(query);
    }
    std::this_thread::sleep_for(wait);
  }

  void carry_out_write(const uint8_t* query) {
    const uint8_t* pdu = query + modbus_get_header_length(ctx);
    const int at = pdu[1] << 8 | pdu[2];
    const int value = pdu[3] << 8 | pdu[4];
    if (pdu[0] == MODBUS_FC_WRITE_SINGLE_COIL && at < map->nb_bits) map->tab_bits[at] = value == 0xFF00;
    if (pdu[0] == MODBUS_FC_WRITE_SINGLE_REGISTER && at < map->nb_registers)
      map->tab_registers[at] = static_cast<uint16_t>(value);
  }

  // One request on the pty; requests for another unit are ignored, as on a shared RS-485 line.
  void answer_rtu() {
    uint8_t query[MODBUS_RTU_MAX_ADU_LENGTH];
    const int n = modbus_receive(ctx, query);
    if (n <= 0) return;  // the indication timeout (nothing asked), or another unit's request
    const auto [wait, drop_now] = faults();
    if (drop_now) return;
    delay_reply(query, wait);
    std::lock_guard lock(mutex);
    modbus_reply(ctx, query, n, map);
    ++requests;
  }

  // TCP, as a gateway serves it: several masters at once, each closed when idle longer than idle_close,
  // and a request for a unit behind it that is not there answered with exception 0x0B.
  void serve_tcp() {
    using clock = std::chrono::steady_clock;
    std::vector<std::pair<int, clock::time_point>> clients;  // fd, last request
    while (!stopping) {
      std::vector<pollfd> fds{{listen_fd, POLLIN, 0}};
      for (const auto& c : clients) fds.push_back({c.first, POLLIN, 0});
      ::poll(fds.data(), fds.size(), 50);
      if (fds[0].revents & POLLIN) {
        const int fd = ::accept(listen_fd, nullptr, nullptr);
        if (fd >= 0) {
          clients.emplace_back(fd, clock::now());
          std::lock_guard lock(mutex);
          ++connections;
        }
      }
      for (size_t i = 1; i < fds.size(); ++i) {
        auto& [fd, last] = clients[i - 1];
        if (fds[i].revents && answer_tcp(fd))
          last = clock::now();
        else if (fds[i].revents)
          fd = close_fd(fd);
      }
      const auto idle = idle_close.load();
      for (auto& [fd, last] : clients)
        if (fd >= 0 && idle.count() > 0 && clock::now() - last > idle) fd = close_fd(fd);
      std::erase_if(clients, [](const auto& c) { return c.first < 0; });
    }
    for (const auto& c : clients) ::close(c.first);
  }

  int close_fd(int fd) const {
    const linger reset{1, 0};  // a zero linger time: close sends RST and drops what is unsent
    if (reset_on_close) ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &reset, sizeof reset);
    ::close(fd);
    return -1;
  }

  // False when the client went away (or its request is dropped: the connection is closed instead).
  bool answer_tcp(int fd) {
    uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
    modbus_set_socket(ctx, fd);
    const int n = modbus_receive(ctx, query);
    if (n <= 0) return n == 0;
    const auto [wait, drop_now] = faults();
    if (drop_now) return false;
    delay_reply(query, wait);
    std::lock_guard lock(mutex);
    if (query[6] != unit_id) return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_GATEWAY_TARGET) >= 0;
    ++requests;
    return modbus_reply(ctx, query, n, map) >= 0;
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
  impl_->acts_first = false;
}

void LaserSim::set_late_reply(std::chrono::milliseconds delay) {
  std::lock_guard lock(impl_->mutex);
  impl_->delay = delay;
  impl_->acts_first = true;
}

void LaserSim::drop_next_requests(int n) {
  std::lock_guard lock(impl_->mutex);
  impl_->drops = n;
}

void LaserSim::set_idle_close(std::chrono::milliseconds after) {
  impl_->idle_close = after;
}

void LaserSim::set_unit_id(int unit_id) {
  std::lock_guard lock(impl_->mutex);
  impl_->unit_id = unit_id;
}

void LaserSim::set_reset_on_close(bool reset) {
  impl_->reset_on_close = reset;
}

int LaserSim::connections() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->connections;
}

}  // namespace handeye
