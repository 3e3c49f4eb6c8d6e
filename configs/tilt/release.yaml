# Constant tilt, ball held at 45 deg and released from rest at t = 1 s: a damped
# oscillation about theta = 0 for identifying the rolling resistance c (fit-damping).
name: release
kind: release
description: release from rest at constant tilt, for damping identification
theta0_deg: 45
release_time: 1.0     # s, hall clock; the video starts 0.5 s earlier
tilt:
  kind: constant
  phi_deg: -8
hall_rate: 200        # Hz
video:
  duration: 16        # s
  time_offset: 0.5    # s
  fps: 30
  noise: 2.5          # DN
  seed: 3
