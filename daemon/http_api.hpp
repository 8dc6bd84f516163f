#pragma once
// The HTTP API's JSON (proto/HTTP.md), apart from the server: what each route makes of a request's body
// (the line protocol's typed request, with its checks and messages) and of the service's reply, the rules
// a control request's headers must meet, and the replies themselves. Pure: no sockets, no threads.

#include <nlohmann/json.hpp>

#include <expected>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "daemon/run_store.hpp"
#include "io/tar_archive.hpp"
#include "proto/protocol.hpp"

namespace handeye::http {

// What goes back to the client: the status, the body and its type, and any other headers. A body too big
// to hold (a run directory as a tar) is a stream instead, sent chunked piece by piece as it writes them;
// what goes wrong once it has begun can only cut it short (the client sees no last chunk).
struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  std::function<Result<void>(const ByteSink&)> stream = nullptr;
};

// A request as the routes see it, taken whole from the server's connection: its line, the headers the
// rules read, and a POST's body.
using Header = std::optional<std::string>;  // absent, or its value
struct Request {
  std::string method;  // "GET", "POST", ...
  std::string path;    // without the query
  std::string peer_address;
  int peer_port = 0;
  Header content_type, origin, host, authorization;
  std::optional<std::string> body;  // a POST's; nothing when it is over kMaxBodyBytes
};

// Statuses of HTTP's own, beside the line protocol's codes (proto::Code), which are HTTP statuses too.
inline constexpr int kMethodNotAllowed = 405;
inline constexpr int kPayloadTooLarge = 413;
inline constexpr int kUnsupportedMediaType = 415;
inline constexpr size_t kMaxBodyBytes = 4096;  // of a control request's JSON

// Our replies keep their members in the order proto/HTTP.md gives (a document of the store's, the
// order it has).
using Json = nlohmann::ordered_json;
Response json_response(const Json& body, int status = 200);
// {"code", "message"}, the code as the status.
Response error_response(int code, std::string_view message);
Response error_response(const proto::Reply& err);

// A control request's headers (DESIGN.md 14): why they are refused (the response), or nothing. The body
// must be JSON; an Origin, when there is one, must name the daemon itself (http://<Host>), so that no
// other page in the operator's browser can move the robot.
std::optional<Response> refused_content_type(const Header& content_type);
std::optional<Response> refused_origin(const Header& origin, const Header& host);
// The token of `Authorization: Bearer <token>`; nullopt for another scheme or none.
std::optional<std::string> bearer_token(const Header& authorization);

// A control request's body: a JSON object (an empty body is {}); the message names what is wrong.
std::expected<nlohmann::json, proto::ProtoError> parse_body(std::string_view body);

// Each control route's request from its body, checked as the line protocol checks it.
using Built = std::expected<proto::Request, proto::ProtoError>;
Built laser_request(const nlohmann::json& body);  // {"on": true|false}: LASER ON|OFF
// {"kind": "calib"|"sensor"|"verify"|"robot", and START's parameters: "target", "poses", "resume",
// "from"}: CALIB START, SENSOR START, ...
Built runs_request(const nlohmann::json& body);
Built abort_request(const nlohmann::json& body);  // {}: CALIB ABORT
Built teach_request(const nlohmann::json& body);  // {"target"}: TEACH target=

// The OK replies as JSON. STATUS: {"state", "run", "progress": [done, total], "phase", "captures",
// "result", "error", "capture_ms"}, "-" as null.
Json status_json(const proto::Fields& fields);
Json pose_json(const proto::Fields& fields);  // {"pose": [X, Y, Z, U, V, W]}
// TEACH's and TAUGHT target='s: {"target", "source": "file"|"config"|null, "pose": [6]|null, "joints":
// [6]|null}.
Json taught_json(const proto::Fields& fields);
Json laser_json(const proto::Fields& fields);        // {"on": true|false}
Json run_started_json(const proto::Fields& fields);  // {"run", "poses"}
Json state_json(const proto::Fields& fields);        // CALIB ABORT: {"state"}
// SENSOR RESULT: {"run", "rms_px", "plane_rms_mm", "tool": [6]|null, "views": [used, recorded]}.
Json sensor_result_json(const proto::Fields& fields);
// ROBOT RESULT: {"run", "rms_px", "rms_px_nominal", "identified", "tool": [6], "views": [used, recorded]}.
Json robot_result_json(const proto::Fields& fields);
// {"runs": [{"id", "kind", "state"[, "problem"]}, ...]}, oldest first; kind as run.json has it.
Json runs_json(const std::vector<RunRecord>& runs);

}  // namespace handeye::http
