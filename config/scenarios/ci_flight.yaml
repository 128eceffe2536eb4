# The CI-sized end-to-end flight (tests/pipeline/test_vio_end_to_end.cpp): 32 s in a textured
# room, three asynchronous cameras of mixed types at 240x180 so rendering and estimation fit in
# about a minute on two cores. Rest for initialization, take-off, two loops with yaw turns.
name: ci_flight
description: 32 s room flight, mono + stereo + RGB-D at 240x180 (the CI end-to-end test)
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
    - [1.5, -2.0, -1.0, 0.4, 0]       # at rest for initialisation
    - [4.0, -2.0, -1.0, 1.5, 20]      # take-off
    - [7.0, 0.0, 0.5, 1.7, 90, 3, -4]
    - [10.0, 2.0, 1.5, 1.4, 180, -3, 4]
    - [12.5, 2.0, -1.5, 1.6, 270, 4, 3]
    - [15.0, -0.5, -2.0, 1.3, 330, -3, -3]
    - [17.5, -2.0, 0.5, 1.6, 400, 0, 0]
    - [20.5, 0.5, 2.0, 1.2, 330, 4, 0]
    - [23.5, 2.2, 0.0, 1.8, 250, -4, 3]
    - [26.5, 1.0, -2.2, 1.5, 160, 0, -4]
    - [29.5, -2.0, -1.0, 1.5, 90, 0, 0]
    - [32.0, -2.0, -1.0, 1.5, 90, 0, 0]

estimator:
  coordinator:
    total_features: 180
