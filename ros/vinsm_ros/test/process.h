#pragma once

// Child processes of the ROS tests: each in its own process group, stopped (with everything it
// started, found through /proc) when the handle goes out of scope, also when a test fails.

#include <signal.h>
#include <sys/types.h>

#include <string>
#include <vector>

namespace vinsm::testing {

class ChildProcess {
 public:
  /// Starts argv[0] (searched on PATH) with stdout and stderr to `log_path`. Throws
  /// vinsm::Error when fork fails; a failed exec shows as exit code 127.
  ChildProcess(const std::vector<std::string>& argv, const std::string& log_path);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  /// True while the process has not exited. Reaps it when it has.
  bool Running();
  /// Waits up to timeout_s for the exit; true if it exited (exit_code() is then valid).
  bool Wait(double timeout_s);
  int exit_code() const { return exit_code_; }
  /// Sends `sig` to the process group and to every descendant (roslaunch starts its nodes in
  /// sessions of their own), waits up to grace_s, then SIGKILLs whatever is left. Idempotent.
  void Stop(int sig = SIGINT, double grace_s = 5.0);
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int exit_code_ = -1;
};

/// The pids of all descendants of `pid` (children, grandchildren, ...), from /proc.
std::vector<pid_t> Descendants(pid_t pid);

/// A TCP port that was free a moment ago (bound to port 0 and released).
int FreePort();

/// Full path of an executable found on PATH, or "".
std::string FindOnPath(const std::string& name);

}  // namespace vinsm::testing
