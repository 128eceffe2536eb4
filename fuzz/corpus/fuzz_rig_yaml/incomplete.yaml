imu:
  rate_hz: 200
modules: []
