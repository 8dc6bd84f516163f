#include "drivers/net/line_client.hpp"

#include <fmt/format.h>

#include <asio.hpp>

namespace handeye {

struct LineClient::Impl {
  Impl(std::string host, std::uint16_t port, std::string terminator)
      : host_(std::move(host)),
        port_(port),
        terminator_(std::move(terminator)),
        name_(fmt::format("{}:{}", host_, port_)) {}

  Result<void> connect(std::chrono::milliseconds timeout);
  Result<std::string> request(std::string_view line, std::chrono::milliseconds timeout);
  void close();
  // Runs the io_context until the operation started before has finished, or the timeout.
  Result<void> wait(const asio::error_code& ec, std::chrono::milliseconds timeout, std::string_view what);

  std::string host_;
  std::uint16_t port_;
  std::string terminator_;
  std::string name_;
  asio::io_context io_;
  asio::ip::tcp::socket socket_{io_};
  asio::streambuf input_;
};

LineClient::LineClient(std::string host, std::uint16_t port, std::string terminator)
    : impl_(std::make_unique<Impl>(std::move(host), port, std::move(terminator))) {}

LineClient::~LineClient() = default;

Result<void> LineClient::connect(std::chrono::milliseconds timeout) {
  return impl_->connect(timeout);
}

Result<std::string> LineClient::request(std::string_view line, std::chrono::milliseconds timeout) {
  return impl_->request(line, timeout);
}

void LineClient::close() {
  impl_->close();
}

bool LineClient::is_open() const {
  return impl_->socket_.is_open();
}

const std::string& LineClient::endpoint() const {
  return impl_->name_;
}

Result<void> LineClient::Impl::wait(const asio::error_code& ec, std::chrono::milliseconds timeout,
                                    std::string_view what) {
  io_.restart();
  io_.run_for(timeout);
  if (!io_.stopped()) {  // still pending: give up on it
    close();
    io_.run();  // let the cancelled handler run
    return fail(ErrorKind::timeout,
                fmt::format("{}: {} timed out after {} ms", name_, what, timeout.count()));
  }
  if (ec) {  // refused, reset, closed by the peer, unreachable
    close();
    return fail(ErrorKind::unavailable, fmt::format("{}: {} failed: {}", name_, what, ec.message()));
  }
  return {};
}

Result<void> LineClient::Impl::connect(std::chrono::milliseconds timeout) {
  close();
  asio::error_code ec;
  const asio::ip::address address = asio::ip::make_address(host_, ec);
  if (ec) return fail(ErrorKind::invalid, fmt::format("{}: '{}' is not a numeric IP address", name_, host_));
  ec = asio::error::would_block;
  socket_.async_connect({address, port_}, [&](const asio::error_code& e) { ec = e; });
  return wait(ec, timeout, "connect");
}

Result<std::string> LineClient::Impl::request(std::string_view line, std::chrono::milliseconds timeout) {
  if (!socket_.is_open()) return fail(ErrorKind::unavailable, fmt::format("{}: not connected", name_));
  const std::string out = std::string(line) + terminator_;
  asio::error_code ec = asio::error::would_block;
  asio::async_write(socket_, asio::buffer(out), [&](const asio::error_code& e, size_t) { ec = e; });
  if (auto ok = wait(ec, timeout, "send"); !ok) return std::unexpected(ok.error());
  ec = asio::error::would_block;
  size_t n = 0;
  asio::async_read_until(socket_, input_, terminator_, [&](const asio::error_code& e, size_t got) {
    ec = e;
    n = got;
  });
  if (auto ok = wait(ec, timeout, fmt::format("reply to '{}'", line)); !ok)
    return std::unexpected(ok.error());
  std::string reply(asio::buffers_begin(input_.data()),
                    asio::buffers_begin(input_.data()) + n - terminator_.size());
  input_.consume(n);
  return reply;
}

void LineClient::Impl::close() {
  asio::error_code ignored;
  socket_.close(ignored);
  input_.consume(input_.size());
}

}  // namespace handeye
