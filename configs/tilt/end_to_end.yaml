# The ball travels from end to end repeatedly (the paper's Fig. 3c kind of run).
# The tilt pumps it parametrically: phi oscillates about -12 deg at 0.87 Hz, about twice
# the ball's swing frequency at its ~70 deg amplitude, with the tilt steepest when the
# ball is near an end (phase -90 deg: phi = offset - A cos(2 pi f t), the ball starting
# at rest near the lower end). Checked with the simulator on configs/trays/hardware.yaml:
# swings between about 60 and 77 deg on both sides, never touching the ends at +-80 deg.
name: end_to_end
kind: end_to_end
description: pumped end-to-end travel, sinusoidal tilt at twice the swing frequency
theta0_deg: -72
tilt:
  kind: sinusoid
  offset_deg: -12
  amplitude_deg: 7
  frequency: 0.87     # Hz
  phase_deg: -90
hall_rate: 200        # Hz
video:
  duration: 14        # s (keeps the sample video under 1.5 MB)
  time_offset: 0.4    # s, hall time of frame 0
  fps: 30
  noise: 2.0          # DN
  seed: 1
