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

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, Service& service, proto::LineEnd line_end, std::shared_ptr<bool> stopped)
      : socket_(std::move(socket)), service_(service), stopped_(std::move(stopped)), splitter_(line_end) {
    asio::error_code ec;
    const auto peer = socket_.remote_endpoint(ec);
    peer_ = ec ? "?" : fmt::format("{}:{}", peer.address().to_string(), peer.port());
  }

  void start() {
    spdlog::info("client {} connected", peer_);
    read();
  }

 private:
  void read() {
    if (*stopped_) return close();
    if (!lines_.empty()) return next();
    socket_.async_read_some(
        asio::buffer(buffer_), [self = shared_from_this()](const asio::error_code& ec, size_t n) {
          if (ec) return self->close();
          for (auto& line : self->splitter_.feed(std::string_view(self->buffer_.data(), n)))
            self->lines_.push_back(std::move(line));
          self->read();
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
    spdlog::debug("{}: {}", peer_, *line);
    const bool quit = std::holds_alternative<proto::Quit>(*request);
    service_.handle(*request, [self = shared_from_this(), tag = tagged->tag, quit](std::string reply) {
      self->send(tag, std::move(reply), quit);
    });
  }

  void send(const std::optional<std::string>& tag, std::string reply, bool then_close) {
    if (reply.size() > proto::kMaxReplyBody) spdlog::warn("{}: reply cut to fit: {}", peer_, reply);
    auto out = std::make_shared<std::string>((tag ? *tag + " " : std::string()) +
                                             proto::fit_reply(std::move(reply)) +
                                             std::string(proto::kReplyTerminator));
    asio::async_write(socket_, asio::buffer(*out),
                      [self = shared_from_this(), out, then_close](const asio::error_code& ec, size_t) {
                        if (ec || then_close) return self->close();
                        self->read();
                      });
  }

  void close() {
    if (!socket_.is_open()) return;
    asio::error_code ec;
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
    spdlog::info("client {} disconnected", peer_);
  }

  tcp::socket socket_;
  Service& service_;
  std::shared_ptr<bool> stopped_;
  std::string peer_;
  std::array<char, 4096> buffer_{};
  proto::LineSplitter splitter_;
  std::deque<proto::LineSplitter::Line> lines_;
};

}  // namespace

Server::Server(asio::io_context& io, Service& service, proto::LineEnd line_end)
    : io_(io), service_(service), line_end_(line_end), acceptor_(io) {}

Result<std::unique_ptr<Server>> Server::start(asio::io_context& io, Service& service,
                                              const std::string& address, std::uint16_t port,
                                              proto::LineEnd line_end) {
  std::unique_ptr<Server> server(new Server(io, service, line_end));
  asio::error_code ec;
  const auto ip = asio::ip::make_address(address, ec);
  if (ec)
    return fail(ErrorKind::invalid, fmt::format("daemon.listen: \"{}\" is not a numeric address", address));
  const tcp::endpoint endpoint(ip, port);
  server->acceptor_.open(endpoint.protocol(), ec);
  if (!ec) server->acceptor_.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) server->acceptor_.bind(endpoint, ec);
  if (!ec) server->acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return fail(ErrorKind::unavailable, fmt::format("PLC port {}:{}: {}", address, port, ec.message()));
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
    // A PLC that lost power never closes its side: keepalive finds such sessions and ends them.
    asio::error_code ignored;
    socket.set_option(asio::socket_base::keep_alive(true), ignored);
    std::make_shared<Session>(std::move(socket), service_, line_end_, stopped_)->start();
    accept();
  });
}

void Server::stop() {
  *stopped_ = true;
  asio::error_code ec;
  acceptor_.close(ec);
}

}  // namespace handeye
