#pragma once
// A TCP client for line protocols (one request line, one reply line), with a timeout on every step.
// After a timeout or an error the connection is closed: a reply that arrives late would otherwise be
// taken as the answer to the next request. Errors: timeout (no answer in time), unavailable (refused,
// reset, closed), invalid (a host that is not a numeric address). Asio stays in line_client.cpp.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace handeye {

class LineClient {
 public:
  // host must be a numeric address (no name lookups from the sensor PC's service).
  LineClient(std::string host, std::uint16_t port, std::string terminator = "\r\n");
  ~LineClient();
  LineClient(const LineClient&) = delete;
  LineClient& operator=(const LineClient&) = delete;

  Result<void> connect(std::chrono::milliseconds timeout);
  // Sends `line` plus the terminator and returns the reply without its terminator.
  Result<std::string> request(std::string_view line, std::chrono::milliseconds timeout);
  void close();
  bool is_open() const;
  const std::string& endpoint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handeye
