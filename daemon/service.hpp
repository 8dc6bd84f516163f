#pragma once
// What each PLC command does. Runs on the io thread and never blocks it: work that touches the devices
// goes to the device worker (one thread, jobs in order), and its reply comes back through `reply`
// (called on the io thread). A command that would disturb a running or solving run gets ERR 409.

#include <asio/io_context.hpp>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "daemon/calibrator.hpp"
#include "proto/protocol.hpp"

namespace handeye {

// One thread that runs jobs in the order posted; after `interval` with none, on_idle() (which does not
// count as a job: a command posted meanwhile waits for it, it is not refused).
class Worker {
 public:
  Worker(std::function<void()> on_idle, std::chrono::milliseconds interval);
  ~Worker();  // finishes the job in hand, drops the rest
  void post(std::function<void()> job);
  bool idle() const;

 private:
  void loop();
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
  bool running_job_ = false;
  bool stopping_ = false;
  std::function<void()> on_idle_;
  std::chrono::milliseconds interval_;
  std::thread thread_;
};

class Service {
 public:
  using Reply = std::function<void(std::string line)>;
  Service(asio::io_context& io, Calibrator& calibrator, RunStore& store);
  ~Service();

  void handle(const proto::Request& request, Reply reply);
  // For SIGTERM: abort a run, wait for the worker to finish its job.
  void shutdown();
  std::string status_line() const;  // the systemd STATUS= text

 private:
  bool busy() const;
  static std::string guarded(const std::function<std::string()>& job);
  // An automatic run of `kind` (CALIB START, SENSOR START) with their parameters.
  struct Start {
    std::string_view kind;
    std::optional<int> poses;
    std::optional<std::string> resume;
    std::optional<TargetKind> target;  // none: the kind's usual one (or the resumed run's)
  };
  std::string run_automatic(const Start& start, const std::function<void(std::string)>& post);
  // Runs job on the worker; its reply line is delivered on the io thread.
  void on_worker(std::function<std::string()> job, Reply reply);

  // One per command.
  void on(const proto::Ping&, Reply reply);
  void on(const proto::Status&, Reply reply);
  void on(const proto::Laser& r, Reply reply);
  void on(const proto::Pose&, Reply reply);
  void on(const proto::Capture& r, Reply reply);
  void on(const proto::CalibStart& r, Reply reply);
  void on(const proto::CalibSolve&, Reply reply);
  void on(const proto::CalibResult&, Reply reply);
  void on(const proto::CalibAbort&, Reply reply);
  void on(const proto::SensorStart& r, Reply reply);
  void on(const proto::SensorResult&, Reply reply);
  void on(const proto::VerifyStart& r, Reply reply);
  void on(const proto::VerifyResult&, Reply reply);
  void on(const proto::Runs&, Reply reply);
  void on(const proto::Help&, Reply reply);
  void on(const proto::Quit&, Reply reply);

  std::string status() const;
  void run_pose(Reply reply, std::chrono::steady_clock::time_point deadline);
  std::string result() const;
  std::string sensor_result() const;
  std::string verify_result() const;
  std::string runs(int from) const;
  void start(const Start& start, Reply reply);
  void abort(Reply reply);

  asio::io_context& io_;
  Calibrator& calibrator_;
  RunStore& store_;
  std::unique_ptr<Worker> worker_;
  bool starting_ = false;  // a CALIB START is queued or connecting (io thread only)
};

}  // namespace handeye
