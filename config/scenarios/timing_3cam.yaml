# Cost benchmark rig (docs/BENCHMARKS.md, scripts/benchmark.sh timing): three monocular cameras
# facing front, top and down at 640x480 and 20 Hz each (asynchronous phases), 400 Hz IMU, a 25 s
# room flight with rest, take-off, yaw turns and loops. `vinsm run --cameras front`,
# `front,down` and `front,top,down` time 1, 2 and 3 cameras on the same images.
name: timing_3cam
description: 3 mono cameras (front, top, down) at 640x480 and 20 Hz, 25 s room flight (timing)
seed: 6

scene:
  kind: box_room
  min_corner: [-6, -6, 0]
  max_corner: [6, 6, 3.5]
  num_obstacles: 8
  seed: 61

imu:
  rate_hz: 400
  initial_gyro_bias: [0.002, -0.002, 0.001]
  initial_accel_bias: [0.03, -0.04, 0.05]

render:
  noise_sigma: 2.0

cameras:
  - {id: front, type: mono, facing: front, position: [0.12, 0.0, 0.02], width: 640, height: 480,
     hfov_deg: 90, rate_hz: 20, phase: 0.0}
  - {id: top, type: mono, facing: top, position: [0.0, 0.0, 0.07], width: 640, height: 480,
     hfov_deg: 100, rate_hz: 20, phase: 0.017, clock_ppm: 35}
  - {id: down, type: mono, facing: down, position: [0.03, 0.0, -0.08], width: 640, height: 480,
     hfov_deg: 90, rate_hz: 20, phase: 0.033, clock_ppm: -45}

trajectory:
  waypoints:
    - [0.0, -3.0, -2.0, 0.35, 0]
    - [1.5, -3.0, -2.0, 0.35, 0]     # at rest
    - [4.0, -3.0, -2.0, 1.6, 15]     # take-off
    - [7.0, -0.5, -1.0, 1.8, 60]
    - [10.0, 1.5, 1.0, 1.5, 140, 3, -3]
    - [13.0, -0.5, 2.5, 1.7, 220, -3, 3]
    - [16.0, -2.5, 0.5, 1.4, 300]
    - [19.0, -0.5, -1.5, 1.8, 380, 3, 0]
    - [22.0, 2.0, -0.5, 1.5, 450]
    - [24.0, 0.5, 1.5, 1.6, 480]
    - [25.0, 0.5, 1.5, 1.6, 480]

estimator:
  coordinator:
    total_features: 300
