# VINS-Multi's wall-inspection experiment (docs/SIMULATOR.md): the front camera faces a black,
# feature-poor wall during take-off and again at times in flight, while the top and down cameras
# see texture. A single front camera would fail; the coordinator should move features to the
# cameras that can track.
name: wall_inspection
description: front camera faces a black feature-poor wall; top and down see texture
seed: 3

scene:
  kind: box_room
  min_corner: [-6, -5, 0]
  max_corner: [6, 5, 3.5]
  num_obstacles: 4
  poor_surfaces: [wall_xmax]
  seed: 31

imu:
  rate_hz: 400
  initial_gyro_bias: [-0.002, 0.003, 0.001]
  initial_accel_bias: [0.03, 0.05, -0.04]

cameras:
  - {id: front, type: mono, facing: front, position: [0.12, 0.0, 0.02], width: 400, height: 300,
     hfov_deg: 70, rate_hz: 20, phase: 0.0}
  - {id: top, type: mono, facing: top, position: [0.0, 0.0, 0.07], width: 400, height: 300,
     hfov_deg: 100, rate_hz: 20, phase: 0.011, clock_ppm: 25}
  - {id: down, type: mono, facing: down, position: [0.03, 0.0, -0.08], width: 400, height: 300,
     hfov_deg: 90, rate_hz: 20, phase: 0.023, clock_ppm: -30}

trajectory:
  # The black wall is x = 6; yaw 0 faces it.
  waypoints:
    - [0.0, 4.2, 0.0, 0.35, 0]
    - [1.5, 4.2, 0.0, 0.35, 0]       # at rest, facing the wall
    - [4.5, 4.3, 0.3, 1.6, 0]        # take-off, still facing the wall
    - [7.0, 4.5, -1.5, 1.8, 0]       # inspect along the wall
    - [9.5, 4.5, 1.5, 1.5, 0]
    - [12.0, 2.0, 2.0, 1.7, 120]     # turn away: texture
    - [15.0, -2.0, 0.0, 1.5, 200]
    - [18.0, 0.5, -2.5, 1.8, 290]
    - [21.0, 4.3, -1.0, 1.6, 360]    # back to the wall
    - [24.0, 4.4, 1.0, 1.4, 360]
    - [26.0, 4.4, 1.0, 1.4, 360]

estimator:
  coordinator:
    total_features: 300
