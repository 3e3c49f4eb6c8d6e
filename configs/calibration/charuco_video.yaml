# A ChArUco calibration video: the board shown to the camera by hand in 18 poses, each
# held for 3 frames, 0.30-0.55 m away, tilted up to 55 deg, under the lamp of the hostile
# footage (30 deg off the vertical), with 4 DN noise, a Bayer sensor and mp4v compression.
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
images: true           # the views also as PNG stills in views/
video:
  fps: 30
  noise: 4.0           # DN
  optical_blur: 0.7    # px
  seed: 3
  footage:
    light: {zenith_deg: 30, azimuth_deg: 160}
    ambient: {sky: 0.15, ground: 0.05}
