#include "daemon/http_api.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "core/parse_number.hpp"

namespace handeye::http {
namespace {

using nlohmann::json;

std::unexpected<proto::ProtoError> bad_request(std::string message) {
  return std::unexpected(proto::ProtoError{proto::Code::bad_request, std::move(message)});
}

// The JSON as text (for a message: what was sent), whatever bytes it holds.
template <typename J>
std::string shown(const J& value) {
  return value.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string lower(std::string_view s) {
  std::string out(s);
  std::ranges::transform(out, out.begin(), [](char c) { return c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c; });
  return out;
}

std::string_view trimmed(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t") - first + 1);
}

// A reply value that is "-" (none) as null.
Json text_or_null(const proto::Fields& fields, std::string_view key) {
  const auto value = fields.get(key);
  return !value || *value == "-" ? Json(nullptr) : Json(std::string(*value));
}

// "n/N" as [n, N].
Json fraction(std::string_view text) {
  const auto slash = text.find('/');
  const auto done = parse_number<int>(text.substr(0, slash));
  const auto total =
      slash == std::string_view::npos ? std::nullopt : parse_number<int>(text.substr(slash + 1));
  return Json::array({done.value_or(0), total.value_or(0)});
}

// "1.000,-2.500,330.125" as numbers ("nan", not measured, as null).
Json numbers(std::string_view text) {
  Json out = Json::array();
  for (size_t at = 0; at <= text.size();) {
    const size_t comma = std::min(text.find(',', at), text.size());
    const auto value = parse_number<double>(text.substr(at, comma - at));
    out.push_back(value && std::isfinite(*value) ? Json(*value) : Json(nullptr));
    at = comma + 1;
  }
  return out;
}

// A number of a reply ("-" or "nan", not measured, as null).
Json number(const proto::Fields& fields, std::string_view key) {
  const auto value = parse_number<double>(fields.get(key).value_or(""));
  return value && std::isfinite(*value) ? Json(*value) : Json(nullptr);
}

// A list of numbers of a reply, "-" (none) as null.
Json numbers_or_null(const proto::Fields& fields, std::string_view key) {
  const auto value = fields.get(key);
  return !value || *value == "-" ? Json(nullptr) : numbers(*value);
}

int integer(const proto::Fields& fields, std::string_view key) {
  return parse_number<int>(fields.get(key).value_or("")).value_or(0);
}

// The members of a body as the parameters of a line protocol command: strings as they are, whole
// numbers as written; the command's parser names any it does not take.
std::expected<std::vector<proto::Parameter>, proto::ProtoError> parameters(const json& body,
                                                                           std::string_view skip = {}) {
  std::vector<proto::Parameter> out;
  for (const auto& [key, value] : body.items()) {
    if (key == skip) continue;
    if (value.is_string())
      out.push_back({key, value.get<std::string>()});
    else if (value.is_number_integer())
      out.push_back({key, value.dump()});
    else
      return bad_request(fmt::format("{}: expected a string or a whole number, got {}", key, shown(value)));
  }
  return out;
}

// POST /api/v1/runs's kinds and the START each is.
struct RunKindName {
  std::string_view kind;
  std::string_view command;
};
constexpr std::array<RunKindName, 4> kRunKinds = {{{"calib", proto::CalibStart::kName},
                                                   {"sensor", proto::SensorStart::kName},
                                                   {"verify", proto::VerifyStart::kName},
                                                   {"robot", proto::RobotStart::kName}}};

}  // namespace

Response json_response(const Json& body, int status) {
  return {.status = status, .content_type = "application/json", .body = shown(body) + "\n", .headers = {}};
}

Response error_response(int code, std::string_view message) {
  return json_response({{"code", code}, {"message", message}}, code);
}

Response error_response(const proto::Reply& err) {
  return error_response(static_cast<int>(err.code), err.message);
}

std::optional<Response> refused_content_type(const Header& content_type) {
  const std::string given = content_type.value_or("");
  if (lower(trimmed(std::string_view(given).substr(0, given.find(';')))) == "application/json")
    return std::nullopt;
  return error_response(kUnsupportedMediaType,
                        fmt::format("a control request's body is JSON: expected Content-Type: "
                                    "application/json, got {}",
                                    content_type ? fmt::format("\"{}\"", given) : "none"));
}

std::optional<Response> refused_origin(const Header& origin, const Header& host) {
  if (!origin) return std::nullopt;  // not from a browser's page: the token and control_allow decide
  if (host && lower(*origin) == lower(fmt::format("http://{}", *host))) return std::nullopt;
  return error_response(static_cast<int>(proto::Code::forbidden),
                        fmt::format("Origin \"{}\" is not this daemon (http://{}): a control request "
                                    "comes from the daemon's own page",
                                    *origin, host.value_or("<no Host>")));
}

std::optional<std::string> bearer_token(const Header& authorization) {
  const std::string whole = authorization.value_or("");
  const std::string_view given = trimmed(whole);
  const auto space = given.find(' ');
  if (space == std::string_view::npos || lower(given.substr(0, space)) != "bearer") return std::nullopt;
  return std::string(trimmed(given.substr(space)));
}

std::expected<json, proto::ProtoError> parse_body(std::string_view body) {
  if (trimmed(body).empty()) return json::object();
  json parsed = json::parse(body, nullptr, false);
  if (parsed.is_discarded()) return bad_request("the body is not JSON");
  if (!parsed.is_object()) return bad_request(fmt::format("expected a JSON object, got {}", shown(parsed)));
  return parsed;
}

Built laser_request(const json& body) {
  const auto on = body.find("on");
  if (on == body.end() || !on->is_boolean())
    return bad_request(
        fmt::format("on: expected true or false, got {}", on == body.end() ? "none" : shown(*on)));
  if (body.size() > 1) return bad_request("LASER: takes only \"on\"");
  return proto::Laser{.on = on->get<bool>()};
}

Built runs_request(const json& body) {
  const auto kind = body.find("kind");
  const auto known = [] {
    std::string names;
    for (size_t i = 0; i < kRunKinds.size(); ++i)
      names += fmt::format("{}\"{}\"",
                           i == 0                      ? ""
                           : i + 1 == kRunKinds.size() ? " or "
                                                       : ", ",
                           kRunKinds[i].kind);
    return names;
  };
  if (kind == body.end() || !kind->is_string())
    return bad_request(
        fmt::format("kind: expected {}, got {}", known(), kind == body.end() ? "none" : shown(*kind)));
  const auto* run = std::ranges::find(kRunKinds, kind->get<std::string>(), &RunKindName::kind);
  if (run == kRunKinds.end())
    return bad_request(fmt::format("kind: expected {}, got {}{}", known(), shown(*kind),
                                   *kind == "check" ? " (the drift check is not in this version)" : ""));
  const auto given = parameters(body, "kind");
  if (!given) return std::unexpected(given.error());
  return proto::make_request(run->command, *given);
}

Built abort_request(const json& body) {
  const auto given = parameters(body);
  if (!given) return std::unexpected(given.error());
  return proto::make_request(proto::CalibAbort::kName, *given);
}

Built teach_request(const json& body) {
  const auto given = parameters(body);
  if (!given) return std::unexpected(given.error());
  return proto::make_request(proto::Teach::kName, *given);
}

Json status_json(const proto::Fields& fields) {
  return {{"state", text_or_null(fields, "state")},
          {"run", text_or_null(fields, "run")},
          {"progress", fraction(fields.get("progress").value_or(""))},
          {"phase", text_or_null(fields, "phase")},
          {"captures", integer(fields, "captures")},
          {"result", text_or_null(fields, "result")},
          {"error", text_or_null(fields, "error")},
          {"capture_ms", integer(fields, "capture_ms")}};
}

Json pose_json(const proto::Fields& fields) {
  return {{"pose", numbers(fields.get("pose").value_or(""))}};
}

Json taught_json(const proto::Fields& fields) {
  return {{"target", text_or_null(fields, "target")},
          {"source", text_or_null(fields, "source")},
          {"pose", numbers_or_null(fields, "pose")},
          {"joints", numbers_or_null(fields, "joints")}};
}

Json laser_json(const proto::Fields& fields) {
  return {{"on", fields.get("laser") == "on"}};
}

Json run_started_json(const proto::Fields& fields) {
  return {{"run", text_or_null(fields, "run")}, {"poses", integer(fields, "poses")}};
}

Json sensor_result_json(const proto::Fields& fields) {
  return {{"run", text_or_null(fields, "run")},
          {"rms_px", number(fields, "rms_px")},
          {"plane_rms_mm", number(fields, "plane_rms_mm")},
          {"tool", numbers_or_null(fields, "tool")},
          {"views", fraction(fields.get("views").value_or(""))}};
}

Json robot_result_json(const proto::Fields& fields) {
  return {{"run", text_or_null(fields, "run")},
          {"rms_px", number(fields, "rms_px")},
          {"rms_px_nominal", number(fields, "rms_px_nominal")},
          {"identified", integer(fields, "identified")},
          {"tool", numbers_or_null(fields, "tool")},
          {"views", fraction(fields.get("views").value_or(""))}};
}

Json state_json(const proto::Fields& fields) {
  return {{"state", text_or_null(fields, "state")}};
}

Json runs_json(const std::vector<RunRecord>& runs) {
  Json list = Json::array();
  for (const RunRecord& r : runs) {
    Json run = {{"id", r.id}, {"kind", to_string(r.kind)}, {"state", to_string(r.state)}};
    if (r.state == RunState::broken) run["problem"] = r.problem;
    list.push_back(std::move(run));
  }
  return {{"runs", std::move(list)}};
}

}  // namespace handeye::http
