#pragma once

// The estimator's internal state and components, reached from an Estimator for the back-end
// benchmarks (bench/bench_backend.cpp): they repeat one window solve or one marginalization of
// a recorded window with the production code. Internal to src/backend; nothing in the library
// uses it.

#include <cstddef>
#include <vector>

#include "estimator_state.h"
#include "marginalizer.h"
#include "problem_builder.h"

namespace vinsm::backend {

class EstimatorInternals {
 public:
  static EstimatorState& State(Estimator& estimator);
  static ProblemBuilder& Builder(Estimator& estimator);
  static Marginalizer& Slider(Estimator& estimator);
};

/// Every value ProblemBuilder::Solve writes (window states, inverse depths and their `active`
/// flags, calibration blocks, the solve's results and counters), captured from one state so
/// that the same solve can be started again from the same point. The window's frames and
/// features must be the same ones when it is restored.
class WindowValues {
 public:
  explicit WindowValues(const EstimatorState& s);
  void Restore(EstimatorState* s) const;

 private:
  std::vector<double> values_;
  std::vector<char> flags_;
  bool last_solve_failed_ = false;
  int last_active_features_ = 0;
  RunningStats ceres_ms_;  // the solve statistics before the solves a Restore undoes
  RunningStats solver_iterations_;
  std::vector<ModuleBackendStats> module_stats_;
};

}  // namespace vinsm::backend
