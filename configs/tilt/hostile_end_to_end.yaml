# The end-to-end run (end_to_end.yaml) as a webcam in a room films it: a lamp 30 deg off
# the vertical on the -x side, little room light (the ball's far limb nearly black),
# vignetting x(1 - 0.22 r^2/(W/2)^2), 20 ms exposure, 0.7 px optical blur, 4 DN noise on a
# Bayer sensor, the sRGB curve; small distractors of other colours; a dark sleeve that
# sweeps over the ball and hides it wholly for 0.3 s (t = 3.6-3.9 s), and a hand whose
# fingers cover part of it (t = 7.0-8.0 s). Film with configs/camera/webcam_hostile.yaml.
name: hostile_end_to_end
kind: end_to_end
description: pumped end-to-end travel, filmed under a side lamp with a sleeve and a hand in view
theta0_deg: -72
tilt:
  kind: sinusoid
  offset_deg: -12
  amplitude_deg: 7
  frequency: 0.87     # Hz
  phase_deg: -90
hall_rate: 200        # Hz
video:
  duration: 12        # s
  time_offset: 0.4    # s
  fps: 30
  noise: 4.0          # DN, on the raw mosaic
  optical_blur: 0.7   # px
  exposure: 0.02      # s
  blur_samples: 9
  seed: 11
  footage:
    light: {zenith_deg: 30, azimuth_deg: 160}
    ambient: {sky: 0.15, ground: 0.05}
    vignetting: 0.22
    occluders:
      - kind: sleeve
        direction_deg: -45          # the arm comes from the upper right
        width: 2.6                  # ball radii
        keys:                       # fingertips, in ball radii from the ball's centre
          - {t: 3.2, at: [4.0, -4.0]}
          - {t: 3.6, at: [-1.6, 1.6]}
          - {t: 3.9, at: [-1.6, 1.6]}
          - {t: 4.3, at: [4.0, -4.0]}
      - kind: hand
        direction_deg: 180          # from the left
        width: 1.6
        keys:
          - {t: 7.0, at: [-3.5, 0.3]}
          - {t: 7.4, at: [-0.5, 0.3]}
          - {t: 7.6, at: [-0.5, 0.3]}
          - {t: 8.0, at: [-3.5, 0.3]}
    distractors:
      - {at: [250, 140], radius: 7, colour: yellow}
      - {at: [405, 332], radius: 6, colour: red}
      - {at: [330, 118], radius: 5, colour: green}
      - {at: [150, 215], radius: 6, colour: skin}
      - {at: [480, 200], radius: 5, colour: blue}
