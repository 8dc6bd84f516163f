#include "daemon/service.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <asio/post.hpp>
#include <asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include <future>

#include "calib/result_format.hpp"
#include "calib/sawtooth.hpp"
#include "daemon/codes.hpp"

namespace handeye {
namespace {

// A verification of a fixed point (handeye-verify/1): K, the points used of those recorded, the mean and
// the largest deviation.
void scatter_fields(const nlohmann::json& r, proto::Fields& fields) {
  const double mean[] = {r.at("mean_base").at(0).get<double>(), r.at("mean_base").at(1).get<double>(),
                         r.at("mean_base").at(2).get<double>()};
  fields.add("K", proto::format_number(r.at("K_mm").get<double>(), proto::kFitDecimals))
      .add("n", fmt::format("{}/{}", r.at("points_base").size(), r.value("captures_recorded", 0)))
      .add("mean", proto::format_numbers(mean, proto::kPoseDecimals))
      .add("max_dev", proto::format_number(r.at("max_deviation_mm").get<double>(), proto::kFitDecimals));
}

// A gauge measurement (handeye-measure/1): the crest points used of the captures recorded, the RMS
// spacing error, and the paper's EF, CD, AB (mean over the rounds), "-" where not measured.
void gauge_fields(const nlohmann::json& r, proto::Fields& fields) {
  size_t used = 0;
  for (const auto& c : r.at("crests")) used += c.at("points_base").size();
  const auto number = [](const nlohmann::json& v) {
    return v.is_number() ? proto::format_number(v.get<double>(), proto::kFitDecimals) : std::string("-");
  };
  fields.add("n", fmt::format("{}/{}", used, r.value("captures_recorded", 0)))
      .add("rmse", number(r.at("rmse_mm")));
  for (const char* name : {"EF", "CD", "AB"}) {
    const auto& t = r.at("table4");
    fields.add(name, t.contains(name) && t[name].is_object() ? number(t[name].at("measured_mm")) : "-");
  }
}

// The protocol parsed the name: it is one of the target kinds.
std::optional<TargetKind> target_kind(const std::optional<std::string>& name) {
  return name ? parse_target_kind(*name) : std::nullopt;
}

using proto::Code;
using proto::Fields;

std::string pose_text(const EpsonPose& p) {
  const double v[] = {p.x_mm, p.y_mm, p.z_mm, p.u_deg, p.v_deg, p.w_deg};
  return proto::format_numbers(v, proto::kPoseDecimals);
}

std::string json_numbers(const nlohmann::json& a, int decimals) {
  std::vector<double> v;
  for (const auto& x : a) v.push_back(x.is_number() ? x.get<double>() : std::nan(""));
  return proto::format_numbers(v, decimals);
}

// How far a result's X is from the AX = XB estimate of the sensor run whose model it used: "mm,deg",
// "-" when it has none.
std::string vs_sensor(const std::optional<std::array<double, 2>>& check) {
  return check ? proto::format_numbers(*check, proto::kFitDecimals) : std::string("-");
}

// The ERR reply for an error: its code follows the kind (daemon/codes.hpp), never the message.
proto::Reply error_reply(const Error& e) {
  return proto::err_reply(protocol_code(e.kind), e.message);
}

// A capture whose centre was measured is OK, accepted or missed; one that could not be measured is 422.
proto::Reply capture_reply(const CaptureOutcome& c, int accepted) {
  const CaptureMeasurement& m = c.measurement;
  if (!m.measured())
    return proto::err_reply(Code::rejected, fmt::format("capture {} not usable: {}", c.id, m.reason));
  const double p[] = {m.p_sensor.x(), m.p_sensor.y(), m.p_sensor.z()};
  return proto::ok_reply(Fields()
                             .add("id", c.id)
                             .add("captures", accepted)
                             .add("point", proto::format_numbers(p, proto::kPoseDecimals))
                             .add("miss_mm", proto::format_number(m.miss_mm, proto::kPoseDecimals))
                             .add("accepted", m.accepted() ? "yes" : "no"));
}

// A target's taught pose, where it comes from ("-": it has none), and the joints TEACH read ("-": none).
Fields taught_fields(TaughtTarget target, const std::optional<TaughtPose>& taught) {
  const auto& joints = taught ? taught->flange.joints : std::nullopt;
  return Fields()
      .add("target", to_string(target))
      .add("source", taught ? to_string(taught->source) : "-")
      .add("pose", taught ? pose_text(taught->flange.pose) : "-")
      .add("joints", joints ? proto::format_numbers(*joints, proto::kPoseDecimals) : "-");
}

proto::Reply solve_reply(const RunOutcome& o) {
  const SolveReport& r = *o.hand_eye;
  Fields f;
  f.add("run", o.run)
      .add("K", proto::format_number(r.K_mm, proto::kFitDecimals))
      .add("rms", proto::format_number(r.rms_mm, proto::kFitDecimals))
      .add("tool", pose_text(r.tool))
      .add("used", fmt::format("{}/{}", r.used_count(), o.recorded))
      .add("accepted", o.accepted ? "yes" : "no")
      .add("vs_sensor", vs_sensor(hand_eye_check_of(o.document)));
  return proto::ok_reply(f);
}

// A RESULT reply of a run's result.json; a file without the fields it needs is an internal error naming it.
proto::Reply result_reply(const RunStore& store, const nlohmann::json& result,
                          const std::function<Fields(const nlohmann::json&)>& fields) {
  try {
    return proto::ok_reply(fields(result));
  } catch (const nlohmann::json::exception& e) {
    return proto::err_reply(
        Code::internal,
        fmt::format("{}: {}", (store.data_dir() / "runs" / result.value("run", "?") / "result.json").string(),
                    e.what()));
  }
}

// The live view's grabs come at this pace while a page watches: four a second, at least the two of
// DESIGN.md 14 between commands. The robot's keep-alive is its driver's to pace (a no-op when not due).
constexpr std::chrono::milliseconds kIdleInterval{250};

}  // namespace

Worker::Worker(std::function<void()> on_idle, std::chrono::milliseconds interval)
    : on_idle_(std::move(on_idle)), interval_(interval), thread_([this] { loop(); }) {}

Worker::~Worker() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    jobs_.clear();
  }
  wake_.notify_one();
  thread_.join();
}

void Worker::post(std::function<void()> job) {
  {
    std::lock_guard lock(mutex_);
    jobs_.push_back(std::move(job));
  }
  wake_.notify_one();
}

void Worker::loop() {
  std::unique_lock lock(mutex_);
  auto due = std::chrono::steady_clock::now() + interval_;
  while (true) {
    if (!wake_.wait_until(lock, due, [this] { return stopping_ || !jobs_.empty(); })) {
      lock.unlock();
      due = std::chrono::steady_clock::now() + interval_;
      on_idle_();
      lock.lock();
      continue;
    }
    if (stopping_) return;
    std::function<void()> job = std::move(jobs_.front());
    jobs_.pop_front();
    lock.unlock();
    job();
    lock.lock();
  }
}

Service::Service(asio::io_context& io, Calibrator& calibrator, RunStore& store, AccessPolicy access)
    : io_(io),
      calibrator_(calibrator),
      store_(store),
      worker_(std::make_unique<Worker>([this] { idle(); }, kIdleInterval)),
      access_(std::move(access)) {}

void Service::idle() {
  calibrator_.keep_alive();
  calibrator_.grab_live();
}

Service::~Service() = default;

bool Service::busy() const {
  return starting_ || calibrator_.status().busy();
}

// A bug or an unexpected system error in one command must not end the service: ERR 500, logged.
proto::Reply Service::guarded(const std::function<proto::Reply()>& job) {
  try {
    return job();
  } catch (const std::exception& e) {
    spdlog::error("internal error: {}", e.what());
    return proto::err_reply(Code::internal,
                            fmt::format("internal error: {} (see the daemon's log)", e.what()));
  }
}

void Service::on_worker(std::function<proto::Reply()> job, Reply reply) {
  worker_->post([this, job = std::move(job), reply = std::move(reply)] {
    proto::Reply r = guarded(job);
    asio::post(io_, [reply, r = std::move(r)] { reply(r); });
  });
}

void Service::on_devices(const Caller& caller, std::function<proto::Reply()> job, Reply reply) {
  devices_owner_ = caller.id;
  ++devices_pending_;
  // Released before the reply goes out, so that the client's next command finds the devices free; a
  // client with several queued (Modbus writes without waiting) holds them until the last is answered.
  on_worker(std::move(job), [this, reply = std::move(reply)](proto::Reply r) {
    if (--devices_pending_ == 0) devices_owner_.reset();
    reply(std::move(r));
  });
}

// ERR 409 for a control command that would disturb a run or another client's command; none when it may go.
std::optional<proto::Reply> Service::refused_busy(const Caller& caller, const proto::Request& request) const {
  if (busy()) {
    const CalibStatus s = calibrator_.status();
    return proto::err_reply(
        Code::busy, fmt::format("run {} is {} ({}/{}): {} refused until it ends or CALIB ABORT", s.run,
                                status_word(s.state), s.progress, s.total, proto::name(request)));
  }
  if (devices_owner_ && *devices_owner_ != caller.id)
    return proto::err_reply(
        Code::busy,
        fmt::format("{} refused: another client's command is using the devices", proto::name(request)));
  return std::nullopt;
}

void Service::handle(Caller& caller, const proto::Request& request, Reply reply) {
  if (auto refused = refusal(access_, caller, request)) {
    spdlog::warn("{}: {} refused: {}", caller.peer, proto::name(request), refused->message);
    return reply(*refused);
  }
  if (proto::refused_while_busy(request))
    if (auto refused = refused_busy(caller, request)) return reply(*refused);
  proto::Reply failure = guarded([&] {
    std::visit(
        [&](const auto& r) {
          if constexpr (requires { on(r, caller, reply); })
            on(r, caller, reply);
          else
            on(r, reply);
        },
        request);
    return proto::ok_reply({});
  });
  if (!failure.ok) reply(failure);
}

void Service::on(const proto::Ping&, Reply reply) {
  reply(proto::ok_reply(Fields().word("pong").add("version", HANDEYE_VERSION)));
}

void Service::on(const proto::Status&, Reply reply) {
  reply(status());
}

// A device's failure in a manual command, logged with its code (at most a few a command and period: a
// client retrying a dead device in a loop must not flood the journal); on the worker only.
proto::Reply Service::device_error(std::string_view command, const Error& e) {
  const proto::Reply r = error_reply(e);
  int suppressed = 0;
  if (device_log_.allow(std::string(command), std::chrono::steady_clock::now(), suppressed))
    spdlog::warn("{}: ERR {} {}{}", command, static_cast<int>(r.code), e.message,
                 suppressed ? fmt::format(" ({} more failures of {} not logged)", suppressed, command) : "");
  return r;
}

void Service::on(const proto::Laser& r, const Caller& caller, Reply reply) {
  on_devices(
      caller,
      [this, on = r.on] {
        auto ok = calibrator_.set_laser(on);
        return ok ? proto::ok_reply(Fields().add("laser", on ? "on" : "off"))
                  : device_error("LASER", ok.error());
      },
      reply);
}

void Service::on(const proto::Pose&, Reply reply) {
  if (busy()) return run_pose(reply, std::chrono::steady_clock::now() + std::chrono::seconds(10));
  pose_waiting_.push_back(std::move(reply));
  if (pose_waiting_.size() > 1) return;  // the reading in hand answers this one too
  on_worker(
      [this] {
        auto p = calibrator_.pose();
        return p ? proto::ok_reply(Fields().add("pose", pose_text(*p))) : device_error("POSE", p.error());
      },
      [this](const proto::Reply& r) {
        for (const Reply& waiting : std::exchange(pose_waiting_, {})) waiting(r);
      });
}

// The protocol parsed the name, so it is one of the taught targets.
void Service::on(const proto::Teach& r, const Caller& caller, Reply reply) {
  const TaughtTarget target = parse_taught_target(r.target).value();
  on_devices(
      caller,
      [this, target] {
        auto taught = calibrator_.teach(target);
        if (!taught) return device_error("TEACH", taught.error());
        spdlog::info("TEACH: {} taught at {}", to_string(target), pose_text(taught->flange.pose));
        return proto::ok_reply(taught_fields(target, *taught));
      },
      reply);
}

void Service::on(const proto::Taught& r, Reply reply) {
  reply(taught(r.target));
}

void Service::on(const proto::Capture& r, const Caller& caller, Reply reply) {
  on_devices(
      caller,
      [this, id = r.id] {
        auto c = calibrator_.capture(id);
        return c ? capture_reply(*c, calibrator_.status().captures) : device_error("CAPTURE", c.error());
      },
      reply);
}

void Service::on(const proto::CalibStart& r, Reply reply) {
  start({RunKind::automatic, r.poses, r.resume, target_kind(r.target)}, reply);
}

void Service::on(const proto::SensorStart& r, Reply reply) {
  start({RunKind::sensor, r.poses, r.resume, std::nullopt}, reply);
}

void Service::on(const proto::SensorResult&, Reply reply) {
  reply(sensor_result_reply(store_));
}

void Service::on(const proto::VerifyStart& r, Reply reply) {
  start({RunKind::verify, r.poses, r.resume, target_kind(r.target)}, reply);
}

void Service::on(const proto::VerifyResult&, Reply reply) {
  reply(verify_result());
}

void Service::on(const proto::RobotStart& r, Reply reply) {
  start({RunKind::robot, r.poses, r.resume, std::nullopt, r.from}, reply);
}

void Service::on(const proto::RobotResult&, Reply reply) {
  reply(robot_result_reply(store_));
}

void Service::on(const proto::CalibSolve&, const Caller& caller, Reply reply) {
  if (calibrator_.status().run.empty())
    return reply(proto::err_reply(Code::not_found, "no run to solve: CAPTURE at some poses, or CALIB START"));
  on_devices(
      caller,
      [this] {
        auto o = calibrator_.solve_current();
        return o ? solve_reply(*o) : error_reply(o.error());
      },
      reply);
}

void Service::on(const proto::CalibResult&, Reply reply) {
  reply(result());
}

void Service::on(const proto::CalibAbort&, Reply reply) {
  abort(reply);
}

void Service::on(const proto::Runs& r, Reply reply) {
  reply(runs(r.from));
}

// A wrong token is answered after a second, so that guessing it costs a second a try on each connection.
void Service::on(const proto::Auth& r, Caller& caller, Reply reply) {
  if (access_.token.empty()) return reply(proto::ok_reply(Fields().add("auth", "not_required")));
  caller.authenticated = token_matches(access_.token, r.token);
  if (caller.authenticated) {
    spdlog::info("{}: authenticated", caller.peer);
    return reply(proto::ok_reply(Fields().word("auth")));
  }
  spdlog::warn("{}: AUTH with a wrong token", caller.peer);
  auto timer = std::make_shared<asio::steady_timer>(io_, std::chrono::seconds(1));
  timer->async_wait([timer, reply](const asio::error_code&) {
    reply(proto::err_reply(Code::unauthorized, "wrong token"));
  });
}

void Service::on(const proto::Help&, Reply reply) {
  reply(proto::ok_reply(Fields().add("commands", fmt::format("{}", fmt::join(proto::kCommandNames, ",")))));
}

void Service::on(const proto::Quit&, Reply reply) {
  reply(proto::ok_reply(Fields().word("bye")));
}

// While a run holds the robot, POSE answers with the run's latest reading (which it takes after every
// move), waiting for the first one.
void Service::run_pose(Reply reply, std::chrono::steady_clock::time_point deadline) {
  const CalibStatus s = calibrator_.status();
  if (s.pose) return reply(proto::ok_reply(Fields().add("pose", pose_text(*s.pose))));
  if (std::chrono::steady_clock::now() > deadline || !busy())
    return reply(proto::err_reply(Code::unavailable, "the run has not read the robot's pose"));
  auto timer = std::make_shared<asio::steady_timer>(io_, std::chrono::milliseconds(50));
  timer->async_wait([this, timer, reply, deadline](const asio::error_code&) { run_pose(reply, deadline); });
}

// The error text is cut to what the line has room for.
proto::Fields status_fields(const CalibStatus& s) {
  Fields fields = Fields()
                      .add("state", status_word(s.state))
                      .add("progress", fmt::format("{}/{}", s.progress, s.total))
                      .add("run", s.run.empty() ? "-" : s.run)
                      .add("phase", to_string(s.phase))
                      .add("captures", s.captures)
                      .add("result", s.result.empty() ? "-" : s.result)
                      .add("error", s.error ? s.error->message : "-")
                      .add("capture_ms", fmt::format("{:.0f}", s.capture_ms));
  proto::shorten_to_fit(fields, "error");
  return fields;
}

proto::Reply Service::status() const {
  return proto::ok_reply(status_fields(calibrator_.status()));
}

std::string Service::status_line() const {
  const CalibStatus s = calibrator_.status();
  if (s.state == RunState::running)
    return fmt::format("run {}: pose {}/{} ({})", s.run, s.progress, s.total, to_string(s.phase));
  return fmt::format("{}{}{}", status_word(s.state), s.result.empty() ? "" : ", result from run ", s.result);
}

proto::Reply Service::result() const {
  const auto r = store_.active_result();
  if (!r)
    return proto::err_reply(Code::not_found,
                            "no accepted result yet: run CALIB START or CAPTURE + CALIB SOLVE");
  return proto::ok_reply(Fields()
                             .add("run", r->run.empty() ? "-" : r->run)
                             .add("K", proto::format_number(r->K_mm, proto::kFitDecimals))
                             .add("rms", proto::format_number(r->rms_mm, proto::kFitDecimals))
                             .add("tool", proto::format_numbers(r->tool_xyzuvw, proto::kPoseDecimals))
                             .add("std_t", proto::format_numbers(r->std_translation_mm, proto::kFitDecimals))
                             .add("std_r", proto::format_numbers(r->std_rotation_deg, proto::kFitDecimals))
                             .add("used", fmt::format("{}/{}", r->used, r->recorded))
                             .add("vs_sensor", vs_sensor(r->vs_sensor)));
}

// Where each target's taught pose comes from; with a target, that pose.
proto::Reply Service::taught(const std::optional<std::string>& name) const {
  const TaughtPoses& poses = calibrator_.taught();
  if (auto problem = poses.problem()) return error_reply(*problem);
  if (name) {
    const TaughtTarget target = parse_taught_target(*name).value();
    return proto::ok_reply(taught_fields(target, poses.of(target)));
  }
  Fields fields;
  for (const TaughtTarget target : kEveryTaughtTarget) {
    const auto taught = poses.of(target);
    fields.add(to_string(target), taught ? to_string(taught->source) : "-");
  }
  return proto::ok_reply(std::move(fields));
}

// The newest verification run's result: the fixed point's scatter, or the gauge's spacings.
proto::Reply Service::verify_result() const {
  const auto latest = store_.latest_run(RunKind::verify);
  if (!latest) return proto::err_reply(Code::not_found, "no verification yet: run VERIFY START");
  const RunRecord& run = latest->record;
  if (!latest->result)
    return proto::err_reply(
        run.state == RunState::running || run.state == RunState::solving ? Code::busy : Code::not_found,
        fmt::format(
            "verification {} is {} and has no result{}", run.id, status_word(run.state),
            run.state == RunState::running || run.state == RunState::solving ? " yet" : " (STATUS: why)"));
  return result_reply(store_, *latest->result, [](const nlohmann::json& r) {
    Fields fields;
    fields.add("run", r.value("run", "-")).add("target", r.value("target", "circle"));
    if (r.value("format", "") == kMeasureFormat)
      gauge_fields(r, fields);
    else
      scatter_fields(r, fields);
    return fields.add("result", r.value("result_run", "-"))
        .add("passed", r.value("accepted", false) ? "yes" : "no");
  });
}

proto::Reply sensor_result_reply(const RunStore& store) {
  const auto r = store.active_sensor_result();
  if (!r)
    return proto::err_reply(Code::not_found,
                            "no accepted sensor calibration yet: run SENSOR START (the configured "
                            "sensor.yaml is in use)");
  return result_reply(store, *r, [](const nlohmann::json& doc) {
    int used = 0;
    for (const auto& v : doc.at("views")) used += v.value("used", false) ? 1 : 0;
    const auto tool = doc.contains("hand_eye")
                          ? json_numbers(doc.at("hand_eye").at("tool_xyzuvw"), proto::kPoseDecimals)
                          : std::string("-");
    return Fields()
        .add("run", doc.value("run", "-"))
        .add("rms_px", proto::format_number(doc.at("reprojection_rms_px").get<double>(), proto::kFitDecimals))
        .add("plane_rms_mm",
             proto::format_number(doc.at("laser_plane_rms_mm").get<double>(), proto::kFitDecimals))
        .add("tool", tool)
        .add("views", fmt::format("{}/{}", used, doc.value("captures_recorded", used)));
  });
}

// The active robot model's run (DESIGN.md 13): the corrected and nominal reprojection RMS, the kinematic
// parameters identified, X relative to the corrected flange, the views used.
proto::Reply robot_result_reply(const RunStore& store) {
  const auto r = store.active_robot_result();
  if (!r)
    return proto::err_reply(Code::not_found,
                            "no accepted robot calibration yet: run ROBOT START (the controller's poses are "
                            "in use)");
  return result_reply(store, *r, [](const nlohmann::json& doc) {
    const auto& rms = doc.at("reprojection_rms_px");
    const int views = static_cast<int>(doc.at("views").size());
    return Fields()
        .add("run", doc.value("run", "-"))
        .add("rms_px", proto::format_number(rms.at("corrected").get<double>(), proto::kFitDecimals))
        .add("rms_px_nominal", proto::format_number(rms.at("nominal").get<double>(), proto::kFitDecimals))
        .add("identified", static_cast<int>(doc.at("identified").size()))
        .add("tool", json_numbers(doc.at("tool_xyzuvw"), proto::kPoseDecimals))
        .add("views", fmt::format("{}/{}", views, doc.value("captures_recorded", views)));
  });
}

// As many runs from `from` on as fit in one reply line; next= says where the next page starts. Only the
// runs that may fit are taken from the store's index: a request costs a page, however many runs there are.
proto::Reply Service::runs(int from) const {
  constexpr size_t kShortestItem = 6;  // "a:done"
  const size_t first = static_cast<size_t>(from);
  const RunStore::Page runs = store_.list(first, proto::kMaxReplyBody / kShortestItem);
  const auto page = [&](size_t count) {
    std::vector<std::string> items;
    for (size_t i = 0; i < count; ++i)
      items.push_back(fmt::format("{}:{}", runs.runs[i].id, to_string(runs.runs[i].state)));
    const size_t next = first + count;
    return Fields()
        .add("runs", fmt::format("{}", fmt::join(items, ",")))
        .add("total", static_cast<int>(runs.total))
        .add("next", next < runs.total ? std::to_string(next) : "-");
  };
  size_t count = 0;
  while (count < runs.runs.size() && proto::format_ok(page(count + 1)).size() <= proto::kMaxReplyBody)
    ++count;
  return proto::ok_reply(page(count));
}

void Service::start(const Start& start, Reply reply) {
  if (start.resume)
    if (auto ok = calibrator_.resumable(*start.resume, start.kind); !ok)
      return reply(error_reply(ok.error()));
  // The reply goes out once the run is on disk; the run goes on in the worker after it. Until then the
  // service counts as busy, so that POSE and CALIB ABORT meanwhile act on this run.
  starting_ = true;
  calibrator_.arm();
  worker_->post([this, start, reply] {
    bool replied = false;
    auto post = [&](proto::Reply r) {
      replied = true;
      asio::post(io_, [this, reply, r = std::move(r)] {
        starting_ = false;
        reply(r);
      });
    };
    proto::Reply failure = guarded([&] { return run_automatic(start, post).value_or(proto::ok_reply({})); });
    if (!replied) post(failure);
  });
}

// The run on the worker: posts one reply (its start), then goes on; why it did not start is returned.
std::optional<proto::Reply> Service::run_automatic(const Start& start,
                                                   const std::function<void(proto::Reply)>& post) {
  auto started = [&](const std::string& id, int total) {
    spdlog::info("{} run {}: started, {} poses", to_string(start.kind), id, total);
    post(proto::ok_reply(Fields().add("run", id).add("poses", total)));
  };
  auto outcome = start.from ? calibrator_.robot_from(*start.from, started)
                            : calibrator_.run_auto(start.kind, start.target, start.poses.value_or(0),
                                                   start.resume, started);
  if (!outcome) {
    spdlog::error("run: {}", outcome.error().message);
    return error_reply(outcome.error());
  }
  spdlog::info("run {}: {}", outcome->run, outcome->brief());
  return std::nullopt;
}

void Service::abort(Reply reply) {
  const auto state_reply = [this] {
    return proto::ok_reply(Fields().add("state", status_word(calibrator_.status().state)));
  };
  if (!busy() || calibrator_.status().state == RunState::solving)
    return reply(state_reply());  // nothing to stop
  calibrator_.request_abort();
  on_worker(state_reply, reply);  // answered once the run has stopped (after the move in hand)
}

void Service::shutdown() {
  calibrator_.request_stop();
  worker_.reset();
}

}  // namespace handeye
