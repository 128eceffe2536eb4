# Flight along a narrow textured ventilation pipe (docs/SIMULATOR.md), the paper's confined-space
# scenario: every camera sees the pipe wall at about half a metre; the front camera looks along
# the pipe.
name: vent_pipe
description: flight along a narrow textured pipe (radius 0.6 m)
seed: 5

scene:
  kind: vent_pipe
  min_corner: [-1.5, -1, 0]
  max_corner: [13.0, 1, 2]
  pipe_radius: 0.6
  pipe_axis_point: [0, 0, 1.0]
  seed: 51

imu:
  rate_hz: 400
  initial_gyro_bias: [0.001, 0.002, -0.003]
  initial_accel_bias: [0.02, 0.04, -0.03]

cameras:
  - {id: front, type: mono, facing: front, position: [0.12, 0.0, 0.0], width: 400, height: 300,
     hfov_deg: 90, rate_hz: 20, phase: 0.0}
  - {id: top, type: mono, facing: top, position: [0.0, 0.0, 0.05], width: 400, height: 300,
     hfov_deg: 100, rate_hz: 20, phase: 0.013, clock_ppm: 20}
  - {id: down, type: mono, facing: down, position: [0.03, 0.0, -0.05], width: 400, height: 300,
     hfov_deg: 100, rate_hz: 20, phase: 0.029, clock_ppm: -20}

trajectory:
  waypoints:
    - [0.0, 0.0, 0.0, 0.75, 0]
    - [1.5, 0.0, 0.0, 0.75, 0]       # resting on the pipe's floor mount
    - [3.5, 0.3, 0.0, 1.0, 0]        # lift to the axis
    - [6.0, 2.0, 0.12, 1.08, 8]
    - [8.5, 4.0, -0.12, 0.95, -8]
    - [11.0, 6.0, 0.1, 1.05, 6]
    - [13.5, 8.0, -0.1, 0.97, -5]
    - [16.0, 10.0, 0.0, 1.0, 0]
    - [17.5, 10.5, 0.0, 1.0, 0]
    - [18.5, 10.5, 0.0, 1.0, 0]

estimator:
  frontend:
    min_distance_px: 20
  coordinator:
    total_features: 300
