#pragma once
// A child process started by a tool (the virtual arm, rhpd, cyclictest, stress-ng): spawned with
// its output in a file, optionally at SCHED_FIFO, and never left behind — the destructor
// terminates (SIGTERM, then SIGKILL) and reaps it.

#include <sys/types.h>

#include <string>
#include <vector>

namespace rhp::app {

struct ChildOptions {
  std::string output_path;  ///< the child's stdout goes here (created/truncated); empty: inherited
  bool stderr_to_output = false;  ///< stderr to the same file (needs output_path)
  int fifo_priority = 0;  ///< > 0: start at SCHED_FIFO; if not permitted, at normal priority
};

class ChildProcess {
 public:
  /// Starts argv[0] (searched in PATH) with `argv`. Throws std::runtime_error if it cannot start.
  ChildProcess(const std::vector<std::string>& argv, const ChildOptions& options = {});
  ~ChildProcess();  ///< terminate(2.0)
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  [[nodiscard]] pid_t pid() const noexcept { return pid_; }
  /// True while the child has not exited (reaps it, without waiting, once it has).
  [[nodiscard]] bool running();
  /// Waits for the exit; returns the exit code, or -signal if a signal ended it.
  int wait();
  /// SIGTERM, up to `timeout_s` for the exit, then SIGKILL; returns what wait() returns.
  int terminate(double timeout_s = 2.0);

 private:
  void reaped(int wait_status);

  pid_t pid_ = -1;
  int status_ = 0;
};

}  // namespace rhp::app
