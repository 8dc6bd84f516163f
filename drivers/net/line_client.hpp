#pragma once
// A TCP client for line protocols (one request line, one reply line), with a timeout on every step.
// After a timeout or an error the connection is closed: a reply that arrives late would otherwise be
// taken as the answer to the next request. Errors: timeout (no answer in time), unavailable (refused,
// reset, closed), invalid (a host that is not a numeric address).

#include <asio.hpp>
#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

#include "calib/error.hpp"

namespace handeye {

class LineClient {
 public:
  // host must be a numeric address (no name lookups from the sensor PC's service).
  LineClient(std::string host, std::uint16_t port, std::string terminator = "\r\n");

  Result<void> connect(std::chrono::milliseconds timeout);
  // Sends `line` plus the terminator and returns the reply without its terminator.
  Result<std::string> request(std::string_view line, std::chrono::milliseconds timeout);
  void close();
  bool is_open() const { return socket_.is_open(); }
  const std::string& endpoint() const { return name_; }

 private:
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

}  // namespace handeye
