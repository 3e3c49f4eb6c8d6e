"""The gait problem: what is solved, apart from how.

A :class:`GaitProblem` holds the walker (its pelvis model, docs/model.md, pelvis models), the pelvis
path PS, the timing of the ball's path against the step (§3b) and the options; it
provides casadi functions of ``(x, u, s, t_f, e, k)`` on the normalised step phase
``s = t / t_f`` of step ``k`` of a cycle, with ``e`` the problem's own decision
parameters (:attr:`GaitProblem.extras`: the ball's phase ``s_0`` at the strike, the
mount offset, the elastic deviation ``eps``, the single-swing phases). The
transcription (:mod:`coretray_cli.gait.collocation`) only sees these functions.

Timing (:class:`Timing`). One round trip of the ball takes ``T_c`` (the PS's
``cycle_duration``) and spans ``K`` steps (``steps_per_cycle``). Step ``k`` follows
the path at its phase ``sigma = s_0 + (k + s) / K``:
``d_t = offset + PS(sigma mod 1)``, played at ``dsigma/dt = 1 / (K t_f)``. Where the phase
runs past 1 (a free or nonzero ``s_0``) the path is PS's smooth periodic extension
(:meth:`~coretray_cli.gait.ps.PelvisPath.periodic`: 12 harmonics, within 3e-5 m of the sample
PS): the quintic's second derivative jumps at its wrap, a ball's acceleration does not, and
the jump would put a step in the rail force that moves with ``s_0``. The ball's own
clock is ``t_f = T_c / K`` (``step_time="cycle"``, the default); ``"free"`` re-times it
(the paper's variant, reported with its ``time_scale = T_c / (K t_f)``).

Two formulations of d_t:

* exact (``ps_tolerance = 0``, default): d_t is prescribed analytically; the state is
  the other coordinates and their rates (``[q_st, q_sw, qd_st, qd_sw]``, with a torso
  ``q_T`` too), and the rail force ``u2`` is the input that the rail's equation of motion
  ties to the prescribed motion;
* with a tolerance (or ``elastic``): the full state and all inputs are free and
  ``|d_t - d_t_des| <= ps_tolerance`` (elastic: ``<= eps``, with ``eps`` minimised:
  the smallest deviation from the tray's path for which a gait exists).

One forward swing per step (``single_swing``, default). Eq. (5) lets the swing leg
swing back and forth under the hip within one step, its foot crossing the stance foot
(and, on a walker without knees, scuffing the ground) several times. The default allows
one forward movement of the swing foot, with at most a backward wind-up before it and
a retraction after it: with ``v_sw`` its velocity along the ground and free phases
``0 <= s_a <= s_r <= 1`` (one pair per step), ``v_sw(s) (s - s_a) (s_r - s) >= -eps_sw``
at every collocation point (:data:`SWING_RELAXATION`). The foot goes from ``-TL``
behind to ``+TL`` ahead of the stance foot, so it passes the stance foot exactly once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from coretray_cli.config.biped import BipedConfig
from coretray_cli.errors import InputError
from coretray_cli.gait.contact import GROUND_NAMES, STRIKE_NAMES, ground_bounds, ground_rows, strike_bounds, strike_rows
from coretray_cli.gait.model import IMPACTS, PELVIS_MODELS, WalkerModel, max_step_length, model_from_config
from coretray_cli.gait.ps import PelvisPath

Objective = Literal["auto", "fastest", "effort", "regularised", "feasibility"]
OBJECTIVES = ("auto", "fastest", "effort", "regularised", "feasibility")
STEP_TIMES = ("cycle", "free")

#: Weight of the default regulariser on the mean square of the normalised free inputs.
REGULARISER_WEIGHT = 1e-2
#: Weight (s^2) of the regulariser on the normalised inputs' rate, ``int (du/dt / u_max)^2 dt``.
#: Where a state bound is active (the swing leg at +-90 deg) the inputs are otherwise free to
#: zigzag from node to node; 1e-3 removes that at no measurable cost in t_f (< 1 ms).
RATE_WEIGHT = 1e-3
#: Relaxation of the single-swing constraint ``v_sw (s - s_a) (s_r - s) >= -eps`` (m/s, times
#: phase^2). At the switch phases the product vanishes with its gradient in v_sw, and the
#: exact constraint (eps = 0) makes warm starts erratic. Near one switch phase the other factor
#: is of order 1, so at a collocation point 1/128 of the step away the foot may creep the wrong
#: way by about 1e-4 m/s (a fraction of a mm over the step), far below the swing check's 1 cm.
SWING_RELAXATION = 1e-6
#: Scale (m) of the elastic deviation in the elastic objective ``eps / ELASTIC_SCALE``.
ELASTIC_SCALE = 0.01
#: Range (phases) of a free ``s_0``: wide enough to cross the wrap of ``[0, 1)`` in a warm start.
PHASE_RANGE = (-1.0, 2.0)
#: Mismatch (m, m per unit phase) below which a PS counts as periodic.
PERIODIC_TOL = 1e-9


def reachable_step_length(cfg: BipedConfig) -> float:
    """Longest step (m) the legs of the config ``cfg`` reach: ``2 r sin(q_max - |gamma|)``."""
    b = cfg.bounds.q
    return max_step_length(cfg.r, min(abs(b[0]), abs(b[1])), cfg.gamma)


def check_step_lengths(cfg: BipedConfig, tls) -> None:
    """Refuse step lengths ``tls`` (m) beyond the reach of the legs of ``cfg`` (InputError naming ``--tl``
    with the reachable range)."""
    reach = reachable_step_length(cfg)
    for TL in tls:
        if not (np.isfinite(TL) and 0.0 < TL <= reach):
            raise InputError(f"TL = {TL:g} m is beyond reach: legs of r = {cfg.r:g} m within |q| <= "
                             f"{np.degrees(min(abs(cfg.bounds.q[0]), abs(cfg.bounds.q[1]))):g} deg on a "
                             f"{cfg.slope_deg:g} deg slope reach 0 < TL <= {reach:.4g} m", field="--tl")


@dataclass(frozen=True)
class Timing:
    """How the ball's path is timed against the step (docs/model.md, timing).

    ``step_time``: "cycle" (``t_f = T_c / K``, the ball's own clock), "free" (within the
    config's bounds: the paper's re-timed variant) or a step time (s). ``phase``: "free"
    (``s_0`` a decision variable) or ``s_0`` in [0, 1). ``steps_per_cycle``: ``K``, 1 or 2.
    """

    step_time: str | float = "cycle"
    phase: str | float = "free"
    steps_per_cycle: int = 1

    @property
    def phase_free(self) -> bool:
        return isinstance(self.phase, str)

    @property
    def K(self) -> int:
        return int(self.steps_per_cycle)


@dataclass(frozen=True)
class Extra:
    """A decision parameter of the problem (not of a collocation point): name, bounds, guess."""

    name: str
    lo: float
    hi: float
    guess: float
    unit: str


@dataclass(frozen=True)
class GaitProblem:
    """The periodic gait problem (the paper's eq. 5 and docs/model.md, pelvis models and timing) for one PS; TL is a parameter.

    Parameters
    ----------
    cfg : biped config (Table II, mu, slope, mount_offset, impact, pelvis, bounds, margins).
    ps : pelvis path PS(s) (m); None holds the mass at the mount offset (the compass walker
        without a tray: implies a free step time, no phase).
    pelvis : "level" | "bisecting" | "torso"; None takes the config's.
    objective : "auto" (default: "effort" when t_f is fixed, "fastest" when free), "fastest"
        (``t_f`` (s) plus the regulariser), "effort" (``int sum u_i^2 dt`` over the hip
        torque(s) and the rail force, N^2 m^2 s and N^2 s, plus the small input-rate term),
        "regularised" (``w int sum (u_i / u_i,max)^2 dt`` over the free inputs plus the
        rate term) or "feasibility" (the paper's constant objective).
    ps_tolerance : m; 0 prescribes d_t exactly.
    timing : :class:`Timing` (step time, phase, steps per cycle).
    mount : "config" (the config's mount_offset) or "free" (within the rail's range).
    valid_strikes : constrain the heel strike to be physically valid (False: eq. 5 as printed).
    single_swing : one forward swing per step (module docstring); False drops it.
    impact : "locked_rail" | "free_rail"; None takes ``cfg.impact``.
    elastic : minimise the deviation ``eps`` (m) of d_t from the path instead (the answer for a
        step length that has no gait).
    """

    cfg: BipedConfig
    ps: PelvisPath | None
    pelvis: str | None = None
    objective: Objective = "auto"
    ps_tolerance: float = 0.0
    timing: Timing = Timing()
    mount: str = "config"
    valid_strikes: bool = True
    single_swing: bool = True
    impact: str | None = None
    elastic: bool = False
    model: WalkerModel | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        self.check_options()
        if self.model is None:
            object.__setattr__(self, "model", model_from_config(self.cfg, self.pelvis_model))
        self.check_ps()

    # ------------------------------------------------------------------ options
    def check_options(self) -> None:
        """Refuse options the config or the geometry rule out (InputError naming the option)."""
        if self.objective not in OBJECTIVES:
            raise InputError(f"unknown objective {self.objective!r}; expected one of {', '.join(OBJECTIVES)}",
                             field="--objective")
        if self.pelvis is not None and self.pelvis not in PELVIS_MODELS:
            raise InputError(f"unknown pelvis model {self.pelvis!r}; expected one of {', '.join(PELVIS_MODELS)}",
                             field="--pelvis")
        if self.pelvis_model == "torso" and self.cfg.pelvis.torso is None:
            raise InputError("the torso pelvis model needs a pelvis.torso block (mass, length, inertia) in the "
                             "biped config", field="pelvis.torso")
        if self.impact is not None and self.impact not in IMPACTS:
            raise InputError(f"expected one of {', '.join(IMPACTS)}", field="--impact")
        if not (np.isfinite(self.ps_tolerance) and self.ps_tolerance >= 0.0):
            raise InputError("must be >= 0 m", field="--ps-tolerance")
        lo, hi = self.cfg.bounds.d_t
        if self.ps_tolerance > hi - lo:
            raise InputError(f"{self.ps_tolerance} m is more than the rail's whole range {hi - lo:g} m "
                             f"(d_t in [{lo}, {hi}] m)", field="--ps-tolerance")
        if self.mount not in ("config", "free"):
            raise InputError("expected config or free", field="--mount")
        t = self.timing
        if t.K not in (1, 2):
            raise InputError("a round trip of the ball spans 1 or 2 steps", field="--steps-per-cycle")
        if not t.phase_free:
            if t.phase != t.phase or not 0.0 <= float(t.phase) < 1.0:
                raise InputError(f"{t.phase} is outside [0, 1)", field="--phase")
        elif t.phase != "free":
            raise InputError(f"expected free or a value in [0, 1), got {t.phase!r}", field="--phase")
        if isinstance(t.step_time, str) and t.step_time not in STEP_TIMES:
            raise InputError(f"expected cycle, free or seconds, got {t.step_time!r}", field="--step-time")
        if self.ps is None:
            if t.step_time == "cycle":
                raise InputError("--ps none has no ball and no cycle: use --step-time free or seconds",
                                 field="--step-time")
            if t.K != 1:
                raise InputError("--ps none has no ball cycle to span", field="--steps-per-cycle")
        fixed = self.fixed_step_time
        if fixed is not None:
            lo_t, hi_t = self.cfg.step_time
            if not (fixed == fixed and lo_t <= fixed <= hi_t):
                what = (f"the cycle's step time T_c / K = {fixed:.4g} s" if t.step_time == "cycle"
                        else f"{fixed:g} s")
                raise InputError(f"{what} is outside the config's step_time bounds [{lo_t}, {hi_t}] s",
                                 field="--step-time")

    def check_step_length(self, TL: float) -> None:
        """Refuse a step length ``TL`` (m) beyond the legs' reach (InputError with the reachable range)."""
        check_step_lengths(self.cfg, [TL])

    @property
    def pelvis_model(self) -> str:
        return self.pelvis or self.cfg.pelvis.model

    @property
    def impact_variant(self) -> str:
        return self.impact or self.cfg.impact

    @property
    def K(self) -> int:
        """Steps per round trip of the ball."""
        return self.timing.K

    @property
    def cycle_duration(self) -> float:
        """T_c (s), NaN without a ball."""
        return float("nan") if self.ps is None else float(self.ps.cycle_duration)

    @property
    def fixed_step_time(self) -> float | None:
        """The fixed t_f (s), or None when it is free."""
        st = self.timing.step_time
        if st == "free":
            return None
        if st == "cycle":
            return self.cycle_duration / self.K
        return float(st)

    @property
    def objective_name(self) -> str:
        """The objective solved ("auto" resolved; "deviation" for the elastic problem)."""
        if self.elastic:
            return "deviation"
        if self.objective == "auto":
            return "fastest" if self.fixed_step_time is None else "effort"
        return self.objective

    @property
    def exact(self) -> bool:
        """True when d_t is prescribed exactly (no tolerance, not elastic)."""
        return self.ps_tolerance == 0.0 and not self.elastic

    @property
    def wraps(self) -> bool:
        """True when the path's phase runs past 1 within a cycle (PS evaluated modulo 1)."""
        t = self.timing
        return self.ps is not None and (t.phase_free or float(t.phase) != 0.0)

    def check_ps(self) -> None:
        """Refuse a PS that no periodic gait can follow (InputError naming the mismatch)."""
        if self.ps is None:
            return
        src = self.ps.source
        dpos, dvel = self.ps.mismatch()
        periodic = abs(dpos) <= PERIODIC_TOL and abs(dvel) <= PERIODIC_TOL
        if self.wraps and not periodic:
            what = "a free phase" if self.timing.phase_free else f"a phase of {float(self.timing.phase):g}"
            raise InputError(f"{what} needs a periodic PS: the path runs past its end within the cycle "
                             f"(PS(1) - PS(0) = {dpos:.3g} m, PS'(1) - PS'(0) = {dvel:.3g} m); refit with "
                             f"the periodic form, or give --phase 0", file=src, field="coefficients")
        tol = self.ps_tolerance
        need_vel = self.impact_variant == "locked_rail"
        # a bounded deviation e(s) = -dpos (s - 1/2) - dvel/2 (s - 1/2)^2 + const closes both gaps
        suggest = abs(dpos) / 2 + (abs(dvel) / 16 if need_vel else 0.0)
        if abs(dpos) > PERIODIC_TOL and tol < abs(dpos) / 2 and not self.elastic:
            raise InputError(
                f"PS is not periodic: PS(1) - PS(0) = {dpos:.3g} m, but d_t is continuous through the "
                f"strike; refit with the periodic form, or allow --ps-tolerance {1.05 * suggest:.3g} (m)",
                file=src, field="coefficients")
        if need_vel and abs(dvel) > PERIODIC_TOL and tol == 0.0 and not self.elastic:
            raise InputError(
                f"PS is not periodic in rate: PS'(1) - PS'(0) = {dvel:.3g} m per step, but the locked-rail "
                f"impact keeps d_t_dot; refit with the periodic form, use impact free_rail, or allow "
                f"--ps-tolerance {1.05 * max(suggest, 1e-4):.3g} (m)", file=src, field="coefficients")
        lo, hi = self.ps.range()
        dlo, dhi = self.cfg.bounds.d_t
        if self.mount == "free":
            if hi - lo > dhi - dlo + 2 * tol:
                raise InputError(f"PS spans {hi - lo:.3f} m, more than the rail's range {dhi - dlo:g} m",
                                 file=src, field="coefficients")
            return
        off = self.cfg.mount_offset
        if (off + lo < dlo - tol or off + hi > dhi + tol) and not self.elastic:
            raise InputError(
                f"mount_offset + PS spans [{off + lo:.3f}, {off + hi:.3f}] m, outside the d_t bounds "
                f"[{dlo}, {dhi}] m; change mount_offset or use --mount free", file=src, field="coefficients")

    # ------------------------------------------------------------------ sizes and bounds
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def legs(self) -> list[int]:
        """Indices of the coordinates other than d_t."""
        return self.model.geometry.legs

    @property
    def nx(self) -> int:
        return 2 * len(self.legs) if self.exact else 2 * self.nq

    @property
    def nu(self) -> int:
        """Inputs at each point: the hip torque(s) and the rail force u2 (which, with d_t prescribed,
        the rail's equation of motion fixes)."""
        return self.model.nu

    @property
    def n_controls(self) -> int:
        """The leading inputs that are controls (piecewise linear, regularised): the hip torque(s), and
        the rail force when d_t is a state; with d_t prescribed the rail force follows the motion."""
        return self.model.nu - 1 if self.exact else self.model.nu

    @property
    def state_names(self) -> list[str]:
        """Names of the full state's entries."""
        q = ["q_st", "q_sw"] + (["q_T"] if self.nq == 4 else []) + ["d_t"]
        return q + [f"{n}_dot" for n in q]

    @property
    def state_units(self) -> list[str]:
        q = ["rad"] * (self.nq - 1) + ["m"]
        return q + [f"{u}/s" for u in q]

    @property
    def input_names(self) -> list[str]:
        """Names of the inputs."""
        return (["u_st", "u_sw"] if self.nq == 4 else ["u1"]) + ["u2"]

    @property
    def input_units(self) -> list[str]:
        return ["N m"] * (self.model.nu - 1) + ["N"]

    def _full_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.cfg.bounds
        q_lo, q_hi = [b.q[0], b.q[0]], [b.q[1], b.q[1]]
        v_lo, v_hi = [b.qdot[0], b.qdot[0]], [b.qdot[1], b.qdot[1]]
        if self.nq == 4:
            t = self.cfg.pelvis.torso
            q_lo.append(t.angle[0])
            q_hi.append(t.angle[1])
            v_lo.append(b.qdot[0])
            v_hi.append(b.qdot[1])
        return (np.array(q_lo + [b.d_t[0]] + v_lo + [b.d_t_dot[0]]),
                np.array(q_hi + [b.d_t[1]] + v_hi + [b.d_t_dot[1]]))

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the transcription state."""
        lo, hi = self._full_bounds()
        return self.reduce_state(lo), self.reduce_state(hi)

    def _input_bounds_full(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.cfg.bounds
        if self.nq == 4:
            tb = self.cfg.pelvis.torso.torque_bounds
            return np.array([tb[0], tb[0], b.u2[0]]), np.array([tb[1], tb[1], b.u2[1]])
        return np.array([b.u1[0], b.u2[0]]), np.array([b.u1[1], b.u2[1]])

    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the transcription's inputs (N m; N)."""
        lo, hi = self._input_bounds_full()
        return lo[: self.nu], hi[: self.nu]

    def input_scale(self) -> np.ndarray:
        """Largest magnitude of each control allowed by the bounds (N m; N), to normalise them."""
        lo, hi = self.control_bounds()
        return np.maximum(np.abs(lo), np.abs(hi))[: self.n_controls]

    def t_f_bounds(self) -> tuple[float, float]:
        fixed = self.fixed_step_time
        if fixed is not None:
            return fixed, fixed
        return tuple(self.cfg.step_time)

    def reduce_state(self, xf: np.ndarray) -> np.ndarray:
        """Transcription state from a full state ``xf`` (drops d_t, d_t_dot when they are prescribed)."""
        xf = np.asarray(xf, float)
        if not self.exact:
            return xf
        idx = self.legs + [self.nq + i for i in self.legs]
        return xf[..., idx]

    # ------------------------------------------------------------------ extras
    @cached_property
    def extras(self) -> list[Extra]:
        """The problem's own decision parameters, in the order of the decision vector's tail."""
        out = []
        if self.ps is not None and self.timing.phase_free:
            out.append(Extra("s_0", PHASE_RANGE[0], PHASE_RANGE[1], 0.0, "1"))
        if self.mount == "free":
            dlo, dhi = self.cfg.bounds.d_t
            plo, phi = self.ps.range() if self.ps is not None else (0.0, 0.0)
            lo, hi = dlo - plo, dhi - phi
            out.append(Extra("offset", lo, hi, float(np.clip(self.cfg.mount_offset, lo, hi)), "m"))
        if self.elastic:
            dlo, dhi = self.cfg.bounds.d_t
            out.append(Extra("eps", 0.0, dhi - dlo, 0.05, "m"))
        if self.single_swing:
            for k in range(self.K):
                out += [Extra(f"s_a{k}", 0.0, 1.0, 0.0, "1"), Extra(f"s_r{k}", 0.0, 1.0, 1.0, "1")]
        return out

    def extra_index(self, name: str) -> int | None:
        """Position of the extra ``name`` in ``e`` (None if the problem has no such extra)."""
        for i, ex in enumerate(self.extras):
            if ex.name == name:
                return i
        return None

    def _extra(self, e, name: str, default):
        i = self.extra_index(name)
        return default if i is None else e[i]

    def phase_offset(self, e):
        """``s_0``: the ball's phase at the first strike (from the extras ``e`` when free, else the fixed value)."""
        fixed = 0.0 if self.timing.phase_free else float(self.timing.phase)
        return self._extra(e, "s_0", fixed)

    def mount_offset(self, e):
        """The mount offset (m): the config's, or the free one in the extras ``e``."""
        return self._extra(e, "offset", self.cfg.mount_offset)

    def sigma(self, s, k, e):
        """The path's phase at step phase ``s`` of step ``k``: ``s_0 + (k + s) / K`` (``s_0`` from ``e``)."""
        return self.phase_offset(e) + (k + s) / self.K

    def d_des(self, sigma, e, order: int = 0):
        """``d^order d_t_des / dsigma^order`` (m per unit phase^order) at the path's phase ``sigma``
        (the mount offset from the extras ``e``)."""
        base = self.mount_offset(e) if order == 0 else 0.0
        if self.ps is None:
            return base + 0.0 * sigma
        if self.wraps:          # the smooth periodic path through PS (no step in its second derivative)
            return base + self.ps.periodic(sigma, order)
        return base + self.ps(sigma, order)

    # ------------------------------------------------------------------ functions
    @property
    def na(self) -> int:
        """Acceleration variables per collocation point: of the coordinates that are states."""
        return self.nx // 2

    @property
    def n_residual(self) -> int:
        """Rows of the implicit dynamics at a point: every coordinate's equation of motion."""
        return self.nq

    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """Phase functions of ``(x, u, a, s, t_f, e, k)``, with ``a`` the states' accelerations.

        The transcription imposes the dynamics implicitly: ``a`` is a decision variable and
        ``dynamics`` = 0 its equation of motion (``M qdd + C qd + G - B u`` on the state's
        coordinates), far cheaper to differentiate twice than the explicit ``M^-1`` form.

        * ``xdot``: dx/dt = ``[qd, a]``; * ``dynamics``: the residual;
        * ``full``: ``(x_full, u_full, grf, support_moment, d_des, qdd)``: the full state, the
          inputs,
          ``(F_T, F_N)`` (N), the level rail's support moment (N m), the path's d_t (m) and all
          accelerations; * ``path``: path-constraint vector g(.) with bounds from
          :meth:`path_bounds`; * ``running``: objective integrand per unit time;
        * ``foot``: the swing foot ``[x_sw, v_sw, h_sw]``, its position and velocity along
          the ground relative to the stance foot (m, m/s) and its height above it (m).

        And of ``(x, u, s, t_f, e, k)``, the explicit dynamics (for accuracy checks,
        interpolation and guesses): ``f`` dx/dt.
        """
        mdl, nq = self.model, self.nq
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", self.nu)
        acc = ca.SX.sym("a", self.na)
        s, tf, k = ca.SX.sym("s"), ca.SX.sym("t_f"), ca.SX.sym("k")
        e = ca.SX.sym("e", len(self.extras))
        sig = self.sigma(s, k, e)
        rate = 1.0 / (self.K * tf)
        dd = self.d_des(sig, e)
        mu = self.cfg.mu
        B = ca.DM(mdl.B)
        if self.exact:
            d = ca.vertcat(dd, self.d_des(sig, e, 1) * rate, self.d_des(sig, e, 2) * rate ** 2)
            xf = self.full_state(x, d)
            qdd = ca.vertcat(acc, d[2])
            # every coordinate's equation: the legs' give their accelerations, the rail's the force u2
            residual = mdl.inverse_dynamics(xf[:nq], xf[nq:], qdd) - ca.mtimes(B, u)
            uf = u
            f_explicit = mdl.rail(x, u[: self.nu - 1], d)[0]
            path = [d[1]]
        else:
            xf, uf, qdd = x, u, acc
            residual = mdl.inverse_dynamics(x[:nq], x[nq:], acc) - ca.mtimes(B, u)
            f_explicit = mdl.xdot(x, u)
            dev = x[mdl.rail_index] - dd
            if self.elastic:
                eps = e[self.extra_index("eps")]
                path = [dev - eps, dev + eps]
            else:
                path = [dev]
        grf = mdl.grf_qdd(xf[:nq], xf[nq:], qdd)
        path = ground_rows(grf, mu) + path
        foot = mdl.swing_foot(xf[:nq])
        vfoot = mdl.swing_foot_velocity(xf)
        foot_out = ca.vertcat(ca.dot(foot, ca.DM(mdl.tangent)), vfoot[0], ca.dot(foot, ca.DM(mdl.normal)))
        if self.single_swing:
            s_a, s_r = self.swing_phases_expr(e, k)
            path.append(vfoot[0] * (s - s_a) * (s_r - s))
        support = mdl.support_moment(xf[:nq], xf[nq:], qdd)
        xdot = ca.vertcat(x[self.na:], acc)
        args, names = [x, u, acc, s, tf, e, k], ["x", "u", "a", "s", "t_f", "e", "k"]
        eargs, enames = [x, u, s, tf, e, k], ["x", "u", "s", "t_f", "e", "k"]
        return {
            "xdot": ca.Function("xdot", args, [xdot], names, ["xdot"]),
            "dynamics": ca.Function("dynamics", args, [residual], names, ["residual"]),
            "foot": ca.Function("foot", args, [foot_out], names, ["p_v_h"]),
            "full": ca.Function("full", args, [xf, uf, grf, support, dd, qdd], names,
                                ["x_full", "u_full", "grf", "support_moment", "d_des", "qdd"]),
            "path": ca.Function("path", args, [ca.vertcat(*path)], names, ["g"]),
            "running": ca.Function("running", args, [self._running(u, uf)], names, ["L"]),
            "f": ca.Function("f", eargs, [f_explicit], enames, ["xdot"]),
        }

    def swing_phases_expr(self, e, k):
        """``(s_a, s_r)`` of step ``k`` (a number or the symbol of the step index) from the extras ``e``."""
        K = self.K
        ia, ir = self.extra_index("s_a0"), self.extra_index("s_r0")
        if K == 1:
            return e[ia], e[ir]
        # k is 0 or 1: pick the pair by the step index (an exact blend of the two)
        s_a = (1 - k) * e[ia] + k * e[self.extra_index("s_a1")]
        s_r = (1 - k) * e[ir] + k * e[self.extra_index("s_r1")]
        return s_a, s_r

    def full_state(self, x, d):
        """Full state ``[q, qd]`` from the exact formulation's state ``x`` and ``d = [d_t, d_t_dot, ...]``."""
        nl = len(self.legs)
        q = ca.vertcat(x[:nl], d[0])
        qd = ca.vertcat(x[nl:], d[1])
        return ca.vertcat(q, qd)

    def _running(self, u, uf):
        name = self.objective_name
        c = u[: self.n_controls] / self.input_scale()
        if name in ("regularised", "fastest"):
            return REGULARISER_WEIGHT * ca.sumsqr(c)
        if name == "effort":
            return ca.sumsqr(uf)
        if name == "deviation":
            return 1e-2 * REGULARISER_WEIGHT * ca.sumsqr(c)
        return ca.SX(0)

    @property
    def rate_weight(self) -> float:
        """Weight (s^2) of the input-rate regulariser: :data:`RATE_WEIGHT` except for "feasibility"."""
        return 0.0 if self.objective_name == "feasibility" else RATE_WEIGHT

    def extra_cost(self, t_f, e):
        """Cost of the step time ``t_f`` and the extras ``e``: ``t_f`` (s) for "fastest",
        ``eps / ELASTIC_SCALE`` elastic."""
        if self.objective_name == "fastest":
            return t_f
        if self.elastic:
            return e[self.extra_index("eps")] / ELASTIC_SCALE
        return 0.0 * t_f

    def path_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the ``path`` vector: F_N >= min, friction cone, d_t_dot (exact) or the PS band,
        then the single-swing product."""
        b = self.cfg.bounds
        lo, hi = ground_bounds(self.cfg.min_normal_force)
        if self.exact:
            lo += [b.d_t_dot[0]]
            hi += [b.d_t_dot[1]]
        elif self.elastic:
            lo += [-np.inf, 0.0]
            hi += [0.0, np.inf]
        else:
            lo += [-self.ps_tolerance]
            hi += [self.ps_tolerance]
        if self.single_swing:
            lo.append(-SWING_RELAXATION)
            hi.append(np.inf)
        return np.array(lo, float), np.array(hi, float)

    @property
    def path_names(self) -> list[str]:
        """What each row of the path vector is, for naming active constraints."""
        names = list(GROUND_NAMES)
        if self.exact:
            names += ["rail speed d_t_dot bound"]
        elif self.elastic:
            names += ["path deviation (upper)", "path deviation (lower)"]
        else:
            names += ["path tolerance band"]
        if self.single_swing:
            names.append("single swing")
        return names

    # ------------------------------------------------------------------ boundary
    @cached_property
    def boundary(self) -> ca.Function:
        """``(x0_next, x_f, t_f, TL, e, k) -> (g_boundary, strike)``, both per step ``k``.

        ``g_boundary`` (= 0): step length and ground contact at the end of step k, and the
        next step's start ``x0_next = Delta(x_f)`` through the impact map. ``strike``:
        ``[descent speed, I_N, mu I_N - I_T, mu I_N + I_T, lift-off speed]`` of its heel strike,
        bounded below by :meth:`strike_bounds`.
        """
        mdl, nq = self.model, self.nq
        x0 = ca.SX.sym("x0", self.nx)
        xf = ca.SX.sym("xf", self.nx)
        tf, TL, k = ca.SX.sym("t_f"), ca.SX.sym("TL"), ca.SX.sym("k")
        e = ca.SX.sym("e", len(self.extras))
        rate = 1.0 / (self.K * tf)
        sig_end = self.sigma(1.0, k, e)
        if self.exact:
            d_end = ca.vertcat(self.d_des(sig_end, e), self.d_des(sig_end, e, 1) * rate)
            x_full = self.full_state(xf, d_end)
        else:
            x_full = xf
        x_plus, impulse, v_sw, v_trail = mdl.impact(self.impact_variant)(x_full)
        foot = mdl.swing_foot(x_full[:nq])
        g = [ca.dot(foot, ca.DM(mdl.tangent)) - TL, ca.dot(foot, ca.DM(mdl.normal))]
        if self.exact:
            idx = self.legs + [nq + i for i in self.legs]
            g.append(x0 - ca.vertcat(*[x_plus[i] for i in idx]))
            if self.impact_variant == "free_rail":
                # the path's rate at the next step's start: the phase goes on within the cycle; after
                # its last step the cycle starts again at s_0 (the same phase modulo 1 only where
                # the path wraps)
                sig_next = ca.if_else(k == self.K - 1, self.sigma(0.0, 0, e), sig_end)
                g.append(self.d_des(sig_next, e, 1) * rate - x_plus[nq + mdl.rail_index])
        else:
            g.append(x0 - x_plus)
        strike = strike_rows(v_sw, impulse, v_trail, self.cfg.mu)
        return ca.Function("boundary", [x0, xf, tf, TL, e, k], [ca.vertcat(*g), strike],
                           ["x0", "xf", "t_f", "TL", "e", "k"], ["g", "strike"])

    def strike_bounds(self) -> np.ndarray:
        """Lower bounds of the ``strike`` vector (upper bounds are +inf)."""
        return strike_bounds(self.cfg.strike)

    STRIKE_NAMES = STRIKE_NAMES

    def extra_constraints(self, e) -> tuple[list, list, list, list]:
        """Constraints on the extras ``e`` alone: ``(exprs, lo, hi, names)`` (``s_a <= s_r`` per step)."""
        if not self.single_swing:
            return [], [], [], []
        exprs = [e[self.extra_index(f"s_r{k}")] - e[self.extra_index(f"s_a{k}")] for k in range(self.K)]
        return exprs, [0.0] * self.K, [np.inf] * self.K, ["swing phases s_a <= s_r"] * self.K

    # ------------------------------------------------------------------ guess
    def initial_guess(self, TL: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """Start and end states of a cold start's straight line (full states) and a step time (s).

        With ``TL`` (m): the mirrored posture ``q_st = gamma -+ alpha``, ``q_sw = gamma +- alpha``
        with ``2 r sin(alpha) = TL``, the legs swapping at constant rates over the step, the
        mass at the mount offset and a torso upright. Without: the paper's ``x(0), x(t_f)``
        (a torso upright and still). ``t_f`` is the fixed step time, else the config's, else
        the stance leg's travel over its mean rate, clipped to the step-time bounds.
        """
        g = self.cfg.initial_guess
        x0, xf = np.array(g.x0, float), np.array(g.xf, float)
        fixed = self.fixed_step_time
        if fixed is not None:
            tf = fixed
        elif g.t_f is not None:
            tf = g.t_f
        else:
            tf = (xf[0] - x0[0]) / (0.5 * (x0[3] + xf[3]))
        lo, hi = self.t_f_bounds()
        tf = float(np.clip(tf, lo, hi))
        if TL is not None:
            alpha = float(np.arcsin(np.clip(TL / (2 * self.cfg.r), 0.0, 1.0)))
            gam = self.cfg.gamma
            q0 = np.array([gam - alpha, gam + alpha])
            q1 = np.array([gam + alpha, gam - alpha])
            d = self.cfg.mount_offset
            x0 = np.r_[q0, d, (q1 - q0) / tf, 0.0]
            xf = np.r_[q1, d, (q1 - q0) / tf, 0.0]
        if self.nq == 4:
            x0, xf = (np.insert(np.insert(v, 5, 0.0), 2, 0.0) for v in (x0, xf))
        if self.ps is None:             # the mass held at the mount offset
            x0[self.model.rail_index] = xf[self.model.rail_index] = self.cfg.mount_offset
            x0[self.nq + self.model.rail_index] = xf[self.nq + self.model.rail_index] = 0.0
        return x0, xf, tf

    def time_scale(self, t_f: float) -> float:
        """How much faster than the ball's own clock the path is played: ``T_c / (K t_f)``."""
        return self.cycle_duration / (self.K * t_f)
