frontend:
  clahe: true
  min_distance_px: 25
  quality_level: 0.01
  klt_window_px: 21
  klt_pyramid_levels: 3
  fb_check_px: 0.5
  ransac_confidence: 0.99
coordinator:
  total_features: 300
  min_features_per_camera: 30
  exploration_features: 30
  priority_k: 20
  allocation_enabled: true
  priority_enabled: false
backend:
  window_size: 10
  max_solver_iterations: 8
  max_solver_time_s: 0.04
  num_threads: 1
  estimate_td: true
  imu_noise_scale: 40
sequential: true
