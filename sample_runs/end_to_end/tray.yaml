# The carbon-fibre tray of the paper's Fig. 2 with a candlepin bowling ball.
name: hardware
description: Carbon-fibre tray of the paper's Fig. 2 with a 1.1 kg candlepin ball
ball:
  mass: 1.1                   # kg, ball mass m
  radius: 0.05715             # m, candlepin ball radius R_B (4.5 in diameter)
  radius_of_gyration: null    # m, K; null = solid sphere sqrt(2/5) R_B = 0.03614 m
tray:
  R: 0.20                     # m, radius of the path of ball centres
  h: 0.05                     # m, tilt axis to the plane of ball centres (normal to the tray)
  theta_limits_deg: [-80, 80] # deg, tray ends (theta = 0 farthest from the tilt axis)
  restitution: 0.3            # 1, coefficient of restitution at the ends
  alpha:
    value_deg: 30             # deg, rail contact half-angle (rail gap 2 R_B sin(alpha))
damping:
  c: 0.01                     # N m s/rad, viscous rolling resistance on theta
gravity: 9.81                 # m/s^2
hall:
  counts_per_motor_rev: 24    # hall counts per motor revolution
  gear_ratio: 264             # 1, planetary gearbox (BLWRPG112s): 2 pi / 6336 rad per count
