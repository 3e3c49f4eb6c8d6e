"""The stance foot's ground contact and the heel strike's conditions, as constraint rows.

One rule for every walker (the decoupled one of solve-gait and the coupled one with the
tray): the ground force stays inside the friction cone with ``F_N >= min_normal_force``, and
a heel strike is physical when the swing foot moves down, the normal impulse is not negative
and lies inside the friction cone, and the trailing foot lifts off (docs/model.md).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: What each row of :func:`ground_rows` says, for naming active constraints.
GROUND_NAMES = ("normal force F_N >= min", "friction cone (F_T <= mu F_N)", "friction cone (-F_T <= mu F_N)")

#: What each row of :func:`strike_rows` says.
STRIKE_NAMES = ("strike: swing foot descending", "strike: normal impulse >= 0",
                "strike: impulse in the friction cone", "strike: impulse in the friction cone",
                "strike: trailing foot lifting off")


def ground_rows(grf, mu: float) -> list:
    """``[F_N, F_T - mu F_N, -F_T - mu F_N]`` of the ground force ``grf = (F_T, F_N)`` (N),
    bounded by :func:`ground_bounds`; ``mu`` the friction coefficient (1)."""
    return [grf[1], grf[0] - mu * grf[1], -grf[0] - mu * grf[1]]


def ground_bounds(min_normal_force: float) -> tuple[list, list]:
    """Lower and upper bounds of :func:`ground_rows` (N): ``F_N >= min_normal_force``, the cone's
    two sides <= 0."""
    return [min_normal_force, -np.inf, -np.inf], [np.inf, 0.0, 0.0]


def strike_rows(v_sw, impulse, v_trail, mu: float):
    """``[descent speed, I_N, mu I_N - I_T, mu I_N + I_T, lift-off speed]`` of a heel strike
    (casadi): ``v_sw``, ``v_trail`` the striking and trailing feet's velocities (m/s, along and
    normal to the ground) just before and after it, ``impulse = (I_T, I_N)`` (N s), ``mu`` (1);
    bounded below by :func:`strike_bounds`."""
    return ca.vertcat(-v_sw[1], impulse[1], mu * impulse[1] - impulse[0], mu * impulse[1] + impulse[0],
                      v_trail[1])


def strike_bounds(strike) -> np.ndarray:
    """Lower bounds of :func:`strike_rows` from the biped config's ``strike`` block (m/s, N s);
    the upper bounds are +inf."""
    return np.array([strike.min_descent_speed, strike.min_normal_impulse, 0.0, 0.0, strike.min_liftoff_speed])
