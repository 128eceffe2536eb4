# Calibration run (docs/SIMULATOR.md): rich excitation -- roll/pitch swings of +-20 deg, varied
# translation and yaw -- for testing ONLINE extrinsic and time-offset estimation. The true time
# offsets are 5, 10 and 15 ms (rig_true.yaml); the emitted rig.yaml gives t_d = 0 and extrinsics
# perturbed by 2 deg / 3 cm, and estimator.yaml turns on estimate_extrinsic and estimate_td.
name: calibration
description: rich excitation, true t_d 5/10/15 ms, perturbed extrinsics for online calibration
seed: 6

scene:
  kind: box_room
  min_corner: [-5, -5, 0]
  max_corner: [5, 5, 3.2]
  num_obstacles: 4
  seed: 61

imu:
  rate_hz: 400
  initial_gyro_bias: [0.002, -0.002, 0.001]
  initial_accel_bias: [0.03, -0.04, 0.05]

cameras:
  - {id: front, type: mono, facing: front, position: [0.12, 0.01, 0.02], width: 400, height: 300,
     hfov_deg: 90, rate_hz: 20, phase: 0.0, t_d: 0.005}
  - {id: top, type: mono, facing: top, position: [-0.01, 0.02, 0.07], width: 400, height: 300,
     hfov_deg: 100, rate_hz: 20, phase: 0.012, clock_ppm: 30, t_d: 0.010}
  - {id: down, type: mono, facing: down, position: [0.03, -0.02, -0.08], width: 400, height: 300,
     hfov_deg: 90, rate_hz: 20, phase: 0.027, clock_ppm: -30, t_d: 0.015}

trajectory:
  # [t, x, y, z, yaw, pitch, roll] (deg)
  waypoints:
    - [0.0, 0.0, 0.0, 0.4, 0]
    - [1.5, 0.0, 0.0, 0.4, 0]       # at rest
    - [4.0, 0.0, 0.0, 1.5, 0]       # take-off
    - [4.8, -0.37, -1.37, 1.38, 27, -20, 20]
    - [5.6, -1.25, -0.54, 1.84, -4, 20, -20]
    - [6.4, -1.75, 0.59, 1.99, -34, 14, 20]
    - [7.2, -1.71, 1.38, 1.68, -58, -20, -12]
    - [8.0, -1.16, 1.39, 1.21, -69, -20, 12]
    - [8.8, -0.25, 0.61, 1.00, -67, 14, -12]
    - [9.6, 0.73, -0.52, 1.26, -50, 20, 12]
    - [10.4, 1.49, -1.36, 1.74, -24, -20, -20]
    - [11.2, 1.80, -1.42, 2.00, 8, -14, 20]
    - [12.0, 1.56, -0.67, 1.79, 38, 20, -20]
    - [12.8, 0.85, 0.45, 1.32, 60, 20, 20]
    - [13.6, -0.13, 1.32, 1.01, 70, -14, -12]
    - [14.4, -1.06, 1.44, 1.16, 65, -20, 12]
    - [15.2, -1.67, 0.74, 1.62, 47, 20, -12]
    - [16.0, -1.77, -0.38, 1.98, 20, 14, 12]
    - [16.8, -1.34, -1.29, 1.89, -12, -20, -20]
    - [17.6, -0.50, -1.46, 1.44, -41, -20, 20]
    - [18.4, 0.50, -0.80, 1.05, -62, 14, -20]
    - [19.2, 1.34, 0.31, 1.08, -70, 20, 20]
    - [20.0, 1.77, 1.25, 1.50, -64, -20, -12]
    - [20.8, 1.67, 1.47, 1.92, -44, -14, 12]
    - [21.6, 1.06, 0.86, 1.95, -16, 20, -12]
    - [22.4, 0.13, -0.24, 1.56, 16, 20, 12]
    - [23.2, -0.85, -1.21, 1.11, 44, -14, -20]
    - [24.0, -1.56, -1.49, 1.02, 64, -20, 20]
    - [24.8, -1.80, -0.92, 1.38, 70, 20, -20]
    - [25.6, -1.49, 0.17, 1.84, 62, 14, 20]
    - [26.4, -0.73, 1.16, 1.99, 41, -20, -12]
    - [27.2, 0.25, 1.49, 1.68, 12, -20, 12]
    - [28.0, 1.16, 0.98, 1.21, -20, 14, -12]
    - [29.5, 0.0, 0.0, 1.5, 0, 0, 0]
    - [30.5, 0.0, 0.0, 1.5, 0, 0, 0]

given_rig:
  t_d: 0.0
  extrinsic_rotation_error_deg: 2.0
  extrinsic_translation_error_m: 0.03

estimator:
  backend:
    estimate_extrinsic: true
    estimate_td: true
