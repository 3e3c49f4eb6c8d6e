# The coupled chain: each tray design on the walker (the ball rolling in the tray, the tilt
# motor an input of the gait), as `coretray solve-gait --tray`; no simulate-tray or fit-ps.
# 2 tray radii x 2 step lengths: `coretray sweep configs/sweeps/coupled_example.yaml -o results/`.
name: coupled_example
description: tray radius of the hardware tray on the coupled walker
chain: coupled
tray: ../trays/hardware.yaml          # base tray, with its motor block (paths relative to this file)
biped: ../biped/paper.yaml            # the walker (Table II)
axes:
  tray.R: [0.15, 0.20]                # m, radius of the path of ball centres
tl: [0.25, 0.3]                       # m
gait:                                 # solve-gait --tray's options; t_f free within the walker's
  intervals: 16                       # bounds, the fastest step (objective auto), locked_tilt
  defect_tol: 0                       # a coarse mesh for a design map, no refinement
