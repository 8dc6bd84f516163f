#include "daemon/server.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <asio/read.hpp>
#include <asio/steady_timer.hpp>
#include <asio/write.hpp>

#include <array>
#include <deque>

namespace handeye {
namespace {

using asio::ip::tcp;

std::string peer_text(const tcp::endpoint& peer) {
  return fmt::format("{}:{}", peer.address().to_string(), peer.port());
}

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, Caller caller, Service& service, const Server::Options& options,
          std::shared_ptr<bool> stopped, std::shared_ptr<int> sessions)
      : socket_(std::move(socket)),
        idle_(socket_.get_executor()),
        caller_(std::move(caller)),
        service_(service),
        idle_timeout_(options.limits.idle_timeout),
        stopped_(std::move(stopped)),
        sessions_(std::move(sessions)),
        splitter_(options.line_end) {
    ++*sessions_;
  }
  ~Session() { --*sessions_; }

  void start() {
    spdlog::info("client {} connected{}", caller_.peer, caller_.may_control ? "" : " (may only read)");
    read();
  }

 private:
  void read() {
    if (*stopped_) return close();
    if (!lines_.empty()) return next();
    watch("idle");
    socket_.async_read_some(
        asio::buffer(buffer_), [self = shared_from_this()](const asio::error_code& ec, size_t n) {
          self->idle_.cancel();
          if (ec) return self->close();
          for (auto& line : self->splitter_.feed(std::string_view(self->buffer_.data(), n)))
            self->lines_.push_back(std::move(line));
          self->read();
        });
  }

  // Closes the connection when the read or write in hand takes idle_timeout: a client that sends nothing,
  // or one that does not read its replies, must not hold a place for good.
  void watch(const char* what) {
    idle_.expires_after(idle_timeout_);
    idle_.async_wait([self = shared_from_this(), what](const asio::error_code& ec) {
      // Cancelled, or re-armed after this expiry was already queued (data came at the same moment).
      if (ec || self->idle_.expiry() > std::chrono::steady_clock::now()) return;
      spdlog::info("client {}: {} for {} s, closing", self->caller_.peer, what, self->idle_timeout_.count());
      self->close();
    });
  }

  // Handles the oldest line; the next is read once its reply is written.
  void next() {
    proto::LineSplitter::Line line = std::move(lines_.front());
    lines_.pop_front();
    if (!line) return send({}, proto::format_err(line.error().code, line.error().message), false);
    const auto tagged = proto::split_tag(*line);
    if (!tagged) return send({}, proto::format_err(tagged.error().code, tagged.error().message), false);
    auto request = proto::parse_request(tagged->request);
    if (!request)
      return send(tagged->tag, proto::format_err(request.error().code, request.error().message), false);
    // The token is not for the log.
    spdlog::debug("{}: {}", caller_.peer, std::holds_alternative<proto::Auth>(*request) ? "AUTH ..." : *line);
    const bool quit = std::holds_alternative<proto::Quit>(*request);
    service_.handle(caller_, *request,
                    [self = shared_from_this(), tag = tagged->tag, quit](std::string reply) {
                      self->send(tag, std::move(reply), quit);
                    });
  }

  void send(const std::optional<std::string>& tag, std::string reply, bool then_close) {
    if (reply.size() > proto::kMaxReplyBody) spdlog::warn("{}: reply cut to fit: {}", caller_.peer, reply);
    auto out = std::make_shared<std::string>((tag ? *tag + " " : std::string()) +
                                             proto::fit_reply(std::move(reply)) +
                                             std::string(proto::kReplyTerminator));
    watch("not reading its replies");
    asio::async_write(socket_, asio::buffer(*out),
                      [self = shared_from_this(), out, then_close](const asio::error_code& ec, size_t) {
                        self->idle_.cancel();
                        if (ec || then_close) return self->close();
                        self->read();
                      });
  }

  void close() {
    if (!socket_.is_open()) return;
    asio::error_code ec;
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
    idle_.cancel();
    spdlog::info("client {} disconnected", caller_.peer);
  }

  tcp::socket socket_;
  asio::steady_timer idle_;
  Caller caller_;
  Service& service_;
  std::chrono::seconds idle_timeout_;
  std::shared_ptr<bool> stopped_;
  std::shared_ptr<int> sessions_;
  std::array<char, 4096> buffer_{};
  proto::LineSplitter splitter_;
  std::deque<proto::LineSplitter::Line> lines_;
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
    : io_(io), service_(service), options_(options), acceptor_(io) {}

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

// Outside daemon.allow: closed without a word (it learns nothing); over max_clients: ERR 503.
void Server::admit(tcp::socket socket) {
  asio::error_code ec;
  const tcp::endpoint peer = socket.remote_endpoint(ec);
  if (ec) return turn_away(socket, "");
  const AccessPolicy& access = service_.access();
  if (!access.may_connect(peer.address())) {
    spdlog::warn("PLC port: refused {} (not in daemon.allow)", peer_text(peer));
    return turn_away(socket, "");
  }
  if (*sessions_ >= options_.limits.max_clients) {
    spdlog::warn("PLC port: refused {}: {} clients already (daemon.max_clients)", peer_text(peer),
                 *sessions_);
    return turn_away(socket, proto::format_err(proto::Code::unavailable, "too many clients"));
  }
  // A PLC that lost power never closes its side: keepalive finds such sessions and ends them.
  socket.set_option(asio::socket_base::keep_alive(true), ec);
  Caller caller{
      .id = new_caller_id(), .peer = peer_text(peer), .may_control = access.may_control(peer.address())};
  std::make_shared<Session>(std::move(socket), std::move(caller), service_, options_, stopped_, sessions_)
      ->start();
}

void Server::stop() {
  *stopped_ = true;
  asio::error_code ec;
  acceptor_.close(ec);
}

}  // namespace handeye
