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
# The tilt motor (used by the coupled walker: `solve-gait --tray`, `design`). The paper's
# motor is the Anaheim Automation BLWRPG112S-24V-10000 (a two-stack BLWR11 brushless motor
# with a 264:1 planetary gearbox); we found no datasheet of the two-stack motor. The values
# below are those of its one-stack sibling BLWR111D-24V-10000 from Anaheim Automation's
# BLWR11 datasheet, as reproduced in the Xilinx Vitis motor-control library's tutorial
# (github.com/Xilinx/Vitis_Libraries, motorcontrol): rated 2.0 oz-in, peak 6.0 oz-in,
# no-load 12800 rpm, k_t 2.27 oz-in/A, 4.63 ohm line to line, rotor 3.3e-5 oz-in s^2.
# A two-stack motor gives more torque: put its datasheet values here when you have them.
motor:
  name: Anaheim Automation BLWR111D-24V-10000 (stand-in for the paper's BLWRPG112S-24V-10000)
  gear_ratio: 264             # 1, must equal hall.gear_ratio
  rated_torque: 0.014123      # N m at the motor shaft (2.0 oz-in): 3.73 N m at the tray
  peak_torque: 0.042369       # N m at the motor shaft (6.0 oz-in): 11.2 N m at the tray
  no_load_speed: 1340.4       # rad/s at the motor shaft (12800 rpm at 24 V): 5.08 rad/s at the tray
  torque_constant: 0.016030   # N m/A (2.27 oz-in/A)
  winding_resistance: 4.63    # ohm, line to line
  rotor_inertia: 2.3303e-7    # kg m^2 (3.3e-5 oz-in s^2): 264^2 J_r = 0.0162 kg m^2 at the tray
