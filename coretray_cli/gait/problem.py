"""The gait problem of the paper's eq. (5): what is solved, apart from how.

A :class:`GaitProblem` holds the walker, the pelvis path PS and the options; it
provides the phase dynamics ``f(x, u, s, t_f)`` on the normalised phase
``s = t / t_f``, the path outputs (full state, both inputs, ground force), the
strike quantities and the objective integrand. The transcription
(:mod:`coretray_cli.gait.collocation`) only sees these functions.

Two formulations of ``d_t = mount_offset + PS(t / t_f)``:

* exact (``ps_tolerance = 0``, default): d_t is prescribed analytically; the
  state is ``z = [q_st, q_sw, qd_st, qd_sw]``, the control ``u1``, and the rail
  force ``u2`` follows from the third equation of motion (bounded as a path
  constraint);
* with a tolerance: the full state ``x`` (6) and both inputs are free, and
  ``|d_t - d_t_des| <= ps_tolerance`` along the step.

One forward swing per step (``single_swing``, default). Eq. (5) lets the swing leg
swing back and forth under the hip within one step, its foot crossing the stance
foot (and, on a walker without knees, scuffing the ground) several times. The
default allows one forward movement of the swing foot over the ground, with at most
a backward wind-up before it and a retraction after it: with ``v_sw`` its velocity
along the ground and free phases ``0 <= s_a <= s_r <= 1``,
``v_sw(s) (s - s_a) (s_r - s) >= 0`` at every collocation point (relaxed by
:data:`~coretray_cli.gait.collocation.SWING_RELAXATION`). The foot goes from ``-TL``
behind to ``+TL`` ahead of the stance foot; moving back from ``-TL`` and back towards
``+TL`` it cannot cross, so it passes the stance foot exactly once, in the forward
movement. The late swing-leg retraction of the passive compass gait (foot moving back
just before the strike) is admissible, and so is a wind-up that lifts the leg behind.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from coretray_cli.config.biped import BipedConfig
from coretray_cli.errors import InputError
from coretray_cli.gait.model import WalkerModel, model_from_config
from coretray_cli.gait.ps import PelvisPath

Objective = Literal["fastest", "regularised", "feasibility", "effort"]
OBJECTIVES = ("fastest", "regularised", "feasibility", "effort")

#: Weight of the default regulariser on the mean square of the normalised free inputs.
REGULARISER_WEIGHT = 1e-2
#: Weight (s^2) of the regulariser on the normalised inputs' rate, ``int (du/dt / u_max)^2 dt``.
#: Where a state bound is active (the swing leg at +-90 deg) the inputs are otherwise free to
#: zigzag from node to node; 1e-3 removes that at no measurable cost in t_f (< 1 ms).
RATE_WEIGHT = 1e-3


@dataclass(frozen=True)
class GaitProblem:
    """Eq. (5) for one PS; the step length TL is left as a parameter.

    Parameters
    ----------
    cfg : biped config (Table II, mu, slope, mount_offset, impact, bounds, margins).
    ps : pelvis path PS(s) (m).
    objective : "fastest" (default: ``t_f`` (s) plus the regulariser: the shortest step the
        constraints allow; every effort-like objective decreases with t_f here, since the
        PS's reaction on the walker falls as 1 / t_f^2, and would push t_f to its upper bound),
        "regularised" (``w * int sum (u_i / u_i,max)^2 dt`` over the free
        inputs (s) plus ``w_r * int sum (du_i/dt / u_i,max)^2 dt`` (s, with ``w_r`` in s^2),
        a small regulariser that makes the answer unique),
        "feasibility" (the paper's constant objective) or "effort" (``int u1^2 + u2^2 dt``,
        N^2 m^2 s / N^2 s).
    ps_tolerance : m; 0 prescribes d_t exactly.
    step_time : s; fixes t_f (None: free within ``cfg.step_time``).
    valid_strikes : constrain the heel strike to be physically valid (False: eq. 5 as printed).
    single_swing : constrain the swing foot to one forward movement per step, with an
        optional wind-up before and retraction after it (module docstring); False drops
        it (eq. 5 admits a leg that swings back and forth).
    impact : "locked_rail" | "free_rail"; None takes ``cfg.impact``.
    """

    cfg: BipedConfig
    ps: PelvisPath
    objective: Objective = "fastest"
    ps_tolerance: float = 0.0
    step_time: float | None = None
    valid_strikes: bool = True
    single_swing: bool = True
    impact: str | None = None
    model: WalkerModel | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise InputError(f"unknown objective {self.objective!r}; expected one of {', '.join(OBJECTIVES)}",
                             field="--objective")
        if not self.ps_tolerance >= 0.0:
            raise InputError("must be >= 0 m", field="--ps-tolerance")
        if self.step_time is not None:
            lo, hi = self.cfg.step_time
            if not lo <= self.step_time <= hi:
                raise InputError(f"{self.step_time} s is outside the config's step_time bounds [{lo}, {hi}] s",
                                 field="--step-time")
        if self.model is None:
            object.__setattr__(self, "model", model_from_config(self.cfg))
        self.check_ps()

    # ------------------------------------------------------------------ PS
    @property
    def impact_variant(self) -> str:
        return self.impact or self.cfg.impact

    @property
    def exact(self) -> bool:
        """True when d_t is prescribed exactly (no tolerance)."""
        return self.ps_tolerance == 0.0

    def d_des(self, s, order: int = 0):
        """``d^order d_t_des / ds^order`` (m per unit phase^order) at phase s."""
        return (self.cfg.mount_offset if order == 0 else 0.0) + self.ps(s, order)

    def check_ps(self) -> None:
        """Refuse a PS that no periodic gait can follow (InputError naming the mismatch)."""
        src = self.ps.source
        dpos, dvel = self.ps.mismatch()
        tol = self.ps_tolerance
        need_vel = self.impact_variant == "locked_rail"
        # a bounded deviation e(s) = -dpos (s - 1/2) - dvel/2 (s - 1/2)^2 + const closes both gaps
        suggest = abs(dpos) / 2 + (abs(dvel) / 16 if need_vel else 0.0)
        if abs(dpos) > 1e-9 and tol < abs(dpos) / 2:
            raise InputError(
                f"PS is not periodic: PS(1) - PS(0) = {dpos:.3g} m, but d_t is continuous through the "
                f"strike; refit with the periodic form, or allow --ps-tolerance {1.05 * suggest:.3g} (m)",
                file=src, field="coefficients")
        if need_vel and abs(dvel) > 1e-9 and tol == 0.0:
            raise InputError(
                f"PS is not periodic in rate: PS'(1) - PS'(0) = {dvel:.3g} m per step, but the locked-rail "
                f"impact keeps d_t_dot; refit with the periodic form, use impact free_rail, or allow "
                f"--ps-tolerance {1.05 * max(suggest, 1e-4):.3g} (m)", file=src, field="coefficients")
        lo, hi = self.ps.range()
        dlo, dhi = self.cfg.bounds.d_t
        off = self.cfg.mount_offset
        if off + lo < dlo - tol or off + hi > dhi + tol:
            raise InputError(
                f"mount_offset + PS spans [{off + lo:.3f}, {off + hi:.3f}] m, outside the d_t bounds "
                f"[{dlo}, {dhi}] m; change mount_offset", file=src, field="coefficients")

    # ------------------------------------------------------------------ sizes
    @property
    def nx(self) -> int:
        return 4 if self.exact else 6

    @property
    def nu(self) -> int:
        return 1 if self.exact else 2

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.cfg.bounds
        if self.exact:
            lo = [b.q[0], b.q[0], b.qdot[0], b.qdot[0]]
            hi = [b.q[1], b.q[1], b.qdot[1], b.qdot[1]]
        else:
            lo = [b.q[0], b.q[0], b.d_t[0], b.qdot[0], b.qdot[0], b.d_t_dot[0]]
            hi = [b.q[1], b.q[1], b.d_t[1], b.qdot[1], b.qdot[1], b.d_t_dot[1]]
        return np.array(lo), np.array(hi)

    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.cfg.bounds
        if self.exact:
            return np.array([b.u1[0]]), np.array([b.u1[1]])
        return np.array([b.u1[0], b.u2[0]]), np.array([b.u1[1], b.u2[1]])

    def t_f_bounds(self) -> tuple[float, float]:
        if self.step_time is not None:
            return self.step_time, self.step_time
        return tuple(self.cfg.step_time)

    # ------------------------------------------------------------------ functions
    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """Phase functions, all of ``(x, u, s, t_f)``:

        * ``f``: dx/dt; * ``full``: ``(x6, u2vec, grf)`` the full state, both inputs
          and ``(F_T, F_N)``; * ``path``: path-constraint vector g(.) with bounds
          from :meth:`path_bounds`; * ``running``: objective integrand per unit time;
        * ``foot``: the swing foot ``[x_sw, v_sw, h_sw]``, its position and velocity along
          the ground relative to the stance foot (m, m/s) and its height above it (m).
        """
        mdl = self.model
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", self.nu)
        s = ca.SX.sym("s")
        tf = ca.SX.sym("t_f")
        if self.exact:
            d = ca.vertcat(self.d_des(s), self.d_des(s, 1) / tf, self.d_des(s, 2) / tf ** 2)
            zdot, u2, qdd = mdl.rail(x, u[0], d)
            x6 = ca.vertcat(x[0], x[1], d[0], x[2], x[3], d[1])
            uu = ca.vertcat(u[0], u2)
            grf = mdl.grf_qdd(x6[:3], x6[3:], qdd)
            f = zdot
            path = ca.vertcat(grf[1], grf[0] - self.cfg.mu * grf[1], -grf[0] - self.cfg.mu * grf[1], u2, d[1])
        else:
            f = mdl.xdot(x, u)
            x6 = x
            uu = u
            grf = mdl.grf(x, u)
            path = ca.vertcat(grf[1], grf[0] - self.cfg.mu * grf[1], -grf[0] - self.cfg.mu * grf[1],
                              x[2] - self.d_des(s))
        b = self.cfg.bounds
        if self.objective in ("regularised", "fastest"):
            running = REGULARISER_WEIGHT * ca.sumsqr(u / self.input_scale())
        elif self.objective == "effort":
            running = ca.sumsqr(uu)
        else:
            running = ca.SX(0)
        foot = mdl.swing_foot(x6[:3])
        vfoot = mdl.swing_foot_velocity(x6)
        t_dir, n_dir = ca.DM(mdl.tangent), ca.DM(mdl.normal)
        foot_out = ca.vertcat(ca.dot(foot, t_dir), vfoot[0], ca.dot(foot, n_dir))
        args = [x, u, s, tf]
        names = ["x", "u", "s", "t_f"]
        return {
            "foot": ca.Function("foot", args, [foot_out], names, ["p_v_h"]),
            "f": ca.Function("f", args, [f], names, ["xdot"]),
            "full": ca.Function("full", args, [x6, uu, grf], names, ["x6", "u_full", "grf"]),
            "path": ca.Function("path", args, [path], names, ["g"]),
            "running": ca.Function("running", args, [running], names, ["L"]),
        }

    def input_scale(self) -> np.ndarray:
        """Largest magnitude of each free input allowed by the bounds (N m; N), to normalise them."""
        b = self.cfg.bounds
        return np.array([max(abs(b.u1[0]), abs(b.u1[1])), max(abs(b.u2[0]), abs(b.u2[1]))])[: self.nu]

    @property
    def rate_weight(self) -> float:
        """Weight (s^2) of the input-rate regulariser: :data:`RATE_WEIGHT` for "fastest" and
        "regularised", 0 for the paper's "feasibility" and for "effort"."""
        return RATE_WEIGHT if self.objective in ("regularised", "fastest") else 0.0

    def step_time_cost(self, t_f):
        """Cost of the step time itself: ``t_f`` (s) for "fastest", else 0."""
        return t_f if self.objective == "fastest" else 0.0 * t_f

    def path_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the ``path`` vector: F_N >= min, friction cone, u2 and d_t_dot (exact) or PS band."""
        b = self.cfg.bounds
        lo = [self.cfg.min_normal_force, -np.inf, -np.inf]
        hi = [np.inf, 0.0, 0.0]
        if self.exact:
            lo += [b.u2[0], b.d_t_dot[0]]
            hi += [b.u2[1], b.d_t_dot[1]]
        else:
            lo += [-self.ps_tolerance]
            hi += [self.ps_tolerance]
        return np.array(lo, float), np.array(hi, float)

    def full_state(self, x: np.ndarray, s: np.ndarray, t_f: float) -> np.ndarray:
        """Full state ``[q_st, q_sw, d_t, qd_st, qd_sw, d_t_dot]`` (N, 6) from transcription states."""
        x = np.atleast_2d(x)
        if not self.exact:
            return x.copy()
        s = np.asarray(s, float)
        return np.column_stack([x[:, 0], x[:, 1], self.d_des(s), x[:, 2], x[:, 3], self.d_des(s, 1) / t_f])

    def reduce_state(self, x6: np.ndarray) -> np.ndarray:
        """Transcription state from a full state (drops d_t, d_t_dot when they are prescribed)."""
        x6 = np.asarray(x6, float)
        return x6[..., [0, 1, 3, 4]] if self.exact else x6

    def swing_bounds(self) -> tuple[float, float]:
        """Bounds of the wind-up and retraction phases ``s_a``, ``s_r`` of the single-swing constraint."""
        return 0.0, 1.0

    # ------------------------------------------------------------------ boundary
    @cached_property
    def boundary(self) -> ca.Function:
        """``(x_0, x_f, t_f, TL) -> (g_boundary, strike)`` with bounds from :meth:`boundary_bounds`.

        ``g_boundary``: step length and ground contact at t_f, periodicity
        ``x(0) = Delta(x(t_f))``. ``strike``: ``[descent speed, I_N, mu I_N - |I_T| as two
        rows, lift-off speed]`` of the heel strike.
        """
        mdl = self.model
        x0 = ca.SX.sym("x0", self.nx)
        xf = ca.SX.sym("xf", self.nx)
        tf = ca.SX.sym("t_f")
        TL = ca.SX.sym("TL")
        if self.exact:
            x6f = ca.vertcat(xf[0], xf[1], self.d_des(1.0), xf[2], xf[3], self.d_des(1.0, 1) / tf)
        else:
            x6f = xf
        x_plus, impulse, v_sw, v_trail = mdl.impact(self.impact_variant)(x6f)
        foot = mdl.swing_foot(x6f[:3])
        t, n = ca.DM(mdl.tangent), ca.DM(mdl.normal)
        g = [ca.dot(foot, t) - TL, ca.dot(foot, n)]
        if self.exact:
            g.append(x0 - ca.vertcat(x_plus[0], x_plus[1], x_plus[3], x_plus[4]))
            if self.impact_variant == "free_rail":
                g.append(self.d_des(0.0, 1) / tf - x_plus[5])
        else:
            g.append(x0 - x_plus)
        mu = self.cfg.mu
        strike = ca.vertcat(-v_sw[1], impulse[1], mu * impulse[1] - impulse[0], mu * impulse[1] + impulse[0],
                            v_trail[1])
        return ca.Function("boundary", [x0, xf, tf, TL], [ca.vertcat(*g), strike],
                           ["x0", "xf", "t_f", "TL"], ["g", "strike"])

    def strike_bounds(self) -> np.ndarray:
        """Lower bounds of the ``strike`` vector (upper bounds are +inf)."""
        m = self.cfg.strike
        return np.array([m.min_descent_speed, m.min_normal_impulse, 0.0, 0.0, m.min_liftoff_speed])

    # ------------------------------------------------------------------ guess
    def initial_guess(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The paper's ``x(0), x(t_f)`` (full states) and a step time (s).

        ``t_f`` null in the config is estimated as the stance leg's travel over its mean
        rate, ``(q_st(t_f) - q_st(0)) / mean(qd_st)``, clipped to the step-time bounds.
        """
        g = self.cfg.initial_guess
        x0, xf = np.array(g.x0), np.array(g.xf)
        if self.step_time is not None:
            tf = self.step_time
        elif g.t_f is not None:
            tf = g.t_f
        else:
            tf = (xf[0] - x0[0]) / (0.5 * (x0[3] + xf[3]))
        lo, hi = self.t_f_bounds()
        return x0, xf, float(np.clip(tf, lo, hi))
