// parse_request: the token syntax (tokens.cpp), then one small parser per command from a table.

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <initializer_list>

#include "core/parse_number.hpp"
#include "proto/protocol.hpp"
#include "proto/tokens.hpp"

namespace handeye::proto {
namespace {

using detail::Token;
using Args = std::span<const Token>;
using Parsed = std::expected<Request, ProtoError>;

std::unexpected<ProtoError> bad_request(std::string message) {
  return std::unexpected(ProtoError{Code::bad_request, std::move(message)});
}

// ASCII only, whatever the locale: the protocol is ASCII.
std::string upper(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  return out;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return out;
}

template <typename Command>
Parsed no_parameters(Args args) {
  if (!args.empty())
    return bad_request(fmt::format("{}: takes no parameters, got \"{}\"", Command::kName, args[0].text));
  return Command{};
}

Parsed laser(Args args) {
  constexpr std::string_view expected = "LASER: expected ON or OFF";
  if (args.empty()) return bad_request(std::string(expected));
  const std::string word = args[0].value ? std::string() : upper(args[0].key);
  if (word != "ON" && word != "OFF")
    return bad_request(fmt::format("{}, got \"{}\"", expected, args[0].text));
  if (args.size() > 1)
    return bad_request(fmt::format("LASER: unexpected \"{}\" after {}", args[1].text, word));
  return Laser{.on = word == "ON"};
}

// The key=value arguments of a command that takes only those, matched case-insensitively against `keys`;
// the result holds the value of each key, in the order of `keys`.
using Values = std::vector<std::optional<std::string>>;
std::expected<Values, ProtoError> parameters(std::string_view command, Args args,
                                             std::initializer_list<std::string_view> keys) {
  const std::string known = fmt::format("{}", fmt::join(keys, ", "));
  Values values(keys.size());
  for (const Token& arg : args) {
    if (!arg.value)
      return bad_request(fmt::format("{}: unexpected \"{}\" (parameters are key=value; known: {})", command,
                                     arg.text, known));
    const std::string key = lower(arg.key);
    const auto it = std::ranges::find(keys, key);
    if (it == keys.end())
      return bad_request(fmt::format("{}: unknown parameter \"{}\" (known: {})", command, arg.key, known));
    auto& value = values[static_cast<size_t>(it - keys.begin())];
    if (value) return bad_request(fmt::format("{}: given twice", key));
    value = *arg.value;
  }
  return values;
}

std::expected<std::optional<std::string>, ProtoError> id_value(std::string_view key,
                                                               const std::optional<std::string>& value) {
  if (value && !valid_id(*value))
    return bad_request(fmt::format(
        "{}: expected 1..64 characters of A-Z a-z 0-9 _ . - (not starting with . or -), got \"{}\"", key,
        *value));
  return value;
}

std::expected<std::optional<int>, ProtoError> poses_value(const std::optional<std::string>& value) {
  if (!value) return std::nullopt;
  const std::optional<int> poses = parse_number<int>(*value);
  if (!poses || *poses < kMinPoses || *poses > kMaxPoses)
    return bad_request(
        fmt::format("poses: expected an integer {}..{}, got \"{}\"", kMinPoses, kMaxPoses, *value));
  return *poses;
}

Parsed capture(Args args) {
  const auto values = parameters(Capture::kName, args, {"id"});
  if (!values) return std::unexpected(values.error());
  auto id = id_value("id", (*values)[0]);
  if (!id) return std::unexpected(id.error());
  return Capture{.id = std::move(*id)};
}

// What every run start takes (values[0] poses, values[1] resume): an automatic run of poses=N, or the
// rest of run resume=<id>.
struct StartValues {
  std::optional<int> poses;
  std::optional<std::string> resume;
};
std::expected<StartValues, ProtoError> start_values(const Values& values) {
  const auto poses = poses_value(values[0]);
  if (!poses) return std::unexpected(poses.error());
  auto resume = id_value("resume", values[1]);
  if (!resume) return std::unexpected(resume.error());
  if (*poses && *resume)
    return bad_request("resume: cannot be combined with poses (a resumed run keeps its pose count)");
  return StartValues{*poses, std::move(*resume)};
}

// SENSOR START.
template <typename Start>
Parsed run_start(Args args) {
  const auto values = parameters(Start::kName, args, {"poses", "resume"});
  if (!values) return std::unexpected(values.error());
  auto start = start_values(*values);
  if (!start) return std::unexpected(start.error());
  return Start{.poses = start->poses, .resume = std::move(start->resume)};
}

// A target= value, lower case, one of `targets`.
std::expected<std::optional<std::string>, ProtoError> target_value(
    const std::optional<std::string>& value, std::span<const std::string_view> targets) {
  if (!value) return std::nullopt;
  std::string target = lower(*value);
  if (std::ranges::find(targets, target) == targets.end())
    return bad_request(fmt::format("target: expected {}, got \"{}\"", fmt::join(targets, ", "), *value));
  return target;
}

// CALIB START and VERIFY START: a run start, and the target it runs on (one of `targets`).
template <typename Start>
Parsed targeted_start(Args args, std::span<const std::string_view> targets) {
  const auto values = parameters(Start::kName, args, {"poses", "resume", "target"});
  if (!values) return std::unexpected(values.error());
  auto start = start_values(*values);
  if (!start) return std::unexpected(start.error());
  auto target = target_value((*values)[2], targets);
  if (!target) return std::unexpected(target.error());
  return Start{.poses = start->poses, .resume = std::move(start->resume), .target = std::move(*target)};
}

// ROBOT START: a run start, or from=<id>, a sensor run's views calibrated again (nothing moves).
Parsed robot_start(Args args) {
  const auto values = parameters(RobotStart::kName, args, {"poses", "resume", "from"});
  if (!values) return std::unexpected(values.error());
  auto start = start_values(*values);
  if (!start) return std::unexpected(start.error());
  auto from = id_value("from", (*values)[2]);
  if (!from) return std::unexpected(from.error());
  if (*from && (start->poses || start->resume))
    return bad_request("from: cannot be combined with poses or resume (the run is the sensor run's views)");
  return RobotStart{.poses = start->poses, .resume = std::move(start->resume), .from = std::move(*from)};
}

Parsed calib_start(Args args) {
  return targeted_start<CalibStart>(args, kCalibTargets);
}

Parsed verify_start(Args args) {
  return targeted_start<VerifyStart>(args, kVerifyTargets);
}

// TEACH target=<t>: the target is required (a pose taught for the wrong one would misdirect its runs).
Parsed teach(Args args) {
  const auto values = parameters(Teach::kName, args, {"target"});
  if (!values) return std::unexpected(values.error());
  if (!(*values)[0])
    return bad_request(fmt::format("TEACH: expected target={}", fmt::join(kTaughtTargets, "|")));
  auto target = target_value((*values)[0], kTaughtTargets);
  if (!target) return std::unexpected(target.error());
  return Teach{.target = std::move(**target)};
}

Parsed taught(Args args) {
  const auto values = parameters(Taught::kName, args, {"target"});
  if (!values) return std::unexpected(values.error());
  auto target = target_value((*values)[0], kTaughtTargets);
  if (!target) return std::unexpected(target.error());
  return Taught{.target = std::move(*target)};
}

// The token as written (its characters are checked against the configured one, not here).
Parsed auth(Args args) {
  if (args.size() != 1) return bad_request("AUTH: expected the token (one word)");
  return Auth{.token = std::string(args[0].text)};
}

Parsed runs(Args args) {
  const auto values = parameters(Runs::kName, args, {"from"});
  if (!values) return std::unexpected(values.error());
  if (!(*values)[0]) return Runs{};
  const std::optional<int> from = parse_number<int>(*(*values)[0]);
  if (!from || *from < 0)
    return bad_request(fmt::format("from: expected an integer >= 0, got \"{}\"", *(*values)[0]));
  return Runs{.from = *from};
}

struct Command {
  std::string_view name;  // upper case, as in kName
  Parsed (*parse)(Args);
};

constexpr Command kCommands[] = {
    {Ping::kName, no_parameters<Ping>},
    {Status::kName, no_parameters<Status>},
    {Laser::kName, laser},
    {Pose::kName, no_parameters<Pose>},
    {Teach::kName, teach},
    {Taught::kName, taught},
    {Capture::kName, capture},
    {CalibStart::kName, calib_start},
    {CalibSolve::kName, no_parameters<CalibSolve>},
    {CalibResult::kName, no_parameters<CalibResult>},
    {CalibAbort::kName, no_parameters<CalibAbort>},
    {SensorStart::kName, run_start<SensorStart>},
    {SensorResult::kName, no_parameters<SensorResult>},
    {VerifyStart::kName, verify_start},
    {VerifyResult::kName, no_parameters<VerifyResult>},
    {RobotStart::kName, robot_start},
    {RobotResult::kName, no_parameters<RobotResult>},
    {Runs::kName, runs},
    {Auth::kName, auth},
    {Help::kName, no_parameters<Help>},
    {Quit::kName, no_parameters<Quit>},
};

// The commands of two words: the second is the subcommand, one of `subcommands`.
struct Family {
  std::string_view name;
  std::string_view subcommands;  // for the error message
};
constexpr Family kFamilies[] = {{"CALIB", "START, SOLVE, RESULT or ABORT"},
                                {"SENSOR", "START or RESULT"},
                                {"VERIFY", "START or RESULT"},
                                {"ROBOT", "START or RESULT"}};

const Command* find_command(std::string_view name) {
  const auto* command = std::ranges::find(kCommands, name, &Command::name);
  return command == std::end(kCommands) ? nullptr : command;
}

Parsed dispatch(Args tokens) {
  const Token& first = tokens[0];
  if (first.value)
    return bad_request(fmt::format("expected a command first, got \"{}\" (try HELP)", first.text));
  std::string name = upper(first.key);
  std::string written = first.key;
  Args args = tokens.subspan(1);
  if (const auto* family = std::ranges::find(kFamilies, name, &Family::name); family != std::end(kFamilies)) {
    if (args.empty() || args[0].value)
      return bad_request(fmt::format("{}: expected {}{}", family->name, family->subcommands,
                                     args.empty() ? "" : fmt::format(", got \"{}\"", args[0].text)));
    name += " " + upper(args[0].key);
    written += " " + args[0].key;
    args = args.subspan(1);
  }
  const Command* command = find_command(name);
  if (!command)
    return std::unexpected(
        ProtoError{Code::not_found, fmt::format("unknown command \"{}\" (try HELP)", written)});
  return command->parse(args);
}

}  // namespace

Parsed make_request(std::string_view command, std::span<const Parameter> parameters) {
  const Command* found = find_command(command);
  assert(found && "make_request: not a command's kName");
  std::vector<std::string> texts;  // what each token's text views, for the messages
  texts.reserve(parameters.size());
  std::vector<Token> tokens;
  for (const Parameter& p : parameters) {
    texts.push_back(fmt::format("{}={}", p.key, p.value));
    tokens.push_back({.text = texts.back(), .key = p.key, .value = p.value});
  }
  return found->parse(tokens);
}

Parsed parse_request(std::string_view line) {
  if (line.ends_with('\r')) line.remove_suffix(1);
  if (line.size() > kMaxLineBytes)
    return std::unexpected(ProtoError{
        Code::too_long, fmt::format("line too long: {} bytes, at most {}", line.size(), kMaxLineBytes)});
  if (std::string bad = detail::check_printable(line); !bad.empty()) return bad_request(std::move(bad));
  const auto tokens = detail::tokenize(line);
  if (!tokens) return bad_request(tokens.error());
  if (tokens->empty()) return bad_request("empty request");
  return dispatch(*tokens);
}

std::string_view name(const Request& request) {
  return std::visit([](const auto& command) { return std::remove_cvref_t<decltype(command)>::kName; },
                    request);
}

bool refused_while_busy(const Request& request) {
  return std::holds_alternative<Laser>(request) || std::holds_alternative<Teach>(request) ||
         std::holds_alternative<Capture>(request) || std::holds_alternative<CalibStart>(request) ||
         std::holds_alternative<CalibSolve>(request) || std::holds_alternative<SensorStart>(request) ||
         std::holds_alternative<VerifyStart>(request) || std::holds_alternative<RobotStart>(request);
}

bool is_control(const Request& request) {
  return refused_while_busy(request) || std::holds_alternative<CalibAbort>(request);
}

bool valid_id(std::string_view id) {
  const auto allowed = [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '.' || c == '-';
  };
  return !id.empty() && id.size() <= 64 && id[0] != '.' && id[0] != '-' && std::ranges::all_of(id, allowed);
}

}  // namespace handeye::proto
