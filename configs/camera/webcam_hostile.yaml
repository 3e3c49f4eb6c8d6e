# A webcam with a noticeably distorted lens and the sRGB tone curve, at the Kinect's place
# (0.6 m above the tilt axis, 0.1 m behind it, looking at the tray centre). It films the
# hostile sample runs (configs/tilt/hostile_*.yaml) and the calibration video
# (configs/calibration/charuco_video.yaml).
schema_version: 2
name: webcam_hostile
description: >-
  640x480 webcam, barrel distortion, sRGB; camera 0.6 m above the tilt axis, 0.1 m behind
  it (on the -y side), looking down at the tray centre (0, 0.32, 0) m.
width: 640          # px
height: 480         # px
fx: 531.0           # px
fy: 529.5           # px
cx: 322.4           # px
cy: 236.8           # px
distortion: {k1: -0.085, k2: 0.032, p1: 0.0008, p2: -0.0005, k3: 0.0}
world_from_camera:
  - [1.0,  0.0,       0.0,       0.0]
  - [0.0, -0.819232,  0.573462, -0.1]
  - [0.0, -0.573462, -0.819232,  0.6]
  - [0.0,  0.0,       0.0,       1.0]
response: srgb      # the camera's tone curve
ball_colour: {hsv_lower: [5, 120, 50], hsv_upper: [25, 255, 255]}
detection:
  radius_tolerance: 0.3
  path_tolerance: 0.5
  min_area_px: 30
  morph_kernel_px: 3
  roi_scale: 1.2
  min_visible_fraction: 0.6
