# Long-track back-end workload (issue 18; docs/BENCHMARKS.md, bench_backend): EuRoC's stereo
# rig at 20 Hz on a REAL EuRoC flight with its REAL IMU, and 130 features per frame that an
# ideal front end keeps while they stay in view, so nearly every landmark is observed in every
# frame of the 11-frame window (a static scene viewed for a while). Meant for ideal tracks:
#   vinsm sim --scenario long_track --motion ../shared/data/euroc_motion/V2_01_easy --out DIR \
#       --tracks-out DIR/tracks.csv
#   vinsm run --dataset DIR --tracks DIR/tracks.csv --out RUN
name: long_track
description: EuRoC stereo rig (20 Hz) on real motion, 130 long-lived features (back-end load)
seed: 9

scene:
  kind: box_room          # sized to the flight: trajectory bounds + margin
  auto_bounds: true
  margin: [2.5, 2.5, 1.0]
  num_obstacles: 6
  seed: 71

rig:
  imu:
    rate_hz: 200
    gyro_noise_density: 1.6968e-04
    gyro_random_walk: 1.9393e-05
    accel_noise_density: 2.0e-03
    accel_random_walk: 3.0e-03
    gravity_magnitude: 9.81
    topic: /imu0
    folder: imu0
  modules:
    - id: cam0
      type: stereo
      rate_hz: 20
      t_d: 0.0
      folder: cam0
      folder_right: cam1
      cam0:
        model: pinhole-radtan
        width: 752
        height: 480
        intrinsics: [458.654, 457.296, 367.215, 248.375]
        distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
      T_imu_cam:
        - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]
        - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]
        - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]
        - [0.0, 0.0, 0.0, 1.0]
      cam1:
        model: pinhole-radtan
        width: 752
        height: 480
        intrinsics: [457.587, 456.134, 379.999, 255.238]
        distortion: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]
      T_imu_cam1:
        - [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556]
        - [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024]
        - [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038]
        - [0.0, 0.0, 0.0, 1.0]

timing:
  cam0: {rate_hz: 20, phase: 0.0}

render:
  noise_sigma: 2.0

estimator:
  coordinator:
    total_features: 130   # ideal tracks: all of them in the one module
  backend:
    imu_noise_scale: 40    # real EuRoC IMU in flight: see docs/BACKEND.md
    window_size: 11
