#pragma once
// What each PLC command does. Runs on the io thread and never blocks it: work that touches the devices
// goes to the device worker (one thread, jobs in order), and its reply comes back through `reply`
// (called on the io thread). A command that would disturb a running or solving run gets ERR 409, and so
// does a control command while another client's is on the devices; a client's own commands are served in
// order, never refused for its previous one. POSE readings are shared: however many clients poll, at most
// one waits on the worker, so polling never holds control back.

#include <asio/io_context.hpp>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "daemon/access.hpp"
#include "daemon/calibrator.hpp"
#include "proto/protocol.hpp"

namespace handeye {

// One thread that runs jobs in the order posted, and on_idle() every `interval` (from the start of the last)
// whenever no job waits: jobs come first, however many are posted, and on_idle() runs only between them.
// It does not count as a job: a command posted meanwhile waits for it, it is not refused.
class Worker {
 public:
  Worker(std::function<void()> on_idle, std::chrono::milliseconds interval);
  ~Worker();  // finishes the job in hand, drops the rest
  void post(std::function<void()> job);

 private:
  void loop();
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
  bool stopping_ = false;
  std::function<void()> on_idle_;
  std::chrono::milliseconds interval_;
  std::thread thread_;
};

class Service {
 public:
  using Reply = std::function<void(proto::Reply reply)>;
  Service(asio::io_context& io, Calibrator& calibrator, RunStore& store, AccessPolicy access = {});
  ~Service();

  // `caller` is the connection's (AUTH marks it); `reply` may be called later, on the io thread.
  void handle(Caller& caller, const proto::Request& request, Reply reply);
  const AccessPolicy& access() const { return access_; }
  // For SIGTERM: abort a run, wait for the worker to finish its job.
  void shutdown();
  std::string status_line() const;  // the systemd STATUS= text

 private:
  // Between commands: the robot's keep-alive, and while a page watches the live view, its next frame.
  void idle();
  proto::Reply device_error(std::string_view command, const Error& e);
  bool busy() const;
  static proto::Reply guarded(const std::function<proto::Reply()>& job);
  // An automatic run of `kind` (CALIB START, SENSOR START) with their parameters.
  struct Start {
    RunKind kind;
    std::optional<int> poses;
    std::optional<std::string> resume;
    std::optional<TargetKind> target;  // none: the kind's usual one (or the resumed run's)
    std::optional<std::string> from =
        std::nullopt;  // ROBOT START from=: the sensor run whose views it reuses
  };
  std::optional<proto::Reply> run_automatic(const Start& start,
                                            const std::function<void(proto::Reply)>& post);
  // Runs job on the worker; its reply is delivered on the io thread.
  void on_worker(std::function<proto::Reply()> job, Reply reply);
  // The same for a control command of `caller`, which holds the devices until its reply is delivered.
  void on_devices(const Caller& caller, std::function<proto::Reply()> job, Reply reply);
  std::optional<proto::Reply> refused_busy(const Caller& caller, const proto::Request& request) const;

  // One per command.
  void on(const proto::Ping&, Reply reply);
  void on(const proto::Status&, Reply reply);
  void on(const proto::Laser& r, const Caller& caller, Reply reply);
  void on(const proto::Pose&, Reply reply);
  void on(const proto::Teach& r, const Caller& caller, Reply reply);
  void on(const proto::Taught& r, Reply reply);
  void on(const proto::Capture& r, const Caller& caller, Reply reply);
  void on(const proto::CalibStart& r, Reply reply);
  void on(const proto::CalibSolve&, const Caller& caller, Reply reply);
  void on(const proto::CalibResult&, Reply reply);
  void on(const proto::CalibAbort&, Reply reply);
  void on(const proto::SensorStart& r, Reply reply);
  void on(const proto::SensorResult&, Reply reply);
  void on(const proto::VerifyStart& r, Reply reply);
  void on(const proto::VerifyResult&, Reply reply);
  void on(const proto::RobotStart& r, Reply reply);
  void on(const proto::RobotResult&, Reply reply);
  void on(const proto::Runs&, Reply reply);
  void on(const proto::Auth& r, Caller& caller, Reply reply);
  void on(const proto::Help&, Reply reply);
  void on(const proto::Quit&, Reply reply);

  proto::Reply status() const;
  void run_pose(Reply reply, std::chrono::steady_clock::time_point deadline);
  proto::Reply taught(const std::optional<std::string>& target) const;
  proto::Reply result() const;
  proto::Reply verify_result() const;
  proto::Reply runs(int from) const;
  void start(const Start& start, Reply reply);
  void abort(Reply reply);

  asio::io_context& io_;
  Calibrator& calibrator_;
  RunStore& store_;
  std::unique_ptr<Worker> worker_;
  AccessPolicy access_;
  bool starting_ = false;  // a CALIB START is queued or connecting (io thread only)
  // The client whose control command is on the worker, until its reply is delivered (io thread only).
  std::optional<unsigned long> devices_owner_;
  int devices_pending_ = 0;          // its commands on the worker
  std::vector<Reply> pose_waiting_;  // POSE replies waiting on the one reading in hand (io thread only)
  LogThrottle device_log_;           // device failures of manual commands (worker only)
};

// The replies of the read commands whose values other interfaces publish too (MQTT), made here alone.
proto::Fields status_fields(const CalibStatus& status);   // STATUS's
proto::Reply sensor_result_reply(const RunStore& store);  // SENSOR RESULT: ERR 404 without a sensor run
proto::Reply robot_result_reply(const RunStore& store);   // ROBOT RESULT: ERR 404 without a robot run

// What an interface of the service beside the line protocol's (Modbus, HTTP) is given: the io thread its
// requests are posted to, the service, and what it reads itself from its own threads (Calibrator::status()
// and the RunStore, both thread-safe).
struct InterfaceParts {
  asio::io_context& io;
  Service& service;
  const Calibrator& calibrator;
  const RunStore& store;
  LiveView& live;  // the camera's image for the console (HTTP's live.jpg)
};

}  // namespace handeye
