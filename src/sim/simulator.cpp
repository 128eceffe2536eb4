#include "vinsm/sim/simulator.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "sim_random.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/asl.h"

namespace vinsm::sim {
namespace {

namespace fs = std::filesystem;

constexpr std::uint8_t kCoveredLevel = 6;  // grey level of a blocked lens

std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteWholeFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path.string() + ": cannot write");
  out << text;
  if (!out.flush()) throw Error(path.string() + ": write failed");
}

// The leading bytes of an ASL CSV up to (excluding) the first data row stamped after end_ns:
// every output row is an input row, byte for byte. Also counts the data rows kept and the
// stamps of the first and last one.
std::string CsvPrefix(const std::string& text, std::optional<std::int64_t> end_ns,
                      const std::string& where, std::size_t* rows, std::int64_t* first_ns,
                      std::int64_t* last_ns) {
  *rows = 0;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    const std::size_t next = eol == std::string::npos ? text.size() : eol + 1;
    ++line_no;
    const std::string_view line(text.data() + pos, next - pos);
    if (!line.empty() && line[0] != '#' && line.find_first_not_of(" \t\r\n") != std::string::npos) {
      std::int64_t t = 0;
      try {
        t = std::stoll(std::string(line.substr(0, line.find(','))));
      } catch (const std::exception&) {
        throw Error(fmt::format("{}: line {}: expected a nanosecond timestamp", where, line_no));
      }
      if (end_ns && t > *end_ns) return text.substr(0, pos);
      if (*rows == 0) *first_ns = t;
      *last_ns = t;
      ++*rows;
    }
    pos = next;
  }
  return text;
}

struct FrameJob {
  int module = 0;
  FrameTime slot;
  bool covered = false;
};

// Render buffers of one in-flight frame, reused across chunks.
struct FrameBuffers {
  cv::Mat image, image_right, depth_mm, depth_out;
};

void FillCovered(const RenderOptions& options, std::uint64_t seed, cv::Mat* image) {
  SimRng rng(seed);
  for (int r = 0; r < image->rows; ++r) {
    auto* row = image->ptr<std::uint8_t>(r);
    for (int c = 0; c < image->cols; ++c) {
      const double v = kCoveredLevel + options.noise_sigma * rng.Gaussian();
      row[c] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  }
}

class FrameRenderer {
 public:
  FrameRenderer(const Scenario& scenario, const MotionModel& motion, const Scene& scene)
      : scenario_(scenario), motion_(motion), scene_(scene) {
    for (std::size_t m = 0; m < scenario.rig.modules.size(); ++m) {
      const ModuleCalib& module = scenario.rig.modules[m];
      const std::string where = fmt::format("{}: modules[{}]", scenario.source, m);
      cam0_.push_back(MakeCameraModel(module.cam0, where + ".cam0"));
      cam1_.push_back(module.cam1 ? MakeCameraModel(*module.cam1, where + ".cam1") : nullptr);
    }
  }

  void Render(const FrameJob& job, FrameBuffers* buf) const {
    const ModuleCalib& module = scenario_.rig.modules[static_cast<std::size_t>(job.module)];
    const RenderOptions& base = scenario_.render[static_cast<std::size_t>(job.module)];
    const std::uint64_t render_seed =
        DeriveSeed(scenario_.seed, static_cast<std::uint64_t>(job.module),
                   kSeedRender + 4 * static_cast<std::uint64_t>(job.slot.index));
    const bool rgbd = module.type == ModuleType::kRgbd;
    const bool stereo = module.type == ModuleType::kStereo;
    const CameraModel& cam0 = *cam0_[static_cast<std::size_t>(job.module)];
    if (job.covered) {
      buf->image.create(cam0.height(), cam0.width(), CV_8UC1);
      FillCovered(base, render_seed + 2, &buf->image);
      if (stereo) {
        const CameraModel& cam1 = *cam1_[static_cast<std::size_t>(job.module)];
        buf->image_right.create(cam1.height(), cam1.width(), CV_8UC1);
        FillCovered(base, render_seed + 3, &buf->image_right);
      }
      if (rgbd) {
        buf->depth_out.create(cam0.height(), cam0.width(), CV_16UC1);
        buf->depth_out.setTo(0);
      }
      return;
    }
    const double t = NsToSec(job.slot.exposure_ns - scenario_.start_ns);
    const Pose3 T_w_b = motion_.Evaluate(t).T_w_b;
    RenderOptions options = base;
    if (rgbd) {
      options.depth_min_m = module.depth.min_m;
      options.depth_max_m = module.depth.max_m;
      options.depth_noise_sigma_1m = module.depth.noise_sigma_m;
    }
    scene_.Render(cam0, T_w_b * module.T_imu_cam, options, render_seed, &buf->image,
                  rgbd ? &buf->depth_mm : nullptr);
    if (stereo) {
      scene_.Render(*cam1_[static_cast<std::size_t>(job.module)], T_w_b * *module.T_imu_cam1,
                    options, render_seed + 1, &buf->image_right, nullptr);
    }
    if (rgbd) {
      // The renderer gives millimetres; the rig's depth unit may differ.
      const double factor = 0.001 / module.depth.scale;
      if (std::abs(factor - 1.0) < 1e-12) {
        buf->depth_mm.copyTo(buf->depth_out);
      } else {
        buf->depth_mm.convertTo(buf->depth_out, CV_16UC1, factor);
      }
    }
  }

 private:
  const Scenario& scenario_;
  const MotionModel& motion_;
  const Scene& scene_;
  std::vector<std::unique_ptr<CameraModel>> cam0_, cam1_;
};

// Runs fn(i) for i in [0, n) on `threads` threads; rethrows the first exception.
template <typename Fn>
void ParallelFor(int n, int threads, Fn fn) {
  if (threads <= 1 || n <= 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto worker = [&]() {
    for (int i = next++; i < n; i = next++) {
      try {
        fn(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int k = 1; k < std::min(threads, n); ++k) pool.emplace_back(worker);
  worker();
  for (std::thread& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

// A camera centre inside geometry renders garbage: refuse flights that touch the scene.
void CheckClearance(const Scene& scene, const MotionModel& motion, double duration,
                    const std::string& where) {
  constexpr double kMinClearance = 0.05;
  for (double t = 0.0; t <= duration; t += 0.02) {
    const Eigen::Vector3d p = motion.Evaluate(t).T_w_b.p;
    const double clearance = scene.Clearance(p);
    if (clearance < kMinClearance) {
      throw Error(
          fmt::format("{}: the flight comes within {:.3f} m of the scene geometry at "
                      "t = {:.2f} s, p = ({:.2f}, {:.2f}, {:.2f}) (minimum {} m)",
                      where, clearance, t, p.x(), p.y(), p.z(), kMinClearance));
    }
  }
}

struct EventRow {
  std::int64_t t_ns;
  int module;
  std::string event;
};

}  // namespace

std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t module, std::uint64_t stream) {
  return Mix64(Mix64(Mix64(seed) ^ (module + 0x51ed2701ULL)) ^
                         (stream * 0x2545f4914f6cdd1dULL));
}

std::vector<FrameTime> GenerateFrameTimes(const CameraTiming& timing, std::int64_t start_ns,
                                          double duration_s, std::uint64_t seed) {
  assert(timing.rate_hz > 0.0);
  const double period = 1.0 / (timing.rate_hz * (1.0 + timing.clock_ppm * 1e-6));
  const std::int64_t t_d_ns = SecToNs(timing.true_t_d);
  SimRng rng(seed);
  std::vector<FrameTime> frames;
  frames.reserve(static_cast<std::size_t>(duration_s / period) + 2);
  for (int k = 0;; ++k) {
    const double t = timing.phase_s + k * period;
    if (t > duration_s + 1e-12) break;
    // Both draws happen for every slot so that changing one model does not shift the other.
    const double jitter = std::clamp(rng.Gaussian(), -3.0, 3.0) * timing.jitter_s;
    const bool dropped = rng.Uniform() < timing.drop_probability;
    FrameTime f;
    f.index = k;
    f.exposure_ns = start_ns + SecToNs(t);
    f.stamp_ns = f.exposure_ns - t_d_ns + SecToNs(jitter);
    f.dropped = dropped;
    frames.push_back(f);
  }
  return frames;
}

void ApplySimOptions(const SimOptions& options, Scenario* scenario) {
  if (options.seed) scenario->seed = *options.seed;
  if (options.duration_s) {
    if (!(*options.duration_s > 0.0)) throw Error("--duration: expected a positive number");
    scenario->duration_s = *options.duration_s;
  }
  if (!options.motion_dir.empty()) {
    scenario->motion_dir = options.motion_dir;
    scenario->waypoints.clear();
  }
}

std::unique_ptr<MotionModel> BuildMotion(Scenario* scenario) {
  std::unique_ptr<MotionModel> motion;
  if (scenario->motion_dir.empty()) {
    if (scenario->waypoints.empty()) {
      throw Error(scenario->source +
                  ": no trajectory: give trajectory.waypoints, trajectory.motion or --motion "
                  "SEQDIR");
    }
    motion = std::make_unique<WaypointTrajectory>(scenario->waypoints,
                                                  scenario->source + ": trajectory.waypoints");
  } else {
    const fs::path gt_path =
        fs::path(scenario->motion_dir) / "mav0" / "state_groundtruth_estimate0" / "data.csv";
    if (!fs::exists(gt_path)) {
      throw Error(fmt::format("motion {}: no ground truth (expected {})", scenario->motion_dir,
                              gt_path.string()));
    }
    Diagnostics diag;
    std::vector<GroundTruthState> states = ReadAslGroundTruth(gt_path.string(), &diag);
    auto recorded = std::make_unique<RecordedTrajectory>(std::move(states), gt_path.string());
    scenario->start_ns = recorded->start_ns();
    motion = std::move(recorded);
  }
  const double full = motion->Duration();
  scenario->duration_s = std::min(scenario->duration_s.value_or(full), full);
  return motion;
}

SceneSpec ResolveSceneSpec(const Scenario& scenario, const MotionModel& motion) {
  SceneSpec spec = scenario.scene;
  if (scenario.scene_auto_bounds || !scenario.motion_dir.empty()) {
    Eigen::Vector3d lo, hi;
    TrajectoryBounds(motion, 0.05, &lo, &hi);
    spec.min_corner = lo - scenario.scene_margin_m;
    spec.max_corner = hi + scenario.scene_margin_m;
  }
  if (spec.keep_clear.empty()) {
    // Obstacles stay off the flight path.
    const double duration = scenario.duration_s.value_or(motion.Duration());
    for (double t = 0.0; t <= duration; t += 0.2)
      spec.keep_clear.push_back(motion.Evaluate(t).T_w_b.p);
  }
  return spec;
}

RigConfig GivenRig(const Scenario& scenario) {
  RigConfig rig = scenario.rig;
  constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
  for (std::size_t m = 0; m < rig.modules.size(); ++m) {
    ModuleCalib& module = rig.modules[m];
    if (scenario.given_t_d) module.t_d = *scenario.given_t_d;
    if (scenario.extrinsic_rotation_error_deg <= 0.0 &&
        scenario.extrinsic_translation_error_m <= 0.0) {
      continue;
    }
    SimRng rng(DeriveSeed(scenario.seed, m, kSeedExtrinsic));
    const auto unit = [&rng]() {
      const double x = rng.Gaussian();
      const double y = rng.Gaussian();
      const double z = rng.Gaussian();
      return Eigen::Vector3d(x, y, z).normalized();
    };
    const Eigen::Vector3d axis = unit();
    const Eigen::Vector3d dir = unit();
    // The error is a rigid motion of the whole module: a stereo pair keeps its exact baseline.
    const Pose3 error(ExpSO3(axis * scenario.extrinsic_rotation_error_deg * kDegToRad),
                      dir * scenario.extrinsic_translation_error_m);
    const Pose3 T_cam0_cam1 =
        module.T_imu_cam1 ? module.T_imu_cam.Inverse() * *module.T_imu_cam1 : Pose3();
    module.T_imu_cam = module.T_imu_cam * error;
    if (module.T_imu_cam1) module.T_imu_cam1 = module.T_imu_cam * T_cam0_cam1;
  }
  return rig;
}

SimReport RunSimulation(Scenario scenario, const SimOptions& options, std::ostream* log) {
  ApplySimOptions(options, &scenario);
  if (options.out_dir.empty()) throw Error("sim: no output folder given");
  const fs::path out(options.out_dir);
  const std::vector<fs::path> outputs = {out / "mav0", out / "rig.yaml", out / "rig_true.yaml",
                                         out / "estimator.yaml", out / "events.csv"};
  for (const fs::path& p : outputs) {
    if (!fs::exists(p)) continue;
    if (!options.overwrite) {
      throw Error(fmt::format("{}: already exists (choose another output folder or overwrite)",
                              p.string()));
    }
    fs::remove_all(p);
  }

  const std::unique_ptr<MotionModel> motion = BuildMotion(&scenario);
  const double duration = *scenario.duration_s;
  const bool real_motion = !scenario.motion_dir.empty();
  const std::size_t num_modules = scenario.rig.modules.size();
  std::optional<std::int64_t> cut_ns;
  if (options.duration_s || scenario.duration_s < motion->Duration()) {
    cut_ns = scenario.start_ns + SecToNs(duration);
  }

  // Real motion: the recorded IMU rows, untouched; the rig's IMU rate follows the recording.
  std::string imu_text, gt_text;
  std::size_t imu_rows = 0, gt_rows = 0;
  if (real_motion) {
    const fs::path imu_path = fs::path(scenario.motion_dir) / "mav0" / "imu0" / "data.csv";
    const fs::path gt_path =
        fs::path(scenario.motion_dir) / "mav0" / "state_groundtruth_estimate0" / "data.csv";
    std::int64_t first = 0, last = 0;
    imu_text = CsvPrefix(ReadWholeFile(imu_path.string()), cut_ns, imu_path.string(), &imu_rows,
                         &first, &last);
    if (imu_rows < 2) throw Error(imu_path.string() + ": fewer than 2 IMU rows");
    scenario.rig.imu.rate_hz =
        std::round(1e9 * static_cast<double>(imu_rows - 1) / static_cast<double>(last - first));
    gt_text = CsvPrefix(ReadWholeFile(gt_path.string()), cut_ns, gt_path.string(), &gt_rows, &first,
                        &last);
  }

  const SceneSpec spec = ResolveSceneSpec(scenario, *motion);
  const std::unique_ptr<Scene> scene = BuildScene(spec);
  CheckClearance(*scene, *motion, duration, scenario.source);
  const FrameRenderer renderer(scenario, *motion, *scene);

  SimReport report;
  report.duration_s = duration;
  report.frames_written.assign(num_modules, 0);
  report.frames_dropped.assign(num_modules, 0);
  report.frames_unplugged.assign(num_modules, 0);
  report.frames_covered.assign(num_modules, 0);
  for (const ModuleCalib& m : scenario.rig.modules) report.module_ids.push_back(m.id);

  // Frame schedule of every camera, with faults and drops applied.
  std::vector<FrameJob> jobs;
  std::vector<EventRow> events;
  for (const FaultEvent& e : scenario.faults) {
    if (e.t <= duration) {
      events.push_back({scenario.start_ns + SecToNs(e.t), e.module, ToString(e.kind)});
    }
  }
  for (std::size_t m = 0; m < num_modules; ++m) {
    const std::vector<FrameTime> slots = GenerateFrameTimes(
        scenario.timing[m], scenario.start_ns, duration, DeriveSeed(scenario.seed, m, kSeedTiming));
    for (const FrameTime& slot : slots) {
      const double t = NsToSec(slot.exposure_ns - scenario.start_ns);
      const FaultState state = FaultStateAt(scenario.faults, static_cast<int>(m), t);
      if (state.unplugged) {
        ++report.frames_unplugged[m];
        continue;
      }
      if (slot.dropped) {
        ++report.frames_dropped[m];
        events.push_back({slot.stamp_ns, static_cast<int>(m), "drop"});
        continue;
      }
      if (state.covered) ++report.frames_covered[m];
      jobs.push_back({static_cast<int>(m), slot, state.covered});
    }
  }
  std::stable_sort(jobs.begin(), jobs.end(), [](const FrameJob& a, const FrameJob& b) {
    return a.slot.stamp_ns != b.slot.stamp_ns ? a.slot.stamp_ns < b.slot.stamp_ns
                                              : a.module < b.module;
  });
  std::stable_sort(events.begin(), events.end(), [](const EventRow& a, const EventRow& b) {
    return a.t_ns != b.t_ns ? a.t_ns < b.t_ns : a.module < b.module;
  });

  AslWriter writer(out.string());
  if (!real_motion) {
    std::vector<ImuSample> imu;
    std::vector<GroundTruthState> truth;
    SynthesizeImu(*motion, scenario.start_ns, duration, scenario.rig.imu, scenario.imu,
                  DeriveSeed(scenario.seed, kSeedRigWide, kSeedImu), &imu, &truth);
    for (const ImuSample& s : imu) writer.WriteImu(s);
    for (const GroundTruthState& g : truth) writer.WriteGroundTruth(g);
    imu_rows = imu.size();
    gt_rows = truth.size();
  }

  // Frames are rendered in chunks on the worker threads and written in schedule order.
  const int threads = std::max(1, options.threads);
  const std::size_t chunk = static_cast<std::size_t>(8 * threads);
  std::vector<FrameBuffers> buffers(std::min(chunk, std::max<std::size_t>(jobs.size(), 1)));
  std::size_t next_log = 0;
  for (std::size_t begin = 0; begin < jobs.size(); begin += chunk) {
    const int n = static_cast<int>(std::min(chunk, jobs.size() - begin));
    ParallelFor(n, threads, [&](int i) {
      renderer.Render(jobs[begin + static_cast<std::size_t>(i)],
                      &buffers[static_cast<std::size_t>(i)]);
    });
    for (int i = 0; i < n; ++i) {
      const FrameJob& job = jobs[begin + static_cast<std::size_t>(i)];
      const FrameBuffers& buf = buffers[static_cast<std::size_t>(i)];
      const ModuleCalib& module = scenario.rig.modules[static_cast<std::size_t>(job.module)];
      writer.WriteImage(module.folder, job.slot.stamp_ns, buf.image);
      if (module.type == ModuleType::kStereo) {
        writer.WriteImage(module.folder_right, job.slot.stamp_ns, buf.image_right);
      }
      if (module.type == ModuleType::kRgbd) {
        writer.WriteImage(module.depth_folder, job.slot.stamp_ns, buf.depth_out);
      }
      ++report.frames_written[static_cast<std::size_t>(job.module)];
    }
    const std::size_t done = begin + static_cast<std::size_t>(n);
    if (log && (done >= next_log || done == jobs.size())) {
      *log << fmt::format("sim: {}/{} frames\n", done, jobs.size()) << std::flush;
      next_log = done + std::max<std::size_t>(jobs.size() / 10, 1);
    }
  }
  writer.Close();

  if (real_motion) {
    fs::create_directories(out / "mav0" / scenario.rig.imu.folder);
    WriteWholeFile(out / "mav0" / scenario.rig.imu.folder / "data.csv", imu_text);
    fs::create_directories(out / "mav0" / "state_groundtruth_estimate0");
    WriteWholeFile(out / "mav0" / "state_groundtruth_estimate0" / "data.csv", gt_text);
  }

  std::string events_csv = "#t_ns,camera,event\n";
  for (const EventRow& e : events) {
    events_csv += fmt::format("{},{},{}\n", e.t_ns,
                              scenario.rig.modules[static_cast<std::size_t>(e.module)].id, e.event);
  }
  WriteWholeFile(out / "events.csv", events_csv);
  WriteWholeFile(out / "rig.yaml", RigConfigToYaml(GivenRig(scenario)));
  WriteWholeFile(out / "rig_true.yaml", RigConfigToYaml(scenario.rig));
  WriteWholeFile(out / "estimator.yaml", EstimatorConfigToYaml(scenario.estimator));

  report.imu_rows = imu_rows;
  report.ground_truth_rows = gt_rows;
  report.events = events.size();
  return report;
}

}  // namespace vinsm::sim
