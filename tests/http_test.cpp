// The operator console's HTTP API (DESIGN.md 14, proto/HTTP.md): its rules for a control request on
// their own, then the daemon binary on the simulated cell (handeyed --sim --http-port N) with curl as the
// client, its answers checked against the line protocol's to the same daemon.

#include <fmt/format.h>

#include "daemon/http_api.hpp"
#include "io/files.hpp"
#include "tests/support/daemon_fixture.hpp"
#include "tests/support/http_client.hpp"
#include "tests/support/http_daemon.hpp"

namespace handeye::testing {
namespace {

using nlohmann::json;

TEST(HttpRules, AControlRequestIsJsonFromTheDaemonsOwnPage) {
  EXPECT_FALSE(http::refused_content_type("application/json"));
  EXPECT_FALSE(http::refused_content_type("Application/JSON; charset=utf-8"));
  for (const char* other : {"text/plain", "application/x-www-form-urlencoded", "application/jsonx", ""})
    EXPECT_EQ(http::refused_content_type(other)->status, 415) << other;
  EXPECT_EQ(http::refused_content_type(std::nullopt)->status, 415);
  EXPECT_FALSE(http::refused_origin(std::nullopt, "10.0.0.5:8080"));  // no browser page: the token decides
  EXPECT_FALSE(http::refused_origin("http://10.0.0.5:8080", "10.0.0.5:8080"));
  for (const char* foreign : {"http://10.0.0.6:8080", "http://10.0.0.5:8081", "https://10.0.0.5:8080", "null",
                              "http://10.0.0.5:8080.evil.example"})
    EXPECT_EQ(http::refused_origin(foreign, "10.0.0.5:8080")->status, 403) << foreign;
  EXPECT_EQ(http::refused_origin("http://10.0.0.5:8080", std::nullopt)->status, 403);
  EXPECT_EQ(http::bearer_token("Bearer abc.def"), "abc.def");
  EXPECT_EQ(http::bearer_token("bearer   abc"), "abc");
  EXPECT_FALSE(http::bearer_token("Basic YWJjOmRlZg=="));
  EXPECT_FALSE(http::bearer_token("Bearer"));
}

// A body's mistakes are 400 naming the field and what was expected, in the line protocol's words where
// the field is one of its parameters.
TEST(HttpRules, BodiesBecomeTheLineProtocolsRequests) {
  EXPECT_EQ(*http::runs_request({{"kind", "calib"}, {"poses", 12}, {"target", "sphere"}}),
            proto::Request(proto::CalibStart{.poses = 12, .resume = std::nullopt, .target = "sphere"}));
  EXPECT_EQ(*http::runs_request({{"kind", "sensor"}}), proto::Request(proto::SensorStart{}));
  EXPECT_EQ(*http::laser_request({{"on", false}}), proto::Request(proto::Laser{.on = false}));
  EXPECT_EQ(*http::abort_request(json::object()), proto::Request(proto::CalibAbort{}));
  const auto message = [](const http::Built& b) { return b ? std::string("(accepted)") : b.error().message; };
  EXPECT_EQ(message(http::runs_request({{"kind", "calib"}, {"poses", 3}})),
            "poses: expected an integer 6..500, got \"3\"");
  EXPECT_EQ(message(http::runs_request({{"kind", "calib"}, {"poses", 6.5}})),
            "poses: expected a string or a whole number, got 6.5");
  EXPECT_NE(message(http::runs_request({{"kind", "check"}})).find("not in this version"), std::string::npos);
  EXPECT_TRUE(message(http::runs_request({{"poses", 6}})).starts_with("kind: expected \"calib\""));
  EXPECT_EQ(message(http::laser_request({{"on", "yes"}})), "on: expected true or false, got \"yes\"");
  EXPECT_EQ(message(http::abort_request({{"now", 1}})), "CALIB ABORT: takes no parameters, got \"now=1\"");
  EXPECT_EQ(http::parse_body("{bad").error().message, "the body is not JSON");
  EXPECT_EQ(http::parse_body("[1]").error().code, proto::Code::bad_request);
  EXPECT_EQ(*http::parse_body(""), json::object());
}

// The daemon with an HTTP port (tests/support/http_daemon.hpp), and what a run's report and downloads
// must be.
class Http : public HttpDaemon {
 protected:
  // The run's report and downloads (GET /api/v1/runs/<id>/<item>) against its directory and its result.
  void expect_the_runs_downloads(const HttpClient& http, const std::string& run, const json& result) {
    const fs::path run_dir = dir_ / "data" / "runs" / run;
    const HttpReply report = http.get("/api/v1/runs/" + run + "/report");
    EXPECT_EQ(report.status, 200) << report.body;
    EXPECT_TRUE(report.header("content-type").starts_with("text/html"));
    EXPECT_NE(report.body.find("Hand-eye calibration report"), std::string::npos);
    EXPECT_NE(report.body.find(fmt::format("{:.4f}", result["K_mm"].get<double>())), std::string::npos)
        << "the report's K";

    const HttpReply file = http.get("/api/v1/runs/" + run + "/result.json");
    EXPECT_EQ(file.body, file_bytes(run_dir / "result.json"));
    EXPECT_EQ(file.header("content-disposition"), "attachment; filename=\"" + run + "-result.json\"");

    // TLSet and the ROS YAML say the tool of the result: its six numbers, its translation in metres.
    const json& t = result["tool_xyzuvw"];
    EXPECT_EQ(http.get("/api/v1/runs/" + run + "/tlset.txt").body,
              fmt::format("TLSet 1, XY({:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f})\n", t[0].get<double>(),
                          t[1].get<double>(), t[2].get<double>(), t[3].get<double>(), t[4].get<double>(),
                          t[5].get<double>()));
    const std::string yaml = http.get("/api/v1/runs/" + run + "/ros.yaml").body;
    EXPECT_NE(yaml.find(fmt::format("    z: {:.9f}\n", t[2].get<double>() / 1000.0)), std::string::npos)
        << yaml;

    // The tar holds the directory under the run's name, file for file, byte for byte.
    const HttpReply tar = http.get("/api/v1/runs/" + run + "/run.tar");
    ASSERT_EQ(tar.status, 200);
    EXPECT_EQ(tar.header("transfer-encoding"), "chunked");
    std::ofstream(dir_ / "run.tar", std::ios::binary) << tar.body;
    std::vector<std::string> expected{run + "/"};
    for (const auto& e : fs::recursive_directory_iterator(run_dir))
      expected.push_back(run + "/" + e.path().lexically_relative(run_dir).string() +
                         (e.is_directory() ? "/" : ""));
    std::ranges::sort(expected);
    std::vector<std::string> listed;
    std::istringstream listing(run_command("tar -tf " + (dir_ / "run.tar").string()).output);
    for (std::string line; std::getline(listing, line);) listed.push_back(line);
    std::ranges::sort(listed);
    EXPECT_EQ(listed, expected);
    EXPECT_EQ(
        run_command("tar -xOf " + (dir_ / "run.tar").string() + " " + run + "/images/0001-on.png").output,
        file_bytes(run_dir / "images" / "0001-on.png"));
  }
  static std::string file_bytes(const fs::path& file) {
    return handeye::read_file(file, 1 << 30).value_or("");
  }
};

std::vector<double> numbers(const std::string& text) {
  std::vector<double> v;
  for (size_t at = 0; at < text.size();) {
    const size_t comma = std::min(text.find(',', at), text.size());
    v.push_back(std::stod(text.substr(at, comma - at)));
    at = comma + 1;
  }
  return v;
}

// The samples of a Prometheus text exposition, as prometheus_client's parser reads them: "name{labels}"
// to value. Fails the test when it does not parse.
std::map<std::string, double> parse_metrics(const fs::path& dir, const std::string& text) {
  std::ofstream(dir / "metrics.txt") << text;
  std::ofstream(dir / "parse.py") << R"(import sys
from prometheus_client.parser import text_string_to_metric_families
for family in text_string_to_metric_families(open(sys.argv[1]).read()):
    assert family.documentation, family.name
    for s in family.samples:
        labels = ",".join(f'{k}="{v}"' for k, v in sorted(s.labels.items()))
        print(f"{s.name}{{{labels}}} {s.value!r}")
)";
  ChildProcess python({"/usr/bin/python3", (dir / "parse.py").string(), (dir / "metrics.txt").string()},
                      (dir / "parse.err").string());
  std::map<std::string, double> samples;
  while (const auto line = python.read_line(std::chrono::seconds(30))) {
    const size_t space = line->rfind(' ');
    samples[line->substr(0, space)] = std::stod(line->substr(space + 1));
  }
  const auto status = python.wait(std::chrono::seconds(10));
  EXPECT_TRUE(status && WIFEXITED(*status) && WEXITSTATUS(*status) == 0)
      << "does not parse:\n"
      << text << std::ifstream(dir / "parse.err").rdbuf();
  return samples;
}

TEST_F(Http, ReadsAgreeWithTheLineProtocolAndAGetSwitchesNothing) {
  auto daemon = start();
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());

  const HttpReply status = http.get("/api/v1/status");
  EXPECT_EQ(status.header("content-type"), "application/json");
  const proto::Reply line_status = plc.ask("STATUS");
  EXPECT_EQ(status.json(), json::parse(R"({"state": "idle", "run": null, "progress": [0, 0], "phase": "idle",
                                            "captures": 0, "result": null, "error": null, "capture_ms": 0})"))
      << status.body;
  EXPECT_EQ(line_status.get("state"), "idle");

  const auto line_pose = numbers(plc.get("POSE", "pose"));
  const json pose = http.get("/api/v1/pose").json();
  ASSERT_EQ(pose["pose"].size(), 6u) << pose;
  for (size_t i = 0; i < 6; ++i) EXPECT_NEAR(pose["pose"][i].get<double>(), line_pose[i], 1e-3) << i;

  EXPECT_EQ(http.get("/api/v1/runs").json(), json::parse(R"({"runs": []})"));
  EXPECT_EQ(plc.get("RUNS", "runs"), "");
  const HttpReply result = http.get("/api/v1/result");
  const proto::Reply line_result = plc.ask("CALIB RESULT");
  EXPECT_EQ(result.status, 404);
  EXPECT_EQ(result.json(), (json{{"code", 404}, {"message", line_result.message}}));

  // The laser is switched by a control request only: a GET of its route is refused, whatever it asks.
  EXPECT_FALSE(laser_on());
  for (const char* path : {"/api/v1/laser", "/api/v1/laser?on=true", "/api/v1/abort", "/api/v1/laser/on"}) {
    const HttpReply get = http.get(path);
    EXPECT_TRUE(get.status == 405 || get.status == 404) << path << " " << get.status;
    EXPECT_EQ(get.json().value("code", 0), get.status) << get.body;
  }
  EXPECT_EQ(http.get("/api/v1/laser").header("allow"), "POST");
  EXPECT_FALSE(laser_on());
  EXPECT_EQ(http.post("/api/v1/laser", R"({"on": true})").json(), json::parse(R"({"on": true})"));
  EXPECT_TRUE(laser_on());
  for (const char* path : {"/api/v1/status", "/api/v1/pose", "/api/v1/laser", "/metrics"}) http.get(path);
  EXPECT_TRUE(laser_on());  // and no GET switches it off
  EXPECT_TRUE(http.post("/api/v1/laser", R"({"on": false})").status == 200);
  EXPECT_FALSE(laser_on());

  const auto idle = parse_metrics(dir_, http.get("/metrics").body);
  EXPECT_EQ(idle.at("handeyed_state{state=\"idle\"}"), 1.0);
  EXPECT_EQ(idle.at("handeyed_state{state=\"running\"}"), 0.0);
  EXPECT_EQ(idle.at("handeyed_runs_total{outcome=\"done\"}"), 0.0);
  EXPECT_TRUE(std::isnan(idle.at("handeyed_result_k_mm{}")));
  EXPECT_EQ(idle.at("handeyed_device_errors_total{}"), 0.0);
}

// The console page is the daemon's own, framed by no other site; TAUGHT and TEACH as JSON: the flange's
// pose becomes the sphere's taught pose, from the file, and no reader may teach.
TEST_F(Http, ThePageAndTeachingAPose) {
  auto daemon = start("control_allow = [\"127.0.0.1\"]\n");
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());
  const HttpReply page = http.get("/");
  EXPECT_EQ(page.status, 200);
  EXPECT_EQ(page.header("content-type"), "text/html; charset=utf-8");
  EXPECT_EQ(page.header("x-frame-options"), "DENY");
  EXPECT_NE(page.header("content-security-policy").find("frame-ancestors 'none'"), std::string::npos);
  EXPECT_NE(page.body.find("<title>handeyed</title>"), std::string::npos);
  EXPECT_EQ(page.body.find("http://"), std::string::npos) << "the page loads nothing from elsewhere";
  // The live image: asking starts the grabs, a JPEG follows.
  HttpReply live = http.get("/api/v1/live.jpg");
  for (int i = 0; i < 100 && live.status != 200; ++i) {
    std::this_thread::sleep_for(100ms);
    live = http.get("/api/v1/live.jpg");
  }
  EXPECT_EQ(live.status, 200) << live.body;
  EXPECT_EQ(live.header("content-type"), "image/jpeg");
  EXPECT_EQ(live.body.substr(0, 2), "\xff\xd8") << "a JPEG starts with its SOI marker";

  const json before = http.get("/api/v1/taught").json();
  ASSERT_EQ(before["targets"].size(), 5u) << before;
  EXPECT_EQ(before["targets"][1], json::parse(R"({"target": "sphere", "source": "config", "pose": )" +
                                              before["targets"][1]["pose"].dump() + R"(, "joints": null})"));
  EXPECT_EQ(http.post("/api/v1/teach", R"({"target": "sphere"})", "", "127.0.0.2").status, 403);
  const json taught = http.post("/api/v1/teach", R"({"target": "sphere"})").json();
  const json pose = http.get("/api/v1/pose").json();
  EXPECT_EQ(taught["source"], "file") << taught;
  ASSERT_EQ(taught["joints"].size(), 6u) << taught;
  for (size_t i = 0; i < 6; ++i)
    EXPECT_NEAR(taught["pose"][i].get<double>(), pose["pose"][i].get<double>(), 1e-3);
  EXPECT_EQ(http.get("/api/v1/taught").json()["targets"][1], taught);
  EXPECT_EQ(http.post("/api/v1/teach", R"({"target": "cube"})").status, 400);
}

// A bad body is refused before anything happens: 400 naming the field; an unknown route is 404.
TEST_F(Http, BadBodiesAndRoutesAreRefusedWithTheirCode) {
  auto daemon = start();
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());
  const struct {
    std::string path, body;
    int status;
    std::string said;
  } cases[] = {
      {"/api/v1/runs", "{\"kind\": \"calib\", \"poses\": 3", 400, "the body is not JSON"},
      {"/api/v1/runs", R"({"kind": "calib", "poses": 3})", 400, "poses: expected an integer 6..500"},
      {"/api/v1/runs", R"({"kind": "check"})", 400, "the drift check is not in this version"},
      {"/api/v1/runs", R"({"kind": "verify", "target": "cube"})", 400, "target: expected circle"},
      {"/api/v1/laser", R"({"on": 1})", 400, "on: expected true or false"},
      {"/api/v1/laser", std::string(5000, ' '), 413, "over 4096 bytes"},
      {"/api/v1/home", R"({"target": "circle"})", 404, "no such resource"},
  };
  for (const auto& c : cases) {
    const HttpReply r = http.post(c.path, c.body);
    EXPECT_EQ(r.status, c.status) << c.body;
    EXPECT_EQ(r.json().value("code", 0), c.status) << r.body;
    EXPECT_NE(r.json().value("message", "").find(c.said), std::string::npos) << r.body;
  }
  EXPECT_EQ(http.get("/api/v1/status").json()["state"], "idle");
  EXPECT_EQ(http.get("/api/v1/runs").json()["runs"].size(), 0u);  // nothing started
  // No body, and no length to say so, is {}: answered at once, not when the read times out.
  const auto before = std::chrono::steady_clock::now();
  const HttpReply abort =
      http.send({.method = "POST", .path = "/api/v1/abort", .headers = {"Content-Type: application/json"}});
  EXPECT_EQ(abort.json(), json::parse(R"({"state": "idle"})")) << abort.body;
  EXPECT_LT(std::chrono::steady_clock::now() - before, 5s);

  // A run's items: GET only, of runs the store has (an id is no path).
  for (const std::string path :
       {"/api/v1/runs/20261220-081430/report", "/api/v1/runs/../../active-result.json/report",
        "/api/v1/runs/20261220-081430/dataset.json"}) {
    const HttpReply r = http.get(path);
    EXPECT_EQ(r.status, 404) << path << ": " << r.body;
  }
  // No CORS preflight is granted (civetweb's own default would grant every one), and no icon is missing.
  const HttpReply preflight =
      http.send({.method = "OPTIONS",
                 .path = "/api/v1/laser",
                 .headers = {"Origin: http://elsewhere.example", "Access-Control-Request-Method: POST",
                             "Access-Control-Request-Headers: content-type"}});
  EXPECT_EQ(preflight.status, 405) << preflight.body;
  EXPECT_EQ(preflight.header("access-control-allow-origin"), "");
  EXPECT_EQ(preflight.header("access-control-allow-methods"), "");
  EXPECT_EQ(http.get("/favicon.ico").status, 204);
  const HttpReply posted = http.post("/api/v1/runs/20261220-081430/run.tar", "{}");
  EXPECT_EQ(posted.status, 405) << posted.body;
  EXPECT_EQ(posted.header("allow"), "GET");
}

// POST /api/v1/runs starts a real run, which the line protocol sees; it completes, and GET result is the
// result CALIB RESULT reports; /metrics counts it. While it runs, the Service's busy rule holds for HTTP.
TEST_F(Http, ARunStartedOverHttpCompletesWithTheResultCalibResultReports) {
  // Six poses are enough for the path under test, not for the shipped limits.
  auto daemon =
      start("[validate]\nmin_used = 6\nmax_std_mm = 5\nmax_std_deg = 5\n", kCalibratedSensorIdealArm);
  Plc plc(port_);
  ASSERT_TRUE(plc.connect());
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());
  const HttpReply started = http.post("/api/v1/runs", R"({"kind": "calib", "poses": 6})");
  ASSERT_EQ(started.status, 200) << started.body;
  const std::string run = started.json().value("run", "");
  EXPECT_EQ(started.json()["poses"], 6);
  const HttpReply busy = http.post("/api/v1/laser", R"({"on": true})");
  EXPECT_EQ(busy.status, 409) << busy.body;
  EXPECT_EQ(plc.get("STATUS", "run"), run);

  json status;
  const auto deadline = std::chrono::steady_clock::now() + 300s;
  do {
    status = http.get("/api/v1/status").json();
    if (status["state"] != "running" && status["state"] != "solving") break;
    std::this_thread::sleep_for(200ms);
  } while (std::chrono::steady_clock::now() < deadline);
  ASSERT_EQ(status["state"], "done") << status;
  EXPECT_EQ(status["progress"], json::array({6, 6}));
  EXPECT_EQ(status["run"], run);
  EXPECT_EQ(status["result"], run);

  const proto::Reply line_result = plc.ask("CALIB RESULT");
  ASSERT_TRUE(line_result.ok) << line_result.message;
  const json result = http.get("/api/v1/result").json();
  EXPECT_EQ(result.value("format", ""), "handeye-result/1");
  EXPECT_EQ(result.value("run", ""), run);
  EXPECT_EQ(proto::format_number(result["K_mm"].get<double>(), proto::kFitDecimals), line_result.get("K"));
  std::vector<double> tool;
  for (const auto& v : result["tool_xyzuvw"]) tool.push_back(v.get<double>());
  EXPECT_EQ(proto::format_numbers(tool, proto::kPoseDecimals), line_result.get("tool"));
  EXPECT_EQ(result, read_json(dir_ / "data" / "runs" / run / "result.json"));

  EXPECT_EQ(http.get("/api/v1/runs").json(),
            (json{{"runs", json::array({{{"id", run}, {"kind", "auto"}, {"state", "done"}}})}}));
  EXPECT_EQ(plc.get("RUNS", "runs"), run + ":done");

  const auto metrics = parse_metrics(dir_, http.get("/metrics").body);
  EXPECT_EQ(metrics.at("handeyed_state{state=\"done\"}"), 1.0);
  EXPECT_EQ(metrics.at("handeyed_runs_total{outcome=\"done\"}"), 1.0);
  EXPECT_EQ(metrics.at("handeyed_runs_total{outcome=\"failed\"}"), 0.0);
  EXPECT_NEAR(metrics.at("handeyed_result_k_mm{}"), std::stod(std::string(line_result.get("K").value_or(""))),
              1e-4);
  EXPECT_EQ(metrics.at("handeyed_capture_seconds_count{}"), 6.0);
  EXPECT_GT(metrics.at("handeyed_capture_seconds_sum{}"), 0.0);
  EXPECT_EQ(metrics.at("handeyed_device_errors_total{}"), 0.0);
  expect_the_runs_downloads(http, run, result);
}

// With a token: a control request carries it as a Bearer token (401 with WWW-Authenticate without it, and
// a wrong one costs a second, as AUTH's does); it is JSON, and from no other page than the daemon's.
TEST_F(Http, AControlRequestNeedsTheTokenJsonAndTheDaemonsOwnOrigin) {
  const std::string token = "cell-7-secret-token";
  auto daemon = start(fmt::format("token = \"{}\"\nlog_level = \"debug\"\n", token));
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());  // reading needs no token
  const std::string on = R"({"on": true})";
  const HttpReply without = http.post("/api/v1/laser", on);
  EXPECT_EQ(without.status, 401) << without.body;
  EXPECT_EQ(without.header("www-authenticate"), "Bearer");
  EXPECT_EQ(without.json()["code"], 401);
  const auto before = std::chrono::steady_clock::now();
  const HttpReply wrong = http.post("/api/v1/laser", on, "cell-7-secret-tokeN");
  EXPECT_GE(std::chrono::steady_clock::now() - before, 900ms);  // a guess costs a second
  EXPECT_EQ(wrong.status, 401);
  EXPECT_EQ(wrong.header("www-authenticate"), "Bearer");
  EXPECT_EQ(http.send({.method = "POST",
                       .path = "/api/v1/laser",
                       .headers = {"Content-Type: application/json", "Authorization: Basic YTpi"},
                       .body = on})
                .status,
            401);

  const std::string bearer = "Authorization: Bearer " + token;
  const HttpReply form =
      http.send({.method = "POST", .path = "/api/v1/laser", .headers = {bearer}, .body = on});
  EXPECT_EQ(form.status, 415) << form.body;  // curl's default: application/x-www-form-urlencoded
  EXPECT_EQ(
      http.send({.method = "POST", .path = "/api/v1/laser", .headers = {bearer, "Content-Type:"}, .body = on})
          .status,
      415);
  const std::string own = fmt::format("Origin: http://127.0.0.1:{}", http_port_);
  for (const std::string& foreign : {std::string("Origin: http://evil.example"), std::string("Origin: null"),
                                     fmt::format("Origin: http://127.0.0.1:{}", http_port_ + 1)}) {
    const HttpReply r = http.send({.method = "POST",
                                   .path = "/api/v1/laser",
                                   .headers = {bearer, "Content-Type: application/json", foreign},
                                   .body = on});
    EXPECT_EQ(r.status, 403) << foreign << ": " << r.body;
  }
  EXPECT_FALSE(laser_on());
  const HttpReply page = http.send({.method = "POST",
                                    .path = "/api/v1/laser",
                                    .headers = {bearer, "Content-Type: application/json; charset=utf-8", own},
                                    .body = on});
  EXPECT_EQ(page.status, 200) << page.body;
  EXPECT_TRUE(laser_on());
  EXPECT_EQ(http.post("/api/v1/laser", R"({"on": false})", token).status, 200);
  daemon.reset();
  EXPECT_TRUE(log_has("AUTH with a wrong token"));
  EXPECT_FALSE(log_has(token));  // never logged, not even at debug
}

// The PLC ports' address lists: outside allow, 403 to anything, and logged; outside control_allow, reading
// only (the Service's 403).
TEST_F(Http, TheAddressListsOfThePlcPortsApply) {
  auto daemon =
      start("allow = [\"127.0.0.1\", \"127.0.0.2\"]\ncontrol_allow = [\"127.0.0.1\"]\n", "", PortFrom::file);
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());
  EXPECT_EQ(http.get("/api/v1/status", "127.0.0.2").status, 200);
  const HttpReply reader = http.post("/api/v1/laser", R"({"on": true})", "", "127.0.0.2");
  EXPECT_EQ(reader.status, 403) << reader.body;
  EXPECT_NE(reader.json().value("message", "").find("may only read (daemon.control_allow)"),
            std::string::npos)
      << reader.body;
  const HttpReply abort = http.post("/api/v1/abort", "{}", "", "127.0.0.2");
  EXPECT_EQ(abort.status, 403) << abort.body;
  EXPECT_FALSE(laser_on());
  const HttpReply outsider = http.get("/api/v1/status", "127.0.0.3");
  EXPECT_EQ(outsider.status, 403);
  EXPECT_EQ(outsider.json()["code"], 403);
  EXPECT_TRUE(log_has("HTTP port: refused 127.0.0.3:"));
  EXPECT_TRUE(log_has("(not in daemon.allow)"));
  EXPECT_EQ(http.post("/api/v1/abort", "{}").json(), json::parse(R"({"state": "idle"})"));
}

// A client that connects and sends nothing, or trickles its request, holds one worker until
// request_timeout_s at most, and no other request waits for it.
TEST_F(Http, ASlowClientHoldsUpNoOther) {
  auto daemon = start("request_timeout_s = 2\nmax_clients = 4\n");
  const HttpClient http = client();
  ASSERT_TRUE(http.connect());
  RawPlc silent(http_port_, 6), trickle(http_port_, 6);
  ASSERT_TRUE(silent.connected());
  ASSERT_TRUE(trickle.connected());
  const auto begun = std::chrono::steady_clock::now();
  for (int i = 0; i < 5; ++i) {
    const auto before = std::chrono::steady_clock::now();
    EXPECT_EQ(http.get("/api/v1/status").status, 200);
    EXPECT_LT(std::chrono::steady_clock::now() - before, 1500ms) << "request " << i;
    trickle.try_send("G");  // a byte a request, never a whole header
  }
  EXPECT_TRUE(silent.closed());
  EXPECT_TRUE(trickle.closed());
  EXPECT_LT(std::chrono::steady_clock::now() - begun, 8s);  // closed at request_timeout_s, not at their ease
}

}  // namespace
}  // namespace handeye::testing
