imu:
  rate_hz: 200
  gyro_noise_density: 1.7e-4
  gyro_random_walk: 2.0e-5
  accel_noise_density: 2.0e-3
  accel_random_walk: 3.0e-3
modules:
  - id: front
    type: mono
    rate_hz: 20
    t_d: 0.0
    cam0:
      model: pinhole-radtan
      width: 640
      height: 480
      intrinsics: [400, 400, 320, 240]
      distortion: [-0.2, 0.05, 0.001, 0.0]
    T_imu_cam:
      - [0, 0, 1, 0.05]
      - [-1, 0, 0, 0]
      - [0, -1, 0, 0]
      - [0, 0, 0, 1]
