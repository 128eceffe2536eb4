imu: {rate_hz: 400, gyro_noise_density: 1e-4, gyro_random_walk: 1e-5, accel_noise_density: 1e-3, accel_random_walk: 1e-4, gravity_magnitude: 9.8, topic: /imu, folder: imu0}
modules:
  - id: pair
    type: stereo
    folder: cam0
    folder_right: cam1
    image_topic: /left
    image_topic_right: /right
    cam0: {model: equidistant, width: 320, height: 240, intrinsics: [200, 200, 160, 120], distortion: [0.01, -0.01, 0.001, 0]}
    cam1: {model: equidistant, width: 320, height: 240, intrinsics: [200, 200, 160, 120], distortion: [0.01, -0.01, 0.001, 0]}
    T_imu_cam: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    T_imu_cam1: [1, 0, 0, 0.1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
  - id: down
    type: rgbd
    rate_hz: 15
    t_d: -0.002
    folder: rgb0
    depth_folder: depth0
    depth_topic: /depth
    cam0: {model: pinhole-radtan, width: 64, height: 48, intrinsics: [50, 50, 32, 24]}
    T_imu_cam: [0, -1, 0, 0.03, -1, 0, 0, 0, 0, 0, -1, -0.08, 0, 0, 0, 1]
    depth: {scale: 0.001, min_m: 0.2, max_m: 6.0, noise_sigma_m: 0.01}
