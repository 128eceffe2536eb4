# Rest, move, rest, move (issue 19: static initialization and zero-velocity updates): ci_flight's
# rig (front mono 20 Hz, top stereo 15 Hz, down RGB-D 10 Hz, 240x180) and room, 16 s:
# on the pad 0-5 s, a take-off with turns 5-9 s, a hover held exactly still 9-12 s, a second
# flight 12-16 s ending at rest. CI-sized: renders in seconds.
name: rest_move
description: 16 s at rest 0-5 s, move 5-9 s, rest 9-12 s, move 12-16 s; ci_flight's rig at 240x180
seed: 3

scene:
  kind: box_room
  min_corner: [-5, -5, 0]
  max_corner: [5, 5, 3.2]
  num_obstacles: 6
  seed: 13

imu:
  rate_hz: 200
  initial_gyro_bias: [0.002, -0.001, 0.003]
  initial_accel_bias: [0.02, -0.03, 0.05]

render:
  noise_sigma: 2.0

cameras:
  - id: front
    type: mono
    facing: front
    position: [0.10, 0.0, 0.02]
    width: 240
    height: 180
    hfov_deg: 90
    rate_hz: 20
    phase: 0.0
  - id: top
    type: stereo
    facing: top
    position: [0.0, 0.02, 0.06]
    width: 240
    height: 180
    hfov_deg: 100
    baseline: 0.08
    rate_hz: 15
    phase: 0.013
    clock_ppm: 40
  - id: down
    type: rgbd
    facing: down
    position: [0.03, 0.0, -0.08]
    width: 240
    height: 180
    hfov_deg: 70
    rate_hz: 10
    phase: 0.031
    clock_ppm: -60
    depth: {scale: 0.001, min_m: 0.1, max_m: 8.0, noise_sigma_m: 0.005}

trajectory:
  waypoints:
    - [0.0, -2.0, -1.0, 0.4, 0]
    - [5.0, -2.0, -1.0, 0.4, 0]       # at rest on the pad
    - [7.0, -0.5, 0.5, 1.3, 60, 3, -3]
    - [9.0, 1.0, 1.5, 1.4, 120]       # take-off, turning
    - [12.0, 1.0, 1.5, 1.4, 120]      # hover held still (repeated waypoints: zero velocity)
    - [14.0, 0.0, -0.5, 1.7, 200, -3, 3]
    - [16.0, -1.5, -1.5, 1.0, 270]    # second flight, ends at rest

estimator:
  coordinator:
    total_features: 180
