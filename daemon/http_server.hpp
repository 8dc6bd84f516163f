#pragma once
// The operator console's HTTP server (DESIGN.md 14; the API in proto/HTTP.md) on daemon.http_port, from
// civetweb (Debian's libcivetweb). It runs on threads of its own, bounded: daemon.max_clients workers, each
// serving one connection, and as many accepted connections waiting for one; a request's header must
// arrive within daemon.request_timeout_s, whole, and a body is at most 4 KiB. It never blocks the io thread:
// each request goes to the Service as the line server's do, a typed proto::Request posted to the io thread
// whose reply comes back to the waiting worker, so that every rule (busy, the devices' owner, shared POSE
// readings, control_allow, the token and the second a wrong one costs) is the Service's. What is a store
// read (the runs, the active result's document, the metrics) it reads itself, as Modbus does.

#include <asio/io_context.hpp>
#include <cstdint>
#include <memory>
#include <string>

#include "core/error.hpp"
#include "daemon/access.hpp"
#include "daemon/calibrator.hpp"
#include "daemon/run_store.hpp"
#include "daemon/service.hpp"

namespace handeye {

class HttpServer {
 public:
  using Parts = InterfaceParts;
  struct Options {
    std::string address;        // numeric
    std::uint16_t port = 8080;  // 0: any free one
    ClientLimits limits;        // max_clients and request_timeout apply
  };
  // Listens and serves until destroyed; fails (with the address and why) when it cannot listen.
  static Result<std::unique_ptr<HttpServer>> start(Parts parts, const Options& options);
  // Requests still waiting on the service get 503 (the io thread has stopped), then the threads end.
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  std::uint16_t port() const;

 private:
  struct Impl;
  explicit HttpServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
