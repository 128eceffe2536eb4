#pragma once

#include <ostream>
#include <string>

namespace vinsm {

/// Per-camera front end (feature detection, KLT tracking, outlier rejection).
/// estimator.yaml section `frontend:`.
struct FrontendOptions {
  bool clahe = false;             ///< contrast-limited histogram equalisation before tracking
  double min_distance_px = 30.0;  ///< minimum distance between features (detection mask)
  double quality_level = 0.002;   ///< Shi-Tomasi quality relative to the best corner
  int klt_window_px = 21;         ///< KLT search window side
  int klt_pyramid_levels = 3;     ///< pyramid levels above the base image
  int klt_max_iterations = 30;
  double klt_epsilon = 0.01;
  double fb_check_px = 0.5;          ///< max forward-backward KLT error; <= 0 disables the check
  double ransac_threshold_px = 1.0;  ///< fundamental-matrix RANSAC threshold (pixels at focal f)
  double ransac_confidence = 0.99;
  int border_px = 1;                    ///< features closer than this to the border are dropped
  double stereo_max_epipolar_px = 1.5;  ///< max distance to the epipolar line for stereo matches
  double depth_edge_ratio = 0.05;       ///< reject depth if the 3x3 neighbourhood varies more
};

/// Front-end coordinator: feature allocation (paper eq. 1) and frame priority (eqs. 2-3).
/// Section `coordinator:`.
struct CoordinatorOptions {
  int total_features = 300;          ///< FN, shared by all cameras
  int min_features_per_camera = 30;  ///< floor per camera so a starved camera can re-detect
  /// E: bound of the exploration term (spare corners a camera may add to its demand);
  /// 0 gives plain eq. 1 with a floor (ablation). See docs/COORDINATOR.md.
  int exploration_features = 30;
  double priority_k = 20.0;                ///< k in P_t = exp(-k * dt)
  double priority_dt_tolerance_s = 0.010;  ///< frame intervals must differ by more to decide
  double max_starvation_s = 0.5;           ///< a regular camera is forwarded at least this often
  bool allocation_enabled = true;          ///< false: every camera gets FN / N (ablation)
  bool priority_enabled = true;            ///< false: every frame is forwarded (ablation)
  double near_simultaneous_s = 0.010;      ///< frames closer than this to a window frame attach
};

/// Sliding-window back end and solver. Section `backend:`.
struct BackendOptions {
  int window_size = 21;                 ///< frames of ALL cameras in the window
  double keyframe_parallax_deg = 1.25;  ///< mean parallax angle that makes a keyframe
  int keyframe_min_tracked = 20;        ///< fewer tracked features also make a keyframe
  int min_observations = 2;             ///< before a feature enters the optimization
  /// Window solver: "ceres" (ceres::Solve, DENSE_SCHUR + dogleg; the reference) or
  /// "structured" (backend::StructuredProblem: Levenberg-Marquardt on the reduced camera
  /// system with the inverse depths eliminated per landmark; docs/BACKEND.md, "Solver").
  std::string solver = "ceres";
  int max_solver_iterations = 8;
  double max_solver_time_s = 0.04;       ///< wall-clock budget; not applied when sequential
  int num_threads = 1;                   ///< Ceres threads; 1 in deterministic mode
  double reprojection_huber_px = 1.0;    ///< robust loss scale, pixels at the camera focal
  double outlier_reprojection_px = 3.0;  ///< features above this after a solve are removed
  double imu_noise_scale = 1.0;          ///< multiplies the rig's IMU noise densities
  bool estimate_extrinsic = false;  ///< optimise T_imu_cam online, while the gate below is open
  bool estimate_td = false;         ///< optimise t_d online, while the gate below is open
  /// Excitation gate of online calibration (docs/BACKEND.md, "Online calibration"): T_imu_cam is
  /// free in a solve only when the window's RMS angular rate about its second principal axis
  /// reaches this (one rotation axis leaves the extrinsic unobservable along it); 0 disables
  /// the gate.
  double calib_min_rotation_rate_deg_s = 5.0;
  /// ... and the module has this many features tracked over at least calib_min_track_length
  /// window frames.
  int calib_min_long_tracks = 10;
  int calib_min_track_length = 4;
  /// t_d is free only when the module's tracked features move at least this fast (median over
  /// its window frames, pixels/s): with a still image the time offset is unobservable.
  double td_min_feature_speed_px_s = 20.0;
  /// While free, t_d stays within this of the rig's given t_d (seconds): with a wrong,
  /// fixed extrinsic, t_d can absorb the error and run away (docs/BACKEND.md).
  double td_max_offset_s = 0.03;
  double depth_gate_m = 0.3;  ///< depth factors disagreeing more than this are gated
  int init_min_frames = 8;    ///< frames of the initializing camera before alignment
  int init_min_inliers = 15;  ///< PnP inliers per frame pair during initialization
  /// Features a monocular camera's first and last window frames must share for its SfM (and to
  /// be ranked by parallax when the initializing camera is chosen).
  int init_min_features = 15;
  double init_accel_bias_sigma = 0.3;  ///< prior on b_a (m/s^2) at initialization
  double init_gyro_bias_sigma = 0.02;  ///< prior on b_g (rad/s) around the aligned value
  /// An initialization whose gyroscope-bias fit exceeds this is rejected (rad/s): a MEMS bias
  /// is below ~0.05 rad/s, so a larger fit means a wrong relative rotation in the window.
  double init_max_gyro_bias = 0.1;
  /// Monocular initialization: two successive alignments must agree this well on the metric
  /// distance between the frames they share (relative change) and on the gravity direction,
  /// over at least the baseline below (docs/BACKEND.md, "Initialization").
  double init_max_scale_change = 0.03;
  double init_max_gravity_change_deg = 1.0;     ///< deg
  double init_min_alignment_baseline_m = 0.05;  ///< m
  /// Rest (docs/BACKEND.md, "Rest"): the platform rests at a time when, over the rest_window_s
  /// before it, no mean of the specific force or of the angular rate over a rest_filter_s block
  /// is farther than these from the window's mean (block means remove rotor vibration, which
  /// reaches 1.4 m/s^2 per sample on EuRoC's pad; the largest deviation catches motion as soon
  /// as the newest block shows it), the specific force is within rest_max_gravity_error of
  /// gravity, the mean rate is below init_max_gyro_bias, and every camera tracking at least
  /// rest_min_features features across that window sees them move less than
  /// rest_max_disparity_px (median). At least one camera must vote: the IMU alone cannot tell
  /// rest from constant velocity.
  double rest_window_s = 0.5;             ///< s
  double rest_filter_s = 0.05;            ///< s
  double rest_max_accel_deviation = 0.5;  ///< m/s^2
  double rest_max_gyro_deviation = 0.08;  ///< rad/s
  double rest_max_gravity_error = 0.5;  ///< m/s^2
  double rest_max_disparity_px = 1.0;   ///< px at the camera focal
  int rest_min_features = 10;
  /// Static initialization: at rest, start at once from the IMU (roll and pitch from the mean
  /// specific force, gyro bias from the mean rate, zero velocity) instead of waiting for motion.
  bool static_init = true;
  /// Zero-velocity update: a factor v = 0 on every window state at rest (OpenVINS' ZUPT).
  bool zupt = true;
  double zupt_velocity_sigma = 0.01;  ///< m/s
  /// ... and a no-motion factor (relative pose identity) between consecutive window states of
  /// one rest period: across the long IMU intervals left at rest, v = 0 at both ends does not
  /// hold the position.
  double zupt_position_sigma = 0.002;  ///< m
  double zupt_rotation_sigma = 0.002;  ///< rad

  double feature_sigma_px = 1.5;  ///< feature standard deviation (px at the focal; VINS-Mono)
  double min_depth_m = 0.1;       ///< depth range of a triangulated / measured feature (m)
  double max_depth_m = 60.0;
  /// Minimum angle between the first and last ray of a multi-view triangulation (deg).
  double min_triangulation_angle_deg = 1.0;
  /// Bias drift from an interval's linearization point that triggers its re-integration.
  double repropagate_accel_bias = 0.10;  ///< m/s^2
  double repropagate_gyro_bias = 0.01;   ///< rad/s
  /// States closer than this always share one state (an IMU interval needs a positive length).
  double min_state_interval_s = 0.001;
  /// An IMU interval longer than this carries no IMU factor (a camera gap after a reset), s.
  double max_imu_interval_s = 10.0;
  /// A state is moved to stamp + t_d once the t_d estimate differs by more than this (s); below
  /// it the observations' velocity compensation (eq. 1) absorbs the difference.
  double retime_threshold_s = 0.0005;
  /// No IMU sample for longer than this (s): the estimator drops the frames in the gap and
  /// restarts after it (shorter gaps are interpolated). Not InputGuardOptions::max_imu_gap_s,
  /// which only counts a gap ("imu_gap" warning) and is stricter.
  double imu_gap_restart_s = 0.2;
  /// After a reset the new window is placed in the old world frame only if the IMU bridges the
  /// gap within this long (s; dead reckoning drifts quadratically).
  double max_dead_reckoning_s = 5.0;
  /// Failure detection (VINS-Mono's failureDetection, relaxed for fast drones): a state faster
  /// or with larger biases than these, ...
  double failure_max_speed_m_s = 30.0;
  double failure_max_accel_bias = 2.5;  ///< m/s^2
  double failure_max_gyro_bias = 1.0;   ///< rad/s
  /// ... a jump of the newest state from the last output beyond max_jump_m + max_speed * dt or
  /// max_turn_deg + max_turn_rate * dt, ...
  double failure_max_jump_m = 1.0;
  double failure_max_turn_deg = 50.0;
  double failure_max_turn_rate_rad_s = 10.0;
  /// ... or fewer active landmarks than this for longer than failure_max_starved_s.
  int failure_min_features = 5;
  double failure_max_starved_s = 2.0;
};

/// All tuning of the estimator (estimator.yaml). Calibration lives in rig.yaml.
struct EstimatorConfig {
  FrontendOptions frontend;
  CoordinatorOptions coordinator;
  BackendOptions backend;
  bool sequential = true;  ///< deterministic single-threaded pipeline (Ceres + OpenCV 1 thread)
  std::string source;      ///< file it was loaded from ("<defaults>" otherwise)
};

/// Loads estimator.yaml; every key is optional (documented default). Throws vinsm::Error naming
/// file, key and expectation on unknown keys, wrong types or out-of-range values.
EstimatorConfig LoadEstimatorConfig(const std::string& path);
EstimatorConfig ParseEstimatorConfig(const std::string& yaml_text, const std::string& source);
/// Checks ranges and cross-field rules (e.g. N cameras * floor <= FN needs the rig, see
/// ValidateAgainstRig). Throws vinsm::Error.
void ValidateEstimatorConfig(const EstimatorConfig& config);
/// Rules that need the rig: N * min_features_per_camera <= total_features.
void ValidateAgainstRig(const EstimatorConfig& config, int num_modules);
std::string EstimatorConfigToYaml(const EstimatorConfig& config);
void PrintEstimatorConfig(const EstimatorConfig& config, std::ostream& os);

}  // namespace vinsm
