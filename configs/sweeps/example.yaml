# A small design sweep: 2 tray radii x 2 rail angles, each tray pumped at its own swing,
# 3 step lengths. `coretray sweep configs/sweeps/example.yaml -o results/`.
name: example
description: tray radius and rail angle of the hardware tray, pumped end to end
tray: ../trays/hardware.yaml          # base tray (paths are relative to this file)
biped: ../biped/paper.yaml            # the walker (Table II)
axes:                                 # tray config keys -> a list or {start, stop, num}
  tray.R: [0.15, 0.20]                # m, radius of the path of ball centres
  tray.alpha.value_deg: {start: 20, stop: 40, num: 2}   # deg, rail contact half-angle
tilt:
  # phi = -12 deg + 7 deg sin(2 pi f t - 90 deg), f = 2.12 omega_0 / (2 pi) of each tray:
  # on the hardware tray (R = 0.2 m, alpha = 30 deg) that is configs/tilt/end_to_end.yaml's
  # 0.87 Hz, whose 2.255 s round trip is the bundled PS's.
  - name: pump
    pump: {ratio: 2.12, amplitude_deg: 7, offset_deg: -12, phase_deg: -90}
simulate:
  duration: 16                        # s
  theta0_deg: -72                     # deg, ball released at rest near the lower end
  rate: 100                           # Hz
fit_ps:
  form: periodic
  min_travel_fraction: 0.5            # the round trip covers half the tray's theta range
tl: [0.1, 0.2, 0.3]                   # m
gait:                                 # solve-gait's defaults: the walker config's pelvis
  intervals: 32                       # (bisecting), t_f = the PS's round trip, free phase;
  defect_tol: 0                       # a coarse mesh for a design map, no refinement
