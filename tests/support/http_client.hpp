#pragma once
// An operator's HTTP client against handeyed's JSON API: curl (an independent implementation, as a script
// or a browser is) run as a process, from an address of its own on loopback.

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/process.hpp"

namespace handeye::testing {

struct HttpRequest {
  std::string method = "GET";
  std::string path;
  std::vector<std::string> headers = {};  // "Name: value"; "Name:" drops one curl would send
  std::optional<std::string> body = std::nullopt;
  std::string from = "127.0.0.1";  // the client's own address (another host on loopback: 127.0.0.2, ...)
};

struct HttpReply {
  int status = 0;                              // 0: no reply (curl failed)
  std::map<std::string, std::string> headers;  // the names in lower case
  std::string body;
  nlohmann::json json() const { return nlohmann::json::parse(body, nullptr, false); }
  std::string header(const std::string& name) const {
    const auto it = headers.find(name);
    return it == headers.end() ? "" : it->second;
  }
};

class HttpClient {
 public:
  // `scratch`: a directory of the test's, for curl's files (so: one request at a time).
  HttpClient(std::uint16_t port, std::filesystem::path scratch) : port_(port), scratch_(std::move(scratch)) {}

  HttpReply send(const HttpRequest& r) const {
    const std::filesystem::path head = scratch_ / "http.head", body = scratch_ / "http.body",
                                sent = scratch_ / "http.sent";
    std::vector<std::string> args = {
        "/usr/bin/curl", "-sS", "--max-time",  "120", "--interface", r.from, "-X",
        r.method,        "-D",  head.string(), "-o",  body.string(), "-w",   "%{http_code}\n"};
    for (const std::string& h : r.headers) args.insert(args.end(), {"-H", h});
    if (r.body) {
      std::ofstream(sent, std::ios::binary) << *r.body;
      args.insert(args.end(), {"--data-binary", "@" + sent.string()});
    }
    args.push_back("http://127.0.0.1:" + std::to_string(port_) + r.path);
    ChildProcess curl(std::move(args), (scratch_ / "curl.err").string());  // not while the daemon starts
    HttpReply reply;
    if (const auto code = curl.read_line(std::chrono::seconds(130))) reply.status = std::atoi(code->c_str());
    curl.wait(std::chrono::seconds(10));
    std::ifstream headers(head);
    for (std::string line; std::getline(headers, line);) {
      const auto colon = line.find(':');
      if (colon == std::string::npos) continue;
      std::string name = line.substr(0, colon);
      for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      std::string value = line.substr(colon + 1);
      value.erase(0, value.find_first_not_of(' '));
      if (value.ends_with('\r')) value.pop_back();
      reply.headers[name] = value;
    }
    std::ifstream in(body, std::ios::binary);
    reply.body.assign(std::istreambuf_iterator<char>(in), {});
    return reply;
  }
  HttpReply get(const std::string& path, const std::string& from = "127.0.0.1") const {
    return send({.method = "GET", .path = path, .from = from});
  }
  // A control request as the daemon's page sends it: JSON, and the token where one is given.
  HttpReply post(const std::string& path, const std::string& json, const std::string& token = "",
                 const std::string& from = "127.0.0.1") const {
    HttpRequest r{.method = "POST",
                  .path = path,
                  .headers = {"Content-Type: application/json"},
                  .body = json,
                  .from = from};
    if (!token.empty()) r.headers.push_back("Authorization: Bearer " + token);
    return send(r);
  }

  // Retries GET /api/v1/status while the daemon starts.
  bool connect(std::chrono::seconds within = std::chrono::seconds(60)) const {
    const auto deadline = std::chrono::steady_clock::now() + within;
    while (std::chrono::steady_clock::now() < deadline) {
      if (get("/api/v1/status").status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    return false;
  }

 private:
  std::uint16_t port_;
  std::filesystem::path scratch_;
};

}  // namespace handeye::testing
