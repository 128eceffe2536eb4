// Ideal feature tracks of a simulated flight: landmark projections instead of rendered images.

#include "vinsm/sim/ideal_tracks.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>

#include "sim_random.h"
#include "vinsm/core/time.h"
#include "vinsm/io/tracks.h"

namespace vinsm::sim {
namespace {

// DeriveSeed stream of the ideal tracks (free in SeedStream: 1-3 and 16+ are taken).
constexpr std::uint64_t kSeedIdealTracks = 4;
// Flight positions the landmark rays start from.
constexpr int kRayOrigins = 256;
// A landmark is occluded when the ray from the camera hits a surface this much before it.
constexpr double kOcclusionToleranceM = 0.01;
constexpr double kMinDepthM = 0.05;

struct Active {
  std::size_t landmark;
  std::int64_t id;
};

// One camera of a module at one exposure.
struct View {
  const CameraModel* camera;
  Pose3 T_c_w;
  Eigen::Vector3d centre_w;
};

class ModuleTracker {
 public:
  ModuleTracker(const ModuleCalib& calib, int module, int budget, double min_distance_px,
                double noise_px, int border_px, std::uint64_t seed)
      : calib_(calib),
        module_(module),
        budget_(budget),
        min_distance_px_(min_distance_px),
        noise_px_(noise_px),
        border_px_(border_px),
        rng_(seed),
        cam0_(MakeCameraModel(calib.cam0, "module " + calib.id + " cam0")) {
    if (calib.type == ModuleType::kStereo && calib.cam1 && calib.T_imu_cam1) {
      cam1_ = MakeCameraModel(*calib.cam1, "module " + calib.id + " cam1");
    }
  }

  FrameMeasurement Frame(std::int64_t stamp_ns, const Pose3& T_w_b, bool covered,
                         const Scene& scene, const std::vector<Eigen::Vector3d>& landmarks) {
    FrameMeasurement m;
    m.module = module_;
    m.t_ns = stamp_ns;
    if (taken_.size() != landmarks.size()) taken_.assign(landmarks.size(), 0);
    if (covered) {
      for (const Active& a : active_) taken_[a.landmark] = 0;
      active_.clear();
      return m;
    }
    const Pose3 T_w_c0 = T_w_b * calib_.T_imu_cam;
    const View left{cam0_.get(), T_w_c0.Inverse(), T_w_c0.p};
    std::optional<View> right;
    if (cam1_) {
      const Pose3 T_w_c1 = T_w_b * *calib_.T_imu_cam1;
      right = View{cam1_.get(), T_w_c1.Inverse(), T_w_c1.p};
    }
    pixels_.clear();
    std::size_t kept = 0;
    for (const Active& a : active_) {
      Eigen::Vector2d uv;
      if (static_cast<int>(kept) < budget_ && Visible(left, landmarks[a.landmark], scene, &uv) &&
          Observe(a, uv, landmarks[a.landmark], left, right, scene, &m)) {
        active_[kept++] = a;
      } else {
        taken_[a.landmark] = 0;
      }
    }
    active_.resize(kept);
    m.tracked = static_cast<int>(kept);
    for (std::size_t k = 0; k < landmarks.size() && static_cast<int>(active_.size()) < budget_;
         ++k) {
      if (taken_[k]) continue;
      Eigen::Vector2d uv;
      if (!InView(left, landmarks[k], &uv) || Crowded(uv) || Occluded(left, landmarks[k], scene)) {
        continue;
      }
      const Active a{k, next_id_};
      if (!Observe(a, uv, landmarks[k], left, right, scene, &m)) continue;
      ++next_id_;
      taken_[k] = 1;
      active_.push_back(a);
      ++m.detected;
    }
    return m;
  }

 private:
  bool InView(const View& v, const Eigen::Vector3d& p_w, Eigen::Vector2d* uv) const {
    const Eigen::Vector3d p_c = v.T_c_w * p_w;
    if (p_c.z() < kMinDepthM) return false;
    if (v.camera->Project(p_c, uv) != ProjectionStatus::kOk) return false;
    const double b = border_px_;
    return uv->x() >= b && uv->y() >= b && uv->x() <= v.camera->width() - 1 - b &&
           uv->y() <= v.camera->height() - 1 - b;
  }

  static bool Occluded(const View& v, const Eigen::Vector3d& p_w, const Scene& scene) {
    const Eigen::Vector3d ray = p_w - v.centre_w;
    const double dist = ray.norm();
    double t = 0.0, intensity = 0.0;
    if (!scene.Cast(v.centre_w, ray / dist, 1e-3, &t, &intensity)) return false;
    return t < dist - kOcclusionToleranceM;
  }

  bool Visible(const View& v, const Eigen::Vector3d& p_w, const Scene& scene,
               Eigen::Vector2d* uv) const {
    return InView(v, p_w, uv) && !Occluded(v, p_w, scene);
  }

  bool Crowded(const Eigen::Vector2d& uv) const {
    const double d2 = min_distance_px_ * min_distance_px_;
    return std::any_of(pixels_.begin(), pixels_.end(),
                       [&](const Eigen::Vector2d& q) { return (q - uv).squaredNorm() < d2; });
  }

  // The noisy pixel on the normalized plane; false when noise pushed it out of the model.
  bool Measure(const CameraModel& camera, const Eigen::Vector2d& uv, Eigen::Vector2d* xy) {
    const double nx = rng_.Gaussian();
    const double ny = rng_.Gaussian();
    const Eigen::Vector2d noisy = uv + noise_px_ * Eigen::Vector2d(nx, ny);
    return camera.IsInImage(noisy) && camera.UnprojectToNormalized(noisy, xy);
  }

  // Adds the observation of landmark `a` (pixel uv in the left camera) to `m`; false when the
  // noisy pixel left the image.
  bool Observe(const Active& a, const Eigen::Vector2d& uv, const Eigen::Vector3d& p_w,
               const View& left, const std::optional<View>& right, const Scene& scene,
               FrameMeasurement* m) {
    FeatureObservation obs;
    obs.id = a.id;
    if (!Measure(*left.camera, uv, &obs.xy)) return false;
    pixels_.push_back(uv);
    if (right) {
      Eigen::Vector2d uv_right;
      if (Visible(*right, p_w, scene, &uv_right) &&
          Measure(*right->camera, uv_right, &obs.xy_right)) {
        obs.has_right = true;
        ++m->stereo_matched;
      }
    }
    if (calib_.type == ModuleType::kRgbd) {
      const double z = (left.T_c_w * p_w).z();
      const double depth = z + calib_.depth.noise_sigma_m * z * z * rng_.Gaussian();
      if (z >= calib_.depth.min_m && z <= calib_.depth.max_m && depth > 0.0) {
        obs.depth = depth;
        ++m->with_depth;
      }
    }
    m->features.push_back(obs);
    return true;
  }

  const ModuleCalib& calib_;
  int module_;
  int budget_;
  double min_distance_px_;
  double noise_px_;
  int border_px_;
  SimRng rng_;
  std::unique_ptr<CameraModel> cam0_, cam1_;
  std::vector<Active> active_;
  std::vector<std::uint8_t> taken_;  // per landmark: tracked by this module now
  std::vector<Eigen::Vector2d> pixels_;
  std::int64_t next_id_ = 0;
};

// Surface points seen from the flight: rays in uniformly random directions from positions
// spread over the flight, each hit point a landmark.
std::vector<Eigen::Vector3d> CastLandmarks(const Scene& scene, const MotionModel& motion,
                                           double duration, int count, std::uint64_t seed) {
  SimRng rng(seed);
  std::vector<Eigen::Vector3d> origins;
  for (int k = 0; k < kRayOrigins; ++k) {
    origins.push_back(motion.Evaluate(duration * k / (kRayOrigins - 1)).T_w_b.p);
  }
  std::vector<Eigen::Vector3d> landmarks;
  landmarks.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    const double x = rng.Gaussian();
    const double y = rng.Gaussian();
    const double z = rng.Gaussian();
    const Eigen::Vector3d dir = Eigen::Vector3d(x, y, z).normalized();
    const Eigen::Vector3d& o = origins[static_cast<std::size_t>(i % kRayOrigins)];
    double t = 0.0, intensity = 0.0;
    if (scene.Cast(o, dir, 1e-3, &t, &intensity)) landmarks.push_back(o + t * dir);
  }
  return landmarks;
}

}  // namespace

IdealTracksReport WriteIdealTracks(Scenario scenario, const SimOptions& options,
                                   const IdealTracksOptions& tracks, const std::string& path) {
  ApplySimOptions(options, &scenario);
  const std::unique_ptr<MotionModel> motion = BuildMotion(&scenario);
  const double duration = *scenario.duration_s;
  const std::unique_ptr<Scene> scene = BuildScene(ResolveSceneSpec(scenario, *motion));
  const std::vector<Eigen::Vector3d> landmarks =
      CastLandmarks(*scene, *motion, duration, tracks.num_landmarks,
                    DeriveSeed(scenario.seed, kSeedRigWide, kSeedIdealTracks));

  const std::size_t num_modules = scenario.rig.modules.size();
  const int budget = tracks.features_per_frame > 0 ? tracks.features_per_frame
                                                   : scenario.estimator.coordinator.total_features /
                                                         std::max(1, static_cast<int>(num_modules));
  const double min_distance = tracks.min_distance_px >= 0.0
                                  ? tracks.min_distance_px
                                  : scenario.estimator.frontend.min_distance_px;
  std::vector<ModuleTracker> trackers;
  trackers.reserve(num_modules);
  for (std::size_t m = 0; m < num_modules; ++m) {
    trackers.emplace_back(scenario.rig.modules[m], static_cast<int>(m), budget, min_distance,
                          tracks.pixel_noise_px, scenario.estimator.frontend.border_px,
                          DeriveSeed(scenario.seed, m, kSeedIdealTracks));
  }

  // The frame slots of RunSimulation: same timing streams, faults and drops.
  struct Slot {
    int module;
    FrameTime time;
    bool covered;
  };
  std::vector<Slot> slots;
  for (std::size_t m = 0; m < num_modules; ++m) {
    for (const FrameTime& f : GenerateFrameTimes(scenario.timing[m], scenario.start_ns, duration,
                                                 DeriveSeed(scenario.seed, m, kSeedTiming))) {
      const FaultState state = FaultStateAt(scenario.faults, static_cast<int>(m),
                                            NsToSec(f.exposure_ns - scenario.start_ns));
      if (state.unplugged || f.dropped) continue;
      slots.push_back({static_cast<int>(m), f, state.covered});
    }
  }
  std::stable_sort(slots.begin(), slots.end(), [](const Slot& a, const Slot& b) {
    return a.time.stamp_ns != b.time.stamp_ns ? a.time.stamp_ns < b.time.stamp_ns
                                              : a.module < b.module;
  });

  IdealTracksReport report;
  report.landmarks = landmarks.size();
  report.frames.assign(num_modules, 0);
  report.mean_features.assign(num_modules, 0.0);
  for (const ModuleCalib& m : scenario.rig.modules) report.module_ids.push_back(m.id);
  TracksWriter writer(path, scenario.rig);
  for (const Slot& s : slots) {
    const Pose3 T_w_b = motion->Evaluate(NsToSec(s.time.exposure_ns - scenario.start_ns)).T_w_b;
    const FrameMeasurement m = trackers[static_cast<std::size_t>(s.module)].Frame(
        s.time.stamp_ns, T_w_b, s.covered, *scene, landmarks);
    writer.Write(m);
    ++report.frames[static_cast<std::size_t>(s.module)];
    report.mean_features[static_cast<std::size_t>(s.module)] +=
        static_cast<double>(m.features.size());
  }
  writer.Close();
  for (std::size_t m = 0; m < num_modules; ++m) {
    if (report.frames[m] > 0) report.mean_features[m] /= report.frames[m];
  }
  return report;
}

}  // namespace vinsm::sim
