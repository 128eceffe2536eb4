# EuRoC MAV rig with its left camera (cam0) alone, as a monocular module: the same IMU and cam0
# calibration as config/euroc/rig.yaml, no cam1. For monocular runs on EuRoC recordings, e.g.
#   vinsm run --dataset ../shared/data/euroc_micro --rig config/euroc/rig_mono_cam0.yaml
#             --config config/euroc/estimator.yaml --out OUT
# (scripts/benchmark.sh init, issue 19). Format: docs/CONFIG.md.
imu:
  rate_hz: 200
  gyro_noise_density: 1.6968e-04   # rad/s/sqrt(Hz)
  gyro_random_walk: 1.9393e-05     # rad/s^2/sqrt(Hz)
  accel_noise_density: 2.0e-03     # m/s^2/sqrt(Hz)
  accel_random_walk: 3.0e-03       # m/s^3/sqrt(Hz)
  gravity_magnitude: 9.81          # m/s^2
  topic: /imu0
  folder: imu0

modules:
  - id: cam0
    type: mono
    rate_hz: 20
    t_d: 0.0
    folder: cam0
    image_topic: /cam0/image_raw
    cam0:
      model: pinhole-radtan
      width: 752
      height: 480
      intrinsics: [458.654, 457.296, 367.215, 248.375]  # fx, fy, cx, cy
      distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]  # k1, k2, p1, p2
    T_imu_cam:  # EuRoC T_BS of cam0
      - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]
      - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]
      - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]
      - [0.0, 0.0, 0.0, 1.0]
