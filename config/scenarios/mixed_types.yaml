# VINS-Multi's mixed-camera-types experiment (docs/SIMULATOR.md): front and down RGB-D cameras and
# an upward stereo pair, all asynchronous, with fast yaw turns that sweep the cameras past
# feature-poor walls.
name: mixed_types
description: front + down RGB-D, top stereo; fast yaw turns past feature-poor walls
seed: 4

scene:
  kind: hall
  min_corner: [-8, -5, 0]
  max_corner: [8, 5, 4.0]
  num_obstacles: 6
  poor_surfaces: [wall_ymax, wall_xmin]
  poor_boxes:
    - [7.9, -5.0, 0.0, 8.0, 0.0, 4.0]   # black half of the x = 8 wall
  seed: 41

imu:
  rate_hz: 400
  initial_gyro_bias: [0.002, -0.003, 0.002]
  initial_accel_bias: [0.05, -0.02, 0.03]

cameras:
  - id: front
    type: rgbd
    facing: front
    position: [0.12, 0.0, 0.0]
    width: 400
    height: 300
    hfov_deg: 70
    rate_hz: 15
    phase: 0.0
    depth: {scale: 0.001, min_m: 0.2, max_m: 8.0, noise_sigma_m: 0.008}
  - id: top
    type: stereo
    facing: top
    position: [0.0, 0.03, 0.07]
    width: 400
    height: 300
    hfov_deg: 100
    baseline: 0.06
    rate_hz: 20
    phase: 0.007
    clock_ppm: 30
  - id: down
    type: rgbd
    facing: down
    position: [0.03, 0.0, -0.08]
    width: 400
    height: 300
    hfov_deg: 70
    rate_hz: 15
    phase: 0.033
    clock_ppm: -40
    depth: {scale: 0.001, min_m: 0.2, max_m: 8.0, noise_sigma_m: 0.008}

trajectory:
  waypoints:
    - [0.0, -5.0, -2.0, 0.4, 0]
    - [1.5, -5.0, -2.0, 0.4, 0]
    - [4.0, -5.0, -2.0, 1.6, 0]        # take-off
    - [6.0, -2.0, -1.0, 1.8, 30]
    - [7.0, -1.0, -0.5, 1.8, 210]      # fast yaw: 180 deg in 1 s
    - [9.0, 2.0, 1.0, 1.6, 240]
    - [10.0, 3.0, 1.5, 1.6, 420]       # and back
    - [12.5, 5.0, -1.0, 1.9, 450]
    - [13.5, 5.0, -2.0, 1.9, 270]      # fast yaw the other way
    - [16.0, 1.0, -2.5, 1.5, 240]
    - [17.0, 0.0, -2.5, 1.5, 60]
    - [20.0, -4.0, 0.0, 1.7, 30]
    - [22.0, -5.0, -1.5, 1.6, 0]
    - [23.0, -5.0, -1.5, 1.6, 0]

estimator:
  coordinator:
    total_features: 300
