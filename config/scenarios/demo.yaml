# Quick look at the simulator (docs/SIMULATOR.md): about 20 s of flight in a textured room with
# three asynchronous camera modules of three types (front mono, top stereo, down RGB-D) on small
# 320x240 images, fast to render.   vinsm sim --scenario demo --out /tmp/demo
name: demo
description: 20 s room flight, 3 asynchronous cameras (mono, stereo, RGB-D), 320x240
seed: 1

scene:
  kind: box_room
  min_corner: [-5, -5, 0]
  max_corner: [5, 5, 3.2]
  num_obstacles: 6
  seed: 11

imu:
  rate_hz: 200        # EuRoC-like ADIS16448 noise (the rig.yaml defaults)
  initial_gyro_bias: [0.002, -0.001, 0.003]
  initial_accel_bias: [0.02, -0.03, 0.05]

render:
  noise_sigma: 2.0

cameras:
  - id: front
    type: mono
    facing: front
    position: [0.10, 0.0, 0.02]
    width: 320
    height: 240
    hfov_deg: 90
    rate_hz: 20
    phase: 0.0
  - id: top
    type: stereo
    facing: top
    position: [0.0, 0.02, 0.06]
    width: 320
    height: 240
    hfov_deg: 100
    baseline: 0.08
    rate_hz: 15
    phase: 0.013
    clock_ppm: 40        # free-running: drifts against the other cameras
  - id: down
    type: rgbd
    facing: down
    position: [0.03, 0.0, -0.08]
    width: 320
    height: 240
    hfov_deg: 70
    rate_hz: 10
    phase: 0.031
    clock_ppm: -60
    depth: {scale: 0.001, min_m: 0.1, max_m: 8.0, noise_sigma_m: 0.005}

trajectory:
  # [t s, x m, y m, z m, yaw deg(, pitch deg, roll deg)]
  waypoints:
    - [0.0, -2.0, -1.0, 0.4, 0]
    - [1.5, -2.0, -1.0, 0.4, 0]       # at rest for initialisation
    - [4.0, -2.0, -1.0, 1.5, 20]      # take-off
    - [5.0, -2.0, -1.0, 1.5, 20]      # hover
    - [7.5, 0.0, 0.5, 1.7, 90, 3, -4]
    - [10.0, 2.0, 1.5, 1.4, 180, -3, 4]
    - [12.0, 2.0, -1.5, 1.6, 270, 4, 3]
    - [14.5, -0.5, -2.0, 1.3, 330, -3, -3]
    - [17.0, -2.0, 0.5, 1.6, 400, 0, 0]
    - [19.0, -2.0, -1.0, 1.5, 380, 0, 0]
    - [20.0, -2.0, -1.0, 1.5, 380, 0, 0]

estimator:
  coordinator:
    total_features: 240
