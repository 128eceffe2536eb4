#pragma once

// The sliding-window estimator's shared state: the window's frames, the landmark database,
// the raw IMU buffer, the per-module calibration blocks and the marginalization prior. The
// components of the back end (Window, ProblemBuilder, Marginalizer, HealthMonitor,
// Initializer; docs/BACKEND.md, "Structure") each work on one EstimatorState owned by
// Estimator. Internal to src/backend.

#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include <ceres/loss_function.h>
#include <Eigen/Core>

#include "vinsm/backend/estimator.h"
#include "vinsm/backend/factors/point_transfer.h"
#include "vinsm/backend/marginalization.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/pose_block.h"
#include "vinsm/frontend/frame_measurement.h"
#include "vinsm/imu/imu_factor.h"
#include "vinsm/imu/imu_types.h"
#include "vinsm/imu/pose_manifold.h"
#include "vinsm/imu/preintegration.h"

namespace vinsm::backend {

struct Frame;

/// A feature's observation in one window frame (the frame's own, or attached to it).
struct Observation {
  Frame* frame = nullptr;
  FeatureObservation f;
  double td_at_obs = 0.0;
  double dt_to_state = 0.0;

  TimedObservation Left() const { return TimedObservation::Left(f, td_at_obs, dt_to_state); }
  TimedObservation Right() const { return TimedObservation::Right(f, td_at_obs, dt_to_state); }
};

/// (module, front-end track id): a landmark of the database.
using FeatureKey = std::pair<int, std::int64_t>;

struct Feature {
  int module = -1;
  std::vector<Observation> obs;  ///< ordered by frame time; obs[0] is the anchor
  double rho[1] = {0.0};
  bool has_depth = false;
  bool active = false;  ///< in the last solve (and in its marginalization, if anchored there)
};

struct Frame {
  std::int64_t id = 0;
  int module = -1;
  std::int64_t stamp_ns = 0;
  std::int64_t t_ns = 0;  ///< state time on the IMU clock
  double pose[7] = {0, 0, 0, 0, 0, 0, 1};
  double speed_bias[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  bool has_state = false;
  bool at_rest = false;  ///< the platform rested at this state (RestCheck): ZUPT factor
  /// Its rest period (consecutive inserted states at rest; 0: none): two window neighbours of
  /// one period rested all the time between them (no-motion factor).
  int rest_period = 0;
  std::unique_ptr<Preintegration> to_next;
  std::int64_t to_next_t_ns = 0;  ///< end of to_next
  std::vector<FeatureKey> keys;   ///< features observed in this state
  /// The frame's own features (its module, not attached ones): id and xy, sorted by id.
  std::vector<std::pair<std::int64_t, Eigen::Vector2d>> own;
  int tracked = 0;

  ImuState State() const { return ImuFactor::StateFromBlocks(pose, speed_bias); }
  void SetState(const ImuState& s) {
    WritePoseBlock(Pose3(s.q, s.p), pose);
    Eigen::Map<Eigen::Matrix<double, 9, 1>> sb(speed_bias);
    sb << s.v, s.ba, s.bg;
    has_state = true;
  }
};

/// Calls fn(xy_a, xy_b) for every feature in both frames' `own` lists (sorted by id), in id
/// order: the parallax of IsKeyframe and of the initializer, the displacement of CheckRest.
template <typename Fn>
void ForEachSharedFeature(const Frame& a, const Frame& b, Fn&& fn) {
  for (auto i = a.own.begin(), j = b.own.begin(); i != a.own.end() && j != b.own.end();) {
    if (i->first < j->first) {
      ++i;
    } else if (j->first < i->first) {
      ++j;
    } else {
      fn(i->second, j->second);
      ++i;
      ++j;
    }
  }
}

/// One camera module's calibration blocks (estimated online when enabled) and weights.
struct ModuleState {
  ModuleCalib calib;
  bool stereo = false;
  bool rgbd = false;
  double ext0[7] = {0, 0, 0, 0, 0, 0, 1};
  double ext1[7] = {0, 0, 0, 0, 0, 0, 1};
  double td[1] = {0.0};
  double sqrt_info0 = 1.0;
  double sqrt_info1 = 1.0;
  double focal0 = 1.0;
  std::unique_ptr<ceres::LossFunction> reprojection_loss;
  std::unique_ptr<ceres::LossFunction> depth_loss;

  Pose3 TLeftRight() const { return ReadPoseBlock(ext0).Inverse() * ReadPoseBlock(ext1); }
};

struct EstimatorState {
  EstimatorState(const RigConfig& rig_in, const EstimatorConfig& config_in);

  RigConfig rig;
  EstimatorConfig config;
  ImuNoise noise;
  Eigen::Vector3d gravity_w;
  PoseManifold pose_manifold;
  std::vector<std::unique_ptr<ModuleState>> modules;

  std::vector<ImuSample> imu;
  std::vector<std::unique_ptr<Frame>> window;  ///< sorted by t_ns
  std::map<FeatureKey, Feature> features;
  std::shared_ptr<const MarginalizationPrior> prior;

  bool initialized = false;
  /// The last output before a reset: the re-initialized window is placed in the old world
  /// frame by dead reckoning from it (docs/BACKEND.md, "Failure detection and recovery").
  std::optional<FrameEstimate> reset_anchor;
  std::optional<FrameEstimate> last_output;
  bool last_solve_failed = false;
  bool last_state_at_rest = false;  ///< the latest inserted state was at rest (rest periods)
  int rest_period = 0;              ///< the id of the latest rest period
  std::int64_t next_frame_id = 0;
  int last_active_features = 0;
  EstimatorStats stats;
};

/// How the window's marginalization priors are built: the Ceres path evaluates the prior as a
/// residual (MarginalizationFactor, square-root form); the structured solver keeps it in
/// information form and eliminates the landmarks one by one while building it.
inline MarginalizationOptions PriorOptions(const EstimatorConfig& config) {
  MarginalizationOptions options;
  options.square_root = config.backend.solver != "structured";
  options.eliminate_scalar_blocks = !options.square_root;
  return options;
}

}  // namespace vinsm::backend
