#include "daemon/modbus_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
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

constexpr int kBacklog = 8;     // libmodbus' listen backlog; more wait in the kernel's queue
constexpr int kMbapHeader = 7;  // transaction, protocol, length, unit id: the function code follows

std::uint16_t be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}

// One Modbus TCP client: its socket (non-blocking), the bytes of the frame it is sending, and the times
// admission and the timeouts go by.
struct ModbusClient {
  int fd;
  Caller caller;
  asio::ip::address host;
  std::chrono::steady_clock::time_point last_request;   // its last complete frame, or its connection
  std::chrono::steady_clock::time_point frame_started;  // the first byte of the frame in `frame`
  std::vector<std::uint8_t> frame;
};

// The register state of STATUS's state.
mb::State register_state(StatusState s) {
  switch (s) {
    case StatusState::idle:
      return mb::State::idle;
    case StatusState::running:
      return mb::State::running;
    case StatusState::solving:
      return mb::State::solving;
    case StatusState::done:
      return mb::State::done;
    case StatusState::error:
      return mb::State::error;
    case StatusState::aborted:
      return mb::State::aborted;
  }
  return mb::State::error;
}

// A whole Modbus TCP frame (MBAP header and PDU) at the front of `bytes`: its size, 0 while incomplete, -1
// when the header cannot be a Modbus request (protocol id not 0, length outside 2..254).
int frame_size(const std::vector<std::uint8_t>& bytes) {
  if (bytes.size() < kMbapHeader) return 0;
  const int length = be16(bytes.data() + 4);  // unit id and PDU
  if (be16(bytes.data() + 2) != 0 || length < 2 || length > MODBUS_TCP_MAX_ADU_LENGTH - 6) return -1;
  return static_cast<int>(bytes.size()) >= 6 + length ? 6 + length : 0;
}

}  // namespace

struct ModbusServer::Impl {
  Parts parts;
  modbus_t* ctx = nullptr;
  modbus_mapping_t* map = nullptr;
  int listen_fd = -1;
  std::uint16_t port = 0;
  ClientLimits limits;
  std::vector<ModbusClient> clients;
  LogThrottle log;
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
  bool run_was_busy = false;   // the current run was running or solving at the last refresh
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
    for (const ModbusClient& c : clients) ::close(c.fd);
    if (listen_fd >= 0) ::close(listen_fd);
    if (map) modbus_mapping_free(map);
    if (ctx) modbus_free(ctx);
  }

  Result<void> listen(const std::string& address, std::uint16_t wanted) {
    ctx = modbus_new_tcp(address.c_str(), wanted);
    // The map on both functions 3 (holding registers) and 4 (input registers), as DESIGN.md 11 says.
    map = modbus_mapping_new(0, 0, mb::kRegisterCount, mb::kRegisterCount);
    if (!ctx || !map) return fail(ErrorKind::invalid, fmt::format("Modbus server: cannot serve {}", address));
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
    K_mm = r->K_mm;
    tool = r->tool_xyzuvw;
  }

  // Register 4: the latest command's reply code; the run's own fault when it has one; and when a run
  // ends, its outcome (0 when it ended well), so that a refusal during the run does not outlive it.
  void refresh_error(const CalibStatus& s) {
    const std::string run_error = s.error ? s.error->message : "";
    const bool ended = run_was_busy && !s.busy();
    run_was_busy = s.busy();
    if (run_error != last_run_error || ended) {
      last_run_error = run_error;
      error_code = s.error ? static_cast<int>(protocol_code(s.error->kind)) : 0;
    }
    if (const int c = command_reply->take(); c >= 0) {  // the latest command is answered
      error_code = c;
      map->tab_registers[mb::kCommand] = 0;
    }
  }

  // The registers as they stand now; register 0 goes back to 0 once the command in it is answered, and
  // register 21 (the target) keeps what the PLC wrote.
  void refresh() {
    const CalibStatus s = parts.calibrator.status();
    refresh_result(s);
    refresh_error(s);
    const mb::Registers r = mb::encode({register_state(status_state(s.state)), s.progress, s.total,
                                        error_code, K_mm, tool, static_cast<std::uint16_t>(s.results)});
    for (int i = 1; i < mb::kTarget; ++i) map->tab_registers[i] = r[i];
    std::copy(map->tab_registers, map->tab_registers + mb::kRegisterCount, map->tab_input_registers);
  }

  // Hands a command (on `target`, register 21) to the service on the io thread; its reply's code goes to
  // register 4.
  void take_command(const Caller& caller, std::uint16_t value, std::uint16_t target) {
    auto request = mb::command_request(value, target);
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
      service.handle(c, r, [reply_to, number](const proto::Reply& reply) {
        reply_to->set(number, reply.ok ? 0 : static_cast<int>(reply.code));
      });
    });
  }

  // One whole request frame of a client: registers 0..21 may be read; registers 0 (the command) and 21 (its
  // target) alone written, one value at a time, by a client that may command (Modbus cannot send AUTH: with
  // a token set, none may). Other functions (mask write, write-and-read) are refused: they would write
  // where a plain write may not.
  // False when the reply cannot be sent (the client does not read): it is dropped.
  bool answer(ModbusClient& client, const std::uint8_t* query, int n) {
    client.last_request = std::chrono::steady_clock::now();
    modbus_set_socket(ctx, client.fd);
    const int function = query[kMbapHeader];
    const int address = n >= kMbapHeader + 3 ? be16(query + kMbapHeader + 1) : -1;
    const int count = function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS && n >= kMbapHeader + 5
                          ? be16(query + kMbapHeader + 3)
                          : 1;
    const bool reads =
        function == MODBUS_FC_READ_HOLDING_REGISTERS || function == MODBUS_FC_READ_INPUT_REGISTERS;
    const bool writes =
        function == MODBUS_FC_WRITE_SINGLE_REGISTER || function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS;
    if (!reads && !writes) return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_ILLEGAL_FUNCTION) >= 0;
    if (writes && ((address != mb::kCommand && address != mb::kTarget) || count != 1))
      return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS) >= 0;
    if (writes && (!client.caller.may_control || !parts.service.access().token.empty())) {
      spdlog::warn("modbus: {}: command refused ({})", client.caller.peer,
                   client.caller.may_control ? "daemon.token is set, and Modbus cannot send AUTH"
                                             : "not in daemon.control_allow");
      return modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_ILLEGAL_FUNCTION) >= 0;
    }
    refresh();
    if (modbus_reply(ctx, query, n, map) < 0) return false;
    if (const std::uint16_t command = map->tab_registers[mb::kCommand];
        writes && address == mb::kCommand && command != 0)  // register 0 keeps it until it is answered
      take_command(client.caller, command, map->tab_registers[mb::kTarget]);
    return true;
  }

  // What a readable client sent: every whole frame in it answered; false when the client is gone, sent
  // what is not Modbus, or does not read its replies. Never waits: a client that trickles its frame
  // holds only itself up.
  bool receive(ModbusClient& client) {
    std::uint8_t bytes[MODBUS_TCP_MAX_ADU_LENGTH];
    const ssize_t got = ::recv(client.fd, bytes, sizeof bytes, MSG_DONTWAIT);
    if (got == 0) return false;
    if (got < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    if (client.frame.empty()) client.frame_started = std::chrono::steady_clock::now();
    client.frame.insert(client.frame.end(), bytes, bytes + got);
    for (int size; (size = frame_size(client.frame)) != 0;) {
      if (size < 0) return false;
      if (!answer(client, client.frame.data(), size)) return false;
      client.frame.erase(client.frame.begin(), client.frame.begin() + size);
      client.frame_started = std::chrono::steady_clock::now();
    }
    return true;
  }

  void serve() {
    while (!stopping) {
      std::vector<pollfd> fds{{listen_fd, POLLIN, 0}};
      for (const ModbusClient& c : clients) fds.push_back({c.fd, POLLIN, 0});
      if (::poll(fds.data(), fds.size(), 200) > 0) {  // a timeout wakes us to see `stopping`
        std::vector<int> gone;
        for (size_t i = 1; i < fds.size(); ++i)
          if (fds[i].revents && !receive(clients[i - 1])) gone.push_back(fds[i].fd);
        for (int fd : gone) drop(fd, "disconnected");
        if (fds[0].revents & POLLIN) accept_client();
      }
      drop_late();
    }
  }

  void refused(const asio::ip::address& address, const std::string& text, std::string_view why) {
    int suppressed = 0;
    if (log.allow(address.to_string(), std::chrono::steady_clock::now(), suppressed))
      spdlog::warn("modbus: refused {} ({}){}", text, why,
                   suppressed ? fmt::format(" ({} more refusals of this host not logged)", suppressed) : "");
  }

  void accept_client() {
    int fd = listen_fd;
    if (modbus_tcp_accept(ctx, &fd) < 0) return;
    const int client = modbus_get_socket(ctx);
    sockaddr_storage peer{};
    socklen_t len = sizeof peer;
    if (::getpeername(client, reinterpret_cast<sockaddr*>(&peer), &len) != 0 || peer.ss_family != AF_INET) {
      ::close(client);
      return;
    }
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&peer);
    const asio::ip::address address = asio::ip::make_address_v4(ntohl(v4->sin_addr.s_addr));
    const std::string text = fmt::format("{}:{}", address.to_string(), ntohs(v4->sin_port));
    const AccessPolicy& access = parts.service.access();
    if (!access.may_connect(address)) {
      refused(address, text, "not in daemon.allow");
      ::close(client);
      return;
    }
    const bool may_control = access.may_control(address);
    const auto now = std::chrono::steady_clock::now();
    std::vector<ClientView> views;
    for (const ModbusClient& c : clients)
      views.push_back({.id = c.caller.id,
                       .host = c.host,
                       .may_control = c.caller.may_control,
                       .idle = c.frame.empty(),
                       .last_request = c.last_request});
    const Admission admission = admit(limits, views, address, may_control);
    if (!admission.admitted) {
      refused(address, text, admission.refusal);
      ::close(client);
      return;
    }
    if (admission.evict)
      drop(
          std::ranges::find(clients, *admission.evict, [](const ModbusClient& c) { return c.caller.id; })->fd,
          "closed to make room for a client that may control (daemon.max_clients)");
    ::fcntl(client, F_SETFL, ::fcntl(client, F_GETFL) | O_NONBLOCK);
    spdlog::info("modbus: client {} connected", text);
    clients.push_back({.fd = client,
                       .caller = {.id = new_caller_id(), .peer = text, .may_control = may_control},
                       .host = address,
                       .last_request = now,
                       .frame_started = now,
                       .frame = {}});
  }

  // Closes a client without a complete request for idle_timeout, or one whose frame is not complete
  // within request_timeout.
  void drop_late() {
    const auto now = std::chrono::steady_clock::now();
    std::vector<std::pair<int, const char*>> late;
    for (const ModbusClient& c : clients) {
      if (!c.frame.empty() && now - c.frame_started > limits.request_timeout)
        late.emplace_back(c.fd, "sent a frame it did not complete, closed");
      else if (now - c.last_request > limits.idle_timeout)
        late.emplace_back(c.fd, "idle, closed");
    }
    for (const auto& [fd, why] : late) drop(fd, why);
  }

  void drop(int fd, std::string_view why) {
    const auto it = std::ranges::find(clients, fd, &ModbusClient::fd);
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
