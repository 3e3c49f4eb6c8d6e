# Microsoft Kinect v1 (Xbox 360) colour camera, nominal intrinsics (the paper's camera).
# Replace intrinsics and distortion with your own calibration (e.g. cv2.calibrateCamera);
# the pose is the camera in the world frame of docs/model.md: x forward along the tilt
# axis, y lateral, z up, origin on the tilt axis, metres.
schema_version: 2
name: kinect_v1
description: >-
  Kinect v1 colour camera 0.6 m above the tilt axis, 0.1 m behind it (on the -y side),
  looking down at the tray centre (0, 0.32, 0) m; image right = world +x.
width: 640          # px
height: 480         # px
fx: 525.0           # px
fy: 525.0           # px
cx: 319.5           # px
cy: 239.5           # px
distortion: {k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0}
# X_world = R X_camera + t; camera axes are OpenCV's (x right, y down, z forward).
# Generated with coretray_cli.config.camera.look_at((0, -0.1, 0.6), (0, 0.32, 0)).
world_from_camera:
  - [1.0,  0.0,       0.0,       0.0]
  - [0.0, -0.819232,  0.573462, -0.1]
  - [0.0, -0.573462, -0.819232,  0.6]
  - [0.0,  0.0,       0.0,       1.0]
# The camera's tone curve, undone before the ball's edges are found: srgb (webcams) or
# linear (the synthetic camera of `coretray synth`'s default renderer, which has none).
response: linear
# Orange ball in OpenCV HSV (H 0..179, S, V 0..255).
ball_colour: {hsv_lower: [5, 120, 50], hsv_upper: [25, 255, 255]}
detection:
  radius_tolerance: 0.3   # accepted |r_measured / r_expected - 1|
  path_tolerance: 0.5     # accepted distance from the path, in ball radii
  min_area_px: 30         # px^2
  morph_kernel_px: 3      # px
  roi_scale: 1.2          # search window half-size, in ball radii, plus 1.5x the motion
  min_visible_fraction: 0.6   # of the outline's arc, for a frame's ball to be found
