# Annotated example rig: a quadrotor with three unsynchronised camera modules of three types, in
# the spirit of the VINS-Multi paper's platform (Wang, Xu, Shen): a forward monocular camera, an
# upward stereo pair and a downward RGB-D camera, all rigidly mounted to one IMU.
# The numbers are ILLUSTRATIVE (plausible, not a real calibration): calibrate your own rig, e.g.
# with Kalibr, and import it (vinsm can read camchain-imucam.yaml + imu.yaml) or edit this file.
# Every key is documented in docs/CONFIG.md. Units: Hz, seconds, metres, pixels.
#
# Frames: the body frame IS the IMU frame. T_imu_cam maps points from the camera frame (x right,
# y down, z forward along the optical axis) to the IMU frame: p_imu = T_imu_cam * p_cam. Its
# columns 1..3 are the camera's x, y, z axes expressed in the IMU frame. Rotation blocks must be
# orthonormal with det +1 (to 1e-5) and the last row must be 0 0 0 1.

imu:                                # the single IMU (required section)
  rate_hz: 400                      # required; nominal sample rate (Hz), > 0
  gyro_noise_density: 2.0e-4        # required; gyro white noise (rad/s/sqrt(Hz)), > 0
  gyro_random_walk: 2.0e-5          # required; gyro bias random walk (rad/s^2/sqrt(Hz)), >= 0
  accel_noise_density: 2.0e-3       # required; accel white noise (m/s^2/sqrt(Hz)), > 0
  accel_random_walk: 3.0e-3         # required; accel bias random walk (m/s^3/sqrt(Hz)), >= 0
  gravity_magnitude: 9.81           # optional (9.81); local gravity (m/s^2), > 0
  topic: /imu0                      # optional (/imu0); ROS topic in bags / the live node
  folder: imu0                      # optional (imu0); ASL folder under mav0/

modules:                            # required; one entry per camera module, at least one
  # ---- forward monocular camera: global shutter, 30 Hz ----------------------------------------
  - id: front                       # required; unique name used in logs and outputs
    type: mono                      # required; mono | stereo | rgbd
    rate_hz: 30                     # optional (20); nominal frame rate (Hz), > 0
    t_d: 0.0                        # optional (0); initial time offset (s): t_imu = t_stamp + t_d
    folder: front                   # optional (= id); ASL image folder under mav0/
    image_topic: /front/image_raw   # optional (/<folder>/image_raw); ROS image topic
    cam0:                           # required; intrinsics of the (only) camera
      model: pinhole-radtan         # required; pinhole-radtan | equidistant
      width: 640                    # required; image width (pixels), > 0
      height: 480                   # required; image height (pixels), > 0
      intrinsics: [380.0, 380.0, 320.5, 240.5]   # required; [fx, fy, cx, cy] (pixels)
      distortion: [-0.02, 0.005, 0.0, 0.0]       # optional ([]); radtan: k1 k2 p1 p2 [k3]
    T_imu_cam:                      # required; camera -> IMU, 4 rows of 4 numbers (or 16 numbers)
      - [0.0, 0.0, 1.0, 0.12]       # optical axis (camera z) along IMU +x, 12 cm ahead of the IMU
      - [-1.0, 0.0, 0.0, 0.0]
      - [0.0, -1.0, 0.0, 0.02]
      - [0.0, 0.0, 0.0, 1.0]

  # ---- upward stereo pair: 20 Hz, 5 cm baseline, fisheye lenses -------------------------------
  - id: top
    type: stereo                    # stereo needs cam1, T_imu_cam1 and folder_right
    rate_hz: 20
    t_d: 0.0
    folder: top_left                # left images
    folder_right: top_right         # required for stereo; right images (matched by timestamp)
    image_topic: /top/left/image_raw
    image_topic_right: /top/right/image_raw   # optional (/<folder_right>/image_raw)
    cam0:                           # left camera
      model: equidistant            # Kannala-Brandt fisheye: distortion k1 k2 k3 k4
      width: 640
      height: 400
      intrinsics: [285.0, 285.0, 320.5, 200.5]
      distortion: [-0.01, 0.04, -0.04, 0.01]
    T_imu_cam:                      # left camera looks up (camera z along IMU +z)
      - [0.0, 1.0, 0.0, 0.0]
      - [-1.0, 0.0, 0.0, 0.025]
      - [0.0, 0.0, 1.0, 0.06]
      - [0.0, 0.0, 0.0, 1.0]
    cam1:                           # required for stereo; right camera intrinsics
      model: equidistant
      width: 640
      height: 400
      intrinsics: [286.0, 286.0, 319.5, 199.5]
      distortion: [-0.012, 0.041, -0.039, 0.011]
    T_imu_cam1:                     # required for stereo; right camera -> IMU (5 cm along left x)
      - [0.0, 1.0, 0.0, 0.0]
      - [-1.0, 0.0, 0.0, -0.025]
      - [0.0, 0.0, 1.0, 0.06]
      - [0.0, 0.0, 0.0, 1.0]

  # ---- downward RGB-D camera: 15 Hz, depth registered to the colour image ----------------------
  - id: down
    type: rgbd                      # rgbd needs depth_folder; depth is aligned to cam0
    rate_hz: 15
    t_d: 0.0
    folder: down_rgb                # colour images
    depth_folder: down_depth        # required for rgbd; 16-bit depth PNGs
    image_topic: /down/color/image_raw
    depth_topic: /down/depth/image_raw   # optional (/<depth_folder>/image_raw)
    cam0:                           # colour camera (the depth image is registered to it)
      model: pinhole-radtan
      width: 640
      height: 480
      intrinsics: [615.0, 615.0, 319.5, 239.5]
      distortion: []                # rectified stream: no distortion
    T_imu_cam:                      # looks down (camera z along IMU -z), 8 cm below the IMU
      - [0.0, -1.0, 0.0, 0.03]
      - [-1.0, 0.0, 0.0, 0.0]
      - [0.0, 0.0, -1.0, -0.08]
      - [0.0, 0.0, 0.0, 1.0]
    depth:                          # optional for rgbd (defaults shown in docs/CONFIG.md)
      scale: 0.001                  # metres per raw 16-bit unit (0.001: millimetres), > 0
      min_m: 0.2                    # closer readings are invalid (m), >= 0, < max_m
      max_m: 6.0                    # farther readings are invalid (m)
      noise_sigma_m: 0.01           # depth noise at 1 m (m), grows with z^2; > 0
