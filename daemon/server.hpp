#pragma once
// The PLC port: TCP, one session per client, each handling its requests one at a time in order (the next
// line is read once the reply to the last has gone out). Lines come from proto::LineSplitter, so a long or
// malformed line gets ERR and the session goes on; a tagged request gets its tag back; no reply is longer
// than proto::kMaxReplyBytes.

#include <asio/ip/tcp.hpp>
#include <cstdint>
#include <memory>
#include <string>

#include "daemon/service.hpp"

namespace handeye {

class Server {
 public:
  // Fails (with the address) when the port cannot be bound.
  static Result<std::unique_ptr<Server>> start(asio::io_context& io, Service& service,
                                               const std::string& address, std::uint16_t port,
                                               proto::LineEnd line_end = proto::LineEnd::any);
  std::uint16_t port() const;
  void stop();  // closes the acceptor; sessions end at their next request

 private:
  Server(asio::io_context& io, Service& service, proto::LineEnd line_end);
  void accept();

  asio::io_context& io_;
  Service& service_;
  proto::LineEnd line_end_;
  asio::ip::tcp::acceptor acceptor_;
  std::shared_ptr<bool> stopped_ = std::make_shared<bool>(false);
};

}  // namespace handeye
