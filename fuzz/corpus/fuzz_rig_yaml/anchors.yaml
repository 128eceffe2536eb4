%YAML:1.0
---
imu: &a {rate_hz: 1}
modules: [*a, {id: "x\ty", type: mono}]
