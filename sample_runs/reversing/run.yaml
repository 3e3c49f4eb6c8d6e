video: video.mp4
hall: hall.csv
tray: tray.yaml
camera: camera.yaml
time_offset: 0.3
kind: reversing
description: tilt steps at the bottom crossings turn the ball back before the far
  end
truth: truth.h5
synth:
  profile:
    name: reversing
    kind: reversing
    description: tilt steps at the bottom crossings turn the ball back before the
      far end
    theta0_deg: -70.0
    thetadot0: 0.0
    release_time: null
    tilt:
      kind: steps
      phi_deg:
      - -5.0
      - -15.0
      - -5.0
      - -15.0
      - -5.0
      - -15.0
      - -5.0
      - -15.0
      - -5.0
      times:
      - 1.07
      - 2.18
      - 4.18
      - 5.29
      - 7.24
      - 8.34
      - 10.26
      - 11.36
      transition: 0.3
    hall_rate: 200.0
    video:
      duration: 14.0
      time_offset: 0.3
      fps: 30.0
      noise: 2.5
      optical_blur: 0.5
      exposure: 0.0
      blur_samples: 5
      uneven_lighting: 0.0
      distractor: null
      seed: 2
  frames: 420
  stop_events: 0
