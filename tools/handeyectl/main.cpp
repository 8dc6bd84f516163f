// handeyectl: the PLC protocol from a shell. One subcommand per protocol command; human output (one
// "key: value" per line) or --json; exit status 0 for OK, 1 for ERR, 2 when the daemon cannot be reached,
// 3 when a waited-for hand-eye run ended with a result not accepted (its result is printed, from CALIB
// SOLVE).
// `calib start --wait` (and sensor, verify, robot) follow the run with a progress bar and end with the
// result (and, given the simulator's truth, the error of its tool).

#include <fmt/format.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <Eigen/Core>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "calib/robot_calib.hpp"
#include "calib/verify.hpp"
#include "core/epson_pose.hpp"
#include "drivers/net/line_client.hpp"
#include "io/dataset_io.hpp"
#include "proto/protocol.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;

struct Options {
  std::string host = "127.0.0.1";
  std::uint16_t port = proto::kDefaultPort;
  bool json = false;
  int timeout_s = 120;  // CAPTURE and CALIB SOLVE answer when done
  std::string token;    // daemon.token: sent as AUTH on connecting
};

class Client {
 public:
  explicit Client(const Options& o) : o_(o), line_(o.host, o.port) {}

  // The parsed reply, or nullopt (after saying why) when the daemon cannot be reached.
  std::optional<proto::Reply> request(const std::string& line) {
    if (!line_.is_open()) {
      if (auto ok = line_.connect(5s); !ok) return unreachable(ok.error());
      if (!o_.token.empty())
        if (auto auth = send("AUTH " + o_.token); !auth || !auth->ok) return auth;
    }
    return send(line);
  }

 private:
  std::optional<proto::Reply> send(const std::string& line) {
    auto text = line_.request(line, std::chrono::seconds(o_.timeout_s));
    if (!text) return unreachable(text.error());
    auto reply = proto::parse_reply(*text);
    if (!reply) return unreachable(reply.error());
    return *reply;
  }

  std::nullopt_t unreachable(const Error& e) {
    fmt::print(stderr, "handeyectl: {}:{}: {}\n", o_.host, o_.port, e.message);
    return std::nullopt;
  }
  const Options& o_;
  LineClient line_;
};

nlohmann::json reply_json(const proto::Reply& r) {
  nlohmann::json j = {{"ok", r.ok}};
  if (!r.ok) {
    j["code"] = static_cast<int>(r.code);
    j["message"] = r.message;
    return j;
  }
  for (const proto::Field& f : r.fields.items()) {
    if (f.value)
      j[f.key] = *f.value;
    else
      j[f.key] = true;
  }
  return j;
}

int print(const Options& o, const proto::Reply& r) {
  if (o.json) {
    fmt::print("{}\n", reply_json(r).dump());
  } else if (!r.ok) {
    fmt::print(stderr, "error {} ({}): {}\n", static_cast<int>(r.code), proto::to_string(r.code), r.message);
  } else {
    for (const proto::Field& f : r.fields.items())
      fmt::print("{}{}{}\n", f.key, f.value ? ": " : "", f.value.value_or(""));
  }
  return r.ok ? 0 : 1;
}

int one(const Options& o, const std::string& line) {
  Client client(o);
  auto reply = client.request(line);
  return reply ? print(o, *reply) : 2;
}

// "OK state=running progress=5/18 ..." as a bar on a terminal, else a line per change.
void show_progress(const proto::Reply& s, std::string& last) {
  const bool tty = ::isatty(::fileno(stderr));
  const std::string state(s.get("state").value_or("?")), progress(s.get("progress").value_or("0/0"));
  const std::string now = fmt::format("{} {}{}", state, progress, tty ? s.get("phase").value_or("") : "");
  if (now == last) return;
  last = now;
  int n = 0, total = 0;
  std::sscanf(progress.c_str(), "%d/%d", &n, &total);
  if (tty) {
    const int width = 30, filled = total > 0 ? width * n / total : 0;
    fmt::print(stderr, "\r[{:#<{}}{:-<{}}] {:>3}/{} {:<10}", "", filled, "", width - filled, n, total,
               s.get("phase").value_or(""));
  } else {
    fmt::print(stderr, "{}\n", now);
  }
}

// Polls STATUS until the run has ended; returns its final STATUS reply.
std::optional<proto::Reply> wait_for_run(Client& client) {
  std::string last;
  while (true) {
    auto s = client.request("STATUS");
    if (!s || !s->ok) return s;
    show_progress(*s, last);
    const std::string_view state = s->get("state").value_or("");
    if (state != "running" && state != "solving") {
      if (::isatty(::fileno(stderr))) fmt::print(stderr, "\n");
      return s;
    }
    std::this_thread::sleep_for(250ms);
  }
}

// The true fixed point of a verification on `target`: the circle's centre (fixed_points_base) or the
// sphere's (T_base_sphere's translation).
std::optional<Eigen::Vector3d> true_fixed_point(const nlohmann::json& truth, std::string_view target) {
  try {
    const auto& q = target == "sphere" ? truth.at("T_base_sphere") : truth.at("fixed_points_base").at(0);
    if (target == "sphere")
      return Eigen::Vector3d(q.at(0).at(3).get<double>(), q.at(1).at(3).get<double>(),
                             q.at(2).at(3).get<double>());
    return Eigen::Vector3d(q.at(0).get<double>(), q.at(1).get<double>(), q.at(2).get<double>());
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

// A run that mapped its poses through a robot calibration's model (DATA_DIR/runs/RUN/active-robot.json,
// DATA_DIR the truth file's: handeyed --sim writes it there) measures in that model's frames: the gauge
// between the true arm and the model over the run's joints (calib/robot_calib.hpp). None otherwise.
std::optional<RobotGauge> run_gauge(const std::string& truth_file, const proto::Reply& result) {
  const auto run_dir =
      std::filesystem::path(truth_file).parent_path() / "runs" / std::string(result.get("run").value_or("-"));
  if (!std::filesystem::exists(run_dir / "active-robot.json")) return std::nullopt;
  std::ifstream in(truth_file);
  const nlohmann::json truth = nlohmann::json::parse(in, nullptr, false);
  auto model = read_robot_model(run_dir / "active-robot.json");
  auto dataset = load_dataset(run_dir);
  auto true_arm = truth.is_object() && truth.contains("robot") ? robot_model_of(truth["robot"], truth_file)
                                                               : fail(ErrorKind::invalid, "no robot");
  if (!model || !dataset || !true_arm) return std::nullopt;
  std::vector<Joints> joints;
  for (const DatasetCapture& c : dataset->index.captures)
    if (c.joints) joints.push_back(*c.joints);
  if (joints.empty()) return std::nullopt;
  return robot_gauge(*true_arm, *model, joints);
}

// The mean of a VERIFY RESULT reply against the simulator's true fixed point.
void compare_mean_with_truth(const proto::Reply& result, const std::string& truth_file) {
  std::ifstream in(truth_file);
  const nlohmann::json truth = nlohmann::json::parse(in, nullptr, false);
  const std::string target(result.get("target").value_or("circle"));
  const auto q = true_fixed_point(truth, target);
  double m[3];
  const std::string mean(result.get("mean").value_or(""));
  if (!q || std::sscanf(mean.c_str(), "%lf,%lf,%lf", &m[0], &m[1], &m[2]) != 3) {
    fmt::print(stderr, "handeyectl: cannot compare with {}\n", truth_file);
    return;
  }
  const Eigen::Vector3d measured(m[0], m[1], m[2]);
  fmt::print("Against the simulator's truth ({}): the mean is {:.4f} mm from the {}'s true centre\n",
             truth_file, (measured - *q).norm(), target);
  if (const auto gauge = run_gauge(truth_file, result))
    fmt::print(
        "  in the corrected robot model's base frame (which stands {:.4f} mm off the true arm's there: "
        "boards "
        "at unknown places leave it free) {:.4f} mm\n",
        (gauge->base.inverse() * *q - *q).norm(), (measured - gauge->base.inverse() * *q).norm());
}

// The tool of a CALIB RESULT reply against the simulator's truth (a gauge's spacings need none: their
// nominal is the truth).
void compare_with_truth(const proto::Reply& result, const std::string& truth_file) {
  if (result.get("mean")) return compare_mean_with_truth(result, truth_file);
  if (result.get("rmse")) return;
  auto X_true = read_truth(truth_file);
  double t[6];
  const std::string tool(result.get("tool").value_or(""));
  if (!X_true ||
      std::sscanf(tool.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &t[0], &t[1], &t[2], &t[3], &t[4], &t[5]) != 6) {
    fmt::print(stderr, "handeyectl: cannot compare with {}: {}\n", truth_file,
               X_true ? "no tool in the reply" : X_true.error().message);
    return;
  }
  const EpsonPose X{t[0], t[1], t[2], t[3], t[4], t[5]};
  fmt::print("Against the simulator's truth ({}):\n{}", truth_file,
             truth_comparison(*X_true, X.to_isometry()));
  if (const auto gauge = run_gauge(truth_file, result)) {
    const PoseDifference shift = pose_difference(gauge->flange * *X_true, *X_true);
    fmt::print(
        "Against the X the run's corrected robot model implies (its flange is {:.4f} mm, {:.4f} deg off the "
        "true arm's, which X absorbs; the model's own error over the run's joints {:.4f} mm RMS):\n{}",
        shift.translation_mm, shift.rotation_deg, gauge->rms_mm,
        truth_comparison(gauge->flange * *X_true, X.to_isometry()));
  }
}

// CALIB START, SENSOR START, VERIFY START or ROBOT START (family "CALIB", ...); with `wait`, then its
// RESULT.
struct StartArgs {
  int poses = 0;
  std::string resume, target, from;  // from: ROBOT START's sensor run
};

int run_start(const Options& o, const std::string& family, const StartArgs& a, bool wait,
              const std::string& truth) {
  Client client(o);
  std::string line = family + " START";
  if (a.poses > 0) line += fmt::format(" poses={}", a.poses);
  if (!a.resume.empty()) line += " resume=" + a.resume;
  if (!a.target.empty()) line += " target=" + a.target;
  if (!a.from.empty()) line += " from=" + a.from;
  auto started = client.request(line);
  if (!started) return 2;
  if (!wait || !started->ok) return print(o, *started);
  if (!o.json)
    fmt::print("run {} started: {} poses\n", started->get("run").value_or("?"),
               started->get("poses").value_or("?"));
  auto end = wait_for_run(client);
  if (!end) return 2;
  if (!o.json)
    fmt::print(
        "run ended: state {}{}\n", end->get("state").value_or("?"),
        end->get("error").value_or("-") == "-" ? "" : fmt::format(" ({})", end->get("error").value_or("")));
  const bool done = end->get("state").value_or("") == "done";
  auto result = client.request(family + " RESULT");
  if (!result) return 2;
  if (!result->ok && done && family == "CALIB") {
    // A run that ended with a result not accepted (its reason is in `run ended` above): the run's own
    // result, from CALIB SOLVE, and its error; exit 3 says "done, not accepted".
    result = client.request("CALIB SOLVE");
    if (!result) return 2;
    print(o, *result);
    if (result->ok && !truth.empty() && !o.json) compare_with_truth(*result, truth);
    return 3;
  }
  const int code = print(o, *result);
  if (result->ok && !truth.empty() && !o.json) compare_with_truth(*result, truth);
  return done ? code : 1;
}

}  // namespace
}  // namespace handeye

int main(int argc, char** argv) {
  using namespace handeye;
  CLI::App app{"handeyectl: command handeyed over its PLC protocol (proto/PROTOCOL.md)"};
  Options o;
  app.add_option("--host", o.host, "The daemon's numeric address")->capture_default_str();
  app.add_option("--port", o.port, "The daemon's PLC port")->capture_default_str();
  app.add_flag("--json", o.json, "Print each reply as one JSON object");
  app.add_option("--timeout", o.timeout_s, "Seconds to wait for a reply")->capture_default_str();
  app.add_option("--token", o.token, "daemon.token, sent as AUTH first (better: the environment variable)")
      ->envname("HANDEYE_TOKEN");
  app.require_subcommand(1);
  int code = 0;
  auto simple = [&](const std::string& name, const std::string& line, const std::string& help) {
    app.add_subcommand(name, help)->callback([&code, &o, line] { code = one(o, line); });
  };
  simple("ping", "PING", "Is the daemon there, and which version");
  simple("status", "STATUS", "State, progress, current run, last error");
  simple("pose", "POSE", "The robot's flange pose (X,Y,Z,U,V,W)");
  simple("runs", "RUNS", "The recorded runs and their states");
  simple("help", "HELP", "The daemon's commands");
  std::string laser_state;
  auto* laser = app.add_subcommand("laser", "Switch the laser: on | off");
  laser->add_option("state", laser_state)->required()->check(CLI::IsMember({"on", "off"}, CLI::ignore_case));
  laser->callback([&] { code = one(o, "LASER " + laser_state); });
  const std::vector<std::string> taught_targets(proto::kTaughtTargets.begin(), proto::kTaughtTargets.end());
  std::string teach_target;
  auto* teach = app.add_subcommand("teach", "Teach a target: the flange's pose now becomes its taught pose");
  teach->add_option("target", teach_target, "circle, sphere, sawtooth, chessboard or chessboard_2")
      ->required()
      ->check(CLI::IsMember(taught_targets));
  teach->callback([&] { code = one(o, "TEACH target=" + teach_target); });
  std::string taught_target;
  auto* taught = app.add_subcommand("taught", "Where each taught pose comes from; with a target, that pose");
  taught->add_option("target", taught_target, "circle, sphere, sawtooth, chessboard or chessboard_2")
      ->check(CLI::IsMember(taught_targets));
  taught->callback(
      [&] { code = one(o, taught_target.empty() ? "TAUGHT" : "TAUGHT target=" + taught_target); });
  std::string capture_id;
  auto* capture = app.add_subcommand("capture", "Capture at the current pose (manual calibration)");
  capture->add_option("--id", capture_id, "The capture's id (default: the next number)");
  capture->callback([&] { code = one(o, capture_id.empty() ? "CAPTURE" : "CAPTURE id=" + capture_id); });
  std::string raw;
  auto* send = app.add_subcommand("send", "Send one protocol line as it is");
  send->add_option("line", raw)->required();
  send->callback([&] { code = one(o, raw); });

  StartArgs start_args;
  std::string truth;
  bool wait = false;
  // `calib start`, `sensor start`, `verify start` and `robot start`: the same options, and the targets a run
  // may be on.
  auto add_start = [&](CLI::App* family, const std::string& name, std::vector<std::string> targets) {
    auto* start = family->add_subcommand("start", "Start an automatic run (or resume one)");
    if (!targets.empty())
      start->add_option("--target", start_args.target, "The target to run on (default: the circle)")
          ->check(CLI::IsMember(targets));
    start->add_option("--poses", start_args.poses, "Number of poses (default: the configured plan)")
        ->check(CLI::Range(6, 500));
    start->add_option("--resume", start_args.resume, "Continue this interrupted run");
    if (name == "ROBOT")
      start->add_option("--from", start_args.from, "Calibrate from this sensor run's views (nothing moves)");
    start->add_flag("--wait", wait, "Follow the run to its end and print the result");
    start->add_option("--truth", truth,
                      "With --wait: compare the result's tool with this truth file (handeyed --sim)");
    start->callback([&, name] { code = run_start(o, name, start_args, wait, truth); });
  };
  auto* calib = app.add_subcommand("calib", "Hand-eye calibration runs")->require_subcommand(1);
  add_start(calib, "CALIB", {"circle", "sphere"});
  calib->add_subcommand("solve", "Solve the current run now")->callback([&] {
    code = one(o, "CALIB SOLVE");
  });
  calib->add_subcommand("abort", "Stop the running run")->callback([&] { code = one(o, "CALIB ABORT"); });
  auto* result = calib->add_subcommand("result", "The accepted result");
  result->add_option("--truth", truth, "Compare with this truth file (handeyed --sim)");
  result->callback([&] {
    Client client(o);
    auto r = client.request("CALIB RESULT");
    code = r ? print(o, *r) : 2;
    if (r && r->ok && !truth.empty() && !o.json) compare_with_truth(*r, truth);
  });
  auto* sensor = app.add_subcommand("sensor", "Sensor calibration runs (camera and laser plane, chessboard)")
                     ->require_subcommand(1);
  add_start(sensor, "SENSOR", {});
  auto* verification = app.add_subcommand("verify", "Verification runs (the active result on new poses)")
                           ->require_subcommand(1);
  add_start(verification, "VERIFY", {"circle", "sphere", "sawtooth"});
  verification->add_subcommand("result", "The newest verification")->callback([&] {
    code = one(o, "VERIFY RESULT");
  });
  sensor->add_subcommand("result", "The accepted sensor calibration")->callback([&] {
    code = one(o, "SENSOR RESULT");
  });
  auto* robot =
      app.add_subcommand("robot", "Robot calibration runs (the arm's geometric errors, chessboards)")
          ->require_subcommand(1);
  add_start(robot, "ROBOT", {});
  robot->add_subcommand("result", "The accepted robot calibration")->callback([&] {
    code = one(o, "ROBOT RESULT");
  });
  CLI11_PARSE(app, argc, argv);
  return code;
}
