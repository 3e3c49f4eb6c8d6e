video: video.mp4
hall: hall.csv
tray: tray.yaml
camera: camera.yaml
time_offset: 0.5
kind: release
description: release from rest at constant tilt, for damping identification
truth: truth.h5
synth:
  profile:
    name: release
    kind: release
    description: release from rest at constant tilt, for damping identification
    theta0_deg: 45.0
    thetadot0: 0.0
    release_time: 1.0
    tilt:
      kind: constant
      phi_deg: -8.0
    hall_rate: 200.0
    video:
      duration: 16.0
      time_offset: 0.5
      fps: 30.0
      noise: 2.5
      optical_blur: 0.5
      exposure: 0.0
      blur_samples: 5
      uneven_lighting: 0.0
      distractor: null
      seed: 3
  frames: 480
  stop_events: 0
