name: paper
description: >-
  Pelvis-mass compass walker of the paper's Sec. VI with the values and ranges of its
  Table II; the tray is mounted so that its x = 0 sits 0.2 m ahead of the hip.
M_t: 1.089            # kg, pelvis (tray + ball) mass
m: 0.544              # kg, mass of each leg
r: 1.0                # m, leg length
a: 0.5                # m, leg mass distance from the foot
gravity: 9.81         # m/s^2
slope_deg: 0.0        # ground slope gamma (deg), falling towards +x
mu: 0.6               # friction coefficient
mount_offset: 0.2     # m, rail position of the tray's x = 0 (d_t = mount_offset + PS)
impact: locked_rail   # locked_rail | free_rail
pelvis:               # what holds the pelvis mass's rail (docs/model.md, pelvis models); --pelvis overrides the model
  model: bisecting    # level (the paper's: held level by nothing in the model, an external support) |
                      # bisecting (a bisecting-hip mechanism sets the rail at half the inter-leg angle) |
                      # torso (the rail is fixed perpendicular to a torso link, driven by two hip torques)
  torso:              # our choice for the torso model, not the paper's (the paper has no torso)
    mass: 1.0         # kg, m_T
    length: 0.3       # m, l_T: hip to the torso's centre of mass
    inertia: 0.03     # kg m^2, J_T about its centre of mass
    torque_bounds: [-100, 100]   # N m, each hip torque (torso to stance leg, torso to swing leg)
    angle_deg: [-90, 90]         # torso angle q_T from the vertical, positive leaning forward
step_time: [0.3, 10.0] # s, bounds on the step time t_f. With a single forward swing per step (the default)
                      # the bundled PS (+-0.19 m of a pelvis mass that is half the walker's mass) gives
                      # steps of 2.2-3.9 s over TL = 0.01-0.45 m: the rail force's reaction on the hip
                      # can only be balanced through the hip torque u1, whose reaction spins the light
                      # swing leg. The default objective (fastest) picks the shortest step, so t_f sits
                      # on neither bound; the upper one leaves room for slower PS. The lower bound
                      # 0.3 s is a fast compass-gait step (the passive swing half-period of these legs
                      # is 0.71 s).
min_normal_force: 0.1 # N, F_N >= this along the whole step
bounds:
  q_deg: [-90, 90]    # leg angles q_st, q_sw
  qdot: [-5, 5]       # rad/s
  d_t: [-0.1, 0.5]    # m
  d_t_dot: [-5, 5]    # m/s
  u1: [-100, 100]     # N m, hip torque
  u2: [-100, 100]     # N, rail force on the pelvis mass
strike:
  min_descent_speed: 0.001   # m/s, swing foot moving into the ground at the strike
  min_liftoff_speed: 0.001   # m/s, trailing foot leaving the ground after it
  min_normal_impulse: 0.0    # N s
initial_guess:        # the paper's x(0) and x(t_f); t_f null = estimated from q_st
  x0: [-0.17, 0.34, 0.25, 1.45, 0.53, -0.39]
  xf: [0.34, -0.17, 0.25, 1.66, -3.25, -0.42]
  t_f: null
