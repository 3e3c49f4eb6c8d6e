"""Passive gaits: the walker as Goswami's compass gait on a slope (stage ``passive-gait``).

With ``d_t`` held at 0 (the rail force u2 holds it), no hip torque and the masses of
Goswami, Espiau and Keramane (1997) the model is the passive compass gait; any pelvis
model without a torso gives the same walker, since the mass sits at the hip. Its
period-1 gaits are fixed points of the Poincaré map on the section just after a heel
strike, ``y = [q_st, qd_st, qd_sw]`` (``q_sw = 2 gamma - q_st``).

A fixed point is found by Newton's method on ``(y, T)``: one step is the flow over the
step time ``T`` (:data:`RK_STEPS` classical Runge-Kutta steps, differentiated exactly by
casadi, so Newton converges quadratically), and the unknowns satisfy ``Delta(Phi(y, T)) = y`` and the strike condition
``q_st + q_sw = 2 gamma`` at ``T``. Each answer is re-simulated by an event-located
integration (DOP853) to confirm that ``T`` is the first strike with the swing foot ahead.
The Floquet multipliers are the eigenvalues of the section map's Jacobian,
``dP/dy = G_y - G_T e_y / e_T`` (``G`` the post-strike section state, ``e`` the strike
condition), exact from the same sensitivities.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from coretray_cli.gait.model import WalkerModel

#: Time after a strike before the next one is looked for (s): skips the lift-off at t = 0.
LIFTOFF_SKIP = 0.02
#: Newton's tolerance on the fixed-point residual (rad, rad/s) and its iteration cap.
NEWTON_TOL = 1e-11
NEWTON_MAX_ITER = 40
#: Runge-Kutta steps of the flow over one step: at 0.73 s, h = 1.8 ms and the global error is
#: of order 1e-11 rad (checked against DOP853 at 1e-12 in the tests).
RK_STEPS = 400
#: Longest step (s) a search follows.
MAX_STEP_TIME = 3.0
#: Two cycles are the same when their section states differ by less than this (rad, rad/s).
SAME_CYCLE = 1e-6
#: Seeds of the default search: half inter-leg angles alpha (rad) and, just after the strike,
#: the stance leg's rate (rad/s) with the swing leg's as a share of it. On Goswami's walker
#: (3 deg) the (1.0, 0.35) seeds reach the stable 0.73 s gait and the (1.2, 0.6-0.8) ones the
#: unstable 0.58 s gait from every alpha listed.
SEED_ALPHAS = (0.2, 0.25, 0.3)
SEED_RATES = ((1.0, 0.35), (1.2, 0.6), (1.2, 0.8))


@dataclass(frozen=True)
class LimitCycle:
    """A period-1 passive gait: post-strike state ``[q_st, q_sw, qd_st, qd_sw]`` (rad, rad/s)."""

    x0: np.ndarray
    period: float             #: step period (s)
    step_length: float        #: foot-to-foot distance along the slope (m)
    eigenvalues: np.ndarray   #: Floquet multipliers: of the Poincaré map's Jacobian (3)
    residual: float           #: |P(y) - y| at the fixed point (rad, rad/s)
    x_minus: np.ndarray = field(default=None, repr=False)   #: pre-strike state

    @property
    def stable(self) -> bool:
        return bool(np.abs(self.eigenvalues).max() < 1.0)


class PassiveWalker:
    """Unactuated ``model`` with the pelvis mass locked at the hip (``d_t = 0``); ``impact``: the strike's
    variant."""

    def __init__(self, model: WalkerModel, impact: str = "locked_rail"):
        if model.nq != 3:
            raise ValueError("the passive walker has two legs and no torso")
        self.model = model
        self.gamma = model.p.gamma
        self._impact = model.impact(impact)
        z = ca.SX.sym("z", 4)
        T = ca.SX.sym("T")
        f = model.rail(z, ca.SX.zeros(model.nu - 1), ca.SX.zeros(3))[0]
        self._f = ca.Function("f", [z], [f])
        self._rhs = lambda t, zz: np.asarray(self._f(zz)).ravel()
        h = ca.SX.sym("h")
        k1 = self._f(z)
        k2 = self._f(z + h / 2 * k1)
        k3 = self._f(z + h / 2 * k2)
        k4 = self._f(z + h * k3)
        rk4 = ca.Function("rk4", [z, h], [z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        flow = rk4.mapaccum("flow", RK_STEPS)
        y = ca.MX.sym("y", 3)
        Tm = ca.MX.sym("T")
        zT = flow(self.to_state(y), ca.repmat(Tm / RK_STEPS, 1, RK_STEPS))[:, -1]
        xm = ca.vertcat(zT[0], zT[1], 0, zT[2], zT[3], 0)
        xp = self._impact(xm)[0]
        G = ca.vertcat(xp[0], xp[3], xp[4])
        e = zT[0] + zT[1] - 2.0 * self.gamma
        self._map = ca.Function("section", [y, Tm], [G, e, ca.jacobian(G, y), ca.jacobian(G, Tm),
                                                    ca.jacobian(e, y), ca.jacobian(e, Tm), zT])
        self._value = ca.Function("section_value", [y, Tm], [G, e])

    def to_state(self, y):
        """Post-strike state ``[q_st, 2 gamma - q_st, qd_st, qd_sw]`` from the section state ``y``."""
        return ca.vertcat(y[0], 2.0 * self.gamma - y[0], y[1], y[2]) if isinstance(y, (ca.MX, ca.SX)) else \
            np.array([y[0], 2.0 * self.gamma - y[0], y[1], y[2]])

    def step(self, z0: np.ndarray, t_max: float = MAX_STEP_TIME, rtol: float = 1e-11, atol: float = 1e-12):
        """Integrate one step from the post-strike state ``z0`` (DOP853 at ``rtol``, ``atol``, up to
        ``t_max`` s); returns ``(t_strike, z_minus)`` or None (fell)."""
        z0 = np.asarray(z0, float)
        first = solve_ivp(self._rhs, (0.0, LIFTOFF_SKIP), z0, method="DOP853", rtol=rtol, atol=atol)
        ev = lambda t, z: z[0] + z[1] - 2.0 * self.gamma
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
        """Post-strike leg state from the pre-strike one ``z_minus`` (d_t = d_t_dot = 0)."""
        x = np.array([z_minus[0], z_minus[1], 0.0, z_minus[2], z_minus[3], 0.0])
        xp = np.asarray(self._impact(x)[0]).ravel()
        return xp[[0, 1, 3, 4]]

    def poincare(self, y: np.ndarray) -> np.ndarray:
        """Section map ``y -> y+`` over one step, by event location (NaN if the walker falls)."""
        res = self.step(self.to_state(y))
        if res is None:
            return np.full(3, np.nan)
        return self.impact(res[1])[[0, 2, 3]]

    def limit_cycle(self, guess) -> LimitCycle | None:
        """The period-1 gait nearest ``guess`` (a post-strike ``[q_st, q_sw, qd_st, qd_sw]`` or a section
        state ``[q_st, qd_st, qd_sw]``); None when Newton fails or the answer is not a first strike."""
        g = np.asarray(guess, float)
        y = g[[0, 2, 3]] if g.size == 4 else g.copy()
        first = self.step(self.to_state(y))
        if first is None:
            return None
        T = first[0]
        for _ in range(NEWTON_MAX_ITER):
            out = self._section(y, T)
            if out is None:
                return None
            G, e, Gy, GT, ey, eT, _ = out
            R = np.r_[G.ravel() - y, float(np.ravel(e)[0])]
            if np.abs(R).max() < NEWTON_TOL:
                break
            J = np.block([[Gy - np.eye(3), GT.reshape(3, 1)], [ey.reshape(1, 3), np.reshape(eT, (1, 1))]])
            try:
                dx = np.linalg.solve(J, -R)
            except np.linalg.LinAlgError:
                return None
            step = 1.0
            while step > 1e-3:                 # halve a step that leaves the section or grows the residual
                y_n, T_n = y + step * dx[:3], T + step * dx[3]
                trial = self._section(y_n, T_n, value=True) if LIFTOFF_SKIP < T_n < MAX_STEP_TIME else None
                if trial is not None:
                    Gn, en = trial[:2]
                    Rn = np.r_[Gn.ravel() - y_n, float(np.ravel(en)[0])]
                    if np.all(np.isfinite(Rn)) and np.abs(Rn).max() < np.abs(R).max():
                        break
                step /= 2
            y, T = y_n, T_n
        out = self._section(y, T)
        if out is None:
            return None
        G, e, Gy, GT, ey, eT, zT = out
        resid = float(np.abs(np.r_[G.ravel() - y, float(np.ravel(e)[0])]).max())
        if not resid < 1e-9:
            return None
        check = self.step(self.to_state(y))
        if check is None or abs(check[0] - T) > 1e-6:     # an earlier strike: not this step
            return None
        P = Gy - GT.reshape(3, 1) @ ey.reshape(1, 3) / float(np.ravel(eT)[0])
        eig = np.linalg.eigvals(P)
        z_minus = zT.ravel()
        length = self.model.step_length(np.array([z_minus[0], z_minus[1], 0.0]))
        return LimitCycle(self.to_state(y), float(T), length, eig[np.argsort(-np.abs(eig))], resid, z_minus)

    def _section(self, y, T, value: bool = False):
        """The section map and its derivatives at ``(y, T)`` as arrays (``value``: only ``G, e``);
        None where the flow fails."""
        try:
            out = [np.asarray(v, float) for v in (self._value if value else self._map)(y, T)]
        except RuntimeError:
            return None
        return out if all(np.all(np.isfinite(v)) for v in out) else None

    def trajectory(self, cycle: LimitCycle, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
        """``(t, z)`` over one step of a cycle (s; rad, rad/s), ``n`` samples."""
        t = np.linspace(0.0, cycle.period, n)
        sol = solve_ivp(self._rhs, (0.0, cycle.period), cycle.x0, method="DOP853", rtol=1e-11, atol=1e-12,
                        t_eval=t)
        return t, sol.y.T


def default_seeds(gamma: float) -> list[np.ndarray]:
    """Post-strike states ``[gamma - alpha, gamma + alpha, w, r w]`` over :data:`SEED_ALPHAS` and the
    ``(w, r)`` of :data:`SEED_RATES`."""
    return [np.array([gamma - a, gamma + a, w, r * w]) for a in SEED_ALPHAS for w, r in SEED_RATES]


def find_limit_cycles(walker: PassiveWalker, seeds, progress=None) -> list[LimitCycle]:
    """The distinct period-1 gaits of ``walker`` reached from ``seeds``, by period (``progress(1)``
    after each seed)."""
    found: list[LimitCycle] = []
    for seed in seeds:
        lc = walker.limit_cycle(seed)
        if progress:
            progress(1)
        if lc is None:
            continue
        if not any(np.abs(lc.x0 - c.x0).max() < SAME_CYCLE for c in found):
            found.append(lc)
    return sorted(found, key=lambda c: c.period)


@dataclass
class PassiveRun:
    """The ``passive-gait`` stage's result: the limit cycles found and how."""

    cycles: list
    walker: PassiveWalker
    n_seeds: int
    guesses: list

    def datasets(self) -> dict:
        from coretray_cli.io.artifacts import Dataset
        c = self.cycles
        eig = np.array([lc.eigenvalues for lc in c]).reshape(len(c), 3)
        out = {
            "period": Dataset(np.array([lc.period for lc in c]), "s", "step period of each cycle"),
            "step_length": Dataset(np.array([lc.step_length for lc in c]), "m", "step length along the slope"),
            "x0": Dataset(np.array([lc.x0 for lc in c]).reshape(len(c), 4), "rad, rad, rad/s, rad/s",
                          "post-strike state [q_st, q_sw, qd_st, qd_sw]"),
            "multipliers_real": Dataset(eig.real, "1", "Floquet multipliers (real part), largest first"),
            "multipliers_imag": Dataset(eig.imag, "1", "Floquet multipliers (imaginary part)"),
            "multipliers_abs": Dataset(np.abs(eig), "1", "|Floquet multipliers|"),
            "stable": Dataset(np.array([lc.stable for lc in c], bool), "1", "all |multipliers| < 1"),
            "residual": Dataset(np.array([lc.residual for lc in c]), "rad, rad/s", "|P(y) - y| at the fixed point"),
        }
        for i, lc in enumerate(c):
            t, z = self.walker.trajectory(lc)
            out[f"cycles/cycle_{i}/time"] = Dataset(t, "s")
            out[f"cycles/cycle_{i}/x"] = Dataset(z, "rad, rad, rad/s, rad/s", "[q_st, q_sw, qd_st, qd_sw]")
        return out

    def attrs(self) -> dict:
        p = self.walker.model.p
        return {"slope_deg": float(np.degrees(p.gamma)), "M_t": p.M_t, "m": p.m, "r": p.r, "a": p.a,
                "n_cycles": len(self.cycles), "n_stable": sum(lc.stable for lc in self.cycles),
                "n_seeds": self.n_seeds, "guesses": [list(map(float, g)) for g in self.guesses],
                "method": f"Newton on (y, T), the flow by {RK_STEPS} RK4 steps differentiated exactly; first "
                          "strike confirmed by DOP853 event location; multipliers from the section-map Jacobian"}


def run_passive_gait(model: WalkerModel, guesses=(), *, seeds: bool = True, progress=None) -> PassiveRun:
    """The ``passive-gait`` stage: limit cycles of ``model`` from the default seeds (``seeds``) and the
    ``guesses``, ``progress(1)`` after each start."""
    walker = PassiveWalker(model)
    start = (default_seeds(walker.gamma) if seeds else []) + [np.asarray(g, float) for g in guesses]
    cycles = find_limit_cycles(walker, start, progress)
    return PassiveRun(cycles, walker, len(start), [list(g) for g in guesses])
