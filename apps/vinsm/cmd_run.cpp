// `vinsm run`: the whole estimator on a dataset folder or bag; camera-rate odometry + summary.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>

#include <sys/ioctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

#include "bag_input.h"
#include "commands.h"
#include "solver_log.h"
#include "vinsm/backend/landmark.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/memory.h"
#include "vinsm/core/running_stats.h"
#include "vinsm/core/time.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/json_writer.h"
#include "vinsm/io/tracks.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/realtime_runner.h"
#include "vinsm/pipeline/vio_runner.h"

namespace vinsm::cli {
namespace {

struct RunArgs {
  std::string dataset;
  std::string rig;
  std::string config;
  std::string out;
  std::string cameras;
  std::string tracks;
  std::string landmarks;
  bool no_allocation = false;
  bool no_priority = false;
  bool quiet = false;
  bool verbose = false;
  bool realtime = false;
  double realtime_speed = 1.0;
  bool solve_every_frame = false;
};

// "0,2" or "front,down" -> module indices of the rig.
std::vector<int> ParseCameras(const std::string& text, const RigConfig& rig) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    int index = rig.ModuleIndex(item);
    if (index < 0) {
      const bool numeric = std::all_of(item.begin(), item.end(), ::isdigit);
      if (!numeric) {
        throw Error("--cameras: '" + item + "' is neither a module id nor an index of " +
                    rig.source);
      }
      index = std::stoi(item);
    }
    out.push_back(index);
  }
  return out;
}

enum class Verbosity { kQuiet, kNormal, kVerbose };

// Counts what the run reads from its source, for the progress display. In real time Next() runs
// on the reader thread and the display on the back-end thread, hence the atomics.
class CountingSource : public MeasurementSource {
 public:
  explicit CountingSource(MeasurementSource* inner) : inner_(inner) {}
  std::optional<Measurement> Next() override {
    std::optional<Measurement> m = inner_->Next();
    if (m) {
      const std::int64_t t_ns = MeasurementTime(*m);
      if (items_.load(std::memory_order_relaxed) == 0) first_ns_.store(t_ns);
      last_ns_.store(t_ns);
      items_.fetch_add(1);
    }
    return m;
  }
  std::size_t SizeHint() const override { return inner_->SizeHint(); }
  std::size_t items() const { return items_.load(); }
  /// Data read so far (s): last minus first stamp.
  double span_s() const { return items() ? NsToSec(last_ns_.load() - first_ns_.load()) : 0.0; }

 private:
  MeasurementSource* inner_;
  std::atomic<std::size_t> items_{0};
  std::atomic<std::int64_t> first_ns_{0};
  std::atomic<std::int64_t> last_ns_{0};
};

// What `vinsm run` writes to stderr while it runs. On a terminal: one bar redrawn in place
// (percent of the source's items, data seconds read and their rate, "at 1.5x" meaning 1.5 data
// seconds per wall second, ETA); otherwise a plain line every 5 s of data. --verbose adds a
// line per frame, --quiet silences all of it. Log messages go through Line() so that they never
// land in the middle of the bar. Thread-safe: in real time frames are reported from the
// front-end threads and progress from the back-end thread.
class RunConsole {
 public:
  RunConsole(Verbosity verbosity, bool tty, const CountingSource* source, const RigConfig& rig)
      : verbosity_(verbosity), tty_(tty), source_(source), rig_(rig) {}
  RunConsole(const RunConsole&) = delete;
  RunConsole& operator=(const RunConsole&) = delete;
  // After an error the bar is cleared, so that the error line stands alone.
  ~RunConsole() {
    if (bar_shown_) std::cerr << "\r\x1b[K" << std::flush;
  }

  void Frame(const FrameRecord& f) {
    if (verbosity_ != Verbosity::kVerbose) return;
    Line(fmt::format("frame t = {:.6f} s  {:<8} budget {:4}  tracked {:4}  features {:4}  {}",
                     NsToSec(f.t_ns), rig_.modules[f.module].id, f.budget, f.tracked, f.features,
                     ToString(f.action)));
  }

  // After every frame the back end processed.
  void Progress(const backend::Estimator& e) {
    if (verbosity_ == Verbosity::kQuiet) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (tty_) {
      const Clock::time_point now = Clock::now();
      if (bar_shown_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
      last_draw_ = now;
      status_ = e.initialized() ? fmt::format("tracking, {} features", e.active_features())
                                : "initializing";
      DrawBar();
      return;
    }
    const double newest = e.WindowSpan().second;
    if (first_t_ < 0.0 && newest > 0.0) first_t_ = newest;
    if (newest - first_t_ < next_report_) return;
    next_report_ += 5.0;
    const double fraction = Fraction();
    const backend::EstimatorStats& stats = e.stats();
    std::cerr << fmt::format(
        "t = {:7.2f} s  {:>4}  {:<13} window {:2} frames  {:4} features  last {:6.1f} ms\n",
        newest - first_t_, fraction < 0.0 ? "" : fmt::format("{:.0f}%", 100.0 * fraction),
        e.initialized() ? "tracking" : "initializing", e.Window().size(), e.active_features(),
        stats.last_solver_ms);
  }

  // A whole line above the bar.
  void Line(const std::string& text) {
    if (verbosity_ == Verbosity::kQuiet) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (bar_shown_) std::cerr << "\r\x1b[K";
    std::cerr << text << "\n";
    if (bar_shown_) DrawBar();
  }

  // The bar at its final state, ended by a newline.
  void Finish() {
    if (verbosity_ == Verbosity::kQuiet || !tty_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    DrawBar();
    std::cerr << "\n" << std::flush;
    bar_shown_ = false;
  }

 private:
  using Clock = std::chrono::steady_clock;

  // Items read / expected; -1 when the source cannot tell.
  double Fraction() const {
    const std::size_t total = source_->SizeHint();
    if (total == 0) return -1.0;
    return std::min(1.0, static_cast<double>(source_->items()) / static_cast<double>(total));
  }

  // Caller holds mutex_.
  void DrawBar() {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    const double span = source_->span_s();
    const double fraction = Fraction();
    std::string line;
    if (fraction >= 0.0) {
      constexpr int kWidth = 20;
      const int filled = static_cast<int>(fraction * kWidth);
      line = fmt::format("[{}{}] {:3.0f}%  ", std::string(filled, '#'),
                         std::string(kWidth - filled, '.'), 100.0 * fraction);
    }
    line += fmt::format("{:.1f} s at {:.2f}x", span, elapsed > 0.0 ? span / elapsed : 0.0);
    if (fraction > 0.0) {
      const auto eta = static_cast<long>(elapsed * (1.0 - fraction) / fraction + 0.5);
      line += fmt::format("  ETA {}:{:02}", eta / 60, eta % 60);
    }
    line += "  " + status_;
    winsize ws{};
    if (ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 1 && line.size() >= ws.ws_col)
      line.resize(ws.ws_col - 1);  // a wrapped line could not be redrawn in place
    std::cerr << "\r" << line << "\x1b[K" << std::flush;
    bar_shown_ = true;
  }

  const Verbosity verbosity_;
  const bool tty_;
  const CountingSource* source_;
  const RigConfig& rig_;
  const Clock::time_point start_ = Clock::now();
  std::mutex mutex_;
  bool bar_shown_ = false;
  Clock::time_point last_draw_;
  std::string status_ = "initializing";
  double first_t_ = -1.0;
  double next_report_ = 0.0;
};

// The library's spdlog messages (initialization, failures) as "level: message" lines through
// the console while a run lasts.
class ConsoleLogSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit ConsoleLogSink(RunConsole* console) : console_(console) { set_pattern_("%l: %v"); }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t text;
    formatter_->format(msg, text);
    std::string line = fmt::to_string(text);
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    console_->Line(line);
  }
  void flush_() override {}

 private:
  RunConsole* console_;
};

// Makes `logger` spdlog's default logger while in scope.
class ScopedDefaultLogger {
 public:
  explicit ScopedDefaultLogger(std::shared_ptr<spdlog::logger> logger)
      : previous_(spdlog::default_logger()) {
    spdlog::set_default_logger(std::move(logger));
  }
  ~ScopedDefaultLogger() { spdlog::set_default_logger(previous_); }
  ScopedDefaultLogger(const ScopedDefaultLogger&) = delete;
  ScopedDefaultLogger& operator=(const ScopedDefaultLogger&) = delete;

 private:
  std::shared_ptr<spdlog::logger> previous_;
};

// One row per frame: the coordinator's allocation fn_i, the front end's result, the decision.
void WriteFrames(const std::vector<FrameRecord>& frames, const RigConfig& rig,
                 const std::string& path) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write");
  out << "# t_s,module,budget,tracked,features,decision\n";
  for (const FrameRecord& f : frames) {
    out << fmt::format("{:.9f},{},{},{},{},{}\n", NsToSec(f.t_ns), rig.modules[f.module].id,
                       f.budget, f.tracked, f.features, ToString(f.action));
  }
}

// Every output state with velocity and biases: "t, module, p, q_xyzw, v, ba, bg" (SI units).
void WriteStates(const RunResult& r, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write");
  out << "# t_s,module,px,py,pz,qx,qy,qz,qw,vx,vy,vz,bax,bay,baz,bgx,bgy,bgz\n";
  for (const backend::FrameEstimate& e : r.states) {
    const ImuState& s = e.state;
    out << fmt::format(
        "{:.9f},{},{:.6f},{:.6f},{:.6f},{:.8f},{:.8f},{:.8f},{:.8f},{:.6f},{:.6f},"
        "{:.6f},{:.6f},{:.6f},{:.6f},{:.7f},{:.7f},{:.7f}\n",
        e.t_ns * 1e-9, r.rig.modules[e.module].id, s.p.x(), s.p.y(), s.p.z(), s.q.x(), s.q.y(),
        s.q.z(), s.q.w(), s.v.x(), s.v.y(), s.v.z(), s.ba.x(), s.ba.y(), s.ba.z(), s.bg.x(),
        s.bg.y(), s.bg.z());
  }
}

// Each landmark's last estimate while it was in the window (one per (module, track id)), as
// PLY (x y z module observations) or CSV by the file's extension.
using LandmarkMap = std::map<std::pair<int, std::int64_t>, backend::Landmark>;
void WriteLandmarks(const LandmarkMap& landmarks, const RigConfig& rig, const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  const bool ply = ext == ".ply" || ext == ".PLY";
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write");
  if (ply) {
    out << "ply\nformat ascii 1.0\ncomment vinsm landmarks (world frame, m)\nelement vertex "
        << landmarks.size()
        << "\nproperty double x\nproperty double y\nproperty double z\nproperty int module\n"
           "property int observations\nend_header\n";
  } else {
    out << "# module,track_id,x,y,z,anchor_t_s,observations\n";
  }
  for (const auto& [key, l] : landmarks) {
    if (ply) {
      out << fmt::format("{:.6f} {:.6f} {:.6f} {} {}\n", l.p_w.x(), l.p_w.y(), l.p_w.z(), l.module,
                         l.observations);
    } else {
      out << fmt::format("{},{},{:.6f},{:.6f},{:.6f},{:.9f},{}\n", rig.modules[l.module].id,
                         l.track_id, l.p_w.x(), l.p_w.y(), l.p_w.z(), NsToSec(l.anchor_t_ns),
                         l.observations);
    }
  }
}

// The module's calibration at the end of the run (the online estimate when enabled):
// T_imu_cam as translation + quaternion xyzw, t_d in seconds.
void WriteCalibration(const ModuleCalib& c, JsonWriter* json) {
  const auto pose = [&](const char* key, const Pose3& T) {
    json->Key(key);
    json->BeginObject(true);
    json->Key("p");
    json->DoubleArray(T.p.data(), 3);
    const double q[4] = {T.q.x(), T.q.y(), T.q.z(), T.q.w()};
    json->Key("q_xyzw");
    json->DoubleArray(q, 4);
    json->EndObject();
  };
  pose("T_imu_cam", c.T_imu_cam);
  if (c.T_imu_cam1) pose("T_imu_cam1", *c.T_imu_cam1);
  json->Key("t_d");
  json->Double(c.t_d);
}

void WriteLatency(const char* key, const LatencyStats& l, JsonWriter* json) {
  json->Key(key);
  json->BeginObject(true);
  json->Key("samples");
  json->Int(static_cast<std::int64_t>(l.count));
  json->Key("p50");
  json->Double(l.p50_ms);
  json->Key("p99");
  json->Double(l.p99_ms);
  json->Key("max");
  json->Double(l.max_ms);
  json->EndObject();
}

// {"count", "mean", "p95", "max"} of per-event times in ms (zeros when there were none); p95
// is the nearest-rank percentile within RunningStats::RelativeError().
void WriteTimes(const char* key, const RunningStats& ms, JsonWriter* json) {
  json->Key(key);
  json->BeginObject(true);
  json->Key("count");
  json->Int(static_cast<std::int64_t>(ms.count()));
  json->Key("mean");
  json->Double(ms.mean());
  json->Key("p95");
  json->Double(ms.Percentile(0.95));
  json->Key("max");
  json->Double(ms.max());
  json->EndObject();
}

// Per-stage cost of the run (docs/BENCHMARKS.md). CPU time and peak RSS are the whole
// process's (all threads, dataset reading included) up to this point.
void WriteTiming(const RunResult& r, JsonWriter* json) {
  RunningStats coordinator_ms;  // all modules together
  for (const ModuleRunStats& m : r.modules) coordinator_ms.Merge(m.coordinator_ms);
  const RunningStats& iterations = r.backend.solver_iterations;
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const auto seconds = [](const timeval& t) { return t.tv_sec + t.tv_usec * 1e-6; };
  const double cpu_s = seconds(usage.ru_utime) + seconds(usage.ru_stime);
  json->Key("timing");
  json->BeginObject();
  WriteTimes("coordinator_ms", coordinator_ms, json);
  WriteTimes("marginalization_ms", r.backend.marginalization_ms, json);
  WriteTimes("ceres_ms", r.backend.ceres_ms, json);
  json->Key("solver_iterations");
  json->BeginObject(true);
  json->Key("solves");
  json->Int(static_cast<std::int64_t>(iterations.count()));
  json->Key("mean");
  json->Double(iterations.mean());
  json->Key("max");
  json->Int(static_cast<std::int64_t>(iterations.max()));
  json->EndObject();
  json->Key("data_span_s");
  json->Double(r.data_span_s);
  json->Key("real_time_factor");  // data seconds per wall second; > 1 is faster than real time
  json->Double(r.wall_s > 0.0 ? r.data_span_s / r.wall_s : 0.0);
  json->Key("cpu_s");
  json->Double(cpu_s);
  json->Key("cpu_use");  // CPU seconds per wall second of the run: 2 = both cores busy
  json->Double(r.wall_s > 0.0 ? cpu_s / r.wall_s : 0.0);
  json->Key("peak_rss_mb");
  json->Double(static_cast<double>(usage.ru_maxrss) / 1024.0);  // ru_maxrss is in KiB on Linux
  json->EndObject();
}

// `rt`: the real-time playback's stats (null in the sequential mode).
// The cameras of the first initialization (bit m of its module mask: module m).
std::vector<std::string> InitializingCameras(const RunResult& r) {
  std::vector<std::string> ids;
  for (std::size_t i = 0; i < r.modules.size() && i < 32; ++i) {
    if (r.backend.first_initialization.modules & (1u << i)) ids.push_back(r.modules[i].id);
  }
  return ids;
}

void WriteSummary(const RunResult& r, const RealtimeStats* rt, const SolverLogCounts& solver_log,
                  const std::string& path) {
  JsonWriter json;
  json.BeginObject();
  json.Key("mode");
  json.String(rt ? "realtime" : "sequential");
  json.Key("sequential");  // the estimator's deterministic mode; forced off in real time
  json.Bool(rt == nullptr);
  if (rt) {
    json.Key("realtime_speed");
    json.Double(rt->speed);
    json.Key("imu_samples");
    json.Int(static_cast<std::int64_t>(rt->imu_samples));
    json.Key("imu_outputs");
    json.Int(static_cast<std::int64_t>(r.imu_rate.size()));
    json.Key("imu_without_estimate");
    json.Int(static_cast<std::int64_t>(rt->imu_without_estimate));
    json.Key("imu_latency_ms");
    json.BeginObject();
    WriteLatency("all", rt->imu_latency, &json);
    WriteLatency("during_solve", rt->imu_latency_during_solve, &json);
    json.Key("during_solve_output_before_solve_end");
    json.Int(static_cast<std::int64_t>(rt->imu_output_before_solve_end));
    json.EndObject();
    json.Key("backend_busy_s");
    json.Double(rt->backend_busy_s);
    json.Key("max_release_late_ms");
    json.Double(rt->max_release_late_ms);
    json.Key("imu_thread_scheduling");
    json.String(rt->imu_thread_priority_granted ? "SCHED_FIFO" : "normal");
    json.Key("imu_rate");  // what the IMU-rate output did with the estimates
    json.BeginObject(true);
    json.Key("rebased");
    json.Int(static_cast<std::int64_t>(rt->imu_rate.rebased));
    json.Key("stale_estimates");
    json.Int(static_cast<std::int64_t>(rt->imu_rate.stale_estimates));
    json.Key("max_estimate_lag_s");
    json.Double(rt->imu_rate.max_estimate_lag_s);
    json.EndObject();
    json.Key("queues");  // every bounded queue between stages: bound, high-water mark, drops
    json.BeginObject();
    for (const auto& [name, queue] : {std::pair{"read_ahead", &rt->read_ahead},
                                      {"imu_output", &rt->imu_output},
                                      {"backend_imu", &rt->backend_imu},
                                      {"backend_frames", &rt->backend_frames}}) {
      json.Key(name);
      json.BeginObject(true);
      json.Key("capacity");
      json.Int(static_cast<std::int64_t>(queue->capacity));
      json.Key("high_water");
      json.Int(static_cast<std::int64_t>(queue->high_water));
      json.Key("dropped");
      json.Int(static_cast<std::int64_t>(queue->dropped));
      json.EndObject();
    }
    json.EndObject();
  }
  json.Key("initializations");
  json.Int(r.backend.initializations);
  // The first initialization: static (at rest, from the IMU) or dynamic (visual motion), its
  // state time and the cameras it used; then the zero-velocity updates (docs/BACKEND.md, "Rest").
  json.Key("initialization");
  json.BeginObject(true);
  const backend::InitializationEvent& init = r.backend.first_initialization;
  json.Key("path");
  json.String(!init.done ? "none" : init.at_rest ? "static" : "dynamic");
  json.Key("t_s");
  json.Double(init.done ? NsToSec(init.t_ns) : 0.0);
  json.Key("cameras");
  json.BeginArray(true);
  for (const std::string& id : InitializingCameras(r)) json.String(id);
  json.EndArray();
  json.Key("static_initializations");
  json.Int(r.backend.static_initializations);
  json.EndObject();
  json.Key("zupt");
  json.BeginObject(true);
  json.Key("states");
  json.Int(r.backend.zupt_states);
  json.Key("revoked");
  json.Int(r.backend.zupt_revoked);
  json.Key("rest_periods");
  json.Int(r.backend.rest_periods);
  json.EndObject();
  json.Key("input_warnings");  // what the input guard dropped or flagged, by kind
  json.BeginObject(true);
  for (const auto& [kind, count] : r.input.Counts()) {
    json.Key(kind);
    json.Int(static_cast<std::int64_t>(count));
  }
  json.EndObject();
  json.Key("solver_linear_failures");  // Ceres' "Linear solver failure" warnings (solver_log.h)
  json.Int(static_cast<std::int64_t>(solver_log.linear_failures));
  json.Key("solver_other_warnings");  // every other Ceres warning or error
  json.Int(static_cast<std::int64_t>(solver_log.other));
  json.Key("resets");
  json.Int(r.backend.resets);
  json.Key("deferred_solves");
  json.Int(r.backend.deferred_solves);
  json.Key("poses");
  json.Int(static_cast<std::int64_t>(r.trajectory.size()));
  json.Key("wall_s");
  json.Double(r.wall_s);
  json.Key("cameras");
  json.BeginObject();
  for (std::size_t i = 0; i < r.modules.size(); ++i) {
    const ModuleRunStats& m = r.modules[i];
    const backend::ModuleBackendStats& b = r.backend.modules[i];
    json.Key(m.id);
    json.BeginObject(true);
    json.Key("frames_received");
    json.Int(m.frames_received);
    json.Key("frames_forwarded");
    json.Int(m.frames_forwarded);
    json.Key("frames_dropped");
    json.Int(m.frames_dropped);
    json.Key("frames_inserted");
    json.Int(b.frames_inserted);
    json.Key("frames_attached");
    json.Int(b.frames_attached);
    json.Key("frames_marginalized");
    json.Int(b.frames_marginalized);
    json.Key("frames_discarded");
    json.Int(b.frames_discarded);
    json.Key("frames_retimed");
    json.Int(b.frames_retimed);
    json.Key("solves_extrinsic_free");
    json.Int(b.solves_extrinsic_free);
    json.Key("solves_td_free");
    json.Int(b.solves_td_free);
    json.Key("mean_features");
    json.Double(m.MeanFeatures());
    WriteTimes("frontend_ms", m.frontend_ms, &json);
    if (rt) {
      const ModuleRealtimeStats& o = rt->modules[i];
      json.Key("frames_released");
      json.Int(o.frames_released);
      json.Key("dropped_overload_frontend");
      json.Int(o.dropped_overload_frontend);
      json.Key("dropped_overload_backend");
      json.Int(o.dropped_overload_backend);
    }
    if (i < r.calibration.size()) WriteCalibration(r.calibration[i], &json);
    json.EndObject();
  }
  json.EndObject();
  const RunningStats& solver_ms = r.backend.solver_ms;
  json.Key("solver_ms");
  json.BeginObject(true);
  json.Key("mean");
  json.Double(solver_ms.mean());
  json.Key("p95");
  json.Double(solver_ms.Percentile(0.95));
  json.Key("max");
  json.Double(solver_ms.max());
  json.EndObject();
  WriteTiming(r, &json);
  json.EndObject();
  json.SaveToFile(path);
}

// The run's counted warnings, after its summary. Input problems (reader, tracks file, input
// guard) and Ceres' warnings: one line per kind with its count and first message; --verbose
// lists every input message instead (Ceres' were shown as they came); --quiet one total line.
void PrintWarnings(Verbosity verbosity, std::initializer_list<const Diagnostics*> input,
                   const SolverLogCounts& solver) {
  Diagnostics all;
  for (const Diagnostics* d : input) all.Merge(*d);
  if (verbosity == Verbosity::kQuiet) {
    if (all.Total() > 0) {
      std::cerr << "warning: " << all.Total()
                << " input problem(s) skipped (run without --quiet to list them)\n";
    }
    if (solver.total() > 0) {
      std::cerr << "warning: " << solver.total()
                << " solver warning(s) (run without --quiet to see them)\n";
    }
    return;
  }
  if (verbosity == Verbosity::kVerbose) {
    for (const Diagnostics* d : input) {
      for (const std::string& msg : d->Messages()) std::cerr << "warning: " << msg << "\n";
    }
  } else {
    for (const std::string& line : all.Summary()) std::cerr << "warning: " << line << "\n";
  }
  if (solver.linear_failures > 0) {
    std::cerr << fmt::format(
        "warning: solver_linear_failures: {} time(s) Ceres could not factor the normal "
        "equations of a step and retried it with more damping; the first: {}\n",
        solver.linear_failures, solver.first_linear_failure);
  }
  if (solver.other > 0) {
    std::cerr << fmt::format("warning: solver_other_warnings: {} from Ceres; the first: {}\n",
                             solver.other, solver.first_other);
  }
  if (verbosity == Verbosity::kNormal && (all.Total() > 0 || solver.total() > 0)) {
    std::cerr << "warning: (--verbose lists each occurrence)\n";
  }
}

int RunRun(const RunArgs& args) {
  const BagKind bag = DetectBag(args.dataset);
  RunInputs inputs = ResolveRunInputs(args.dataset, args.rig, args.config);
  const RigConfig& rig = inputs.rig;
  EstimatorConfig& config = inputs.config;
  if (args.no_allocation) config.coordinator.allocation_enabled = false;
  if (args.no_priority) config.coordinator.priority_enabled = false;

  std::unique_ptr<MeasurementSource> source;
  if (bag != BagKind::kNone) {
    source = OpenBagDataset(args.dataset, bag, rig);
  } else if (!args.tracks.empty()) {
    // Vision comes from the tracks file: the camera folders need no images (nor data.csv).
    RigConfig imu_only = rig;
    imu_only.modules.clear();
    source = OpenAslDataset(args.dataset, imu_only, AslReaderOptions{});
  } else {
    source = OpenAslDataset(args.dataset, rig, AslReaderOptions{});
  }
  Diagnostics tracks_diag;
  const std::vector<FrameMeasurement> tracks = args.tracks.empty()
                                                   ? std::vector<FrameMeasurement>{}
                                                   : ReadTracks(args.tracks, rig, &tracks_diag);
  std::filesystem::create_directories(args.out);

  RunOptions options;
  options.cameras = ParseCameras(args.cameras, rig);
  if (args.realtime && !args.tracks.empty()) {
    throw Error("--realtime plays camera images through the front ends; it cannot use --tracks");
  }
  // After the argument checks, so that an error stays the only line on stderr.
  if (!args.quiet) PrintRunInputs(inputs, std::cerr);
  CountingSource counted(source.get());
  std::vector<int> all_cameras(rig.modules.size());
  std::iota(all_cameras.begin(), all_cameras.end(), 0);
  // The modules the run uses, as FrameRecord::module indexes them.
  const RigConfig used_rig =
      SelectModules(rig, options.cameras.empty() ? all_cameras : options.cameras);
  const Verbosity verbosity = args.quiet     ? Verbosity::kQuiet
                              : args.verbose ? Verbosity::kVerbose
                                             : Verbosity::kNormal;
  RunConsole console(verbosity, isatty(STDERR_FILENO) != 0, &counted, used_rig);
  auto logger =
      std::make_shared<spdlog::logger>("vinsm", std::make_shared<ConsoleLogSink>(&console));
  logger->set_level(verbosity == Verbosity::kQuiet     ? spdlog::level::err
                    : verbosity == Verbosity::kVerbose ? spdlog::level::debug
                                                       : spdlog::level::info);
  const ScopedDefaultLogger log_scope(logger);
  // Ceres' glog lines are this run's counted warnings; --verbose also shows each one.
  SolverLogCapture solver_log(
      verbosity == Verbosity::kVerbose
          ? SolverLogCapture::Echo([&](const std::string& line) { console.Line(line); })
          : nullptr);
  std::vector<FrameRecord> frames;  // on_frame calls are serialised (vio_runner.h)
  options.on_frame = [&](const FrameRecord& f) {
    frames.push_back(f);
    console.Frame(f);
  };
  LandmarkMap landmarks;                      // after_frame calls are serialised (vio_runner.h)
  backend::InitializationReport init_report;  // the last one before initialization
  options.after_frame = [&](const backend::Estimator& e) {
    console.Progress(e);
    if (!e.initialized()) init_report = e.initialization_report();
    if (args.landmarks.empty()) return;
    for (const backend::Landmark& l : e.Landmarks()) landmarks[{l.module, l.track_id}] = l;
  };
  RealtimeRunResult realtime;
  if (args.realtime) {
    RealtimeOptions realtime_options;
    realtime_options.speed = args.realtime_speed;
    if (args.solve_every_frame) realtime_options.max_deferred_solves = 0;
    realtime = RunVioRealtime(&counted, rig, config, options, realtime_options);
  }
  const RunResult result = args.realtime ? std::move(realtime.run)
                           : args.tracks.empty()
                               ? RunVio(&counted, rig, config, options)
                               : RunVioOnTracks(&counted, tracks, rig, config, options);
  console.Finish();
  WriteFrames(frames, result.rig, args.out + "/frames.csv");
  WriteTrajectory(args.out + "/trajectory.tum", result.trajectory, TrajectoryFormat::kTum);
  WriteTrajectory(args.out + "/imu_rate.tum", result.imu_rate, TrajectoryFormat::kTum);
  WriteStates(result, args.out + "/states.csv");
  if (!args.landmarks.empty()) WriteLandmarks(landmarks, result.rig, args.landmarks);
  const RunningStats& solver_ms = result.backend.solver_ms;
  const SolverLogCounts solver_counts = solver_log.counts();
  WriteSummary(result, args.realtime ? &realtime.realtime : nullptr, solver_counts,
               args.out + "/summary.json");

  std::cout << fmt::format(
      "{} poses, {} initialization(s), {} reset(s), back end {:.1f} ms mean "
      "({:.1f} p95), {:.1f} s of data in {:.1f} s wall ({:.2f}x real time)\n",
      result.trajectory.size(), result.backend.initializations, result.backend.resets,
      solver_ms.mean(), solver_ms.Percentile(0.95), counted.span_s(), result.wall_s,
      result.wall_s > 0.0 ? counted.span_s() / result.wall_s : 0.0);
  if (const backend::InitializationEvent& init = result.backend.first_initialization; init.done) {
    std::cout << fmt::format("first initialization: {} at t = {:.3f} s from {}\n",
                             init.at_rest ? "static (at rest)" : "dynamic", NsToSec(init.t_ns),
                             fmt::join(InitializingCameras(result), ", "));
  }
  std::cout << fmt::format("{:<10} {:>9} {:>10} {:>8} {:>13} {:>10} {:>14}\n", "module", "received",
                           "forwarded", "dropped", "marginalized", "discarded", "mean_features");
  for (std::size_t i = 0; i < result.modules.size(); ++i) {
    const auto& m = result.modules[i];
    const auto& b = result.backend.modules[i];
    std::cout << fmt::format("{:<10} {:>9} {:>10} {:>8} {:>13} {:>10} {:>14.1f}\n", m.id,
                             m.frames_received, m.frames_forwarded, m.frames_dropped,
                             b.frames_marginalized, b.frames_discarded, m.MeanFeatures());
  }
  if (args.realtime) {
    const RealtimeStats& rt = realtime.realtime;
    std::cout << fmt::format(
        "real time x{}: IMU-rate latency p50 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms "
        "(during solves p99 {:.3f} ms, max {:.3f} ms)\n",
        rt.speed, rt.imu_latency.p50_ms, rt.imu_latency.p99_ms, rt.imu_latency.max_ms,
        rt.imu_latency_during_solve.p99_ms, rt.imu_latency_during_solve.max_ms);
    for (std::size_t i = 0; i < rt.modules.size(); ++i) {
      std::cout << fmt::format("{:<10} dropped for overload: {} front end, {} back end\n",
                               result.modules[i].id, rt.modules[i].dropped_overload_frontend,
                               rt.modules[i].dropped_overload_backend);
    }
    // IMU is never dropped silently: a dropped sample is a hole in the back end's input or a
    // missing IMU-rate row (docs/REALTIME.md, "What is dropped, and counted").
    if (rt.backend_imu.dropped > 0 || rt.imu_output.dropped > 0) {
      std::cerr << fmt::format(
          "warning: IMU samples dropped for overload: {} before the back end (queue of {}), {} "
          "before the IMU-rate output (queue of {})\n",
          rt.backend_imu.dropped, rt.backend_imu.capacity, rt.imu_output.dropped,
          rt.imu_output.capacity);
    }
    if (rt.imu_rate.stale_estimates > 0) {
      std::cerr << fmt::format(
          "warning: {} estimate(s) older than the IMU-rate output's kept samples were skipped\n",
          rt.imu_rate.stale_estimates);
    }
  }
  PrintWarnings(verbosity, {&source->diagnostics(), &tracks_diag, &result.input}, solver_counts);
  if (result.backend.initializations == 0) {
    std::cerr << "vinsm: error: the estimator never initialized on " << args.dataset
              << "; no trajectory. What the initializer measured:\n";
    std::istringstream lines(init_report.cameras.empty() ? "no attempt (too few frames)"
                                                         : init_report.Describe());
    for (std::string line; std::getline(lines, line);) std::cerr << "  " << line << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

void RegisterRun(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand("run", "Run the estimator on a dataset folder or a ROS bag");
  cmd->add_option(
         "--dataset", args->dataset,
         "ASL/EuRoC dataset folder, ROS 1 .bag, or ROS 2 bag (rosbag2 folder, .mcap, .db3)")
      ->required();
  cmd->add_option("--rig", args->rig,
                  "rig.yaml (default: DIR/rig.yaml or EuRoC sensor.yaml; a bag's stored rig.yaml)");
  cmd->add_option("--config", args->config,
                  "estimator.yaml (default: DIR/estimator.yaml; a bag's stored estimator.yaml)");
  cmd->add_option("--out", args->out,
                  "output folder (trajectory.tum, imu_rate.tum, states.csv, frames.csv, "
                  "summary.json)")
      ->required();
  cmd->add_option("--cameras", args->cameras, "modules to use, e.g. 0,2 or front,down");
  cmd->add_option("--tracks", args->tracks,
                  "feature tracks file (docs/TRACKS.md) instead of images; IMU from --dataset");
  cmd->add_option("--landmarks", args->landmarks,
                  "write each landmark's last window estimate (world frame) to FILE: .ply or "
                  ".csv");
  cmd->add_flag("--no-allocation", args->no_allocation, "equal feature budgets (ablation)");
  cmd->add_flag("--no-priority", args->no_priority, "forward every frame (ablation)");
  auto* quiet = cmd->add_flag("--quiet,-q", args->quiet,
                              "print only the final summary (no progress, no log messages)");
  cmd->add_flag("--verbose,-v", args->verbose, "also a line per frame and debug log messages")
      ->excludes(quiet);
  cmd->add_flag("--realtime", args->realtime,
                "play the dataset at sensor rate through the concurrent pipeline "
                "(docs/REALTIME.md); default: sequential, as fast as possible");
  cmd->add_option("--realtime-speed", args->realtime_speed,
                  "with --realtime: sensor seconds per wall-clock second")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--solve-every-frame", args->solve_every_frame,
                "with --realtime: no deferred solves when the back end is behind; its full "
                "queue drops frames instead");
  cmd->callback([args, exit_code]() { *exit_code = RunRun(*args); });
}

}  // namespace vinsm::cli
