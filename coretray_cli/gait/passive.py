"""Passive validation: the walker as Goswami's compass gait on a slope.

With ``d_t`` held at 0 (the rail force u2 holds it), ``u1 = 0`` and the masses
of Goswami, Espiau and Keramane (1997) the model is the passive compass gait.
Its period-1 gaits are fixed points of the Poincaré map on the section just
after a heel strike, ``y = [q_st, qd_st, qd_sw]`` (``q_sw = 2 gamma - q_st``):
one step is integrated to the next strike (event ``q_st + q_sw = 2 gamma`` with
the swing foot ahead) and the impact map applied. A fixed point is found by
Newton's method (scipy ``root``) and its stability from the eigenvalues of the
map's Jacobian (central differences).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

from coretray_cli.gait.model import WalkerModel

#: Time after a strike before the next one is looked for (s): skips the lift-off at t = 0.
LIFTOFF_SKIP = 0.02


@dataclass(frozen=True)
class LimitCycle:
    """A period-1 passive gait: post-strike state ``[q_st, q_sw, qd_st, qd_sw]`` (rad, rad/s)."""

    x0: np.ndarray
    period: float             #: step period (s)
    step_length: float        #: foot-to-foot distance along the slope (m)
    eigenvalues: np.ndarray   #: of the Poincaré map's Jacobian (3)
    residual: float           #: |P(y) - y| at the fixed point

    @property
    def stable(self) -> bool:
        return bool(np.abs(self.eigenvalues).max() < 1.0)


class PassiveWalker:
    """Unactuated walker with the pelvis mass locked at the hip (``d_t = 0``)."""

    def __init__(self, model: WalkerModel, impact: str = "locked_rail"):
        self.model = model
        self.gamma = model.p.gamma
        self._impact = model.impact(impact)
        rail = model.rail
        zero = np.zeros(3)
        self._rhs = lambda t, z: np.asarray(rail(z, 0.0, zero)[0]).ravel()

    def _strike(self, t, z):
        return z[0] + z[1] - 2.0 * self.gamma

    def step(self, z0: np.ndarray, t_max: float = 3.0, rtol: float = 1e-11, atol: float = 1e-12):
        """Integrate one step from a post-strike state; returns ``(t_strike, z_minus)`` or None (fell)."""
        z0 = np.asarray(z0, float)
        first = solve_ivp(self._rhs, (0.0, LIFTOFF_SKIP), z0, method="DOP853", rtol=rtol, atol=atol)
        ev = lambda t, z: self._strike(t, z)
        ev.terminal, ev.direction = True, 1.0
        sol = solve_ivp(self._rhs, (LIFTOFF_SKIP, t_max), first.y[:, -1], method="DOP853", rtol=rtol,
                        atol=atol, events=ev)
        if sol.status != 1 or not sol.t_events[0].size:
            return None
        z = sol.y_events[0][0]
        if not z[0] > z[1] or abs(z[0]) > np.pi / 2:      # swing foot must be ahead
            return None
        return float(sol.t_events[0][0]), z

    def impact(self, z_minus: np.ndarray) -> np.ndarray:
        """Post-strike leg state from the pre-strike one (d_t = d_t_dot = 0)."""
        x = np.array([z_minus[0], z_minus[1], 0.0, z_minus[2], z_minus[3], 0.0])
        xp = np.asarray(self._impact(x)[0]).ravel()
        return xp[[0, 1, 3, 4]]

    def to_state(self, y: np.ndarray) -> np.ndarray:
        return np.array([y[0], 2.0 * self.gamma - y[0], y[1], y[2]])

    def poincare(self, y: np.ndarray) -> np.ndarray:
        """Section map ``y -> y+`` over one step (NaN if the walker falls)."""
        res = self.step(self.to_state(y))
        if res is None:
            return np.full(3, np.nan)
        zp = self.impact(res[1])
        return zp[[0, 2, 3]]

    def limit_cycle(self, guess, tol: float = 1e-11, fd_step: float = 1e-6) -> LimitCycle | None:
        """The period-1 gait nearest ``guess`` (a post-strike ``[q_st, q_sw, qd_st, qd_sw]``)."""
        g = np.asarray(guess, float)
        y0 = g[[0, 2, 3]] if g.size == 4 else g
        fun = lambda y: np.nan_to_num(self.poincare(y) - y, nan=1e3)
        sol = root(fun, y0, method="hybr", tol=tol)
        y = sol.x
        resid = float(np.abs(fun(y)).max())
        if not np.isfinite(resid) or resid > 1e-8:
            return None
        z0 = self.to_state(y)
        t_strike, z_minus = self.step(z0)
        J = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = fd_step
            J[:, j] = (self.poincare(y + e) - self.poincare(y - e)) / (2 * fd_step)
        eig = np.linalg.eigvals(J)
        length = self.model.step_length(np.array([z_minus[0], z_minus[1], 0.0]))
        return LimitCycle(z0, t_strike, length, eig[np.argsort(-np.abs(eig))], resid)
