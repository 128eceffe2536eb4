#include "solver_log.h"

#include <mutex>

#include <fmt/format.h>
#include <glog/logging.h>

namespace vinsm::cli {
namespace {

// The text Ceres 2.1 starts its linear-solver failure warning with
// (levenberg_marquardt_strategy.cc:115, "... Failed to compute a step: <why>").
constexpr const char* kLinearFailure = "Linear solver failure";

}  // namespace

void InitSolverLogging(const char* argv0) {
  static std::once_flag once;
  std::call_once(once, [argv0] {
    if (!google::IsGoogleLoggingInitialized()) google::InitGoogleLogging(argv0);
    // glog would otherwise write /tmp/<program>.<host>.<user>.log.<SEVERITY>.* files.
    for (int severity = google::GLOG_INFO; severity < google::NUM_SEVERITIES; ++severity) {
      google::SetLogDestination(severity, "");
    }
    FLAGS_logtostderr = false;
    FLAGS_alsologtostderr = false;
    FLAGS_stderrthreshold = google::GLOG_WARNING;
    FLAGS_minloglevel = google::GLOG_WARNING;  // Ceres' INFO lines are not worth formatting
  });
}

class SolverLogCapture::Sink : public google::LogSink {
 public:
  explicit Sink(Echo echo) : echo_(std::move(echo)) {}

  // The deprecated std::tm overload stays visible (-Woverloaded-virtual); glog calls this one.
  using google::LogSink::send;
  void send(google::LogSeverity severity, const char* /*full_filename*/, const char* base_filename,
            int line, const google::LogMessageTime& /*time*/, const char* message,
            std::size_t message_len) override {
    if (severity < google::GLOG_WARNING || severity >= google::GLOG_FATAL) return;
    const std::string text(message, message_len);
    const std::string where = fmt::format("{}:{}] {}", base_filename, line, text);
    const bool linear = text.rfind(kLinearFailure, 0) == 0;
    std::lock_guard<std::mutex> lock(mutex_);
    std::size_t& count = linear ? counts_.linear_failures : counts_.other;
    std::string& first = linear ? counts_.first_linear_failure : counts_.first_other;
    if (count++ == 0) first = where;
    if (echo_) {
      echo_(fmt::format("{}: ceres: {}", severity == google::GLOG_WARNING ? "warning" : "error",
                        where));
    }
  }

  SolverLogCounts counts() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return counts_;
  }

 private:
  const Echo echo_;
  mutable std::mutex mutex_;
  SolverLogCounts counts_;
};

SolverLogCapture::SolverLogCapture(Echo echo) : sink_(std::make_unique<Sink>(std::move(echo))) {
  InitSolverLogging("vinsm");  // without it glog writes every message to stderr
  previous_stderr_threshold_ = FLAGS_stderrthreshold;
  FLAGS_stderrthreshold = google::GLOG_FATAL;
  google::AddLogSink(sink_.get());
}

SolverLogCapture::~SolverLogCapture() {
  google::RemoveLogSink(sink_.get());
  FLAGS_stderrthreshold = previous_stderr_threshold_;
}

SolverLogCounts SolverLogCapture::counts() const { return sink_->counts(); }

}  // namespace vinsm::cli
