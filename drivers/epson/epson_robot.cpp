#include "drivers/epson/epson_robot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <functional>
#include <limits>
#include <thread>
#include <vector>

#include "core/parse_number.hpp"

namespace handeye {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// Splits on any of the separators, dropping empty tokens: replies are parsed by tokens, not columns.
std::vector<std::string_view> tokens(std::string_view s, std::string_view separators = " ,\t") {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    const size_t start = s.find_first_not_of(separators, i);
    if (start == std::string_view::npos) break;
    const size_t end = s.find_first_of(separators, start);
    out.push_back(s.substr(start, end - start));
    i = end == std::string_view::npos ? s.size() : end;
  }
  return out;
}

// The code of an error reply ("!Cmd,13"); 0 (unknown error) when it is not a number.
int reply_code(std::string_view digits) {
  return parse_number<int>(digits).value_or(0);
}

// Remote Ethernet command names are matched without case, and a controller may echo them as sent.
bool starts_with_nocase(std::string_view s, std::string_view prefix) {
  return s.size() >= prefix.size() && std::equal(prefix.begin(), prefix.end(), s.begin(), [](char a, char b) {
           return std::tolower(static_cast<unsigned char>(a)) == std::tolower(static_cast<unsigned char>(b));
         });
}

// What a Remote Ethernet error code means to the daemon's client (its protocol code follows the kind).
ErrorKind remote_error_kind(int code) {
  switch (code) {
    case 19:
      return ErrorKind::timeout;
    case 20:
      return ErrorKind::unavailable;
    case 21:
      return ErrorKind::refused;
    default:
      return ErrorKind::device;
  }
}

// A connection or login that was refused, closed or timed out may go through on another try; an answer
// with an error code (a wrong password, a client the controller does not take) will not.
bool worth_retrying(const Error& e) {
  return e.kind == ErrorKind::unavailable || e.kind == ErrorKind::timeout;
}

struct Backoff {
  milliseconds within;     // no try starts later than this after the first
  int tries;               // at most
  milliseconds max_pause;  // the pauses between tries double from 20 ms up to this
};

// Calls attempt(deadline) until it succeeds, fails for a reason another try cannot change, or the tries
// or the time run out; returns the last failure.
Result<void> with_backoff(const Backoff& b, const std::function<Result<void>(Clock::time_point)>& attempt) {
  const Clock::time_point deadline = Clock::now() + b.within;
  milliseconds pause{20};
  for (int tried = 1;; ++tried) {
    auto ok = attempt(deadline);
    if (ok || !worth_retrying(ok.error()) || tried >= b.tries || Clock::now() + pause >= deadline) return ok;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, b.max_pause);
  }
}

// The time left until the deadline, at least 1 ms (a timeout of 0 would not wait at all).
milliseconds left(Clock::time_point deadline) {
  return std::max(std::chrono::ceil<milliseconds>(deadline - Clock::now()), milliseconds(1));
}

// What keeps the controller from running the pose server, and what the operator must do about it. A
// program paused by the safeguard is named: it is why motor power and $Start are refused (error 20).
std::optional<std::string> not_ready(const EpsonStatus& st) {
  const auto say = [&](std::string_view what, std::string_view action) {
    return fmt::format("Epson controller {}{}: {}, then connect again{}", what,
                       st.paused ? ", and its program is paused" : "", action,
                       st.paused ? " (handeyed then stops the paused program and starts it afresh)" : "");
  };
  if (st.estop) return say("is in emergency stop", "release the emergency stop");
  if (st.safeguard) return say("reports the safeguard open", "close the safeguard");
  if (!st.automatic)
    return say("is not in AUTO mode (Teach on the pendant, or RC+ holds control)",
               "switch it to AUTO with Remote Ethernet as the control device");
  return std::nullopt;
}

std::string pose_args(const EpsonPose& p) {
  return fmt::format("{:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f}", p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg,
                     p.w_deg);
}

}  // namespace

std::string epson_remote_error(int code) {
  switch (code) {
    case 10:
      return "remote command does not begin with $";
    case 11:
      return "remote command is wrong, or Login is not executed";
    case 12:
      return "remote command format is wrong";
    case 13:
      return "Login password is wrong";
    case 14:
      return "number to acquire out of range or omitted";
    case 15:
      return "parameter does not exist or is out of range";
    case 19:
      return "request timed out";
    case 20:
      return "controller is not ready";
    case 21:
      return "cannot execute while Execute (or a task) is running";
    case 98:
      return "login refused: the controller requires a login from a global IP address";
    case 99:
      return "system or communication error";
    default:
      return "unknown error";
  }
}

std::optional<EpsonStatus> parse_epson_status(std::string_view fields) {
  const auto t = tokens(fields, ",");
  if (t.size() != 2 || (t[0].size() != 10 && t[0].size() != 11)) return std::nullopt;
  const std::string_view f = t[0].substr(t[0].size() - 10);  // Teach .. Ready, with or without Test
  for (char c : f)
    if (c != '0' && c != '1') return std::nullopt;
  const std::optional<int> code = parse_number<int>(t[1]);
  if (!code) return std::nullopt;
  EpsonStatus s;
  s.code = *code;
  s.safeguard = f[4] == '1';
  s.estop = f[5] == '1';
  s.error = f[6] == '1' || f[3] == '1';  // Error or SError
  s.paused = f[7] == '1';
  s.running = f[8] == '1';
  s.automatic = f[1] == '1';
  s.ready = f[9] == '1';
  return s;
}

std::optional<FlangeReading> parse_pose_reply(std::string_view reply) {
  if (!reply.starts_with("POSE ")) return std::nullopt;
  const auto t = tokens(reply);  // "POSE" and the numbers
  if (t.size() != 7 && t.size() != 13) return std::nullopt;
  // The pose's six fields as the controller wrote them, from the first to the sixth.
  const std::string_view pose_text(t[1].data(), static_cast<size_t>(t[6].data() + t[6].size() - t[1].data()));
  const std::optional<EpsonPose> pose = parse_epson_pose(pose_text);
  if (!pose) return std::nullopt;
  FlangeReading reading{*pose};
  if (t.size() == 7) return reading;  // a program older than the joints
  Joints q{};
  for (size_t i = 0; i < q.size(); ++i) {
    const std::optional<double> angle = parse_number<double>(t[7 + i]);
    if (!angle || !std::isfinite(*angle)) return std::nullopt;
    q[i] = *angle;
  }
  reading.joints = q;
  return reading;
}

EpsonRobot::EpsonRobot(EpsonConfig config)
    : config_(std::move(config)),
      remote_(config_.host, config_.remote_port, config_.terminator),
      server_(config_.host, config_.server_port) {}

// A request that failed on a dropped connection (not a timeout: that one's reply may still come) is sent
// once more on a new connection; every request here may be repeated safely.
static Result<std::string> request_with_retry(LineClient& client, std::string_view line,
                                              std::chrono::milliseconds timeout,
                                              const std::function<Result<void>()>& reconnect) {
  if (!client.is_open()) {
    if (auto ok = reconnect(); !ok) return std::unexpected(ok.error());
  }
  auto reply = client.request(line, timeout);
  if (reply || reply.error().kind == ErrorKind::timeout) return reply;
  if (auto ok = reconnect(); !ok) return std::unexpected(ok.error());
  return client.request(line, timeout);
}

// The controller takes one Remote Ethernet client, and refuses a new one until it has seen the old
// session close, which takes it a moment after this side closed it (connect() closes the session and logs
// in again at once; so does a request that found the connection dropped). A refused try is repeated a
// few times, all within the request timeout.
Result<void> EpsonRobot::open_remote() {
  return with_backoff({config_.timeout, 5, milliseconds(200)},
                      [this](Clock::time_point deadline) { return login(deadline); });
}

Result<void> EpsonRobot::login(Clock::time_point deadline) {
  if (auto ok = remote_.connect(left(deadline)); !ok) return ok;
  auto reply = remote_.request("$Login," + config_.password, left(deadline));
  if (!reply) return std::unexpected(reply.error());
  if (!starts_with_nocase(*reply, "#Login,0")) {
    remote_.close();
    const int code =
        starts_with_nocase(*reply, "!Login,") ? reply_code(std::string_view(*reply).substr(7)) : 0;
    return fail(remote_error_kind(code),
                fmt::format("Epson $Login: error {} ({})", code, epson_remote_error(code)));
  }
  return {};
}

Result<std::string> EpsonRobot::remote(std::string_view command, std::string_view args) {
  return remote(command, args, config_.timeout);
}

Result<std::string> EpsonRobot::remote(std::string_view command, std::string_view args,
                                       std::chrono::milliseconds timeout) {
  const std::string line = args.empty() ? fmt::format("${}", command) : fmt::format("${},{}", command, args);
  auto reply = request_with_retry(remote_, line, timeout, [this] { return open_remote(); });
  last_remote_ = std::chrono::steady_clock::now();
  if (!reply) return reply;
  const std::string ok_prefix = fmt::format("#{}", command), err_prefix = fmt::format("!{},", command);
  if (starts_with_nocase(*reply, err_prefix)) {
    const int code = reply_code(std::string_view(*reply).substr(err_prefix.size()));
    return fail(remote_error_kind(code),
                fmt::format("Epson ${}: error {} ({})", command, code, epson_remote_error(code)));
  }
  if (!starts_with_nocase(*reply, ok_prefix))
    return fail(ErrorKind::device, fmt::format("Epson ${}: unexpected reply '{}'", command, *reply));
  std::string fields = reply->substr(ok_prefix.size());
  if (!fields.empty() && fields.front() == ',') fields.erase(0, 1);
  return fields;
}

Result<void> EpsonRobot::start_server() {
  server_.close();
  if (auto started = remote("Start", std::to_string(config_.program), config_.start_timeout); !started)
    return std::unexpected(started.error());
  return connect_server();
}

// The program listens only while it waits for a client (its WaitNet): shortly after $Start, and shortly
// after its last client went. Retry with a growing pause until it accepts.
Result<void> EpsonRobot::connect_server() {
  auto ok = with_backoff({config_.server_accept_timeout, std::numeric_limits<int>::max(), milliseconds(500)},
                         [this](Clock::time_point deadline) {
                           return server_.connect(std::min(config_.timeout, left(deadline)));
                         });
  if (ok) return {};
  // Refused until the deadline (unavailable), or the last attempt timed out.
  return fail(ok.error(), fmt::format("Epson pose server did not accept within {} ms: ",
                                      config_.server_accept_timeout.count()));
}

// A program left running (an earlier session's pose server) or paused is stopped, to be started afresh.
// A paused one is not continued ($Continue): that would finish the move the safeguard interrupted, to a
// target the daemon may have given up on (its GO timed out; the run may have been aborted, or a person
// have stepped into the cell meanwhile), and the program would then answer a GO nobody waits for. After
// $Stop the arm stays where it stopped, and moves only on the next GO, which the daemon checks first.
Result<void> EpsonRobot::stop_program(bool paused) {
  auto stopped = remote("Stop");
  if (stopped) return {};
  if (!paused) return std::unexpected(stopped.error());
  return fail(stopped.error(),
              "Epson program is paused and did not stop: stop it on the pendant or in RC+, then connect "
              "again: ");
}

Result<void> EpsonRobot::connect() {
  remote_.close();
  auto st = epson_status();
  if (!st) return std::unexpected(st.error());
  if (auto why = not_ready(*st)) return fail(ErrorKind::unavailable, *why);
  if (st->running || st->paused) {
    if (auto stopped = stop_program(st->paused); !stopped) return stopped;
  }
  if (st->error) {
    if (auto reset = remote("Reset"); !reset) return std::unexpected(reset.error());
  }
  if (auto motors = remote("SetMotorsOn", "1", config_.start_timeout); !motors)
    return std::unexpected(motors.error());
  motors_on_ = true;
  return start_server();
}

Result<RobotStatus> EpsonRobot::status() {
  return epson_status();
}

Result<EpsonStatus> EpsonRobot::epson_status() {
  auto fields = remote("GetStatus");
  if (!fields) return std::unexpected(fields.error());
  auto s = parse_epson_status(*fields);
  if (!s) return fail(ErrorKind::device, fmt::format("Epson $GetStatus: cannot parse '{}'", *fields));
  s->motors_on = motors_on_;  // $GetStatus has no motor flag: the last $SetMotorsOn that succeeded
  return *s;
}

// During a run only the pose server is asked: Remote Ethernet is kept alive on the way. A failure there
// is not this request's (the next Remote Ethernet command reconnects).
Result<std::string> EpsonRobot::server(std::string_view line, std::chrono::milliseconds timeout) {
  (void)keep_alive();
  auto reply = request_with_retry(server_, line, timeout, [this] { return connect_server(); });
  if (!reply) return reply;
  const auto t = tokens(*reply);
  if (!t.empty() && t[0] == "ERR") {
    return fail(ErrorKind::device,
                fmt::format("Epson pose server: {} failed: {}", line.substr(0, line.find(' ')),
                            reply->size() > 4 ? reply->substr(4) : std::string("no reason given")));
  }
  return reply;
}

Result<FlangeReading> EpsonRobot::flange_pose() {
  auto reply = server("POSE", config_.timeout);
  if (!reply) return std::unexpected(reply.error());
  // Finite numbers only: a NaN pose would reach the solver as a capture's flange pose, a NaN joint a robot
  // calibration.
  std::optional<FlangeReading> reading = parse_pose_reply(*reply);
  if (!reading)
    return fail(ErrorKind::device,
                fmt::format("Epson pose server: bad POSE reply '{}': expected POSE and six finite numbers "
                            "(x y z u v w) or twelve (x .. w, j1 .. j6)",
                            *reply));
  return *reading;
}

Result<void> EpsonRobot::move_to(const EpsonPose& T_base_flange, std::chrono::milliseconds timeout) {
  auto reply = server("GO " + pose_args(T_base_flange), timeout);
  if (!reply) return std::unexpected(reply.error());
  if (*reply != "OK")
    return fail(ErrorKind::device, fmt::format("Epson pose server: unexpected GO reply '{}'", *reply));
  return {};
}

Result<void> EpsonRobot::keep_alive() {
  if (config_.keepalive.count() <= 0 || !remote_.is_open()) return {};
  if (std::chrono::steady_clock::now() - last_remote_ < config_.keepalive) return {};
  auto status = remote("GetStatus");
  if (!status) return std::unexpected(status.error());
  return {};
}

Result<void> EpsonRobot::stop() {
  server_.close();                // the program ends with $Stop; its channel goes with it
  auto stopped = remote("Stop");  // stops the program and the motion it commands
  if (!stopped) return std::unexpected(stopped.error());
  return {};
}

}  // namespace handeye
