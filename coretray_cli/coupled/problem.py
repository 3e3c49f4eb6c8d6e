"""The coupled gait problem: a periodic step of the walker with the ball rolling in its tray.

What is solved, apart from how: a problem object of the gait layer's protocol
(:class:`~coretray_cli.gait.problem.GaitProblem` is the other one), so the
Hermite–Simpson transcription, the solver, the mesh refinement and the sweep of
:mod:`coretray_cli.gait` solve it unchanged. The state is the coupled walker's
``x = [q, qd]`` with ``q = [walker q, theta, phi]`` (:mod:`coretray_cli.coupled.model`);
the inputs the hip torque(s) and the tilt motor's torque ``tau`` at the tray (with
``hip_torque="none"`` the tilt torque alone: passive legs, the tray the only actuator).

Constraints, besides the implicit dynamics:

* the stance foot's ground force ``F_N >= min`` inside the friction cone;
* step length and the swing foot on the ground at ``t_f``; periodicity through the strike
  ``x(0) = Delta(x(t_f))`` for the walker and the tray (theta, phi and their rates); the
  physically valid strike and the single forward swing of the walker's problem;
* the ball inside the tray's ends and the tilt within :data:`TILT_LIMITS_DEG`; the tilt
  motor's peak torque, its no-load speed (a bound on phidot), its supply voltage
  ``|R i + k_t N phidot| <= k_t omega_0`` at every point, and the RMS of ``tau`` over the step
  within the rated torque (a constraint on the step's mean of ``tau^2``;
  :mod:`coretray_cli.coupled.motor`).

Free tray geometry (``free``, for ``coretray design``): the path radius ``R``, the cosine
coefficients of ``alpha(theta)`` and the mount offset become decision parameters
(extras) within :class:`DesignBounds`; ``alpha`` is then held within its bounds and the
inner rail's radius ``R - R_B sin(alpha)`` above :data:`MIN_RAIL_RADIUS` on a grid of
theta over the tray's range.

Objectives (:data:`OBJECTIVES`): ``effort`` the hip's effort ``int sum u_hip^2 dt`` plus a
small tilt-motor term ``w_tau int tau^2 dt`` (N^2 m^2 s); ``electrical`` the tilt motor's
drawn electrical energy ``int max(P, 0) dt`` (J, by a slack input ``P+ >= P, P+ >= 0``)
plus the same small hip term; ``fastest`` ``t_f`` (s) plus a small regulariser;
``auto`` is ``effort`` with a fixed step time and ``fastest`` with a free one (as
solve-gait's).

Elastic answers (``elastic``): ``"motor"`` minimises ``eps``, the factor on the tilt
motor's peak and rated torque for which a gait exists (``tau_motor_factor_needed``;
above 1: a motor that much stronger); ``"hip"`` minimises ``eps``, the bound on the hip
torque(s) (N m: ``hip_torque_needed``, the elastic answer of passive legs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from coretray_cli.config.biped import BipedConfig
from coretray_cli.config.tray import TrayConfig
from coretray_cli.coupled.model import CoupledModel, TrayDesign, params_from_configs
from coretray_cli.coupled.motor import Motor
from coretray_cli.errors import InputError
from coretray_cli.gait.model import PELVIS_MODELS
from coretray_cli.gait.contact import GROUND_NAMES, STRIKE_NAMES, ground_bounds, ground_rows, strike_bounds, strike_rows
from coretray_cli.gait.problem import (RATE_WEIGHT, REGULARISER_WEIGHT, SWING_RELAXATION, Extra, check_step_lengths)

OBJECTIVES = ("auto", "effort", "electrical", "fastest", "regularised", "feasibility")
HIP_TORQUES = ("bounded", "none")
ELASTIC = (None, "motor", "hip")
FREE_PARAMETERS = ("R", "alpha", "mount")
#: Weight (1) of the tilt torque's square in the effort objective, against the hip's.
TILT_WEIGHT = 1e-2
#: Weight (W per N^2 m^2) of the hip effort in the electrical objective (a small regulariser).
HIP_WEIGHT_ELECTRICAL = 1e-3
#: Default tilt range (deg): the tray stays within 45 deg of level.
TILT_LIMITS_DEG = (-45.0, 45.0)
#: Bound on the ball's rate along the tray (rad/s): loose, the tray's ends bind first.
THETA_RATE_MAX = 20.0
#: Smallest radius of the inner rail, ``R - R_B sin(alpha)`` (m), of a designed tray.
MIN_RAIL_RADIUS = 0.005
#: Theta samples over the tray's range on which a free alpha is held within its bounds. Between
#: samples d apart alpha can bulge past a bound by up to max|alpha''| d^2 / 8: measured 1 deg with
#: 17 samples over +-80 deg, 0.04 deg with 65; 257 (0.6 deg apart) leave a few thousandths of a deg.
ALPHA_GRID = 257
#: Scale of the elastic variable in the elastic objective (1 for the motor factor; N m for the hip bound).
ELASTIC_SCALE = {"motor": 1.0, "hip": 1.0}


@dataclass(frozen=True)
class DesignBounds:
    """Bounds of a designed tray: ``R`` (m), ``alpha`` (rad, on the whole theta range),
    ``mount`` (m; None: the biped's d_t range), and ``alpha_terms`` cosine coefficients."""

    R: tuple[float, float] = (0.03, 0.3)
    alpha: tuple[float, float] = (math.radians(10.0), math.radians(60.0))
    mount: tuple[float, float] | None = None
    alpha_terms: int = 3


@dataclass(frozen=True)
class CoupledGaitProblem:
    """A periodic coupled step for a biped and a tray; the step length TL is a parameter.

    Parameters
    ----------
    cfg : biped config (legs, pelvis model, bounds, friction, strike margins, step-time bounds).
    tray : tray config with its ``motor`` block (the ball, the path, alpha, c, the motor).
    pelvis : "level" | "bisecting" | "torso"; None takes the biped's.
    objective : :data:`OBJECTIVES` (module docstring).
    step_time : "free" (within the biped's step-time bounds) or a step time (s).
    hip_torque : "bounded" (the biped's bounds) or "none" (passive legs).
    hip_bound : N m; overrides the bound on the hip torque(s) (the elastic answer's check).
    motor_factor : multiplies the motor's peak and rated torque (the elastic answer's check).
    impact : "locked_tilt" | "free_tilt".
    free : the tray parameters that are decision variables (:data:`FREE_PARAMETERS`).
    bounds : their bounds (:class:`DesignBounds`).
    design : the tray vector (fixed parameters, and the guess of free ones); None: the tray config's.
    elastic : None, "motor" or "hip" (module docstring).
    hip_effort_cap : N^2 m^2 s; bounds the hip's effort ``int sum u_hip^2 dt`` over the step (a design
        may then not trade hip effort for tilt effort beyond it).
    """

    cfg: BipedConfig
    tray: TrayConfig
    pelvis: str | None = None
    objective: str = "auto"
    step_time: str | float = "free"
    hip_torque: str = "bounded"
    hip_bound: float | None = None
    motor_factor: float = 1.0
    impact: str = "locked_tilt"
    valid_strikes: bool = True
    single_swing: bool = True
    free: frozenset = frozenset()
    bounds: DesignBounds = DesignBounds()
    design: TrayDesign | None = None
    elastic: str | None = None
    hip_effort_cap: float | None = None
    model: CoupledModel | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        self.check_options()
        terms = self.bounds.alpha_terms if "alpha" in self.free else None
        params, design = params_from_configs(self.cfg, self.tray, self.pelvis, alpha_terms=terms)
        if self.design is None:
            object.__setattr__(self, "design", design)
        elif len(self.design.alpha) != params.n_alpha:
            raise ValueError(f"the design has {len(self.design.alpha)} alpha terms, the model {params.n_alpha}")
        if self.model is None:
            object.__setattr__(self, "model", CoupledModel(params))
        self.check_design()

    # ------------------------------------------------------------------ options
    def check_options(self) -> None:
        """Refuse options the configs rule out (InputError naming the option or key)."""
        if self.objective not in OBJECTIVES:
            raise InputError(f"unknown objective {self.objective!r}; expected one of {', '.join(OBJECTIVES)}",
                             field="--objective")
        if self.hip_torque not in HIP_TORQUES:
            raise InputError(f"expected one of {', '.join(HIP_TORQUES)}", field="--hip-torque")
        if self.pelvis is not None and self.pelvis not in PELVIS_MODELS:
            raise InputError(f"unknown pelvis model {self.pelvis!r}; expected one of {', '.join(PELVIS_MODELS)}",
                             field="--pelvis")
        if self.elastic not in ELASTIC:
            raise ValueError(f"unknown elastic answer {self.elastic!r}")
        if self.elastic == "hip" and self.hip_torque != "bounded":
            raise ValueError("the hip-torque elastic answer needs the hip torque as an input")
        if self.tray.motor is None:
            raise InputError("the coupled walker needs the tilt motor: add a motor block (gear_ratio, rated_torque, "
                             "peak_torque, no_load_speed, torque_constant, winding_resistance, rotor_inertia)",
                             field="motor")
        bad = sorted(set(self.free) - set(FREE_PARAMETERS))
        if bad:
            raise InputError(f"unknown parameter {', '.join(bad)}; expected some of {', '.join(FREE_PARAMETERS)}",
                             field="--free")
        if self.pelvis_model == "torso" and self.cfg.pelvis.torso is None:
            raise InputError("the torso pelvis model needs a pelvis.torso block (mass, length, inertia) in the "
                             "biped config", field="pelvis.torso")
        if abs(self.cfg.gravity - self.tray.gravity) > 1e-9:
            raise InputError(f"the tray's gravity {self.tray.gravity:g} m/s^2 differs from the biped's "
                             f"{self.cfg.gravity:g} m/s^2", field="gravity")
        st = self.step_time
        if isinstance(st, str):
            if st != "free":
                raise InputError(f"expected free or seconds, got {st!r} (a tray has no cycle of its own)",
                                 field="--step-time")
        else:
            lo, hi = self.cfg.step_time
            if not (math.isfinite(st) and lo <= st <= hi):
                raise InputError(f"{st:g} s is outside the config's step_time bounds [{lo}, {hi}] s",
                                 field="--step-time")
        b = self.bounds
        for name, (lo, hi) in (("R", b.R), ("alpha", b.alpha)) + ((("mount", b.mount),) if b.mount else ()):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(f"bounds [{lo:g}, {hi:g}] must be finite and increasing", field=f"--{name}-bounds")
        if not (0.0 < b.R[0]):
            raise InputError("R must be > 0 m", field="--R-bounds")
        if not (-math.pi / 2 < b.alpha[0] and b.alpha[1] < math.pi / 2):
            raise InputError("alpha must lie within (-90, 90) deg", field="--alpha-bounds-deg")
        if not b.alpha_terms >= 1:
            raise InputError("at least one cosine term", field="--alpha-terms")
        if self.free:
            # the smallest inner rail radius any design within the bounds could have
            R_B = self.tray.ball.radius
            best_R = b.R[1] if "R" in self.free else self.tray.tray.R
            alpha_min = b.alpha[0] if "alpha" in self.free else None
            if alpha_min is not None and best_R - R_B * math.sin(max(alpha_min, 0.0)) < MIN_RAIL_RADIUS:
                raise InputError(
                    f"no tray within these bounds carries the template's ball: R <= {best_R:g} m and alpha >= "
                    f"{math.degrees(alpha_min):g} deg leave an inner rail of radius R - R_B sin(alpha) <= "
                    f"{best_R - R_B * math.sin(max(alpha_min, 0.0)):.4g} m for a ball of R_B = {R_B:g} m "
                    f"(needs > {MIN_RAIL_RADIUS:g} m)", field="--R-bounds")

    def check_design(self) -> None:
        """A fixed tray must carry its ball (inner rail radius) within the tray's theta range."""
        if self.free:
            return
        th = np.linspace(*self.tray.tray.theta_limits, 201)
        p = self.design.vector()
        alpha = np.array([float(self.model.alpha(t, p)) for t in th])
        inner = self.design.R - self.tray.ball.radius * np.sin(np.abs(alpha)).max()
        if inner <= 0.0:
            raise InputError(f"the inner rail's radius R - R_B sin(alpha) = {inner:.4g} m is not positive: the "
                             "ball does not fit this tray", field="tray.R")

    def check_step_length(self, TL: float) -> None:
        """Refuse a step length ``TL`` (m) beyond the legs' reach."""
        check_step_lengths(self.cfg, [TL])

    @property
    def pelvis_model(self) -> str:
        return self.pelvis or self.cfg.pelvis.model

    @property
    def impact_variant(self) -> str:
        return self.impact

    @property
    def motor(self) -> Motor:
        return self.model.p.motor

    @property
    def K(self) -> int:
        return 1

    @property
    def ps(self):
        return None

    @property
    def exact(self) -> bool:
        return False

    @property
    def fixed_step_time(self) -> float | None:
        return None if isinstance(self.step_time, str) else float(self.step_time)

    @property
    def cycle_duration(self) -> float:
        return float("nan")

    def time_scale(self, t_f: float) -> float:
        """The ball keeps its own clock on the walker: no time scale (NaN, whatever ``t_f``)."""
        return float("nan")

    @property
    def objective_name(self) -> str:
        if self.elastic == "motor":
            return "motor torque factor"
        if self.elastic == "hip":
            return "hip torque bound"
        if self.objective == "auto":
            return "fastest" if self.fixed_step_time is None else "effort"
        return self.objective

    # ------------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def legs(self) -> list[int]:
        return list(range(self.model.nw))

    @property
    def nx(self) -> int:
        return 2 * self.nq

    @property
    def na(self) -> int:
        return self.nq

    @property
    def n_hip(self) -> int:
        """Hip torques that are inputs (0 with passive legs)."""
        return 0 if self.hip_torque == "none" else self.model.nu - 1

    @property
    def slack(self) -> bool:
        """True when the inputs end with the electrical objective's slack ``P+`` (W)."""
        return self.objective_name == "electrical"

    @property
    def nu(self) -> int:
        return self.n_hip + 1 + int(self.slack)

    @property
    def n_controls(self) -> int:
        """Every input is a control (piecewise linear, regularised): hip torque(s), tau, the slack."""
        return self.nu

    @property
    def n_residual(self) -> int:
        """Rows of the implicit dynamics at a point: every coordinate's equation of motion."""
        return self.nq

    @property
    def q_names(self) -> list[str]:
        return ["q_st", "q_sw"] + (["q_T"] if self.model.nw == 3 else []) + ["theta", "phi"]

    @property
    def state_names(self) -> list[str]:
        return self.q_names + [f"{n}_dot" for n in self.q_names]

    @property
    def state_units(self) -> list[str]:
        return ["rad"] * self.nq + ["rad/s"] * self.nq

    @property
    def hip_names(self) -> list[str]:
        return ["u_st", "u_sw"] if self.model.nw == 3 else ["u1"]

    @property
    def input_names(self) -> list[str]:
        """Names of the problem's inputs (the full inputs are the hip torque(s) and ``tau``)."""
        names = (self.hip_names if self.n_hip else []) + ["tau"]
        return names + (["P_plus"] if self.slack else [])

    @property
    def input_units(self) -> list[str]:
        """Units of the full inputs: the hip torque(s) and ``tau`` (N m)."""
        return ["N m"] * self.model.nu

    def tilt_limits(self) -> tuple[float, float]:
        """The tilt's range (rad)."""
        return tuple(math.radians(v) for v in TILT_LIMITS_DEG)

    # ------------------------------------------------------------------ bounds
    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b, nw = self.cfg.bounds, self.model.nw
        lo, hi = [b.q[0], b.q[0]], [b.q[1], b.q[1]]
        if nw == 3:
            t = self.cfg.pelvis.torso.angle
            lo.append(t[0])
            hi.append(t[1])
        th, ph = self.tray.tray.theta_limits, self.tilt_limits()
        lo += [th[0], ph[0]]
        hi += [th[1], ph[1]]
        w = self.motor.max_tilt_rate
        lo += [b.qdot[0]] * nw + [-THETA_RATE_MAX, -w]
        hi += [b.qdot[1]] * nw + [THETA_RATE_MAX, w]
        return np.array(lo, float), np.array(hi, float)

    def hip_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the hip torque(s) (N m)."""
        if self.hip_bound is not None:
            return np.full(self.model.nu - 1, -self.hip_bound), np.full(self.model.nu - 1, self.hip_bound)
        if self.model.nw == 3:
            t = self.cfg.pelvis.torso.torque_bounds
            return np.array([t[0], t[0]]), np.array([t[1], t[1]])
        u1 = self.cfg.bounds.u1
        return np.array([u1[0]]), np.array([u1[1]])

    @property
    def peak_tilt_torque(self) -> float:
        """Bound on |tau| (N m at the tray): the motor's peak torque times ``motor_factor``."""
        return self.motor_factor * self.motor.peak_tray_torque

    @property
    def rated_tilt_torque(self) -> float:
        """Bound on the RMS of tau (N m): the rated torque times ``motor_factor``."""
        return self.motor_factor * self.motor.rated_tray_torque

    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        if self.n_hip:
            hl, hh = self.hip_limits()
            if self.elastic == "hip":
                hl, hh = np.full(hl.size, -np.inf), np.full(hh.size, np.inf)
            lo += list(hl)
            hi += list(hh)
        tp = np.inf if self.elastic == "motor" else self.peak_tilt_torque
        lo.append(-tp)
        hi.append(tp)
        if self.slack:
            lo.append(0.0)
            hi.append(np.inf)
        return np.array(lo, float), np.array(hi, float)

    def input_scale(self) -> np.ndarray:
        """Magnitudes that normalise the inputs (N m; W for the slack)."""
        scale = []
        if self.n_hip:
            hl, hh = self.hip_limits()
            scale += list(np.maximum(np.abs(hl), np.abs(hh)))
        scale.append(self.motor.peak_tray_torque)
        if self.slack:
            scale.append(10.0)
        return np.array(scale, float)

    def t_f_bounds(self) -> tuple[float, float]:
        fixed = self.fixed_step_time
        if fixed is not None:
            return fixed, fixed
        return tuple(self.cfg.step_time)

    def reduce_state(self, xf):
        return np.asarray(xf, float)

    # ------------------------------------------------------------------ extras and the tray vector
    def mount_bounds(self) -> tuple[float, float]:
        return tuple(self.bounds.mount) if self.bounds.mount is not None else tuple(self.cfg.bounds.d_t)

    @cached_property
    def extras(self) -> list[Extra]:
        """Free tray parameters, the elastic variable ``eps``, the single-swing phases."""
        d, b = self.design, self.bounds
        out = []
        if "R" in self.free:
            out.append(Extra("R", b.R[0], b.R[1], float(np.clip(d.R, *b.R)), "m"))
        if "mount" in self.free:
            lo, hi = self.mount_bounds()
            out.append(Extra("mount", lo, hi, float(np.clip(d.mount, lo, hi)), "m"))
        if "alpha" in self.free:
            for k, a in enumerate(d.alpha):
                lim = b.alpha[1] - b.alpha[0] if k else max(abs(b.alpha[0]), abs(b.alpha[1]))
                guess = float(np.clip(a, b.alpha[0], b.alpha[1])) if k == 0 else float(np.clip(a, -lim, lim))
                out.append(Extra(f"alpha_{k}", -lim if k else b.alpha[0], lim if k else b.alpha[1], guess, "rad"))
        if self.elastic == "motor":
            out.append(Extra("eps", 0.0, 100.0, 1.0, "1"))
        elif self.elastic == "hip":
            hl, hh = self.hip_limits()
            out.append(Extra("eps", 0.0, float(np.max(np.abs(np.r_[hl, hh]))), 1.0, "N m"))
        if self.single_swing:
            out += [Extra("s_a0", 0.0, 1.0, 0.0, "1"), Extra("s_r0", 0.0, 1.0, 1.0, "1")]
        return out

    def extra_index(self, name: str) -> int | None:
        for i, ex in enumerate(self.extras):
            if ex.name == name:
                return i
        return None

    def tray_vector(self, e):
        """``p = [R, mount, a_0, ...]`` from the extras ``e`` (free parameters) and the design (fixed ones)."""
        d = self.design
        iR, im = self.extra_index("R"), self.extra_index("mount")
        R = e[iR] if iR is not None else d.R
        mount = e[im] if im is not None else d.mount
        alpha = []
        for k, a in enumerate(d.alpha):
            i = self.extra_index(f"alpha_{k}")
            alpha.append(e[i] if i is not None else a)
        if isinstance(e, (ca.SX, ca.MX)):
            return ca.vertcat(R, mount, *alpha)
        return np.array([float(R), float(mount)] + [float(a) for a in alpha])

    def design_from(self, e) -> TrayDesign:
        """The tray design of an extras vector ``e`` (numbers)."""
        return TrayDesign.from_vector(self.tray_vector(np.asarray(e, float)))

    def phase_offset(self, e):
        return float("nan")

    def mount_offset(self, e):
        """The mount offset (m): the free one of the extras ``e`` or the design's."""
        i = self.extra_index("mount")
        return e[i] if i is not None else self.design.mount

    def swing_phases_expr(self, e, k):
        return e[self.extra_index("s_a0")], e[self.extra_index("s_r0")]

    # ------------------------------------------------------------------ functions
    def model_input(self, u):
        """The model's input ``[hip torque(s), tau]`` from the problem's inputs ``u``."""
        nh = self.model.nu - 1
        hip = u[: self.n_hip] if self.n_hip else ca.SX.zeros(nh)
        return ca.vertcat(hip, u[self.n_hip])

    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """Phase functions of ``(x, u, a, s, t_f, e, k)`` (and ``f`` of ``(x, u, s, t_f, e, k)``), as
        :attr:`coretray_cli.gait.problem.GaitProblem.functions`, plus ``mean``: the integrand of the
        step's mean constraints (:meth:`mean_bounds`): ``(tau / tau_rated)^2`` (1; less ``eps^2`` for
        the motor's elastic answer)."""
        mdl, nq = self.model, self.nq
        x, u, acc = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("a", self.na)
        s, tf, k = ca.SX.sym("s"), ca.SX.sym("t_f"), ca.SX.sym("k")
        e = ca.SX.sym("e", len(self.extras))
        p = self.tray_vector(e)
        um = self.model_input(u)
        q, qd = x[:nq], x[nq:]
        residual = mdl.residual(x, acc, um, p)
        grf = mdl.grf_qdd(q, qd, acc, p)
        tau, phid = um[-1], qd[mdl.phi_index]
        mu = self.cfg.mu
        path = ground_rows(grf, mu) + [self.motor.voltage(tau, phid) / self.motor.supply_voltage]
        eps = e[self.extra_index("eps")] if self.elastic else None
        if self.elastic == "motor":
            tp = self.motor.peak_tray_torque
            path += [tau / tp - eps, -tau / tp - eps]
        if self.elastic == "hip":
            for j in range(self.n_hip):
                path += [u[j] - eps, -u[j] - eps]
        if self.slack:
            path.append(u[self.n_hip + 1] - self.motor.electrical_power(tau, phid))
        foot = mdl.swing_foot(q)
        vfoot = mdl.swing_foot_velocity(x)
        foot_out = ca.vertcat(ca.dot(foot, ca.DM(mdl.tangent)), vfoot[0], ca.dot(foot, ca.DM(mdl.normal)))
        if self.single_swing:
            s_a, s_r = self.swing_phases_expr(e, k)
            path.append(vfoot[0] * (s - s_a) * (s_r - s))
        support = mdl.support_moment(q, qd, acc, p)
        along = self.mount_offset(e) + p[0] * ca.sin(q[mdl.theta_index])   # the ball along the pelvis (m)
        # the RMS tilt torque against the rated torque: mean((tau / tau_rated)^2) <= factor^2
        mean = [(tau / self.motor.rated_tray_torque) ** 2 - (eps ** 2 if self.elastic == "motor" else 0.0)]
        if self.hip_effort_cap is not None:
            mean.append(ca.sumsqr(um[:-1]) * tf)            # its mean over the phase is int u_hip^2 dt
        mean = ca.vertcat(*mean)
        args, names = [x, u, acc, s, tf, e, k], ["x", "u", "a", "s", "t_f", "e", "k"]
        eargs, enames = [x, u, s, tf, e, k], ["x", "u", "s", "t_f", "e", "k"]
        return {
            "xdot": ca.Function("xdot", args, [ca.vertcat(qd, acc)], names, ["xdot"]),
            "dynamics": ca.Function("dynamics", args, [residual], names, ["residual"]),
            "foot": ca.Function("foot", args, [foot_out], names, ["p_v_h"]),
            "full": ca.Function("full", args, [x, um, grf, support, along, acc], names,
                                ["x_full", "u_full", "grf", "support_moment", "d_des", "qdd"]),
            "path": ca.Function("path", args, [ca.vertcat(*path)], names, ["g"]),
            "running": ca.Function("running", args, [self._running(u, um)], names, ["L"]),
            "mean": ca.Function("mean", args, [mean], names, ["m"]),
            "f": ca.Function("f", eargs, [mdl.xdot(x, um, p)], enames, ["xdot"]),
        }

    def _running(self, u, um):
        name = self.objective_name
        hip, tau = um[:-1], um[-1]
        if name == "effort":
            return ca.sumsqr(hip) + TILT_WEIGHT * tau ** 2
        if name == "electrical":
            return u[self.n_hip + 1] + HIP_WEIGHT_ELECTRICAL * ca.sumsqr(hip)
        if name in ("fastest", "regularised"):
            return REGULARISER_WEIGHT * ca.sumsqr(u / ca.DM(self.input_scale()))
        if self.elastic:
            return 1e-2 * REGULARISER_WEIGHT * ca.sumsqr(u / ca.DM(self.input_scale()))
        return ca.SX(0)

    @property
    def rate_weight(self) -> float:
        """Weight (s^2) of the input-rate regulariser (as solve-gait's; 0 for "feasibility")."""
        return 0.0 if self.objective_name == "feasibility" else RATE_WEIGHT

    def extra_cost(self, t_f, e):
        """``t_f`` for "fastest"; ``eps`` of the extras ``e`` (scaled) for an elastic answer; else 0."""
        if self.elastic:
            return e[self.extra_index("eps")] / ELASTIC_SCALE[self.elastic]
        if self.objective_name == "fastest":
            return t_f
        return 0.0 * t_f

    def path_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the ``path`` vector: the ground contact, the motor's voltage within its supply,
        then the elastic, slack and single-swing rows."""
        lo, hi = ground_bounds(self.cfg.min_normal_force)
        lo, hi = lo + [-1.0], hi + [1.0]
        if self.elastic == "motor":
            lo += [-np.inf, -np.inf]
            hi += [0.0, 0.0]
        if self.elastic == "hip":
            lo += [-np.inf] * (2 * self.n_hip)
            hi += [0.0] * (2 * self.n_hip)
        if self.slack:
            lo.append(0.0)
            hi.append(np.inf)
        if self.single_swing:
            lo.append(-SWING_RELAXATION)
            hi.append(np.inf)
        return np.array(lo, float), np.array(hi, float)

    @property
    def path_names(self) -> list[str]:
        names = list(GROUND_NAMES) + ["tilt motor supply voltage"]
        if self.elastic == "motor":
            names += ["tilt torque <= eps peak", "-tilt torque <= eps peak"]
        if self.elastic == "hip":
            names += ["hip torque bound (upper)", "hip torque bound (lower)"] * self.n_hip
        if self.slack:
            names.append("electrical power slack")
        if self.single_swing:
            names.append("single swing")
        return names

    def mean_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the step's means of the ``mean`` integrand: RMS tilt torque <= factor x rated."""
        lo, hi = [-np.inf], [0.0 if self.elastic == "motor" else self.motor_factor ** 2]
        if self.hip_effort_cap is not None:
            lo.append(-np.inf)
            hi.append(self.hip_effort_cap)
        return np.array(lo), np.array(hi)

    @property
    def mean_names(self) -> tuple:
        return ("tilt torque RMS <= rated",) + (("hip effort <= cap",) if self.hip_effort_cap is not None else ())

    def with_limits(self, tr, *, motor_factor: float | None = None, hip_bound: float | None = None,
                    hip_effort_cap: float | None = None):
        """Transcription ``tr`` of this problem with the tilt motor's torque limits (peak and rated; not its
        supply voltage, which stays the nominal motor's) times ``motor_factor``,
        the hip torque(s) within ``+-hip_bound`` (N m) and the hip's effort within ``hip_effort_cap``
        (N^2 m^2 s; the problem must have been built with a cap): bounds only, no rebuild."""
        from dataclasses import replace

        lbx, ubx, lbg, ubg = tr.lbx.copy(), tr.ubx.copy(), tr.lbg.copy(), tr.ubg.copy()
        points = np.arange(tr.K * tr.n_points) * tr.n_var + self.nx
        if motor_factor is not None:
            tp = motor_factor * self.motor.peak_tray_torque
            lbx[points + self.n_hip], ubx[points + self.n_hip] = -tp, tp
            for b in tr.blocks:
                if b.name == "mean":
                    ubg[b.rows.start] = motor_factor ** 2
        if hip_bound is not None:
            for j in range(self.n_hip):
                lbx[points + j], ubx[points + j] = -hip_bound, hip_bound
        if hip_effort_cap is not None:
            if self.hip_effort_cap is None:
                raise ValueError("this problem has no hip-effort constraint to bound")
            for b in tr.blocks:
                if b.name == "mean":
                    ubg[b.rows.start + 1] = hip_effort_cap
        return replace(tr, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)

    def elastic_solver(self, method, refinement):
        """The elastic answer for step lengths without a gait (:mod:`coretray_cli.coupled.elastic`),
        transcribed by ``method`` and checked with ``refinement``."""
        from coretray_cli.coupled.elastic import CoupledElasticSolver
        return CoupledElasticSolver(self, method, refinement)


    # ------------------------------------------------------------------ boundary
    @cached_property
    def boundary(self) -> ca.Function:
        """``(x0_next, x_f, t_f, TL, e, k) -> (g_boundary, strike)`` as solve-gait's, through the coupled
        strike (the ball and the tray included)."""
        mdl, nq = self.model, self.nq
        x0, xf = ca.SX.sym("x0", self.nx), ca.SX.sym("xf", self.nx)
        tf, TL, k = ca.SX.sym("t_f"), ca.SX.sym("TL"), ca.SX.sym("k")
        e = ca.SX.sym("e", len(self.extras))
        p = self.tray_vector(e)
        x_plus, impulse, v_sw, v_trail, _ = mdl.impact(self.impact)(xf, p)
        foot = mdl.swing_foot(xf[:nq])
        g = ca.vertcat(ca.dot(foot, ca.DM(mdl.tangent)) - TL, ca.dot(foot, ca.DM(mdl.normal)), x0 - x_plus)
        strike = strike_rows(v_sw, impulse, v_trail, self.cfg.mu)
        return ca.Function("boundary", [x0, xf, tf, TL, e, k], [g, strike],
                           ["x0", "xf", "t_f", "TL", "e", "k"], ["g", "strike"])

    def strike_bounds(self) -> np.ndarray:
        """Lower bounds of the ``strike`` vector (upper bounds are +inf)."""
        return strike_bounds(self.cfg.strike)

    STRIKE_NAMES = STRIKE_NAMES

    def extra_constraints(self, e) -> tuple[list, list, list, list]:
        """Constraints on the extras ``e``: ``s_a <= s_r``; with a free tray, alpha within its bounds and the inner rail's radius
        ``R - R_B sin(alpha) >= MIN_RAIL_RADIUS`` on :data:`ALPHA_GRID` thetas of the tray's range."""
        exprs, lo, hi, names = [], [], [], []
        if self.single_swing:
            exprs.append(e[self.extra_index("s_r0")] - e[self.extra_index("s_a0")])
            lo.append(0.0)
            hi.append(np.inf)
            names.append("swing phases s_a <= s_r")
        if "alpha" in self.free or "R" in self.free:
            p = self.tray_vector(e)
            R_B = self.tray.ball.radius
            for th in np.linspace(*self.tray.tray.theta_limits, ALPHA_GRID):
                alpha = sum(p[2 + j] * np.cos(j * th) for j in range(len(self.design.alpha))) \
                    if self.design.alpha else float(self.model.p.alpha_fixed.numpy(np.array(th)))
                if "alpha" in self.free:
                    exprs.append(alpha)
                    lo.append(self.bounds.alpha[0])
                    hi.append(self.bounds.alpha[1])
                    names.append("alpha within its bounds")
                exprs.append(p[0] - R_B * ca.sin(alpha))
                lo.append(MIN_RAIL_RADIUS)
                hi.append(np.inf)
                names.append("inner rail radius R - R_B sin(alpha) >= min")
        return exprs, lo, hi, names

    # ------------------------------------------------------------------ guess
    def initial_guess(self, TL: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """A straight line's ends (full states) and a step time (s).

        The legs as solve-gait's guess (mirrored postures for ``TL``, else the paper's
        ``x(0), x(t_f)``), a torso upright; the ball at rest at 80 % of the way to the tray's
        lower end, in a level tray.
        """
        g = self.cfg.initial_guess
        x0, xf = np.array(g.x0, float), np.array(g.xf, float)
        fixed = self.fixed_step_time
        tf = fixed if fixed is not None else (g.t_f or (xf[0] - x0[0]) / (0.5 * (x0[3] + xf[3])))
        tf = float(np.clip(tf, *self.t_f_bounds()))
        q0, q1, v0, v1 = x0[:2], xf[:2], x0[3:5], xf[3:5]
        if TL is not None:
            a = float(np.arcsin(np.clip(TL / (2 * self.cfg.r), 0.0, 1.0)))
            gam = self.cfg.gamma
            q0, q1 = np.array([gam - a, gam + a]), np.array([gam + a, gam - a])
            v0 = v1 = (q1 - q0) / tf
        theta = 0.8 * self.tray.tray.theta_limits[0]
        torso = [0.0] if self.model.nw == 3 else []

        def full(q, v):
            return np.r_[q, torso, theta, 0.0, v, torso, 0.0, 0.0]

        return full(q0, v0), full(q1, v1), tf
