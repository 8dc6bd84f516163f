#include "daemon/modbus_server.hpp"

#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <asio/post.hpp>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "daemon/codes.hpp"
#include "proto/modbus_map.hpp"

namespace handeye {
namespace {

namespace mb = proto::modbus;

constexpr int kBacklog = 8;  // libmodbus' listen backlog; more wait in the kernel's queue

std::uint16_t be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}

}  // namespace

struct ModbusServer::Impl {
  Parts parts;
  modbus_t* ctx = nullptr;
  modbus_mapping_t* map = nullptr;
  int listen_fd = -1;
  std::uint16_t port = 0;
  ClientLimits limits;
  struct Client {
    int fd;
    Caller caller;
    std::chrono::steady_clock::time_point last;  // its last request
  };
  std::vector<Client> clients;
  std::atomic<bool> stopping{false};
  // The reply code of the latest command taken. Commands that reach the robot, laser or camera are
  // answered by the worker, later than those the service answers at once, so replies can come out of
  // order: only the latest command's reply is shown (a late OK of LASER ON must not clear the 400 of the
  // command written after it). Shared: a reply may come after the server is gone.
  struct CommandReply {
    std::mutex mutex;
    unsigned latest = 0;  // the number of the latest command taken
    int code = -1;        // its reply's code, -1 until it comes or once shown
    void set(unsigned command, int c) {
      std::lock_guard lock(mutex);
      if (command == latest) code = c;
    }
    unsigned next() {
      std::lock_guard lock(mutex);
      code = -1;
      return ++latest;
    }
    int take() {
      std::lock_guard lock(mutex);
      return std::exchange(code, -1);
    }
  };
  std::shared_ptr<CommandReply> command_reply = std::make_shared<CommandReply>();
  std::string last_run_error;  // the run's error last shown (server thread)
  int error_code = 0;          // what register 4 shows (server thread)
  std::thread thread;

  // The active result, read again only when another is published.
  int cached_results = -1;
  std::string cached_run;
  std::optional<double> K_mm;
  std::optional<std::array<double, 6>> tool;

  explicit Impl(Parts p) : parts(p) {}

  ~Impl() {
    stopping = true;
    if (thread.joinable()) thread.join();
    for (const Client& c : clients) ::close(c.fd);
    if (listen_fd >= 0) ::close(listen_fd);
    if (map) modbus_mapping_free(map);
    if (ctx) modbus_free(ctx);
  }

  Result<void> listen(const std::string& address, std::uint16_t wanted) {
    ctx = modbus_new_tcp(address.c_str(), wanted);
    map = modbus_mapping_new(0, 0, mb::kRegisterCount, 0);
    if (!ctx || !map) return fail(ErrorKind::invalid, fmt::format("Modbus server: cannot serve {}", address));
    // A client that sends its request a byte at a time must not hold the one Modbus thread.
    modbus_set_byte_timeout(ctx, 0, 100000);
    modbus_set_indication_timeout(ctx, 1, 0);
    listen_fd = modbus_tcp_listen(ctx, kBacklog);
    if (listen_fd < 0)
      return fail(ErrorKind::unavailable, fmt::format("Modbus server: cannot listen on {}:{}: {}", address,
                                                      wanted, modbus_strerror(errno)));
    sockaddr_in bound{};
    socklen_t len = sizeof bound;
    ::getsockname(listen_fd, reinterpret_cast<sockaddr*>(&bound), &len);
    port = ntohs(bound.sin_port);
    return {};
  }

  void refresh_result(const CalibStatus& s) {
    if (s.results == cached_results && s.result == cached_run) return;
    cached_results = s.results;
    cached_run = s.result;
    K_mm.reset();
    tool.reset();
    const auto r = parts.store.active_result();
    if (!r) return;
    if (const auto k = r->find("K_mm"); k != r->end() && k->is_number()) K_mm = k->get<double>();
    if (const auto t = r->find("tool_xyzuvw"); t != r->end() && t->is_array() && t->size() == 6) {
      std::array<double, 6> v{};
      for (size_t i = 0; i < 6; ++i) v[i] = (*t)[i].is_number() ? (*t)[i].get<double>() : 0.0;
      tool = v;
    }
  }

  // The registers as they stand now; register 0 goes back to 0 once the command in it is answered.
  void refresh() {
    const CalibStatus s = parts.calibrator.status();
    refresh_result(s);
    const std::string run_error = s.error ? s.error->message : "";
    if (run_error != last_run_error) {  // the run's own fault, or a new run that clears it
      last_run_error = run_error;
      error_code = s.error ? static_cast<int>(protocol_code(s.error->kind)) : 0;
    }
    if (const int c = command_reply->take(); c >= 0) {  // the latest command is answered
      error_code = c;
      map->tab_registers[mb::kCommand] = 0;
    }
    const mb::Registers r = mb::encode({status_word(s.state), s.progress, s.total, error_code, K_mm, tool,
                                        static_cast<std::uint16_t>(s.results)});
    for (int i = 1; i < mb::kRegisterCount; ++i) map->tab_registers[i] = r[i];
  }

  // Hands a command to the service on the io thread; its reply's code goes to register 4.
  void take_command(const Caller& caller, std::uint16_t value) {
    auto request = mb::command_request(value);
    if (request && !*request) return;  // 0: no command
    const unsigned number = command_reply->next();
    if (!request) {
      command_reply->set(number, static_cast<int>(request.error().code));
      spdlog::warn("modbus: {}", request.error().message);
      return;
    }
    spdlog::info("modbus: command {} ({})", value, proto::name(**request));
    asio::post(parts.io, [&service = parts.service, caller, r = **request, reply_to = command_reply, number] {
      Caller c = caller;  // Modbus has no AUTH: nothing in it changes
      service.handle(c, r, [reply_to, number](std::string line) {
        const auto reply = proto::parse_reply(line);
        reply_to->set(number, reply && !reply->ok ? static_cast<int>(reply->code) : 0);
      });
    });
  }

  // One request of a client: registers 0..19 may be read; register 0 alone written, one value at a time,
  // by a client that may command (Modbus cannot send AUTH: with a token set, none may). Other functions
  // (mask write, write-and-read) are refused: they would write where a plain write may not.
  bool answer(Client& client) {
    client.last = std::chrono::steady_clock::now();
    modbus_set_socket(ctx, client.fd);
    std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
    const int n = modbus_receive(ctx, query);
    if (n < 0) return false;  // the client went away, or sent garbage
    if (n == 0) return true;
    const int h = modbus_get_header_length(ctx);
    const int function = query[h];
    const int address = be16(query + h + 1);
    const int count = function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS ? be16(query + h + 3) : 1;
    const bool reads =
        function == MODBUS_FC_READ_HOLDING_REGISTERS || function == MODBUS_FC_READ_INPUT_REGISTERS;
    const bool writes =
        function == MODBUS_FC_WRITE_SINGLE_REGISTER || function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS;
    if (!reads && !writes) return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_ILLEGAL_FUNCTION) >= 0;
    if (writes && (address != mb::kCommand || count != 1))
      return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS) >= 0;
    if (writes && (!client.caller.may_control || !parts.service.access().token.empty())) {
      spdlog::warn("modbus: {}: command refused ({})", client.caller.peer,
                   client.caller.may_control ? "daemon.token is set, and Modbus cannot send AUTH"
                                             : "not in daemon.control_allow");
      return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_ILLEGAL_FUNCTION) >= 0;
    }
    refresh();
    if (modbus_reply(ctx, query, n, map) < 0) return false;
    if (const std::uint16_t command = map->tab_registers[mb::kCommand]; writes && command != 0)
      take_command(client.caller, command);  // register 0 keeps it until it is answered (refresh())
    return true;
  }

  void serve() {
    while (!stopping) {
      std::vector<pollfd> fds{{listen_fd, POLLIN, 0}};
      for (const Client& c : clients) fds.push_back({c.fd, POLLIN, 0});
      if (::poll(fds.data(), fds.size(), 200) > 0) {  // a timeout wakes us to see `stopping`
        std::vector<int> gone;
        for (size_t i = 1; i < fds.size(); ++i)
          if (fds[i].revents && !answer(clients[i - 1])) gone.push_back(fds[i].fd);
        for (int fd : gone) drop(fd, "disconnected");
        if (fds[0].revents & POLLIN) accept_client();
      }
      drop_idle();
    }
  }

  void accept_client() {
    int fd = listen_fd;
    if (modbus_tcp_accept(ctx, &fd) < 0) return;
    const int client = modbus_get_socket(ctx);
    sockaddr_storage peer{};
    socklen_t len = sizeof peer;
    // libmodbus select()s on the socket: a descriptor past FD_SETSIZE would overrun its fd_set.
    if (::getpeername(client, reinterpret_cast<sockaddr*>(&peer), &len) != 0 || peer.ss_family != AF_INET ||
        client >= FD_SETSIZE) {
      ::close(client);
      return;
    }
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&peer);
    const asio::ip::address address = asio::ip::make_address_v4(ntohl(v4->sin_addr.s_addr));
    const std::string text = fmt::format("{}:{}", address.to_string(), ntohs(v4->sin_port));
    const AccessPolicy& access = parts.service.access();
    if (!access.may_connect(address) || clients.size() >= static_cast<size_t>(limits.max_clients)) {
      spdlog::warn("modbus: refused {} ({})", text,
                   access.may_connect(address) ? "daemon.max_clients reached" : "not in daemon.allow");
      ::close(client);
      return;
    }
    spdlog::info("modbus: client {} connected", text);
    clients.push_back({client,
                       {.id = new_caller_id(), .peer = text, .may_control = access.may_control(address)},
                       std::chrono::steady_clock::now()});
  }

  void drop_idle() {
    const auto now = std::chrono::steady_clock::now();
    std::vector<int> idle;
    for (const Client& c : clients)
      if (now - c.last > limits.idle_timeout) idle.push_back(c.fd);
    for (int fd : idle) drop(fd, "idle, closed");
  }

  void drop(int fd, std::string_view why) {
    const auto it = std::ranges::find(clients, fd, &Client::fd);
    spdlog::info("modbus: client {} {}", it->caller.peer, why);
    ::close(fd);
    clients.erase(it);
  }
};

Result<std::unique_ptr<ModbusServer>> ModbusServer::start(Parts parts, const Options& options) {
  auto impl = std::make_unique<Impl>(parts);
  impl->limits = options.limits;
  if (auto ok = impl->listen(options.address, options.port); !ok) return std::unexpected(ok.error());
  Impl* raw = impl.get();
  impl->thread = std::thread([raw] { raw->serve(); });
  return std::unique_ptr<ModbusServer>(new ModbusServer(std::move(impl)));
}

ModbusServer::ModbusServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ModbusServer::~ModbusServer() = default;

std::uint16_t ModbusServer::port() const {
  return impl_->port;
}

}  // namespace handeye
