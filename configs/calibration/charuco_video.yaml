# A ChArUco calibration video: the board shown to the camera by hand in 18 poses, each
# held for 3 frames, 0.30-0.55 m away, tilted up to 55 deg, under the lamp of the hostile
# footage (30 deg off the vertical), with 4 DN noise, a Bayer sensor and mp4v compression.
# The board (16 x 11 squares of 25 mm, 400 x 275 mm: A3) fills the frame at 0.30 m, so a
# view puts corners all over the image, close to its corners. The poses follow a stratified
# plan (plan: stratified, the default), all at the near end of the distance range: four
# tilted by 50 deg about four axes, four aimed at the image's quadrants and seven nearly
# facing the camera, tilted a little and turned in their plane, each jittered from the seed;
# plan: random draws them anywhere over the image instead (centre anywhere, tilt uniform
# within tilt_deg). From 15 views, seeds 3-10, the plan put fx within 0.04 %, cx, cy within
# 0.15 px and the distortion within 0.030-0.079 px over the image, where random views gave
# 0.04 %, 0.31 px and 0.026-0.181 px (and the earlier 10 x 7 board of 30 mm with the earlier
# plan of corner, edge and mid-distance views 0.11 %, 0.72 px and 0.09-0.58 px).
# `coretray synth --board configs/calibration/charuco_video.yaml --camera CAMERA.yaml -o calib`
# renders it; `coretray calibrate --board calib/board.yaml --views calib/video.mp4 --every 3 ...`
# calibrates from it.
name: charuco_video
board:
  kind: charuco
  columns: 16          # squares: 400 x 275 mm, printed on A3
  rows: 11
  square: 0.025        # m
  marker: 0.019        # m
  dictionary: DICT_4X4_100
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
