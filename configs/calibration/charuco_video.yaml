# A ChArUco calibration video: the board shown to the camera by hand in 18 poses, each
# held for 3 frames, 0.30-0.55 m away, tilted up to 55 deg, under the lamp of the hostile
# footage (30 deg off the vertical), with 4 DN noise, a Bayer sensor and mp4v compression.
# The poses follow a stratified plan (plan: stratified, the default): boards reaching into
# the image's four corners and four edges tilted by 40 deg, four at the centre tilted by
# 45-50 deg about four axes, and three facing the camera near, far and turned in their
# plane, each jittered from the seed; plan: random draws them anywhere over the image
# instead (centre anywhere, tilt uniform within tilt_deg). From 15 views, seeds 3-10, the
# plan put fx within 0.10 % and cx, cy within 0.72 px where random views gave 0.15 % and
# 0.79 px, the distortion within 0.09-0.44 px against 0.17-0.63 px.
# `coretray synth --board configs/calibration/charuco_video.yaml --camera CAMERA.yaml -o calib`
# renders it; `coretray calibrate --board calib/board.yaml --views calib/video.mp4 --every 3 ...`
# calibrates from it.
name: charuco_video
board:
  kind: charuco
  columns: 10          # squares
  rows: 7
  square: 0.030        # m
  marker: 0.023        # m
  dictionary: DICT_4X4_50
views: 18
hold: 3
distance: [0.30, 0.55] # m
tilt_deg: 55
plan: stratified     # stratified | random
images: true           # the views also as PNG stills in views/
video:
  fps: 30
  noise: 4.0           # DN
  optical_blur: 0.7    # px
  seed: 3
  footage:
    light: {zenith_deg: 30, azimuth_deg: 160}
    ambient: {sky: 0.15, ground: 0.05}
