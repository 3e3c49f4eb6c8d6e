# The ball reverses before completing the cycle (the paper's Fig. 3d kind of run).
# Released near the lower end on a shallow tilt (-5 deg), the ball rolls down; as it
# passes the bottom the tilt steepens to -15 deg, so it turns back well before the upper
# end; as it passes the bottom again the tilt returns to -5 deg, and so on. Step times
# are the bottom crossings found with the simulator on configs/trays/hardware.yaml.
name: reversing
kind: reversing
description: tilt steps at the bottom crossings turn the ball back before the far end
theta0_deg: -70
tilt:
  kind: steps
  phi_deg: [-5, -15, -5, -15, -5, -15, -5, -15, -5]
  times: [1.07, 2.18, 4.18, 5.29, 7.24, 8.34, 10.26, 11.36]   # s
  transition: 0.3     # s
hall_rate: 200        # Hz
video:
  duration: 14        # s
  time_offset: 0.3    # s
  fps: 30
  noise: 2.5          # DN
  seed: 2
