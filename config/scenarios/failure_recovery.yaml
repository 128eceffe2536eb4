# VINS-Multi's failure-recovery experiment (docs/SIMULATOR.md): a quadrotor with cameras facing
# front, top and down takes off with only the top and down cameras running (the front camera is
# not plugged in), the top camera is covered, uncovered, then unplugged, and the front camera is
# plugged in during flight. The estimator must keep going on whatever cameras remain.
name: failure_recovery
description: top camera covered/uncovered/unplugged, front camera plugged in mid-flight
seed: 2

scene:
  kind: box_room
  min_corner: [-6, -6, 0]
  max_corner: [6, 6, 3.5]
  num_obstacles: 8
  seed: 21

imu:
  rate_hz: 400
  initial_gyro_bias: [0.003, 0.002, -0.002]
  initial_accel_bias: [-0.04, 0.03, 0.06]

render:
  noise_sigma: 2.0

cameras:
  - {id: front, type: mono, facing: front, position: [0.12, 0.0, 0.02], width: 400, height: 300,
     hfov_deg: 90, rate_hz: 20, phase: 0.0}
  - {id: top, type: mono, facing: top, position: [0.0, 0.0, 0.07], width: 400, height: 300,
     hfov_deg: 100, rate_hz: 20, phase: 0.017, clock_ppm: 35}
  - {id: down, type: mono, facing: down, position: [0.03, 0.0, -0.08], width: 400, height: 300,
     hfov_deg: 90, rate_hz: 20, phase: 0.009, clock_ppm: -45}

trajectory:
  waypoints:
    - [0.0, -3.0, -2.0, 0.35, 0]
    - [1.5, -3.0, -2.0, 0.35, 0]     # at rest
    - [4.0, -3.0, -2.0, 1.6, 15]     # take-off
    - [7.0, -0.5, -1.0, 1.8, 60]
    - [10.0, 1.5, 1.0, 1.5, 140]
    - [13.0, -0.5, 2.5, 1.7, 220]
    - [16.0, -2.5, 0.5, 1.4, 300]
    - [19.0, -0.5, -1.5, 1.8, 380]
    - [22.0, 2.0, -0.5, 1.5, 450]
    - [25.0, 0.5, 2.0, 1.6, 520]
    - [28.0, -2.5, 0.0, 1.5, 560]
    - [30.0, -3.0, -1.0, 1.5, 560]

faults:
  - {t: 0.0, camera: front, event: unplug}   # starts unplugged
  - {t: 9.0, camera: top, event: cover}
  - {t: 12.0, camera: top, event: uncover}
  - {t: 15.0, camera: top, event: unplug}
  - {t: 18.0, camera: front, event: plug}

estimator:
  coordinator:
    total_features: 300
