# Estimator tuning for EuRoC (one stereo module at 20 Hz). Every key is optional; the values
# written here are the defaults unless marked otherwise. Format: docs/CONFIG.md.
sequential: true   # deterministic single-threaded pipeline

frontend:
  clahe: false
  min_distance_px: 30.0
  quality_level: 0.002
  klt_window_px: 21
  klt_pyramid_levels: 3
  klt_max_iterations: 30
  klt_epsilon: 0.01
  fb_check_px: 0.5
  ransac_threshold_px: 1.0
  ransac_confidence: 0.99
  border_px: 1
  stereo_max_epipolar_px: 1.5
  depth_edge_ratio: 0.05

coordinator:
  total_features: 150          # one module: VINS-Mono's 150 features per camera
  min_features_per_camera: 30
  exploration_features: 30
  priority_k: 20.0
  priority_dt_tolerance_s: 0.010
  max_starvation_s: 0.5
  allocation_enabled: true
  priority_enabled: true
  near_simultaneous_s: 0.010

backend:
  window_size: 11              # one camera at 20 Hz: VINS-Mono's window of 10 + 1
  keyframe_parallax_deg: 1.25
  keyframe_min_tracked: 20
  min_observations: 2
  max_solver_iterations: 8
  max_solver_time_s: 0.04
  num_threads: 1
  reprojection_huber_px: 1.0
  outlier_reprojection_px: 3.0
  imu_noise_scale: 40.0         # in-flight vibration: the datasheet densities x 40 (docs/BACKEND.md)
  estimate_extrinsic: false
  estimate_td: false
  depth_gate_m: 0.3
  init_min_frames: 8
  init_min_inliers: 15
  init_accel_bias_sigma: 0.3
  init_gyro_bias_sigma: 0.02
