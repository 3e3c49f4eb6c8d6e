"""The defaults a command line shows, in one module that imports nothing.

``coretray STAGE --help`` prints these without loading the stage's libraries
(numpy, scipy, casadi, OpenCV): each library module takes its default from
here, and the reasons for the values stay beside their use.
"""

# -- simulate-tray (coretray_cli.tray) ---------------------------------------------
#: Cutoff f_c (Hz) of the quintic smoothing spline of the tilt log (coretray_cli.tray.tilt).
TILT_CUTOFF_HZ = 3.0
#: Integrator tolerances: relative (1) and absolute (rad, rad/s) (coretray_cli.tray.simulate).
RTOL = 1e-9
ATOL = 1e-10

# -- fit-damping (coretray_cli.identify.damping) -----------------------------------
#: Largest spread of the logged tilt (deg) still taken as a constant tilt.
MAX_TILT_VARIATION_DEG = 0.25

# -- fit-ps (coretray_cli.identify.ps) ---------------------------------------------
#: Forms of the PS fit: PS(0) = PS(1) and PS'(0) = PS'(1) imposed, or plain least squares.
PS_FORMS = ("periodic", "unconstrained")
#: Ends a round trip may start at: whichever comes first, front (largest x), rear.
PS_STARTS = ("first", "front", "rear")
#: Hysteresis of the turning-point detector, as a fraction of the range of x (1).
PS_HYSTERESIS = 0.3
#: A turning point within this fraction of the range from an end is "at" that end (1).
PS_END_TOLERANCE = 0.1
