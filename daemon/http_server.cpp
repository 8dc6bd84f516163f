#include "daemon/http_server.hpp"

#include <civetweb.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <asio/post.hpp>

#include <algorithm>
#include <condition_variable>
#include <future>
#include <mutex>
#include <optional>
#include <span>
#include <vector>

#include "daemon/http_api.hpp"
#include "daemon/metrics.hpp"
#include "daemon/run_downloads.hpp"
#include "daemon/web/console_page.hpp"

namespace handeye {
namespace {

using nlohmann::json;

// A reply the service owes takes at most this long: CALIB ABORT waits for the move in hand, a START for
// the devices to answer. Past it the request is answered 504 rather than hold its worker.
constexpr auto kReplyWithin = std::chrono::seconds(90);
// The live view's first frame comes within an idle tick and a grab (live_view.hpp), a camera opened first.
constexpr auto kFirstFrameWithin = std::chrono::seconds(3);

// The service's replies on their way from the io thread to the workers waiting for them. Shared with the
// handlers posted to the io thread, which may outlive the server.
struct Exchange {
  std::mutex mutex;
  std::condition_variable delivered;
  bool stopping = false;
};

http::Response unauthorized(std::string_view message) {
  http::Response r = http::error_response(static_cast<int>(proto::Code::unauthorized), message);
  r.headers.emplace_back("WWW-Authenticate", "Bearer");
  return r;
}

void send(mg_connection* conn, const http::Response& r) {
  const std::string length = std::to_string(r.body.size());
  mg_response_header_start(conn, r.status);
  mg_response_header_add(conn, "Content-Type", r.content_type.c_str(), -1);
  if (r.stream)
    mg_response_header_add(conn, "Transfer-Encoding", "chunked", -1);
  else
    mg_response_header_add(conn, "Content-Length", length.c_str(), -1);
  mg_response_header_add(conn, "Cache-Control", "no-store", -1);  // the state of a moving cell
  for (const auto& [name, value] : r.headers) mg_response_header_add(conn, name.c_str(), value.c_str(), -1);
  mg_response_header_send(conn);
  if (!r.stream) {
    mg_write(conn, r.body.data(), r.body.size());
    return;
  }
  const auto ok = r.stream([conn](std::string_view piece) {
    return mg_send_chunk(conn, piece.data(), static_cast<unsigned>(piece.size())) > 0;
  });
  if (ok)
    mg_send_chunk(conn, "", 0);  // the last chunk: the body is whole
  else
    spdlog::warn("HTTP: a download cut short: {}", ok.error().message);
}

// A POST's body, or nothing when it is over http::kMaxBodyBytes.
std::optional<std::string> read_body(mg_connection* conn) {
  const long long length = mg_get_request_info(conn)->content_length;
  if (length > static_cast<long long>(http::kMaxBodyBytes)) return std::nullopt;
  // Neither a length nor chunks: no body (HTTP/1.1), where civetweb would read to the connection's end.
  if (length < 0 && !mg_get_header(conn, "Transfer-Encoding")) return std::string();
  std::string body;
  char buffer[1024];
  for (int n; (n = mg_read(conn, buffer, sizeof buffer)) > 0;) {
    body.append(buffer, static_cast<size_t>(n));
    if (body.size() > http::kMaxBodyBytes) return std::nullopt;
  }
  return body;
}

http::Header header(mg_connection* conn, const char* name) {
  const char* value = mg_get_header(conn, name);
  return value ? http::Header(value) : std::nullopt;
}

// The request whole: its line, the headers the rules read, a POST's body.
http::Request incoming(mg_connection* conn) {
  const mg_request_info* info = mg_get_request_info(conn);
  http::Request r{.method = info->request_method,
                  .path = info->local_uri ? info->local_uri : "",
                  .peer_address = info->remote_addr,
                  .peer_port = info->remote_port,
                  .content_type = header(conn, "Content-Type"),
                  .origin = header(conn, "Origin"),
                  .host = header(conn, "Host"),
                  .authorization = header(conn, "Authorization"),
                  .body = std::nullopt};
  if (r.method == "POST") r.body = read_body(conn);
  return r;
}

// "0.0.0.0:8080", "[::]:8080": civetweb's listening_ports.
std::string listening_port(const std::string& address, std::uint16_t port) {
  asio::error_code ec;
  const bool v6 = asio::ip::make_address(address, ec).is_v6();
  return v6 ? fmt::format("[{}]:{}", address, port) : fmt::format("{}:{}", address, port);
}

}  // namespace

struct HttpServer::Impl {
  Parts parts;
  mg_context* ctx = nullptr;
  std::shared_ptr<Exchange> exchange = std::make_shared<Exchange>();
  std::mutex log_mutex;  // guards log: requests log refusals at once, and the io thread civetweb's messages
  LogThrottle log;

  // The routes. A read (GET) answers from the service or the store; a control request (POST, a JSON
  // body) becomes the line protocol's request, and its OK reply JSON. A new route is a row and a function.
  struct Read {
    std::string_view path;
    http::Response (Impl::*serve)(const Caller&);
  };
  struct Control {
    std::string_view path;
    http::Built (*request)(const json& body);
    http::Json (*answer)(const proto::Fields& fields);
  };
  static std::span<const Read> reads();
  static std::span<const Control> controls();

  template <typename Route>
  static const Route* route(std::span<const Route> routes, std::string_view path) {
    const auto it = std::ranges::find(routes, path, &Route::path);
    return it == routes.end() ? nullptr : &*it;
  }

  explicit Impl(Parts p) : parts(p) {}

  ~Impl() {
    {
      std::lock_guard lock(exchange->mutex);
      exchange->stopping = true;
    }
    exchange->delivered.notify_all();
    if (ctx) mg_stop(ctx);
  }

  // `request` through the service on the io thread, as the line server hands it over; its reply.
  proto::Reply ask(Caller caller, proto::Request request) {
    const std::string_view command = proto::name(request);
    auto reply = std::make_shared<std::optional<proto::Reply>>();
    asio::post(parts.io, [&service = parts.service, caller, request = std::move(request), exchange = exchange,
                          reply]() mutable {
      service.handle(caller, request, [exchange, reply](const proto::Reply& r) {
        {
          std::lock_guard lock(exchange->mutex);
          *reply = r;
        }
        exchange->delivered.notify_all();
      });
    });
    std::unique_lock lock(exchange->mutex);
    if (!exchange->delivered.wait_for(lock, kReplyWithin,
                                      [&] { return reply->has_value() || exchange->stopping; }))
      return proto::err_reply(proto::Code::timeout,
                              fmt::format("{}: no reply within {} s", command, kReplyWithin.count()));
    if (!*reply) return proto::err_reply(proto::Code::unavailable, "the daemon is stopping");
    return **reply;
  }

  http::Response answered(const Caller& caller, proto::Request request,
                          http::Json (*answer)(const proto::Fields&)) {
    const proto::Reply reply = ask(caller, std::move(request));
    return reply.ok ? http::json_response(answer(reply.fields)) : http::error_response(reply);
  }

  http::Response status(const Caller& caller) { return answered(caller, proto::Status{}, http::status_json); }
  http::Response pose(const Caller& caller) { return answered(caller, proto::Pose{}, http::pose_json); }
  http::Response runs(const Caller&) { return http::json_response(http::runs_json(parts.store.list())); }

  // {"targets": [TAUGHT target= of each, as taught_json]}.
  http::Response taught(const Caller& caller) {
    http::Json targets = http::Json::array();
    for (const std::string_view target : proto::kTaughtTargets) {
      const proto::Reply reply = ask(caller, proto::Taught{.target = std::string(target)});
      if (!reply.ok) return http::error_response(reply);
      targets.push_back(http::taught_json(reply.fields));
    }
    return http::json_response({{"targets", targets}});
  }

  // The camera's newest frame with its overlays (daemon/live_view.hpp); asking keeps live grabs going a
  // few seconds. Answered here, never waiting on a device; the first request waits a little for the first
  // frame (a page that loads gets its image, not an error); 503 while there is none.
  http::Response live(const Caller&) {
    parts.live.watch();
    parts.live.wait_for_first(kFirstFrameWithin);
    const auto image = parts.live.latest();
    if (!image) return http::error_response(static_cast<int>(proto::Code::unavailable), "no frame yet");
    return {.status = 200, .content_type = "image/jpeg", .body = image->jpeg, .headers = {}};
  }

  // The operator's console (daemon/web/index.html, built in). No other site may frame it: a page that
  // did could trick the operator's clicks into moving the robot.
  http::Response page(const Caller&) {
    return {.status = 200,
            .content_type = "text/html; charset=utf-8",
            .body = std::string(http::kConsolePage),
            .headers = {{"X-Frame-Options", "DENY"},
                        {"Content-Security-Policy",
                         "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' "
                         "'unsafe-inline'; img-src 'self'; frame-ancestors 'none'"}}};
  }

  // A browser asks for it with every page: no icon, and no error in the page's console.
  http::Response no_icon(const Caller&) {
    return {.status = 204, .content_type = "image/x-icon", .body = {}, .headers = {}};
  }

  // The active handeye-result/1 itself; the service says when there is none (CALIB RESULT's 404).
  http::Response result(const Caller& caller) {
    const proto::Reply reply = ask(caller, proto::CalibResult{});
    const auto active = parts.store.active_result();
    if (!reply.ok || !active) return http::error_response(reply);
    return http::json_response(http::Json(active->document));
  }

  http::Response metrics(const Caller&) {
    const auto active = parts.store.active_result();
    return {.status = 200,
            .content_type = kMetricsContentType,
            .body = metrics_text({.status = parts.calibrator.status(),
                                  .outcomes = parts.store.outcomes(),
                                  .K_mm = active ? std::optional(active->K_mm) : std::nullopt}),
            .headers = {}};
  }

  // A control request: a JSON body from the daemon's own page (or a client that is no browser), the token
  // where one is set, then the service's rules.
  http::Response control(const http::Request& in, const Control& route, Caller caller) {
    if (auto refused = http::refused_content_type(in.content_type)) return *refused;
    if (auto refused = http::refused_origin(in.origin, in.host)) return *refused;
    if (!in.body)
      return http::error_response(http::kPayloadTooLarge,
                                  fmt::format("the body is over {} bytes", http::kMaxBodyBytes));
    auto body = http::parse_body(*in.body);
    auto request = body ? route.request(*body) : std::unexpected(body.error());
    if (!request)
      return http::error_response(static_cast<int>(request.error().code), request.error().message);
    if (in.authorization) {
      const auto token = http::bearer_token(in.authorization);
      if (!token) return unauthorized("Authorization: expected Bearer <token>");
      const proto::Reply auth = ask(caller, proto::Auth{.token = *token});  // a wrong one costs a second
      if (!auth.ok) return unauthorized(auth.message);
      caller.authenticated = auth.fields.has_word("auth");
    }
    const proto::Reply reply = ask(caller, std::move(*request));
    if (reply.ok) return http::json_response(route.answer(reply.fields));
    if (reply.code == proto::Code::unauthorized)
      return unauthorized(
          fmt::format("POST {}: send Authorization: Bearer <token> (daemon.token)", route.path));
    return http::error_response(reply);
  }

  // No route of this method: 405 naming the methods the path has, else 404.
  static http::Response unrouted(std::string_view path) {
    std::vector<std::string_view> methods;
    if (route(reads(), path) || http::parse_run_item(path)) methods.push_back("GET");
    if (route(controls(), path)) methods.push_back("POST");
    if (methods.empty())
      return http::error_response(static_cast<int>(proto::Code::not_found),
                                  fmt::format("no such resource: {}", path));
    const std::string allowed = fmt::format("{}", fmt::join(methods, ", "));
    http::Response r =
        http::error_response(http::kMethodNotAllowed, fmt::format("{} takes {}", path, allowed));
    r.headers.emplace_back("Allow", allowed);
    return r;
  }

  // A few lines a source and period (LogThrottle): a host retrying in a loop must not flood the journal.
  void warn(const std::string& source, const std::string& text, std::string_view more) {
    std::lock_guard lock(log_mutex);
    int suppressed = 0;
    if (log.allow(source, std::chrono::steady_clock::now(), suppressed))
      spdlog::warn("{}{}", text, suppressed ? fmt::format(" ({} more {} not logged)", suppressed, more) : "");
  }

  void refused(const std::string& host, const std::string& peer, std::string_view why) {
    warn(host, fmt::format("HTTP port: refused {} ({})", peer, why), "refusals of this host");
  }

  // Outside daemon.allow: 403, logged as the PLC ports log it. Then the route, if the path has one for the
  // method.
  http::Response serve(const http::Request& in) {
    const std::string peer = fmt::format("{}:{}", in.peer_address, in.peer_port);
    asio::error_code ec;
    const auto address = asio::ip::make_address(in.peer_address, ec);
    const AccessPolicy& access = parts.service.access();
    if (ec || !access.may_connect(address)) {
      refused(in.peer_address, peer, "not in daemon.allow");
      return http::error_response(static_cast<int>(proto::Code::forbidden),
                                  fmt::format("{} may not connect (daemon.allow)", in.peer_address));
    }
    spdlog::debug("HTTP {}: {} {}", peer, in.method, in.path);  // the path only: no query, no headers
    const Caller caller{.id = new_caller_id(), .peer = peer, .may_control = access.may_control(address)};
    if (const Read* r = in.method == "GET" ? route(reads(), in.path) : nullptr)
      return (this->*r->serve)(caller);
    if (const Control* r = in.method == "POST" ? route(controls(), in.path) : nullptr)
      return control(in, *r, caller);
    if (const auto item = in.method == "GET" ? http::parse_run_item(in.path) : std::nullopt)
      return http::run_item(parts.store, *item);
    return unrouted(in.path);
  }

  // A bug or an unexpected system error in one request must not end the service: 500, logged.
  http::Response guarded(const http::Request& in) {
    try {
      return serve(in);
    } catch (const std::exception& e) {
      spdlog::error("HTTP: internal error: {}", e.what());
      return http::error_response(static_cast<int>(proto::Code::internal),
                                  fmt::format("internal error: {} (see the daemon's log)", e.what()));
    }
  }

  // civetweb's handler of every path. The request is read, answered and its response sent on a thread of
  // ordinary stack while civetweb's worker waits for it: Debian's civetweb gives its workers 100 KiB,
  // too little for JSON, fmt and the log (and, under the sanitizers, for its own formatting). There are
  // max_clients workers, so these threads are bounded too.
  static int handle(mg_connection* conn, void* self) {
    try {
      return std::async(std::launch::async,
                        [conn, self] {
                          const http::Response r = static_cast<Impl*>(self)->guarded(incoming(conn));
                          send(conn, r);
                          return r.status;
                        })
          .get();
    } catch (const std::system_error&) {  // no thread to be had: closed without a reply
      return 503;
    }
  }

  // civetweb's own complaints (a request it cannot parse, a client that timed out), which any client can
  // provoke: throttled as refusals are, and logged on the io thread (civetweb's has little stack).
  static int log_message(const mg_connection* conn, const char* message) {
    auto* self = conn ? static_cast<Impl*>(mg_get_user_data(mg_get_context(conn))) : nullptr;
    if (!self) return 0;  // civetweb's own log (stderr), before the server is up
    asio::post(self->parts.io, [self, text = std::string(message)] {
      self->warn("civetweb", fmt::format("HTTP: {}", text), "messages of the HTTP server");
    });
    return 1;
  }
};

std::span<const HttpServer::Impl::Read> HttpServer::Impl::reads() {
  static constexpr Read kReads[] = {
      {"/", &Impl::page},
      {"/favicon.ico", &Impl::no_icon},
      {"/api/v1/status", &Impl::status},
      {"/api/v1/pose", &Impl::pose},
      {"/api/v1/runs", &Impl::runs},
      {"/api/v1/result", &Impl::result},
      {"/api/v1/taught", &Impl::taught},
      {"/api/v1/live.jpg", &Impl::live},
      {"/metrics", &Impl::metrics},
  };
  return kReads;
}

std::span<const HttpServer::Impl::Control> HttpServer::Impl::controls() {
  static constexpr Control kControls[] = {
      {"/api/v1/laser", http::laser_request, http::laser_json},
      {"/api/v1/runs", http::runs_request, http::run_started_json},
      {"/api/v1/abort", http::abort_request, http::state_json},
      {"/api/v1/teach", http::teach_request, http::taught_json},
  };
  return kControls;
}

Result<std::unique_ptr<HttpServer>> HttpServer::start(Parts parts, const Options& options) {
  auto impl = std::make_unique<Impl>(parts);
  const std::string ports = listening_port(options.address, options.port);
  const std::string threads = std::to_string(options.limits.max_clients);
  const std::string timeout_ms = std::to_string(options.limits.request_timeout.count() * 1000);
  // No document_root: nothing but the routes is served. One request per connection: an idle keep-alive
  // connection would hold a worker.
  const char* settings[] = {"listening_ports", ports.c_str(), "num_threads", threads.c_str(),
                            "connection_queue", threads.c_str(), "listen_backlog", threads.c_str(),
                            "request_timeout_ms", timeout_ms.c_str(), "enable_keep_alive", "no",
                            "max_request_size", "16384",
                            // civetweb grants every CORS preflight by default: no page of another origin
                            // may send the console's JSON requests (an OPTIONS gets the route's 405).
                            "access_control_allow_origin", "", "access_control_allow_methods", "",
                            "access_control_allow_headers", "", nullptr};
  mg_callbacks callbacks{};
  callbacks.log_message = &Impl::log_message;
  char why[256] = "";
  mg_init_data init{.callbacks = &callbacks, .user_data = impl.get(), .configuration_options = settings};
  mg_error_data error{.code = nullptr, .text = why, .text_buffer_size = sizeof why};
  impl->ctx = mg_start2(&init, &error);
  if (!impl->ctx)
    return fail(ErrorKind::unavailable,
                fmt::format("HTTP port {}: {}", ports, why[0] ? why : "cannot listen"));
  mg_set_request_handler(impl->ctx, "/", &Impl::handle, impl.get());
  return std::unique_ptr<HttpServer>(new HttpServer(std::move(impl)));
}

HttpServer::HttpServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

HttpServer::~HttpServer() = default;

std::uint16_t HttpServer::port() const {
  mg_server_port bound{};
  return mg_get_server_ports(impl_->ctx, 1, &bound) == 1 ? static_cast<std::uint16_t>(bound.port) : 0;
}

}  // namespace handeye
