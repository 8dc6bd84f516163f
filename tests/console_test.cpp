// The operator's console (DESIGN.md 14) used as a person uses it: handeyed on the simulated cell with its
// HTTP port, its page in headless Chromium at a laptop's 1366x768 (tests/support/cdp.hpp), clicked with the
// mouse and typed into; what the page shows read from it and from its screenshots, what it did from the
// daemon and the simulated laser.

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "tests/support/cdp.hpp"
#include "tests/support/http_daemon.hpp"

namespace handeye::testing {
namespace {

using nlohmann::json;

constexpr int kWidth = 1366, kHeight = 768;
// What a person at the cell must see without scrolling (proto/HTTP.md: one screen holds it all).
constexpr const char* kPanels[] = {"#live", "#robot", "#teach", "#control", "#runs-section"};
// Six poses are enough for the path under test, not for the shipped limits (as in http_test).
constexpr const char* kShortRuns = "[validate]\nmin_used = 6\nmax_std_mm = 5\nmax_std_deg = 5\n";
const std::string kToken = "cell-7-console-token";

std::string lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

// document.querySelector(selector), as JavaScript.
std::string query(const std::string& selector) {
  return "document.querySelector(" + json(selector).dump() + ")";
}

struct Box {
  double x = 0, y = 0, width = 0, height = 0;
  bool in_viewport() const {
    return width > 0 && height > 0 && x >= 0 && y >= 0 && x + width <= kWidth && y + height <= kHeight;
  }
  cv::Rect rect() const { return cv::Rect(int(x), int(y), int(width), int(height)); }
};

std::ostream& operator<<(std::ostream& out, const Box& b) {
  return out << b.width << "x" << b.height << " at " << b.x << ", " << b.y;
}

class Console : public HttpDaemon {
 protected:
  // Chromium first, then the daemon: neither may still write into the directory TearDown removes.
  void TearDown() override {
    browser_.reset();
    daemon_.reset();
    HttpDaemon::TearDown();
  }

  // The daemon (its [daemon] section `config`, in `world`), then its page in the browser, showing the
  // daemon's state.
  void open(const std::string& config = "", const std::string& world = "") {
    daemon_ = start(config, world);
    ASSERT_TRUE(client().connect()) << "the daemon's HTTP port does not answer";
    browser_.emplace(dir_, kWidth, kHeight);
    page().navigate(url("/"));
    ASSERT_TRUE(wait_for(query("#state") + ".textContent === 'idle'")) << "#state: " << text("#state");
  }
  std::string url(const std::string& path, const std::string& host = "127.0.0.1") const {
    return fmt::format("http://{}:{}{}", host, http_port_, path);
  }
  Browser& page() { return *browser_; }

  // Lets the page run until `condition` (JavaScript) holds in it; false when it does not within `within`.
  bool wait_for(const std::string& condition, std::chrono::seconds within = 60s) {
    const auto deadline = std::chrono::steady_clock::now() + within;
    while (page().evaluate("Boolean(" + condition + ")") != true) {
      if (!page().running() || std::chrono::steady_clock::now() > deadline) return false;
      page().run_for(100ms);
    }
    return true;
  }
  std::string text(const std::string& selector) {
    const json t = page().evaluate(query(selector) + "?.textContent");
    return t.is_string() ? t.get<std::string>() : "(no " + selector + ")";
  }
  Box box(const std::string& selector) {
    const json r = page().evaluate(query(selector) + "?.getBoundingClientRect().toJSON()");
    if (!r.is_object()) return {};
    return {r["x"].get<double>(), r["y"].get<double>(), r["width"].get<double>(), r["height"].get<double>()};
  }
  // Whether a person sees the element: in the viewport and not covered at its centre.
  bool seen(const std::string& selector) {
    const Box b = box(selector);
    return b.in_viewport() &&
           page().evaluate(fmt::format("{}.contains(document.elementFromPoint({}, {}))", query(selector),
                                       b.x + b.width / 2, b.y + b.height / 2)) == true;
  }

  // The mouse pressed and released on the element's centre, as a person clicks it; the release's command
  // id. Chromium answers it once the click's handler has returned, so after a dialog it opened is closed.
  int press(const std::string& selector) {
    page().evaluate(query(selector) + ".scrollIntoViewIfNeeded()");
    const Box b = box(selector);
    EXPECT_GT(b.width, 0) << selector << " is not shown";
    const auto mouse = [&](const char* type) {
      return json{{"type", type},
                  {"x", b.x + b.width / 2},
                  {"y", b.y + b.height / 2},
                  {"button", "left"},
                  {"clickCount", 1}};
    };
    page().call("Input.dispatchMouseEvent", mouse("mousePressed"));
    return page().send("Input.dispatchMouseEvent", mouse("mouseReleased"));
  }
  void click(const std::string& selector) { page().reply(press(selector)); }
  // A click on a button that asks first (confirm()): the question must be asked, and is accepted.
  void click_and_confirm(const std::string& selector, const std::string& question) {
    const int released = press(selector);
    const auto dialog = page().take("Page.javascriptDialogOpening", 30s);
    ASSERT_TRUE(dialog) << selector << " asked nothing";
    EXPECT_EQ((*dialog)["params"]["type"], "confirm");
    EXPECT_NE((*dialog)["params"].value("message", "").find(question), std::string::npos) << *dialog;
    page().call("Page.handleJavaScriptDialog", {{"accept", true}});
    page().reply(released);
  }
  void type(const std::string& selector, const std::string& text) {
    click(selector);
    page().call("Input.insertText", {{"text", text}});
  }

  // A hand-eye run of `poses` started with the page's controls; its id, once the page shows it running.
  std::string start_run(int poses) {
    // A <select>'s list is no part of the page in headless Chromium: the kind is chosen as the list would.
    page().evaluate(query("#kind") + ".value = 'calib'");
    EXPECT_EQ(page().evaluate(query("#kind") + ".value"), "calib") << "#kind offers no hand-eye run";
    type("#poses", std::to_string(poses));
    click_and_confirm("#start", "The robot will move.");
    EXPECT_TRUE(wait_for(query("#state") + ".textContent === 'running'"))
        << "#state: " << text("#state") << ", #message: " << text("#message");
    EXPECT_EQ(text("#message"), fmt::format("run {} started: {} poses", text("#run"), poses));
    return text("#run");
  }
  // The run stopped with the page's abort button, if it still runs (a test that failed may have waited
  // for its end).
  void abort_run() {
    if (text("#state") != "running") return;
    click_and_confirm("#abort", "Abort the run?");
    EXPECT_TRUE(wait_for(query("#state") + ".textContent === 'aborted'", 120s))
        << "#state: " << text("#state");
  }

  bool live_image_shown() { return wait_for(query("#live-image") + ".naturalWidth > 0"); }
  // The pixels #live-image shows, as the page has them (drawn into a canvas: the image is the page's own
  // origin), hashed: SHA-256 in hex; empty while it shows none.
  std::string frame() {
    const json hash = page().evaluate(R"((async () => {
      const image = document.getElementById("live-image");
      if (!image.complete || !image.naturalWidth) return "";
      const canvas = document.createElement("canvas");
      [canvas.width, canvas.height] = [image.naturalWidth, image.naturalHeight];
      const context = canvas.getContext("2d");
      context.drawImage(image, 0, 0);
      const pixels = context.getImageData(0, 0, canvas.width, canvas.height).data;
      const digest = new Uint8Array(await crypto.subtle.digest("SHA-256", pixels));
      return Array.from(digest, (b) => b.toString(16).padStart(2, "0")).join("");
    })())");
    return hash.is_string() ? hash.get<std::string>() : "";
  }

  // The distinct frames the live image shows, looked at every 100 ms until done(those seen so far).
  template <typename Done>
  std::set<std::string> frames_until(Done done) {
    std::set<std::string> seen;
    while (!done(seen)) {
      if (const std::string f = frame(); !f.empty()) seen.insert(f);
      page().run_for(100ms);
    }
    return seen;
  }

  // The viewport as the operator sees it, written to the test's directory as `name`.
  cv::Mat screenshot(const std::string& name) {
    const std::vector<unsigned char> png = page().screenshot();
    std::ofstream(dir_ / name, std::ios::binary).write(reinterpret_cast<const char*>(png.data()), png.size());
    return cv::imdecode(png, cv::IMREAD_COLOR);
  }
  // The screenshot shows the page's panels in the viewport and the camera's image in its box.
  void expect_panels(const cv::Mat& shot, const std::string& name) {
    ASSERT_EQ(shot.cols, kWidth) << name;
    ASSERT_EQ(shot.rows, kHeight) << name;
    for (const char* panel : kPanels)
      EXPECT_TRUE(box(panel).in_viewport()) << name << ": " << panel << " " << box(panel);
    const Box image = box("#live-image");
    ASSERT_TRUE(image.in_viewport()) << name << ": #live-image " << image;
    cv::Scalar mean, deviation;
    cv::meanStdDev(shot(image.rect()), mean, deviation);
    EXPECT_GT(deviation[0] + deviation[1] + deviation[2], 10.0) << name << ": the camera's box is one colour";
  }
  // The colour of #state's badge in the screenshot, beside its text: BGR.
  cv::Vec3b state_colour(const cv::Mat& shot) {
    const Box b = box("#state");
    return shot.at<cv::Vec3b>(int(b.y + b.height / 2), int(b.x + 3));
  }

  std::unique_ptr<ChildProcess> daemon_;
  std::optional<Browser> browser_;
};

// What Chromium reported of the page: uncaught exceptions, console errors and warnings, and its own log's
// errors and warnings (a resource that failed to load is one).
std::vector<std::string> complaints(const std::deque<json>& events) {
  std::vector<std::string> found;
  for (const json& e : events) {
    const std::string method = e.value("method", "");
    const json& p = e.value("params", json::object());
    if (method == "Runtime.exceptionThrown")
      found.push_back("exception: " + p["exceptionDetails"].dump());
    else if (method == "Runtime.consoleAPICalled" &&
             std::set<std::string>{"error", "warning", "assert"}.contains(p.value("type", "")))
      found.push_back("console." + p.value("type", "") + ": " + p["args"].dump());
    else if (method == "Log.entryAdded" &&
             std::set<std::string>{"error", "warning"}.contains(p["entry"].value("level", "")))
      found.push_back("log " + p["entry"].value("level", "") + ": " + p["entry"].value("text", "") + " " +
                      p["entry"].value("url", ""));
  }
  return found;
}

TEST_F(Console, LoadsWithoutErrorsAndShowsItsPanels) {
  open();
  page().run_for(3s);  // what the page does on its own: status, pose, runs, taught poses, live frames
  for (const std::string& complaint : complaints(page().events())) ADD_FAILURE() << complaint;
  for (const char* panel : kPanels) EXPECT_TRUE(seen(panel)) << panel << ": " << box(panel);
  EXPECT_EQ(page().evaluate("[document.documentElement.scrollWidth, document.documentElement.scrollHeight]"),
            json::array({kWidth, kHeight}))
      << "the page scrolls";
  EXPECT_EQ(text("#state"), "idle");
}

// The live image is the camera's: it changes while a run moves the robot, and what it shows then is not the
// idle view.
TEST_F(Console, TheLiveImageChangesWhileTheRobotMoves) {
  open(kShortRuns, kCalibratedSensorIdealArm);
  ASSERT_TRUE(live_image_shown()) << "#live-caption: " << text("#live-caption");
  // The idle view stands still: one frame, or two where a grab failed (the simulated camera loses packets
  // when the machine is busy, and the live view then shows why).
  const auto standing = frames_until([until = std::chrono::steady_clock::now() + 2s](const auto&) {
    return std::chrono::steady_clock::now() > until;
  });
  ASSERT_LE(standing.size(), 2u) << "the live image changes while the robot stands";
  start_run(6);
  const auto deadline = std::chrono::steady_clock::now() + 300s;
  auto moving = frames_until([&](const std::set<std::string>& seen) {
    return seen.size() > 6 || text("#state") != "running" || std::chrono::steady_clock::now() > deadline;
  });
  for (const std::string& f : standing) moving.erase(f);  // the idle view is shown until the first capture
  EXPECT_GE(moving.size(), 4u) << "#state: " << text("#state")
                               << ", #live-caption: " << text("#live-caption");
  abort_run();
}

// A hand-eye run started with the page's controls ends done, is listed in the runs table, and its report
// opens from there.
TEST_F(Console, ARunStartedFromThePageFinishesAndItsReportOpens) {
  open(kShortRuns, kCalibratedSensorIdealArm);
  const std::string run = start_run(6);
  ASSERT_TRUE(wait_for(
      query("#state") + ".textContent !== 'running' && " + query("#state") + ".textContent !== 'solving'",
      300s));
  ASSERT_EQ(text("#state"), "done") << "#error: " << text("#error");
  EXPECT_EQ(text("#progress-text"), "6/6");

  // The table is refreshed every 3 s: the row may say running a while after #state is done.
  const std::string row = fmt::format("#runs tr[data-run=\"{}\"]", run);
  ASSERT_TRUE(wait_for(fmt::format("!/running|solving/.test({}?.textContent ?? 'running')", query(row)), 30s))
      << "no row of run " << run << " ended in #runs: " << text("#runs");
  EXPECT_NE(text(row).find("done"), std::string::npos)
      << "accepted, so done rather than failed: " << text(row);
  const json href = page().evaluate(query(row + " a.report") + "?.getAttribute('href')");
  ASSERT_EQ(href, "/api/v1/runs/" + run + "/report") << "the report's link of " << row;
  page().navigate(url(href.get<std::string>()));
  EXPECT_EQ(page().evaluate("performance.getEntriesByType('navigation')[0].responseStatus"), 200);
  EXPECT_EQ(page().evaluate("document.contentType"), "text/html");
  const std::string shown = "document.title + ' ' + document.body.innerText";
  EXPECT_EQ(page().evaluate(fmt::format("((t) => t.includes('{}') || /\\bK\\b/.test(t))({})", run, shown)),
            true)
      << "the report names neither the run nor K: " << page().evaluate(shown);
}

// With daemon.token set, the laser buttons do nothing until the operator types the token, and the page says
// why.
TEST_F(Console, ControlIsRefusedWithoutTheToken) {
  open(fmt::format("token = \"{}\"\n", kToken));
  click("#laser-on");
  ASSERT_TRUE(wait_for(query("#message") + ".textContent !== ''"));
  EXPECT_TRUE(text("#message").starts_with("laser: 401 ")) << text("#message");
  EXPECT_EQ(page().evaluate(query("#message") + ".className"), "bad");
  EXPECT_FALSE(laser_on());

  type("#token", kToken);
  click("#laser-on");
  EXPECT_TRUE(wait_for(query("#message") + ".textContent === 'laser on'")) << text("#message");
  EXPECT_TRUE(laser_on());
  EXPECT_EQ(page().evaluate(query("#token") + ".value"), kToken);  // kept for the next click
}

// What the operator sees, idle and during a run: the panels in the window, the camera's image in its box,
// the state's badge in its colour.
TEST_F(Console, ScreenshotsShowThePanelsIdleAndDuringARun) {
  open(kShortRuns, kCalibratedSensorIdealArm);
  ASSERT_TRUE(live_image_shown()) << "#live-caption: " << text("#live-caption");
  const cv::Mat idle = screenshot("console-idle.png");
  expect_panels(idle, "idle");
  EXPECT_EQ(state_colour(idle), cv::Vec3b(0x4f, 0x41, 0x39)) << "#state idle: #39414f";

  start_run(6);
  const std::string running_with_progress =
      query("#state") + ".textContent === 'running' && " + query("#progress") + ".value > 0";
  ASSERT_TRUE(wait_for(running_with_progress, 300s)) << "#state: " << text("#state");
  const cv::Mat running = screenshot("console-running.png");
  EXPECT_EQ(page().evaluate(running_with_progress), true) << "the run went on while the shot was taken";
  expect_panels(running, "running");
  EXPECT_EQ(state_colour(running), cv::Vec3b(0x00, 0x5a, 0x8a)) << "#state running: #8a5a00";
  abort_run();
}

// Another page in the operator's browser cannot switch the laser: its JSON request needs a CORS preflight
// that the daemon does not grant, and what it may send without one (no-cors, text/plain) is refused.
TEST_F(Console, AnotherOriginsControlRequestIsRefused) {
  // 127.0.0.2 is another origin on the same machine; no token, so that only these rules stand in the way.
  // The debug log names each request the daemon gets.
  open("listen = \"0.0.0.0\"\nlog_level = \"debug\"\n");
  page().call("Network.enable");
  page().navigate(url("/api/v1/status", "127.0.0.2"));
  const std::string laser = url("/api/v1/laser");
  const std::string post = fmt::format("fetch('{}', {{method: 'POST', body: '{{\"on\": true}}', ", laser);
  EXPECT_EQ(page().evaluate(post + R"(headers: {"Content-Type": "application/json"}})
                              .then((r) => "answered " + r.status, (e) => "refused: " + e.name))"),
            "refused: TypeError");
  EXPECT_EQ(page().evaluate(post + R"(mode: "no-cors", headers: {"Content-Type": "text/plain"}})
                              .then((r) => r.type, (e) => "refused: " + e.name))"),
            "opaque");
  EXPECT_FALSE(laser_on());

  // What the browser was answered: a preflight that grants nothing, and the refusal of the plain request.
  std::vector<int> answers;
  int preflights = 0;
  while (const auto e = page().take("Network.responseReceived", 0ms)) {
    const json& response = (*e)["params"]["response"];
    if (response.value("url", "") != laser) continue;
    if ((*e)["params"].value("type", "") != "Preflight") {
      answers.push_back(response.value("status", 0));
      continue;
    }
    ++preflights;
    for (const auto& [name, value] : response["headers"].items())
      EXPECT_NE(lower(name), "access-control-allow-origin")
          << "the preflight, " << response.value("status", 0) << ", grants " << value;
  }
  EXPECT_EQ(preflights, 1) << "the browser asked the daemon once";
  EXPECT_EQ(answers, std::vector<int>({415}));
  // And the daemon got the plain one only: the JSON request never left the browser.
  EXPECT_EQ(log_count(": POST /api/v1/laser"), 1);

  // Not because the laser cannot be switched: the daemon's own page can.
  page().navigate(url("/"));
  click("#laser-on");
  EXPECT_TRUE(wait_for(query("#message") + ".textContent === 'laser on'")) << text("#message");
  EXPECT_TRUE(laser_on());
}

}  // namespace
}  // namespace handeye::testing
