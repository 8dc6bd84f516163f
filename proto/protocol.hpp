#pragma once
// The PLC line protocol, specified in proto/PROTOCOL.md: request lines parsed into typed commands, reply
// lines formatted (daemon) and parsed (client tool, tests), and a TCP byte stream cut into lines.
// Pure: no sockets, no threads, no I/O. Everything here that reads from the peer returns an error value;
// only the daemon's own mistakes (a bad key or word handed to Fields) assert.

#include <array>
#include <cstddef>
#include <cstdint>
#include <expected>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "core/error.hpp"

namespace handeye::proto {

inline constexpr std::uint16_t kDefaultPort = 5020;
inline constexpr std::size_t kMaxLineBytes = 1024;            // of a request line, without its LF or CRLF
inline constexpr std::string_view kReplyTerminator = "\r\n";  // formatters return lines without it
inline constexpr int kMinPoses = 6;                           // CALIB START, SENSOR START, ... poses=N
inline constexpr int kMaxPoses = 500;

// The number in `ERR <code> <message>`. parse_reply keeps any three-digit code, so a value may be unnamed.
enum class Code : int {
  bad_request = 400,   // syntax, unknown parameter, bad value
  unauthorized = 401,  // a control command before AUTH with the token (daemon.token), or a wrong token
  forbidden = 403,     // a control command from an address outside daemon.control_allow
  not_found = 404,     // unknown command, no result, no such run
  busy = 409,          // refused while a run is busy; state conflicts
  too_long = 413,      // request line over kMaxLineBytes
  rejected = 422,      // capture, solve or validation failed
  internal = 500,
  unavailable = 503,  // robot not ready, e-stop, laser unreachable; too many clients
  timeout = 504,      // a device did not answer in time
  no_space = 507,     // the disk is full: nothing more can be recorded
};
std::string_view to_string(Code code);  // "bad request", ...; "error" for an unnamed code

// A request the daemon answers with `ERR <code> <message>` without acting on it.
struct ProtoError {
  Code code;
  std::string message;
};

// ---- Requests. kName is the command as written in HELP and in logs.

struct Ping {
  static constexpr std::string_view kName = "PING";
  bool operator==(const Ping&) const = default;
};
struct Status {
  static constexpr std::string_view kName = "STATUS";
  bool operator==(const Status&) const = default;
};
struct Laser {
  static constexpr std::string_view kName = "LASER";
  bool on = false;
  bool operator==(const Laser&) const = default;
};
struct Pose {
  static constexpr std::string_view kName = "POSE";
  bool operator==(const Pose&) const = default;
};
// The targets a pose is taught for (DESIGN.md 14): the four targets, and the chessboard's second board
// (chessboard.taught_pose_2, the robot run's). Modbus register 21 holds an index into this list.
inline constexpr std::array<std::string_view, 5> kTaughtTargets = {"circle", "sphere", "sawtooth",
                                                                   "chessboard", "chessboard_2"};
inline constexpr std::array<std::string_view, 2> kCalibTargets = {"circle", "sphere"};  // CALIB START
inline constexpr std::array<std::string_view, 3> kVerifyTargets = {"circle", "sphere",
                                                                   "sawtooth"};  // VERIFY START
// The flange's pose and joints as they are now become the target's taught pose (DATA_DIR/taught.json).
struct Teach {
  static constexpr std::string_view kName = "TEACH";
  std::string target;  // one of kTaughtTargets, lower case
  bool operator==(const Teach&) const = default;
};
// Where each target's taught pose comes from; with a target, that pose.
struct Taught {
  static constexpr std::string_view kName = "TAUGHT";
  std::optional<std::string> target;  // one of kTaughtTargets, lower case
  bool operator==(const Taught&) const = default;
};
struct Capture {
  static constexpr std::string_view kName = "CAPTURE";
  std::optional<std::string> id;  // valid_id(); the daemon numbers the capture when absent
  bool operator==(const Capture&) const = default;
};
struct CalibStart {
  static constexpr std::string_view kName = "CALIB START";
  std::optional<int> poses;           // kMinPoses..kMaxPoses; the configured count when absent
  std::optional<std::string> resume;  // valid_id(); never together with poses (a resumed run keeps its plan)
  std::optional<std::string> target;  // circle (the default) or sphere (the paper's baseline)
  bool operator==(const CalibStart&) const = default;
};
// An automatic sensor calibration run over the chessboard (DESIGN.md 9); the same parameters.
struct SensorStart {
  static constexpr std::string_view kName = "SENSOR START";
  std::optional<int> poses;
  std::optional<std::string> resume;
  bool operator==(const SensorStart&) const = default;
};
struct SensorResult {
  static constexpr std::string_view kName = "SENSOR RESULT";
  bool operator==(const SensorResult&) const = default;
};
// A robot run (DESIGN.md 13): chessboard views at one or two boards, the robot's geometric errors
// identified from them; the same parameters.
struct RobotStart {
  static constexpr std::string_view kName = "ROBOT START";
  std::optional<int> poses;
  std::optional<std::string> resume;
  std::optional<std::string> from;  // valid_id(): a sensor run whose views it reuses; alone
  bool operator==(const RobotStart&) const = default;
};
struct RobotResult {
  static constexpr std::string_view kName = "ROBOT RESULT";
  bool operator==(const RobotResult&) const = default;
};
// A verification run (DESIGN.md 10): new poses of a target, measured with the active result's X.
struct VerifyStart {
  static constexpr std::string_view kName = "VERIFY START";
  std::optional<int> poses;
  std::optional<std::string> resume;
  std::optional<std::string> target;  // circle (the default), sphere, sawtooth
  bool operator==(const VerifyStart&) const = default;
};
struct VerifyResult {
  static constexpr std::string_view kName = "VERIFY RESULT";
  bool operator==(const VerifyResult&) const = default;
};
struct CalibSolve {
  static constexpr std::string_view kName = "CALIB SOLVE";
  bool operator==(const CalibSolve&) const = default;
};
struct CalibResult {
  static constexpr std::string_view kName = "CALIB RESULT";
  bool operator==(const CalibResult&) const = default;
};
struct CalibAbort {
  static constexpr std::string_view kName = "CALIB ABORT";
  bool operator==(const CalibAbort&) const = default;
};
struct Runs {
  static constexpr std::string_view kName = "RUNS";
  int from = 0;  // the page from this run on (0: the oldest); a reply lists what fits and where to go on
  bool operator==(const Runs&) const = default;
};
// The token of daemon.token, once per connection before its first control command.
struct Auth {
  static constexpr std::string_view kName = "AUTH";
  std::string token;
  bool operator==(const Auth&) const = default;
};
struct Help {
  static constexpr std::string_view kName = "HELP";
  bool operator==(const Help&) const = default;
};
struct Quit {
  static constexpr std::string_view kName = "QUIT";
  bool operator==(const Quit&) const = default;
};

using Request = std::variant<Ping, Status, Laser, Pose, Teach, Taught, Capture, CalibStart, CalibSolve,
                             CalibResult, CalibAbort, SensorStart, SensorResult, VerifyStart, VerifyResult,
                             RobotStart, RobotResult, Runs, Auth, Help, Quit>;

// The first words of the commands, in the order HELP lists them (`commands=PING,STATUS,...`).
inline constexpr std::array<std::string_view, 15> kCommandNames = {
    "PING",   "STATUS", "LASER", "POSE", "TEACH", "TAUGHT", "CAPTURE", "CALIB",
    "SENSOR", "VERIFY", "ROBOT", "RUNS", "AUTH",  "HELP",   "QUIT"};

// One request line without its LF (a trailing CR is stripped here too). Checks everything that does not
// depend on the daemon's state: syntax, arity, keywords, parameter names, duplicates, ranges, ids.
// Errors: too_long, bad_request (the message names the parameter and what was expected), not_found
// (unknown command). A blank line is bad_request; LineSplitter never hands one out.
std::expected<Request, ProtoError> parse_request(std::string_view line);

// A request of `command` (a kName: "CALIB START") with key=value parameters that came apart from a line
// (the HTTP API's JSON members): the same checks and messages as parse_request. A command that is no
// kName is the caller's mistake (asserted).
struct Parameter {
  std::string key;
  std::string value;
};
std::expected<Request, ProtoError> make_request(std::string_view command,
                                                std::span<const Parameter> parameters);

std::string_view name(const Request& request);  // Request::kName: "CALIB START"
// The control commands (LASER, TEACH, CAPTURE, CALIB START, CALIB SOLVE, SENSOR START, VERIFY START,
// ROBOT START), which get ERR 409 while a run is running or solving; all others are answered in every state.
bool refused_while_busy(const Request& request);
// The commands that move the robot, switch the laser, start, abort or write: the control commands above and
// CALIB ABORT. Only clients in daemon.control_allow (and after AUTH, with daemon.token) may send them.
bool is_control(const Request& request);

// A run or capture id: 1..64 of [A-Za-z0-9_.-], not starting with '.' or '-'. Ids become file and
// directory names, so this excludes "..", hidden files and names a shell tool takes for options.
bool valid_id(std::string_view id);

// ---- Replies

// One item of an OK reply: `key=value`, or a bare word (`pong`, `bye`) when value is absent.
struct Field {
  std::string key;
  std::optional<std::string> value;
  bool operator==(const Field&) const = default;
};

// The items of an OK reply, in order. Keys and words are [A-Za-z0-9_]-style words chosen by the daemon
// (asserted); values are any text: format_ok quotes them as needed and replaces what is not printable.
class Fields {
 public:
  Fields& word(std::string_view word);
  Fields& add(std::string_view key, std::string_view value);
  Fields& add(std::string_view key, std::int64_t value);

  std::optional<std::string_view> get(std::string_view key) const;  // the first key=value with this key
  bool has_word(std::string_view word) const;
  const std::vector<Field>& items() const { return items_; }
  bool operator==(const Fields&) const = default;

 private:
  std::vector<Field> items_;
};

std::string format_ok(const Fields& fields);                  // "OK pong version=0.1.0"
std::string format_err(Code code, std::string_view message);  // "ERR 404 unknown command ..."; one line

// Numbers for reply values: fixed decimals, '.' as separator, never "-0.000"; NaN (not measured) as "nan".
inline constexpr int kPoseDecimals = 3;  // pose=, tool=, point=, miss_mm= (mm, deg)
inline constexpr int kFitDecimals = 4;   // K=, rms=, std_t=, std_r= (mm, deg)
std::string format_number(double value, int decimals);
std::string format_numbers(std::span<const double> values, int decimals);  // "1.000,-2.500,330.125"

// A reply as the daemon's service gives it and a client reads it: every interface (the line protocol,
// Modbus) formats its own from this, none parses another's text.
struct Reply {
  bool ok = false;
  Fields fields;               // OK only
  Code code = Code::internal;  // ERR only
  std::string message;         // ERR only

  std::optional<std::string_view> get(std::string_view key) const { return fields.get(key); }
};
Reply ok_reply(Fields fields);
Reply err_reply(Code code, std::string message);
// The reply's line without its terminator, at most kMaxReplyBody: an ERR's message is shortened (ending
// "..."); an OK that does not fit is the daemon's mistake and becomes ERR 500.
std::string format_reply(const Reply& reply);
// An OK whose `key` holds free text (STATUS error=): that value shortened until the line fits.
void shorten_to_fit(Fields& fields, std::string_view key);

// One reply line (a trailing CR is stripped). Fails on anything that is not `OK[ items]` or
// `ERR <3 digits> [message]`.
Result<Reply> parse_reply(std::string_view line);

// ---- Framing

// How a request line ends (daemon.line_end): a Rockwell socket ends lines with CR only, most clients with
// LF or CR LF. NUL ends a line in every mode: a Siemens TSEND of fixed length pads the request with NULs.
// CR LF is one ending in every mode.
enum class LineEnd {
  lf,   // LF (or CR LF); a CR alone stays in the line, for the parser to refuse
  cr,   // CR (or CR LF); an LF alone stays in the line
  any,  // LF, CR LF, CR (the default)
};
std::optional<LineEnd> parse_line_end(std::string_view text);  // "lf", "cr", "any"

// How requests are framed on the stream (daemon.framing). A Siemens TSEND of a STRING variable sends the
// variable as it is stored: a byte of its maximum length, a byte of its actual length, then the maximum
// length of characters, of which the first `actual` are the request (the rest is whatever the variable
// held before). The PLC must send the whole variable (TSEND LEN = 0, or the maximum length + 2).
enum class Framing {
  lines,      // lines ended as LineEnd says (the default)
  s7_string,  // one request per S7 STRING, as above; line ends and NULs in it end the request early
};
std::optional<Framing> parse_framing(std::string_view text);  // "lines", "s7_string"

// Cuts a TCP byte stream into request lines, ended as `end` says (and by NUL). Blank lines (empty, or only
// spaces and tabs), and so a run of NULs, are dropped: they get no reply. A line longer than kMaxLineBytes
// gives one too_long error as soon as it is known to be too long, and its bytes are discarded up to the
// next line end, so at most kMaxLineBytes + 1 bytes are ever held. Bytes after the last line end wait for
// the next feed (pending()); they are lost if the connection ends.
class LineSplitter {
 public:
  using Line = std::expected<std::string, ProtoError>;

  explicit LineSplitter(LineEnd end = LineEnd::any, Framing framing = Framing::lines)
      : end_(end), framing_(framing) {}
  std::vector<Line> feed(std::string_view bytes);
  // Bytes of a request not yet complete are held: the server gives such a request a deadline.
  bool pending() const;

 private:
  bool ends_line(char c) const;
  void append(char c, std::vector<Line>& out);
  void finish(std::vector<Line>& out);
  void feed_s7(char c, std::vector<Line>& out);

  LineEnd end_;
  Framing framing_;
  std::string partial_;
  bool discarding_ = false;  // inside an overlong line, until its end
  bool held_cr_ = false;     // lf mode: a CR that is part of the ending if an LF follows
  bool after_cr_ = false;    // the last byte was a CR that ended a line: an LF now is part of that ending
  // s7_string: the header bytes read of the string in hand, and how many of its stored bytes are to come.
  std::string s7_header_;
  int s7_left_ = 0;  // stored bytes still to come
  int s7_take_ = 0;  // of them, the request's
};

// A request may start with a tag, `#` and 1 to 9 digits, then a space: its reply starts with the same tag
// (`#7 OK pong ...`), so a PLC that gave up on a slow reply can match the next one.
struct Tagged {
  std::optional<std::string> tag;  // "#7", when the line had one
  std::string_view request;        // the rest, without the tag and the spaces after it
};
std::expected<Tagged, ProtoError> split_tag(std::string_view line);

// Reply lines are at most kMaxReplyBytes, CR LF and tag included (a PLC STRING holds 254 characters);
// kMaxReplyBody leaves room for the longest tag ("#123456789 ").
inline constexpr std::size_t kMaxReplyBytes = 254;
inline constexpr std::size_t kMaxReplyBody = kMaxReplyBytes - kReplyTerminator.size() - 11;
// Text shortened to at most max_bytes, ending "..." when it was cut.
std::string shorten(std::string_view text, std::size_t max_bytes);

}  // namespace handeye::proto
