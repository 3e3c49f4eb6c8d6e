name: goswami
description: >-
  Goswami, Espiau and Keramane (1997) passive compass gait: hip mass 10 kg, legs of
  5 kg at mid-length, 3 deg slope. With d_t held at 0 and u1 = 0 the pelvis-mass
  walker reduces to it; used to validate the model against the known limit cycle.
M_t: 10.0
m: 5.0
r: 1.0
a: 0.5
gravity: 9.81
slope_deg: 3.0
mu: 0.6
mount_offset: 0.0
impact: locked_rail
step_time: [0.2, 2.0]
