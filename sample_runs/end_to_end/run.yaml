video: video.mp4
hall: hall.csv
tray: tray.yaml
camera: camera.yaml
time_offset: 0.4
kind: end_to_end
description: pumped end-to-end travel, sinusoidal tilt at twice the swing frequency
truth: truth.h5
synth:
  profile:
    name: end_to_end
    kind: end_to_end
    description: pumped end-to-end travel, sinusoidal tilt at twice the swing frequency
    theta0_deg: -72.0
    thetadot0: 0.0
    release_time: null
    tilt:
      kind: sinusoid
      offset_deg: -12.0
      amplitude_deg: 7.0
      frequency: 0.87
      phase_deg: -90.0
      ramp: 0.0
    hall_rate: 200.0
    video:
      duration: 14.0
      time_offset: 0.4
      fps: 30.0
      noise: 2.0
      optical_blur: 0.5
      exposure: 0.0
      blur_samples: 5
      uneven_lighting: 0.0
      distractor: null
      seed: 1
  frames: 420
  stop_events: 0
