# A 10 s pumped swing under the hostile footage's lamp and sensor (hostile_end_to_end.yaml)
# with nothing in the way: the run for `coretray calibrate --run` (the pose from the ball's
# path); render it with --render-camera to film with a camera other than the run's file.
name: hostile_swing
kind: end_to_end
description: pumped swing under a side lamp, for the camera pose from a run
theta0_deg: -72
tilt:
  kind: sinusoid
  offset_deg: -12
  amplitude_deg: 7
  frequency: 0.87     # Hz
  phase_deg: -90
hall_rate: 200        # Hz
video:
  duration: 10        # s
  time_offset: 0.4    # s
  fps: 30
  noise: 4.0          # DN
  optical_blur: 0.7   # px
  exposure: 0.02      # s
  blur_samples: 9
  seed: 7
  footage:
    light: {zenith_deg: 30, azimuth_deg: 160}
    ambient: {sky: 0.15, ground: 0.05}
    vignetting: 0.22
