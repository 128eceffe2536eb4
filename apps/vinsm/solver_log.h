// Ceres' glog messages in `vinsm run`: counted and summarised instead of printed raw.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

namespace vinsm::cli {

/// Initializes glog for the process, once (main() calls it before any command runs): no log
/// files, and messages outside a SolverLogCapture reach stderr from WARNING up as plain glog
/// lines (without glog's "Logging before InitGoogleLogging()" line). Safe to call again.
void InitSolverLogging(const char* argv0);

/// What Ceres logged at WARNING or ERROR while a SolverLogCapture was installed.
struct SolverLogCounts {
  /// "Linear solver failure" warnings: Ceres could not factor the normal equations of one
  /// trust-region step (e.g. dense Cholesky of a matrix that is not positive definite); the
  /// Levenberg-Marquardt strategy then retries with more damping.
  std::size_t linear_failures = 0;
  std::size_t other = 0;             ///< every other warning or error
  std::string first_linear_failure;  ///< "file.cc:line] text" of the first of each kind
  std::string first_other;

  std::size_t total() const { return linear_failures + other; }
};

/// While in scope, Ceres' glog messages at WARNING and ERROR go to this object's counts
/// instead of stderr (FATAL still reaches stderr: it aborts). `echo`, when given, also receives
/// each message as one line (`vinsm run --verbose`). Owned by the run, so the counts are that
/// run's; at most one should be installed at a time. Thread-safe: glog calls it from whichever
/// thread logged (the real-time driver solves on its back-end thread). `echo` calls are
/// serialised, made with glog's lock and the capture's held: `echo` must not log through glog.
class SolverLogCapture {
 public:
  using Echo = std::function<void(const std::string& line)>;

  explicit SolverLogCapture(Echo echo = nullptr);
  ~SolverLogCapture();
  SolverLogCapture(const SolverLogCapture&) = delete;
  SolverLogCapture& operator=(const SolverLogCapture&) = delete;

  /// The counts so far.
  SolverLogCounts counts() const;

 private:
  class Sink;
  std::unique_ptr<Sink> sink_;
  int previous_stderr_threshold_;
};

}  // namespace vinsm::cli
