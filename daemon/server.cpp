#include "daemon/server.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <asio/read.hpp>
#include <asio/steady_timer.hpp>
#include <asio/write.hpp>

#include <array>
#include <deque>
#include <map>

namespace handeye {
namespace {

using asio::ip::tcp;

std::string peer_text(const tcp::endpoint& peer) {
  return fmt::format("{}:{}", peer.address().to_string(), peer.port());
}

class Session;

}  // namespace

// The open sessions, for admission (io thread only). Shared with the sessions: one may outlive the server.
struct Server::Registry {
  std::map<unsigned long, std::weak_ptr<Session>> sessions;
  LogThrottle log;
};

namespace {

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, Caller caller, asio::ip::address host, Service& service,
          const Server::Options& options, std::shared_ptr<bool> stopped,
          std::shared_ptr<Server::Registry> registry)
      : socket_(std::move(socket)),
        idle_(socket_.get_executor()),
        request_(socket_.get_executor()),
        caller_(std::move(caller)),
        host_(std::move(host)),
        service_(service),
        limits_(options.limits),
        stopped_(std::move(stopped)),
        registry_(std::move(registry)),
        splitter_(options.line_end, options.framing) {}
  ~Session() { registry_->sessions.erase(caller_.id); }

  void start() {
    registry_->sessions[caller_.id] = weak_from_this();
    spdlog::info("client {} connected{}", caller_.peer, caller_.may_control ? "" : " (may only read)");
    await_request();
  }

  ClientView view() const {
    return {.id = caller_.id,
            .host = host_,
            .may_control = caller_.may_control,
            .idle = idle_now_,
            .last_request = last_request_};
  }

  // Closed to make room for a client that may control the cell (admit()).
  void evict() {
    spdlog::warn("client {}: closed to make room for a client that may control (daemon.max_clients)",
                 caller_.peer);
    const std::string why =
        proto::format_reply(proto::err_reply(proto::Code::unavailable, "closed: too many clients")) +
        std::string(proto::kReplyTerminator);
    asio::error_code ec;
    socket_.non_blocking(true, ec);  // one try: it is idle, and may not read
    socket_.write_some(asio::buffer(why), ec);
    close();
  }

 private:
  // After the connection and after each reply: the idle clock runs from here, and only a complete request
  // stops it.
  void await_request() {
    if (*stopped_) return close();
    if (!lines_.empty()) return next();
    idle_now_ = true;
    watch(idle_, limits_.idle_timeout, "no request");
    watch_request();
    read();
  }

  void read() {
    socket_.async_read_some(
        asio::buffer(buffer_), [self = shared_from_this()](const asio::error_code& ec, size_t n) {
          if (ec) return self->close();
          for (auto& line : self->splitter_.feed(std::string_view(self->buffer_.data(), n)))
            self->lines_.push_back(std::move(line));
          if (self->lines_.empty()) {
            self->watch_request();
            return self->read();
          }
          self->idle_.cancel();
          self->request_.cancel();
          self->request_armed_ = false;
          self->next();
        });
  }

  // A request begun must end within request_timeout, whatever comes in the meantime.
  void watch_request() {
    if (!splitter_.pending()) {
      request_.cancel();
      request_armed_ = false;
    } else if (!request_armed_) {
      request_armed_ = true;
      watch(request_, limits_.request_timeout, "a request not completed");
    }
  }

  // Closes the connection when `timer` expires: a client that sends nothing, trickles a request or does
  // not read its replies must not hold a place for good.
  void watch(asio::steady_timer& timer, std::chrono::seconds after, const char* what) {
    timer.expires_after(after);
    timer.async_wait([self = shared_from_this(), &timer, after, what](const asio::error_code& ec) {
      // Cancelled, or re-armed after this expiry was already queued (data came at the same moment).
      if (ec || timer.expiry() > std::chrono::steady_clock::now()) return;
      spdlog::info("client {}: {} for {} s, closing", self->caller_.peer, what, after.count());
      self->close();
    });
  }

  // Handles the oldest line; the next is read once its reply is written.
  void next() {
    idle_now_ = false;
    last_request_ = std::chrono::steady_clock::now();
    proto::LineSplitter::Line line = std::move(lines_.front());
    lines_.pop_front();
    if (!line) {
      // An S7 stream that cannot be framed cannot be read further.
      const bool framing_lost = line.error().code == proto::Code::bad_request;
      return send({}, proto::err_reply(line.error().code, line.error().message), framing_lost);
    }
    const auto tagged = proto::split_tag(*line);
    if (!tagged) return send({}, proto::err_reply(tagged.error().code, tagged.error().message), false);
    auto request = proto::parse_request(tagged->request);
    if (!request)
      return send(tagged->tag, proto::err_reply(request.error().code, request.error().message), false);
    // The token is not for the log.
    spdlog::debug("{}: {}", caller_.peer, std::holds_alternative<proto::Auth>(*request) ? "AUTH ..." : *line);
    const bool quit = std::holds_alternative<proto::Quit>(*request);
    service_.handle(caller_, *request,
                    [self = shared_from_this(), tag = tagged->tag, quit](const proto::Reply& reply) {
                      self->send(tag, reply, quit);
                    });
  }

  void send(const std::optional<std::string>& tag, const proto::Reply& reply, bool then_close) {
    if (reply.ok && proto::format_ok(reply.fields).size() > proto::kMaxReplyBody)
      spdlog::error("{}: a reply over {} bytes: {}", caller_.peer, proto::kMaxReplyBytes,
                    proto::format_ok(reply.fields));
    auto out = std::make_shared<std::string>((tag ? *tag + " " : std::string()) + proto::format_reply(reply) +
                                             std::string(proto::kReplyTerminator));
    watch(idle_, limits_.idle_timeout, "not reading its replies");
    asio::async_write(socket_, asio::buffer(*out),
                      [self = shared_from_this(), out, then_close](const asio::error_code& ec, size_t) {
                        self->idle_.cancel();
                        if (ec || then_close) return self->close();
                        self->await_request();
                      });
  }

  void close() {
    if (!socket_.is_open()) return;
    asio::error_code ec;
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
    idle_.cancel();
    request_.cancel();
    registry_->sessions.erase(caller_.id);  // its place is free now, not when the last handler is gone
    spdlog::info("client {} disconnected", caller_.peer);
  }

  tcp::socket socket_;
  asio::steady_timer idle_, request_;
  Caller caller_;
  asio::ip::address host_;
  Service& service_;
  ClientLimits limits_;
  std::shared_ptr<bool> stopped_;
  std::shared_ptr<Server::Registry> registry_;
  std::array<char, 4096> buffer_{};
  proto::LineSplitter splitter_;
  std::deque<proto::LineSplitter::Line> lines_;
  bool idle_now_ = true, request_armed_ = false;
  std::chrono::steady_clock::time_point last_request_ = std::chrono::steady_clock::now();
};

// A connection that is not served: told why where it may hear it (one try: a peer that does not read must
// not stall the io thread), and closed.
void turn_away(tcp::socket& socket, std::string_view reply) {
  asio::error_code ec;
  socket.non_blocking(true, ec);
  if (!reply.empty())
    socket.write_some(asio::buffer(std::string(reply) + std::string(proto::kReplyTerminator)), ec);
  socket.close(ec);
}

}  // namespace

Server::Server(asio::io_context& io, Service& service, const Options& options)
    : io_(io), service_(service), options_(options), acceptor_(io), registry_(std::make_shared<Registry>()) {}

Result<std::unique_ptr<Server>> Server::start(asio::io_context& io, Service& service,
                                              const Options& options) {
  std::unique_ptr<Server> server(new Server(io, service, options));
  asio::error_code ec;
  const auto ip = asio::ip::make_address(options.address, ec);
  if (ec)
    return fail(ErrorKind::invalid,
                fmt::format("daemon.listen: \"{}\" is not a numeric address", options.address));
  const tcp::endpoint endpoint(ip, options.port);
  server->acceptor_.open(endpoint.protocol(), ec);
  if (!ec) server->acceptor_.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) server->acceptor_.bind(endpoint, ec);
  if (!ec) server->acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec)
    return fail(ErrorKind::unavailable,
                fmt::format("PLC port {}:{}: {}", options.address, options.port, ec.message()));
  server->accept();
  return server;
}

std::uint16_t Server::port() const {
  return acceptor_.local_endpoint().port();
}

void Server::accept() {
  acceptor_.async_accept([this](const asio::error_code& ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || *stopped_) return;  // closed by stop()
    if (ec) {  // out of descriptors, say: the port must not go deaf for good
      spdlog::warn("PLC port: accept failed: {}; trying again in 1 s", ec.message());
      auto timer = std::make_shared<asio::steady_timer>(io_, std::chrono::seconds(1));
      timer->async_wait([this, timer](const asio::error_code&) { accept(); });
      return;
    }
    admit(std::move(socket));
    accept();
  });
}

// Outside daemon.allow: closed without a word (it learns nothing); over the limits: ERR 503, unless
// admit() makes room. Refusals are logged at most a few times a host and period.
void Server::admit(tcp::socket socket) {
  asio::error_code ec;
  const tcp::endpoint peer = socket.remote_endpoint(ec);
  if (ec) return turn_away(socket, "");
  const AccessPolicy& access = service_.access();
  const auto refused = [&](std::string_view why) {
    int suppressed = 0;
    if (registry_->log.allow(peer.address().to_string(), std::chrono::steady_clock::now(), suppressed))
      spdlog::warn("PLC port: refused {} ({}){}", peer_text(peer), why,
                   suppressed ? fmt::format(" ({} more refusals of this host not logged)", suppressed) : "");
  };
  if (!access.may_connect(peer.address())) {
    refused("not in daemon.allow");
    return turn_away(socket, "");
  }
  const bool may_control = access.may_control(peer.address());
  std::vector<ClientView> clients;
  for (const auto& [id, weak] : registry_->sessions)
    if (const auto session = weak.lock()) clients.push_back(session->view());
  const Admission admission = handeye::admit(options_.limits, clients, peer.address(), may_control);
  if (!admission.admitted) {
    refused(admission.refusal);
    return turn_away(socket,
                     proto::format_reply(proto::err_reply(proto::Code::unavailable, admission.refusal)));
  }
  if (admission.evict)
    if (const auto session = registry_->sessions.at(*admission.evict).lock()) session->evict();
  // A PLC that lost power never closes its side: keepalive finds such sessions and ends them.
  socket.set_option(asio::socket_base::keep_alive(true), ec);
  Caller caller{.id = new_caller_id(), .peer = peer_text(peer), .may_control = may_control};
  std::make_shared<Session>(std::move(socket), std::move(caller), peer.address(), service_, options_,
                            stopped_, registry_)
      ->start();
}

void Server::stop() {
  *stopped_ = true;
  asio::error_code ec;
  acceptor_.close(ec);
}

}  // namespace handeye
