#pragma once
// A program of ours run as a real child process, as systemd or a user would: its stdout read line by line
// with a timeout, signals sent to it, its exit awaited. The destructor kills what is still running.

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace handeye::testing {

class ChildProcess {
 public:
  // argv[0] is a path; stderr goes to stderr_file when given (else it is inherited). extra_env entries
  // are "NAME=value".
  ChildProcess(std::vector<std::string> argv, std::string stderr_file = {},
               std::vector<std::string> extra_env = {});
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  // The next line of stdout, or nullopt at end of output or after the timeout.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  // Lines until one starts with `prefix` (that one is returned), or nullopt.
  std::optional<std::string> read_until(const std::string& prefix, std::chrono::milliseconds timeout);
  void signal(int sig);
  // The exit status (as from waitpid), or nullopt if it has not exited within the timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout);

 private:
  pid_t pid_ = -1;
  int out_fd_ = -1;
  std::string buffer_;
  std::optional<int> status_;
};

// A shell command run to its end: its exit status (-1 when it did not exit) and standard output (standard
// error too where the command says 2>&1).
struct CommandRun {
  int exit_code = -1;
  std::string output;
};
CommandRun run_command(const std::string& command);

// A free TCP port on 127.0.0.1 (bound, read back and released; good enough for tests run in turn).
int free_tcp_port();

}  // namespace handeye::testing
