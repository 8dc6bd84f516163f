// The PLC line protocol: every command and its case variants, every documented error with its code and the
// field its message names, reply formatting and parsing round trips, and the line splitter on hostile
// streams (byte-at-a-time, CRLF split across reads, overlong lines, binary garbage); the code each kind of
// error gets.

#include <gtest/gtest.h>

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <random>
#include <set>

#include "daemon/codes.hpp"
#include "proto/modbus_map.hpp"
#include "proto/protocol.hpp"

namespace handeye::proto {
namespace {

Request parsed(std::string_view line) {
  auto r = parse_request(line);
  EXPECT_TRUE(r) << "\"" << line << "\": " << (r ? "" : r.error().message);
  return r ? *r : Request{};
}

ProtoError refused(std::string_view line) {
  auto r = parse_request(line);
  EXPECT_FALSE(r) << "\"" << line << "\" parsed as " << (r ? name(*r) : "");
  return r ? ProtoError{Code::internal, "parsed"} : r.error();
}

Reply reply(std::string_view line) {
  auto r = parse_reply(line);
  EXPECT_TRUE(r) << "\"" << line << "\": " << (r ? "" : r.error().message);
  return r ? *r : Reply{};
}

TEST(ParseRequest, EveryCommandInAnyCase) {
  const std::vector<std::pair<std::string_view, Request>> cases = {
      {"PING", Ping{}},
      {"ping", Ping{}},
      {"PiNg", Ping{}},
      {" \tping \t ", Ping{}},
      {"PING\r", Ping{}},
      {"STATUS", Status{}},
      {"status", Status{}},
      {"LASER ON", Laser{.on = true}},
      {"laser on", Laser{.on = true}},
      {"Laser\tOff", Laser{.on = false}},
      {"POSE", Pose{}},
      {"pose", Pose{}},
      {"CAPTURE", Capture{.id = std::nullopt}},
      {"capture id=cap-01.b_X", Capture{.id = "cap-01.b_X"}},
      {"CAPTURE ID=Left7", Capture{.id = "Left7"}},
      {"CAPTURE id=\"q1\"", Capture{.id = "q1"}},
      {"CALIB START", CalibStart{.poses = std::nullopt, .resume = std::nullopt, .target = std::nullopt}},
      {"calib start poses=18", CalibStart{.poses = 18, .resume = std::nullopt, .target = std::nullopt}},
      {"Calib Start POSES=6", CalibStart{.poses = 6, .resume = std::nullopt, .target = std::nullopt}},
      {"CALIB START poses=500", CalibStart{.poses = 500, .resume = std::nullopt, .target = std::nullopt}},
      {"CALIB  START   Resume=Run-20250301_0907",
       CalibStart{.poses = std::nullopt, .resume = "Run-20250301_0907", .target = std::nullopt}},
      {"CALIB START target=Sphere poses=12",
       CalibStart{.poses = 12, .resume = std::nullopt, .target = "sphere"}},
      {"CALIB SOLVE", CalibSolve{}},
      {"calib solve", CalibSolve{}},
      {"CALIB RESULT", CalibResult{}},
      {"cAlIb ReSuLt", CalibResult{}},
      {"CALIB ABORT", CalibAbort{}},
      {"calib abort", CalibAbort{}},
      {"SENSOR START", SensorStart{.poses = std::nullopt, .resume = std::nullopt}},
      {"sensor start poses=24", SensorStart{.poses = 24, .resume = std::nullopt}},
      {"Sensor Start resume=s-1", SensorStart{.poses = std::nullopt, .resume = "s-1"}},
      {"SENSOR RESULT", SensorResult{}},
      {"VERIFY START", VerifyStart{.poses = std::nullopt, .resume = std::nullopt, .target = std::nullopt}},
      {"verify start poses=16 target=Circle",
       VerifyStart{.poses = 16, .resume = std::nullopt, .target = "circle"}},
      {"VERIFY START target=sphere resume=v1",
       VerifyStart{.poses = std::nullopt, .resume = "v1", .target = "sphere"}},
      {"VERIFY RESULT", VerifyResult{}},
      {"ROBOT START", RobotStart{.poses = std::nullopt, .resume = std::nullopt, .from = std::nullopt}},
      {"robot start poses=40", RobotStart{.poses = 40, .resume = std::nullopt, .from = std::nullopt}},
      {"ROBOT START from=20261220-021626",
       RobotStart{.poses = std::nullopt, .resume = std::nullopt, .from = "20261220-021626"}},
      {"ROBOT RESULT", RobotResult{}},
      {"TEACH target=circle", Teach{.target = "circle"}},
      {"teach TARGET=Chessboard_2", Teach{.target = "chessboard_2"}},
      {"TAUGHT", Taught{.target = std::nullopt}},
      {"taught target=SAWTOOTH", Taught{.target = "sawtooth"}},
      {"RUNS", Runs{}},
      {"runs", Runs{}},
      {"HELP", Help{}},
      {"help", Help{}},
      {"QUIT", Quit{}},
      {"quit", Quit{}},
  };
  for (const auto& [line, expected] : cases) EXPECT_EQ(parsed(line), expected) << line;
}

TEST(ParseRequest, NamesAndTheCommandsRefusedWhileBusy) {
  EXPECT_EQ(name(parsed("calib start")), "CALIB START");
  EXPECT_EQ(name(parsed("laser off")), "LASER");
  for (const std::string_view line : {"LASER ON", "TEACH target=sphere", "CAPTURE", "CALIB START",
                                      "CALIB SOLVE", "SENSOR START", "ROBOT START"}) {
    EXPECT_TRUE(refused_while_busy(parsed(line))) << line;
    EXPECT_TRUE(is_control(parsed(line))) << line;
  }
  for (const std::string_view line :
       {"PING", "STATUS", "POSE", "TAUGHT", "TAUGHT target=circle", "CALIB RESULT", "CALIB ABORT",
        "SENSOR RESULT", "ROBOT RESULT", "RUNS", "HELP", "QUIT"})
    EXPECT_FALSE(refused_while_busy(parsed(line))) << line;
  EXPECT_FALSE(is_control(parsed("TAUGHT")));
}

TEST(ParseRequest, EveryNameHelpListsIsACommand) {
  for (const std::string_view command : kCommandNames) {
    auto r = parse_request(command);
    // LASER and CALIB need a word after them; what matters is that they are not unknown.
    if (!r) {
      EXPECT_EQ(r.error().code, Code::bad_request) << command << ": " << r.error().message;
    }
  }
}

TEST(ParseRequest, UnknownCommandsAreNotFound) {
  EXPECT_EQ(refused("FOO").code, Code::not_found);
  EXPECT_EQ(refused("FOO").message, "unknown command \"FOO\" (try HELP)");
  EXPECT_EQ(refused("calib frobnicate x=1").message, "unknown command \"calib frobnicate\" (try HELP)");
  EXPECT_EQ(refused("CALIB FROB").code, Code::not_found);
  EXPECT_EQ(refused("SENSOR SOLVE").message, "unknown command \"SENSOR SOLVE\" (try HELP)");
}

void expect_bad(std::string_view line, std::string_view in_message) {
  const ProtoError e = refused(line);
  EXPECT_EQ(e.code, Code::bad_request) << line;
  EXPECT_NE(e.message.find(in_message), std::string::npos) << line << " -> " << e.message;
}

TEST(ParseRequest, ArityAndKeywords) {
  expect_bad("CALIB", "CALIB: expected START, SOLVE, RESULT or ABORT");
  expect_bad("CALIB poses=18", "got \"poses=18\"");
  expect_bad("SENSOR", "SENSOR: expected START or RESULT");
  expect_bad("SENSOR RESULT now", "SENSOR RESULT: takes no parameters");
  expect_bad("SENSOR START poses=18 resume=r1", "resume: cannot be combined with poses");
  expect_bad("SENSOR START poses=5", "poses: expected an integer 6..500");
  expect_bad("VERIFY START target=cube", "target: expected circle, sphere, sawtooth, got \"cube\"");
  expect_bad("CALIB START target=sawtooth", "target: expected circle, sphere, got \"sawtooth\"");
  expect_bad("VERIFY START poses=16 resume=v1", "resume: cannot be combined with poses");
  expect_bad("VERIFY START foo=1", "VERIFY START: unknown parameter \"foo\" (known: poses, resume, target)");
  expect_bad("ROBOT", "ROBOT: expected START or RESULT");
  expect_bad("ROBOT START from=s1 poses=20", "from: cannot be combined with poses or resume");
  expect_bad("ROBOT START from=../etc", "from: ");
  expect_bad("ROBOT START target=circle",
             "ROBOT START: unknown parameter \"target\" (known: poses, resume, from)");
  expect_bad("TEACH", "TEACH: expected target=circle|sphere|sawtooth|chessboard|chessboard_2");
  expect_bad("TEACH target=cube",
             "target: expected circle, sphere, sawtooth, chessboard, chessboard_2, got \"cube\"");
  expect_bad("TEACH circle", "TEACH: unexpected \"circle\" (parameters are key=value; known: target)");
  expect_bad("TEACH target=circle target=sphere", "target: given twice");
  expect_bad("TEACH target=circle pose=1", "TEACH: unknown parameter \"pose\" (known: target)");
  expect_bad("TAUGHT target=chessboard_3",
             "target: expected circle, sphere, sawtooth, chessboard, chessboard_2");
  expect_bad("LASER", "LASER: expected ON or OFF");
  expect_bad("LASER BLINK", "LASER: expected ON or OFF, got \"BLINK\"");
  expect_bad("LASER on=1", "got \"on=1\"");
  expect_bad("LASER ON OFF", "unexpected \"OFF\"");
  expect_bad("PING now", "PING: takes no parameters, got \"now\"");
  expect_bad("STATUS verbose=1", "STATUS: takes no parameters, got \"verbose=1\"");
  expect_bad("CALIB SOLVE x", "CALIB SOLVE: takes no parameters");
  expect_bad("QUIT please", "QUIT: takes no parameters");
  expect_bad("poses=18", "expected a command first, got \"poses=18\"");
}

TEST(ParseRequest, Parameters) {
  EXPECT_EQ(refused("CALIB START poses=abc").message, "poses: expected an integer 6..500, got \"abc\"");
  for (const std::string_view bad :
       {"5", "501", "-18", "+18", "18.0", "1e2", "0x12", "", "\"\"", "18a", "99999999999999999999"})
    expect_bad(fmt::format("CALIB START poses={}", bad), "poses: expected an integer 6..500");
  expect_bad("CALIB START foo=1", "CALIB START: unknown parameter \"foo\" (known: poses, resume, target)");
  expect_bad("CAPTURE name=x", "CAPTURE: unknown parameter \"name\" (known: id)");
  expect_bad("CALIB START 18", "CALIB START: unexpected \"18\" (parameters are key=value");
  expect_bad("CALIB START poses=18 POSES=20", "poses: given twice");
  expect_bad("CAPTURE id=a id=b", "id: given twice");
  expect_bad("CALIB START poses=18 resume=r1", "resume: cannot be combined with poses");
}

TEST(ParseRequest, IdsAreSafeFileNames) {
  EXPECT_EQ(parsed("CAPTURE id=" + std::string(64, 'a')), Request(Capture{.id = std::string(64, 'a')}));
  for (const std::string_view bad :
       {"a/b", "..", ".hidden", "-rf", "\"\"", "\"a b\"", "a:b", "\"a\\\\b\"", "a*"})
    expect_bad(fmt::format("CAPTURE id={}", bad), "id: expected 1..64 characters");
  expect_bad("CAPTURE id=" + std::string(65, 'a'), "id: expected 1..64 characters");
  expect_bad("CALIB START resume=../etc", "resume: expected 1..64 characters");
  EXPECT_TRUE(valid_id("0_a.B-9"));
  EXPECT_FALSE(valid_id(""));
  EXPECT_FALSE(valid_id("a\\b"));
}

TEST(ParseRequest, Syntax) {
  expect_bad("CAPTURE id=\"abc", "unterminated quote at column 12");
  expect_bad("CAPTURE id=\"a\\nb\"", "bad escape");
  expect_bad("CAPTURE id=a\"b", "unexpected '\"' at column 13");
  expect_bad("CAPTURE id=a=b", "unexpected '='");
  expect_bad("CAPTURE id=\"a\"b", "unexpected 'b'");
  expect_bad("CAPTURE \"id\"", "unexpected '\"' at column 9");
  expect_bad("CAPTURE =x", "'=' without a key");
  expect_bad("PING \\", "unexpected '\\'");
  // Quoted values may hold what the syntax needs; validation then judges the value.
  expect_bad("CAPTURE id=\"a \\\"b\\\" c\"", "got \"a \"b\" c\"");
}

TEST(ParseRequest, BlankAndNonPrintable) {
  expect_bad("", "empty request");
  expect_bad(" \t ", "empty request");
  expect_bad("PING\x01", "byte 0x01 at column 5 is not printable ASCII");
  expect_bad(std::string_view("PI\0NG", 5), "byte 0x00 at column 3");
  expect_bad("PING \xc3\xa9", "byte 0xc3 at column 6");
  expect_bad("PING\x7f", "byte 0x7f");
  expect_bad("PING\r\r", "byte 0x0d at column 5");  // only one CR is a terminator's
  expect_bad("PING\n", "byte 0x0a");
}

TEST(ParseRequest, LineLimit) {
  const std::string at_limit = "PING" + std::string(kMaxLineBytes - 4, ' ');
  EXPECT_EQ(parsed(at_limit), Request(Ping{}));
  EXPECT_EQ(parsed(at_limit + "\r"), Request(Ping{}));
  const ProtoError e = refused(at_limit + " ");
  EXPECT_EQ(e.code, Code::too_long);
  EXPECT_EQ(e.message, "line too long: 1025 bytes, at most 1024");
}

TEST(FormatOk, WordsFieldsAndQuoting) {
  EXPECT_EQ(format_ok(Fields()), "OK");
  EXPECT_EQ(format_ok(Fields().word("pong").add("version", "0.1.0")), "OK pong version=0.1.0");
  EXPECT_EQ(format_ok(Fields().add("captures", 12).add("delta", -3)), "OK captures=12 delta=-3");
  EXPECT_EQ(format_ok(Fields().add("error", "robot \"e-stop\" at C:\\x")),
            "OK error=\"robot \\\"e-stop\\\" at C:\\\\x\"");
  EXPECT_EQ(format_ok(Fields().add("a", "").add("b", "x=y").add("c", "\t").add("d", "-")),
            "OK a=\"\" b=\"x=y\" c=\"\t\" d=-");
  EXPECT_EQ(format_ok(Fields().add("error", "line1\nline2\r\xc2\xb0")), "OK error=\"line1 line2 ??\"");
}

TEST(FormatErr, OneLineWithCode) {
  EXPECT_EQ(format_err(Code::bad_request, "poses: expected an integer 6..500, got \"abc\""),
            "ERR 400 poses: expected an integer 6..500, got \"abc\"");
  EXPECT_EQ(format_err(Code::busy, "a\nb\r\nc"), "ERR 409 a b  c");
  EXPECT_EQ(format_err(Code::unavailable, ""), "ERR 503 device unavailable");
  EXPECT_EQ(format_err(Code::timeout, "laser \x01"), "ERR 504 laser ?");
}

TEST(Codes, NumbersAndNames) {
  const std::vector<std::pair<Code, int>> codes = {
      {Code::bad_request, 400}, {Code::not_found, 404}, {Code::busy, 409},        {Code::too_long, 413},
      {Code::rejected, 422},    {Code::internal, 500},  {Code::unavailable, 503}, {Code::timeout, 504}};
  std::set<std::string_view> names;
  for (const auto& [code, number] : codes) {
    EXPECT_EQ(static_cast<int>(code), number);
    EXPECT_NE(to_string(code), "error");
    names.insert(to_string(code));
  }
  EXPECT_EQ(names.size(), codes.size());
  EXPECT_EQ(to_string(static_cast<Code>(429)), "error");
}

// PROTOCOL.md's error table: 422 a capture or solve the data cannot support, 503 a device unavailable
// (also one that refuses: e-stop, not ready), 504 a device timeout, 409 the state forbids it, 404 no such
// run, 500 the daemon's own failure (its files).
TEST(Codes, EachErrorKindHasOneCode) {
  const std::vector<std::pair<ErrorKind, Code>> table = {
      {ErrorKind::invalid, Code::rejected},   {ErrorKind::io, Code::internal},
      {ErrorKind::timeout, Code::timeout},    {ErrorKind::unavailable, Code::unavailable},
      {ErrorKind::device, Code::unavailable}, {ErrorKind::refused, Code::busy},
      {ErrorKind::not_found, Code::not_found}};
  std::set<std::string_view> kinds;
  for (const auto& [kind, code] : table) {
    EXPECT_EQ(protocol_code(kind), code) << to_string(kind);
    kinds.insert(to_string(kind));
  }
  EXPECT_EQ(kinds.size(), table.size());                                   // each kind once
  EXPECT_EQ(kinds.size(), static_cast<size_t>(ErrorKind::not_found) + 1);  // and every kind
}

TEST(RoundTrip, FormattedFieldsParseBackEqual) {
  const Fields fields = Fields()
                            .word("pong")
                            .add("state", "running")
                            .add("progress", "3/18")
                            .add("error", "robot said \"E-STOP\" at C:\\spel\\main.prg")
                            .add("empty", "")
                            .add("spaces", "  a  b  ")
                            .add("eq", "k=v")
                            .add("tab", "a\tb")
                            .add("backslash", "\\")
                            .add("quote", "\"")
                            .add("K", "0.0512")
                            .word("bye");
  const Reply r = reply(format_ok(fields));
  EXPECT_TRUE(r.ok);
  EXPECT_EQ(r.fields, fields);
  EXPECT_EQ(r.get("error"), "robot said \"E-STOP\" at C:\\spel\\main.prg");
  EXPECT_EQ(r.get("K"), "0.0512");
  EXPECT_EQ(r.get("k"), std::nullopt);  // reply keys are case-sensitive
  EXPECT_EQ(r.get("pong"), std::nullopt);
  EXPECT_TRUE(r.fields.has_word("pong"));
  EXPECT_FALSE(r.fields.has_word("state"));
}

// Parameters that came apart from a line (the HTTP API's JSON members) get the line's checks and messages.
TEST(MakeRequest, ChecksParametersAsTheLineDoes) {
  const std::vector<Parameter> sphere = {{"target", "Sphere"}, {"poses", "12"}};
  const auto start = make_request("CALIB START", sphere);
  ASSERT_TRUE(start);
  EXPECT_EQ(*start, *parse_request("CALIB START target=Sphere poses=12"));
  for (const auto& [command, key, value] :
       {std::tuple{"SENSOR START", "poses", "3"}, std::tuple{"SENSOR START", "target", "circle"},
        std::tuple{"VERIFY START", "target", "cube"}, std::tuple{"CALIB ABORT", "now", "1"},
        std::tuple{"ROBOT START", "from", "../x"}}) {
    const std::vector<Parameter> given = {{key, value}};
    const auto made = make_request(command, given);
    ASSERT_FALSE(made) << command << " " << key;
    const auto line = parse_request(fmt::format("{} {}={}", command, key, value));
    EXPECT_EQ(made.error().code, line.error().code);
    EXPECT_EQ(made.error().message, line.error().message);
  }
  // No tokenizing: a value with a space is one value, and refused as the parameter's value.
  const std::vector<Parameter> spaced = {{"resume", "20250101-000000 poses=6"}};
  const auto resumed = make_request("CALIB START", spaced);
  ASSERT_FALSE(resumed);
  EXPECT_TRUE(resumed.error().message.starts_with("resume: expected 1..64 characters"))
      << resumed.error().message;
  EXPECT_EQ(*make_request("CALIB ABORT", {}), Request(CalibAbort{}));
}

TEST(RoundTrip, EveryPrintableCharacterInAValue) {
  for (char c = ' '; c <= '~'; ++c)
    for (const std::string& value : {std::string(1, c), "x" + std::string(1, c) + "y", std::string(2, c)}) {
      const Fields fields = Fields().add("v", value);
      EXPECT_EQ(reply(format_ok(fields)).fields, fields) << format_ok(fields);
    }
}

TEST(RoundTrip, ErrReplies) {
  const Reply r = reply(format_err(Code::not_found, "unknown command \"FOO\" (try HELP)") + "\r");
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.code, Code::not_found);
  EXPECT_EQ(r.message, "unknown command \"FOO\" (try HELP)");
  EXPECT_TRUE(r.fields.items().empty());
  const Reply bare = reply("ERR 429");
  EXPECT_EQ(static_cast<int>(bare.code), 429);
  EXPECT_EQ(bare.message, "");
}

TEST(ParseReply, ToleratesSpacingAndCr) {
  const Reply r = reply("OK  a=1\t\tb=\"x y\"  flag \r");
  EXPECT_EQ(r.fields, Fields().add("a", "1").add("b", "x y").word("flag"));
  EXPECT_EQ(reply("ERR   422   capture rejected: no stripe").message, "capture rejected: no stripe");
}

TEST(ParseReply, Malformed) {
  for (const std::string_view bad : {"", "ok", "OKAY", "HELLO world", "ERR", "ERR abc x", "ERR 40 x",
                                     "ERR 4000 x", "OK a=\"b", "OK a=b=c", "OK \x01", "OK a=\xff"}) {
    auto r = parse_reply(bad);
    EXPECT_FALSE(r) << "\"" << bad << "\"";
    if (!r) {
      EXPECT_TRUE(r.error().message.starts_with("malformed reply")) << r.error().message;
    }
  }
}

TEST(FormatNumber, FixedDecimals) {
  EXPECT_EQ(format_number(0.05123, kFitDecimals), "0.0512");
  EXPECT_EQ(format_number(329.99951, kPoseDecimals), "330.000");
  EXPECT_EQ(format_number(-1.5, kPoseDecimals), "-1.500");
  EXPECT_EQ(format_number(-0.0004, kPoseDecimals), "0.000");
  EXPECT_EQ(format_number(-0.0, kFitDecimals), "0.0000");
  EXPECT_EQ(format_number(-0.0005, kPoseDecimals), "-0.001");
  EXPECT_EQ(format_number(std::nan(""), kFitDecimals), "nan");
  const std::array<double, 6> tool = {0.412, -1.2, 330.0625, 0.0, -89.99999, 180.0};
  EXPECT_EQ(format_numbers(tool, kPoseDecimals), "0.412,-1.200,330.062,0.000,-90.000,180.000");
  EXPECT_EQ(format_numbers({}, kPoseDecimals), "");
}

// The lines of a feed, with "413" standing for each too-long event.
std::vector<std::string> lines_of(LineSplitter& splitter, std::string_view bytes) {
  std::vector<std::string> out;
  for (auto& line : splitter.feed(bytes)) {
    if (line) {
      out.push_back(std::move(*line));
    } else {
      EXPECT_EQ(line.error().code, Code::too_long);
      out.push_back("413");
    }
  }
  return out;
}

std::vector<std::string> byte_at_a_time(std::string_view bytes, LineEnd end = LineEnd::lf) {
  LineSplitter splitter(end);
  std::vector<std::string> out;
  for (const char c : bytes)
    for (auto& line : lines_of(splitter, std::string_view(&c, 1))) out.push_back(std::move(line));
  return out;
}

using Lines = std::vector<std::string>;

// ---- daemon.line_end = "lf": LF or CR LF; a CR alone stays in the line.

TEST(LineSplitter, LfCrlfAndSeveralLinesInOneFeed) {
  LineSplitter s(LineEnd::lf);
  EXPECT_EQ(lines_of(s, "PING\nSTATUS\r\nCALIB START poses=18\n"),
            (Lines{"PING", "STATUS", "CALIB START poses=18"}));
  EXPECT_EQ(lines_of(s, "a\rb\n"), (Lines{"a\rb"}));  // CR inside a line is the parser's to refuse
  EXPECT_EQ(byte_at_a_time("PING\r\nPOSE\nRUNS\r\n"), (Lines{"PING", "POSE", "RUNS"}));
}

TEST(LineSplitter, KeepsThePartialLineAndCrlfSplitAcrossFeeds) {
  LineSplitter s(LineEnd::lf);
  EXPECT_EQ(lines_of(s, "PI"), Lines{});
  EXPECT_EQ(lines_of(s, "NG\r"), Lines{});
  EXPECT_EQ(lines_of(s, "\nSTA"), Lines{"PING"});
  EXPECT_EQ(lines_of(s, "TUS\r\nPOSE"), Lines{"STATUS"});
  EXPECT_EQ(lines_of(s, "\n"), Lines{"POSE"});
  EXPECT_EQ(lines_of(s, "CR\ralone"), Lines{});  // CR alone ends nothing
  EXPECT_EQ(lines_of(s, "\n"), Lines{"CR\ralone"});
}

TEST(LineSplitter, BlankLinesGetNoReply) {
  LineSplitter s(LineEnd::lf);
  EXPECT_EQ(lines_of(s, "\n\r\n \t \r\n\t\nPING\n\n"), Lines{"PING"});
}

TEST(LineSplitter, LimitIsExact) {
  const std::string max(kMaxLineBytes, 'x');
  LineSplitter s(LineEnd::lf);
  EXPECT_EQ(lines_of(s, max + "\n"), Lines{max});
  EXPECT_EQ(lines_of(s, max + "\r\n"), Lines{max});
  EXPECT_EQ(lines_of(s, max + "y\n"), Lines{"413"});
  EXPECT_EQ(lines_of(s, max + "\ry\n"), Lines{"413"});
  EXPECT_EQ(byte_at_a_time(max + "\r\n" + max + "y\r\nPING\r\n"), (Lines{max, "413", "PING"}));
}

TEST(LineSplitter, OverlongLineGivesOneEventThenTheNextLine) {
  const std::string stream = std::string(2000, 'A') + "\nPING\n";
  LineSplitter s(LineEnd::lf);
  EXPECT_EQ(lines_of(s, stream), (Lines{"413", "PING"}));
  EXPECT_EQ(byte_at_a_time(stream), (Lines{"413", "PING"}));
}

TEST(LineSplitter, OverlongLineIsReportedBeforeItsEnd) {
  // A peer that never sends LF still gets its answer, and its bytes are not kept.
  LineSplitter s(LineEnd::lf);
  EXPECT_EQ(lines_of(s, std::string(kMaxLineBytes + 1, 'A')), Lines{"413"});
  for (int i = 0; i < 1000; ++i) EXPECT_EQ(lines_of(s, std::string(1000, 'B')), Lines{});
  EXPECT_EQ(lines_of(s, "still the same line\nPING\n"), Lines{"PING"});
  // Byte kMaxLineBytes + 1 may be the CR of a CRLF: the byte after it decides.
  EXPECT_EQ(lines_of(s, std::string(kMaxLineBytes, 'A') + "\r"), Lines{});
  EXPECT_EQ(lines_of(s, "A"), Lines{"413"});
  EXPECT_EQ(lines_of(s, "\n" + std::string(kMaxLineBytes, 'C') + "\r"), Lines{});
  EXPECT_EQ(lines_of(s, "\n"), Lines{std::string(kMaxLineBytes, 'C')});
}

TEST(LineSplitter, BinaryGarbageBecomesBadRequestsNotCrashes) {
  LineSplitter s(LineEnd::lf);
  const std::string garbage("\x01\xff\x1b[2J\xfe\x80", 8);
  const Lines lines = lines_of(s, garbage + "\r\n");
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], garbage);
  const ProtoError e = refused(lines[0]);
  EXPECT_EQ(e.code, Code::bad_request);
  EXPECT_EQ(e.message, "byte 0x01 at column 1 is not printable ASCII");
}

// ---- NUL, CR only, and "any" (the default): what Siemens and Rockwell PLCs send.

TEST(LineSplitter, NulPaddingOfAFixedLengthSendEndsTheRequest) {
  // A TSEND of 32 bytes: the request, then NULs; twice in a row, with and without an LF.
  const std::string ping = "PING" + std::string(28, '\0');
  const std::string status = "STATUS\n" + std::string(25, '\0');
  for (LineEnd end : {LineEnd::any, LineEnd::lf, LineEnd::cr}) {
    LineSplitter s(end);
    EXPECT_EQ(lines_of(s, ping + ping), (Lines{"PING", "PING"}));
    EXPECT_EQ(lines_of(s, std::string(100, '\0')), Lines{}) << "a run of NULs is no request";
    EXPECT_EQ(byte_at_a_time(ping + "POSE" + std::string(3, '\0'), end), (Lines{"PING", "POSE"}));
  }
  LineSplitter any;
  EXPECT_EQ(lines_of(any, status + ping), (Lines{"STATUS", "PING"}));
}

TEST(LineSplitter, CrOnlyEndsLinesInCrAndAnyModes) {
  for (LineEnd end : {LineEnd::any, LineEnd::cr}) {
    LineSplitter s(end);
    EXPECT_EQ(lines_of(s, "PING\rSTATUS\rPOSE\r\n"), (Lines{"PING", "STATUS", "POSE"}));
    EXPECT_EQ(lines_of(s, "PI"), Lines{});
    EXPECT_EQ(lines_of(s, "NG\r"), Lines{"PING"});
    EXPECT_EQ(lines_of(s, "\nRUNS\r"), Lines{"RUNS"}) << "the LF of a CR LF split across feeds";
    EXPECT_EQ(byte_at_a_time("PING\r\nPOSE\rRUNS\r\n", end), (Lines{"PING", "POSE", "RUNS"}));
  }
  LineSplitter cr(LineEnd::cr);
  EXPECT_EQ(lines_of(cr, "a\nb\r"), Lines{"a\nb"}) << "an LF alone is the parser's to refuse";
  LineSplitter any;
  EXPECT_EQ(lines_of(any, "a\nb\rc\r\nd\n"), (Lines{"a", "b", "c", "d"}));
  EXPECT_EQ(parse_line_end("cr"), LineEnd::cr);
  EXPECT_EQ(parse_line_end("any"), LineEnd::any);
  EXPECT_FALSE(parse_line_end("crlf"));
}

TEST(LineSplitter, LimitHoldsInEveryMode) {
  const std::string max(kMaxLineBytes, 'x');
  for (LineEnd end : {LineEnd::any, LineEnd::cr}) {
    LineSplitter s(end);
    EXPECT_EQ(lines_of(s, max + "\r"), Lines{max});
    EXPECT_EQ(lines_of(s, max + "y\rPING\r"), (Lines{"413", "PING"}));
    EXPECT_EQ(lines_of(s, max + "y" + std::string(4, '\0') + "PING" + std::string(1, '\0')),
              (Lines{"413", "PING"}));
  }
}

// ---- Tags and the reply limit.

TEST(Tags, ATagIsHashAndOneToNineDigitsThenASpace) {
  auto t = split_tag("#7 PING");
  ASSERT_TRUE(t);
  EXPECT_EQ(t->tag, "#7");
  EXPECT_EQ(t->request, "PING");
  t = split_tag("#123456789   CALIB START poses=12");
  ASSERT_TRUE(t);
  EXPECT_EQ(t->tag, "#123456789");
  EXPECT_EQ(t->request, "CALIB START poses=12");
  t = split_tag("PING");
  ASSERT_TRUE(t);
  EXPECT_FALSE(t->tag);
  EXPECT_EQ(t->request, "PING");
  for (const char* bad : {"#", "# PING", "#1234567890 PING", "#7PING", "#x PING", "#-1 PING"})
    EXPECT_EQ(split_tag(bad).error().code, Code::bad_request) << bad;
}

TEST(ReplyLimit, ErrMessagesAreShortenedAndOverlongOksBecomeErr500) {
  EXPECT_EQ(kMaxReplyBody + 11 + 2, kMaxReplyBytes);
  const std::string fits = format_reply(err_reply(Code::unavailable, std::string(kMaxReplyBody - 8, 'm')));
  EXPECT_EQ(fits, "ERR 503 " + std::string(kMaxReplyBody - 8, 'm'));
  const std::string cut = format_reply(err_reply(Code::unavailable, std::string(2000, 'm')));
  EXPECT_EQ(cut.size(), kMaxReplyBody);
  EXPECT_TRUE(cut.starts_with("ERR 503 mmm"));
  EXPECT_TRUE(cut.ends_with("..."));
  const std::string ok = format_reply(ok_reply(Fields().add("runs", std::string(300, 'r'))));
  EXPECT_TRUE(ok.starts_with("ERR 500 internal error"));
  EXPECT_EQ(shorten("abcdef", 5), "ab...");
  EXPECT_EQ(shorten("abc", 5), "abc");
}

// STATUS's error= is free text: it is cut, the other fields stay whole, and quoting is counted.
TEST(ReplyLimit, AFreeTextFieldIsShortenedUntilTheLineFits) {
  Fields f = Fields().add("state", "error").add("error", "a \"b\" " + std::string(400, 'e')).add("run", "r1");
  shorten_to_fit(f, "error");
  const std::string line = format_reply(ok_reply(f));
  EXPECT_EQ(line.size(), kMaxReplyBody) << line;
  EXPECT_TRUE(line.starts_with("OK state=error error=\"a \\\"b\\\" eee")) << line;
  EXPECT_TRUE(line.ends_with("...\" run=r1")) << line;
  Fields short_one = Fields().add("error", "disk full");
  shorten_to_fit(short_one, "error");
  EXPECT_EQ(short_one.get("error"), "disk full");
}

// Property: on a random stream (printable text, CR, LF, tabs, binary, long runs), the lines do not depend
// on how the stream is cut into feeds, and every line is within the limit, has no LF and is not blank.
TEST(LineSplitter, RandomStreamsInRandomFeeds) {
  const unsigned seed = 20250301;
  SCOPED_TRACE(testing::Message() << "seed " << seed);
  std::mt19937 rng(seed);
  for (int round = 0; round < 200; ++round) {
    std::string stream;
    while (stream.size() < 6000) {
      switch (rng() % 6) {
        case 0:
          stream += '\n';
          break;
        case 1:
          stream += "\r\n";
          break;
        case 2:
          stream += '\r';
          break;
        case 3:
          stream += static_cast<char>(rng() % 256);
          break;
        case 4:
          stream.append(rng() % 1100, static_cast<char>('a' + rng() % 26));
          break;
        default:
          stream += "PING \t";
          break;
      }
    }
    const LineEnd end = std::array{LineEnd::lf, LineEnd::cr, LineEnd::any}[round % 3];
    LineSplitter whole(end);
    const Lines expected = lines_of(whole, stream);
    LineSplitter pieces(end);
    Lines got;
    for (size_t pos = 0; pos < stream.size();) {
      const size_t n = std::min<size_t>(1 + rng() % 1500, stream.size() - pos);
      for (auto& line : lines_of(pieces, std::string_view(stream).substr(pos, n))) got.push_back(line);
      pos += n;
    }
    ASSERT_EQ(got, expected) << "round " << round;
    for (const std::string& line : expected) {
      EXPECT_LE(line.size(), kMaxLineBytes);
      if (end != LineEnd::cr) {
        EXPECT_EQ(line.find('\n'), std::string::npos);
      }
      if (end != LineEnd::lf) {
        EXPECT_EQ(line.find('\r'), std::string::npos);
      }
      EXPECT_EQ(line.find('\0'), std::string::npos);
      EXPECT_FALSE(line.find_first_not_of(" \t") == std::string::npos);
    }
  }
}

// ---- The Modbus register map (DESIGN.md section 11), against values worked out by hand.

TEST(ModbusMap, RegistersHoldTheSnapshotAsTheDesignSays) {
  namespace mb = modbus;
  const mb::Registers r =
      mb::encode({.state = mb::State::solving,
                  .progress_done = 18,
                  .progress_total = 18,
                  .error_code = 409,
                  .K_mm = 0.0474,
                  .tool = std::array<double, 6>{15.4467, -30.750, 330.218, 5.572, -1.3614, 180.0},
                  .result_counter = 3});
  EXPECT_EQ(r[0], 0);  // the command register is the PLC's
  EXPECT_EQ(r[1], 2);
  EXPECT_EQ(r[2], 18);
  EXPECT_EQ(r[3], 18);
  EXPECT_EQ(r[4], 409);
  EXPECT_EQ(r[5], 0);  // K = 47 um, high word first
  EXPECT_EQ(r[6], 47);
  EXPECT_EQ(r[7], 0);  // X = 15447 um (15.4467 rounded)
  EXPECT_EQ(r[8], 15447);
  EXPECT_EQ(r[9], 0xFFFF);  // Y = -30750 um: two's complement 0xFFFF87E2
  EXPECT_EQ(r[10], 0x87E2);
  EXPECT_EQ(r[11], 0x0005);  // Z = 330218 um = 0x509EA
  EXPECT_EQ(r[12], 0x09EA);
  EXPECT_EQ(mb::int32_at(r, 13), 5572);  // U, V, W in millidegrees
  EXPECT_EQ(mb::int32_at(r, 15), -1361);
  EXPECT_EQ(mb::int32_at(r, 17), 180000);
  EXPECT_EQ(r[19], 3);
}

TEST(ModbusMap, StatesAndAnUnknownResultAreZeroWhereTheyMustBe) {
  namespace mb = modbus;
  const mb::Registers r = mb::encode({});  // no result yet
  for (int i = 0; i < mb::kRegisterCount; ++i) EXPECT_EQ(r[i], 0) << i;
  mb::Snapshot not_a_number;
  not_a_number.K_mm = std::nan("");
  EXPECT_EQ(mb::int32_at(mb::encode(not_a_number), mb::kK), 0);
}

TEST(ModbusMap, CommandsAreTheLineProtocolsRequests) {
  namespace mb = modbus;
  EXPECT_EQ(mb::command_request(0, 0).value(), std::nullopt);
  EXPECT_EQ(mb::command_request(1, 0).value(), Request{CalibStart{}});
  EXPECT_EQ(mb::command_request(2, 0).value(), Request{CalibAbort{}});
  EXPECT_EQ(mb::command_request(5, 0).value(), Request{Laser{true}});
  EXPECT_EQ(mb::command_request(6, 0).value(), Request{Laser{false}});
  EXPECT_EQ(mb::command_request(4, 0).value(), Request{SensorStart{}});
  EXPECT_EQ(mb::command_request(7, 0).value(), Request{RobotStart{}});
  EXPECT_EQ(mb::command_request(9, 0).error().code, Code::bad_request);  // CHECK START: not yet
  EXPECT_EQ(mb::command_request(0xFFFF, 0).error().code, Code::bad_request);
  // Register 21 is the target of commands 3 and 8; the others ignore it.
  EXPECT_EQ(mb::command_request(1, 4).value(), Request{CalibStart{}});
  EXPECT_EQ(mb::command_request(5, 99).value(), Request{Laser{true}});
}

// A PLC that never writes register 21 gets what command 3 always did: VERIFY START on the circle.
TEST(ModbusMap, RegisterTwentyOneIsTheTargetOfVerifyStartAndTeach) {
  namespace mb = modbus;
  const auto verify = [](std::string t) {
    return Request{VerifyStart{.poses = std::nullopt, .resume = std::nullopt, .target = std::move(t)}};
  };
  EXPECT_EQ(mb::command_request(3, 0).value(), verify("circle"));
  EXPECT_EQ(mb::command_request(3, 1).value(), verify("sphere"));
  EXPECT_EQ(mb::command_request(3, 2).value(), verify("sawtooth"));
  const auto board = mb::command_request(3, 3);
  ASSERT_FALSE(board);
  EXPECT_EQ(board.error().code, Code::bad_request);
  EXPECT_EQ(board.error().message,
            "register 21 (target) = 3: VERIFY START takes 0 circle, 1 sphere, 2 sawtooth");
  for (std::uint16_t t = 0; t < kTaughtTargets.size(); ++t)
    EXPECT_EQ(mb::command_request(8, t).value(), Request{Teach{.target = std::string(kTaughtTargets[t])}});
  EXPECT_EQ(mb::command_request(8, 4).value(), Request{Teach{.target = "chessboard_2"}});
  const auto beyond = mb::command_request(8, 5);
  ASSERT_FALSE(beyond);
  EXPECT_EQ(beyond.error().message,
            "register 21 (target) = 5: TEACH takes 0 circle, 1 sphere, 2 sawtooth, "
            "3 chessboard, 4 chessboard_2");
}

TEST(ModbusMap, TheAlarmAndTargetRegistersAreZeroFromTheDaemon) {
  namespace mb = modbus;
  EXPECT_EQ(mb::kRegisterCount, 22);
  mb::Snapshot done;
  done.state = mb::State::done;
  done.result_counter = 7;
  const mb::Registers r = mb::encode(done);
  EXPECT_EQ(r[mb::kAlarms], 0);  // no drift check sets them yet
  EXPECT_EQ(r[mb::kTarget], 0);  // the PLC's
}

}  // namespace
}  // namespace handeye::proto
