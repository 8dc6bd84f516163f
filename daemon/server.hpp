#pragma once
// The PLC port: TCP, one session per client, each handling its requests one at a time in order (the next
// line is read once the reply to the last has gone out). Lines come from proto::LineSplitter, so a long or
// malformed line gets ERR and the session goes on; a tagged request gets its tag back; no reply is longer
// than proto::kMaxReplyBytes. Who may connect and command is the service's AccessPolicy; a connection from
// outside daemon.allow, or over the limits of admit(), is closed at once; one without a complete request
// for idle_timeout, or with a request begun and not complete within request_timeout, is closed.

#include <asio/ip/tcp.hpp>
#include <cstdint>
#include <memory>
#include <string>

#include "daemon/access.hpp"
#include "daemon/service.hpp"

namespace handeye {

class Server {
 public:
  struct Options {
    std::string address;  // numeric
    std::uint16_t port = proto::kDefaultPort;
    proto::LineEnd line_end = proto::LineEnd::any;
    proto::Framing framing = proto::Framing::lines;
    ClientLimits limits;
  };
  // Fails (with the address) when the port cannot be bound.
  static Result<std::unique_ptr<Server>> start(asio::io_context& io, Service& service,
                                               const Options& options);
  std::uint16_t port() const;
  void stop();      // closes the acceptor; sessions end at their next request
  struct Registry;  // the open sessions (server.cpp)

 private:
  Server(asio::io_context& io, Service& service, const Options& options);
  void accept();
  void admit(asio::ip::tcp::socket socket);

  asio::io_context& io_;
  Service& service_;
  Options options_;
  asio::ip::tcp::acceptor acceptor_;
  std::shared_ptr<bool> stopped_ = std::make_shared<bool>(false);
  std::shared_ptr<Registry> registry_;
};

}  // namespace handeye
