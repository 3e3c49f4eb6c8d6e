"""The coupled walker: the compass walker and the ball rolling in the tray it carries.

One Lagrangian for the walker of MODEL.md §3a (any pelvis model; its legs, the torso
link, and a ``pelvis_mass`` point at the hip) and the ball in its tilting tray
(MODEL.md §1), differentiated by casadi as :mod:`coretray_cli.gait.model` and
:mod:`coretray_cli.tray.dynamics` are. Frames: the walker's plane (x forward, y up) is
the world's (x, z); y is the world's lateral axis. The tray frame is fixed to the pelvis
body, whose pitch ``psi`` (clockwise in the walker's plane, MODEL.md §3a: ``level`` 0,
``bisecting`` (q_st + q_sw)/2, ``torso`` q_T) is a rotation ``R_y(psi)`` about the world's
lateral axis; the tilt axis runs along the pelvis's forward axis, ``mount`` (m) ahead of
the hip::

    ball centre  r_B = hip + R_y(psi) (mount x_hat + R_x(phi) p(theta)),
    p(theta) = (R sin theta, R (1 + cos theta), h)                       (tray frame)

The ball keeps its lateral and vertical motion in the energy although the walker is
planar (the planarising constraint's forces and moments have no component about the
lateral axis, so they do no work and leave the walker's equations as they are).
Rolling without slip on both rails spins the ball relative to the tray about the path's
in-plane normal ``n`` at ``|p'| thetadot / (R_B cos alpha)``; its angular velocity in the
tray frame is ``R_x(phi)^T (0, psidot, 0) + (phidot, 0, 0) + w_rel n``. The rotor of the
tilt motor spins at ``N phidot`` about the tilt axis (``1/2 J_r N^2 phidot^2``; the
pelvis's pitch rate is perpendicular to that axis and the rotor's transverse inertia is
neglected). Coordinates and inputs::

    level, bisecting: q = [q_st, q_sw, theta, phi],        u = [u1, tau]
    torso:            q = [q_st, q_sw, q_T, theta, phi],   u = [u_st, u_sw, tau]

with the hip torque(s) as in :mod:`coretray_cli.gait.model` and ``tau`` the tilt motor's
torque at the tray (after the gearbox); the rolling resistance ``c thetadot`` opposes
theta. The tray's geometry is the parameter vector ``p = [R, mount, a_0, ..., a_K]``
(``alpha(theta) = sum_k a_k cos(k theta)``, rad) given to every function, so that
``coretray design`` can make it a decision variable; a tray whose alpha is a table or a
formula keeps that profile and ``p = [R, mount]``.

Heel strike: the extended-coordinate impulse model over all coordinates (stance foot
free, swing foot stopped, no impulsive hip torque, theta free so the ball's rate jumps
with the hip's while it rolls without slip). ``locked_tilt`` (default) keeps phidot
through the strike: the 264:1 gear train is not back-driven by an impulse of a few
milliseconds (the motor would have to reverse the rotor at 264 times the jump in tilt
rate, against the train's friction), so the gearbox carries an impulsive torque, which is
reported. ``free_tilt`` lets the tray (with the rotor's reflected inertia) take the jump.
Both tilt variants are internal to the walker: about the lateral axis the strike
conserves the whole system's angular momentum about the striking foot (``bisecting``,
``torso``); ``level`` holds the tray's pitch with an external support whose moment
(:attr:`CoupledModel.support_moment`) is reported.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from coretray_cli.coupled.motor import Motor
from coretray_cli.gait.model import WalkerGeometry, WalkerParams
from coretray_cli.tray.alpha import AlphaProfile, alpha_profile

#: Heel-strike variants for the tilt axis.
TILT_IMPACTS = ("locked_tilt", "free_tilt")


@dataclass(frozen=True)
class BallParams:
    """The ball: mass ``m`` (kg), radius ``R_B`` (m), radius of gyration ``K`` (m)."""

    m: float
    R_B: float
    K: float


@dataclass(frozen=True)
class TrayDesign:
    """The geometry ``coretray design`` may change: path radius ``R`` (m), the cosine
    coefficients of ``alpha(theta)`` (rad; empty when alpha is a fixed table or formula)
    and the ``mount`` offset from the hip to the tilt axis's x = 0 (m)."""

    R: float
    mount: float
    alpha: tuple[float, ...] = ()

    def vector(self) -> np.ndarray:
        """``p = [R, mount, a_0, ..., a_K]``."""
        return np.array([self.R, self.mount, *self.alpha], dtype=float)

    @classmethod
    def from_vector(cls, p: Any) -> "TrayDesign":
        p = np.asarray(p, dtype=float).ravel()
        return cls(R=float(p[0]), mount=float(p[1]), alpha=tuple(float(a) for a in p[2:]))


@dataclass(frozen=True)
class CoupledParams:
    """Everything fixed in the coupled walker (SI).

    ``walker``: the walker's parameters, its ``M_t`` being the ``pelvis_mass`` at the hip;
    ``ball``; ``h`` (m) the plane of ball centres above the tilt axis; ``c`` (N m s/rad)
    rolling resistance; ``motor`` (None: no rotor inertia, for comparisons with the bench
    model); ``n_alpha`` cosine terms of alpha in ``p`` (0: ``alpha_fixed`` is used, clamped
    to ``theta_limits`` (rad) like the bench model's tables).
    """

    walker: WalkerParams
    ball: BallParams
    h: float
    c: float
    motor: Motor | None
    n_alpha: int = 1
    alpha_fixed: AlphaProfile | None = None
    theta_limits: tuple[float, float] = (-math.pi, math.pi)

    def __post_init__(self):
        if self.n_alpha == 0 and self.alpha_fixed is None:
            raise ValueError("alpha needs cosine terms in p or a fixed profile")

    @property
    def reflected_inertia(self) -> float:
        """``N^2 J_r`` (kg m^2) on the tilt axis."""
        return 0.0 if self.motor is None else self.motor.reflected_inertia

    @property
    def total_mass(self) -> float:
        """Walker (legs, pelvis mass, torso) plus ball (kg)."""
        return self.walker.total_mass + self.ball.m


def alpha_coefficients(spec: Any, theta_limits: tuple[float, float], terms: int | None = None) -> tuple | None:
    """Cosine coefficients (rad) of a tray config's ``alpha`` section ``spec``, or None for a table or a
    formula unless ``terms`` asks for a least-squares fit of that many terms on ``theta_limits`` (rad)."""
    if spec.value_deg is not None:
        coef = [math.radians(spec.value_deg)]
    elif spec.coefficients is not None:
        coef = list(spec.coefficients)
    elif terms is None:
        return None
    else:
        th = np.linspace(*theta_limits, 401)
        A = np.cos(np.outer(th, np.arange(terms)))
        coef = list(np.linalg.lstsq(A, alpha_profile(spec).numpy(th), rcond=None)[0])
    if terms is not None:
        coef = (coef + [0.0] * terms)[:max(terms, 1)] if len(coef) <= terms else coef[:terms]
    return tuple(float(a) for a in coef)


def params_from_configs(biped: Any, tray: Any, pelvis: str | None = None, *, alpha_terms: int | None = None,
                        c: float | None = None, with_motor: bool = True) -> tuple[CoupledParams, TrayDesign]:
    """The coupled walker of a biped config and a tray config, and the tray's design vector.

    ``pelvis`` overrides the biped's pelvis model; ``alpha_terms`` asks for that many cosine
    terms of alpha (a design with alpha free); ``c`` overrides the tray's rolling resistance.
    The biped's ``M_t`` is not used: the ball and ``pelvis_mass`` replace it. The mount is the
    tray's ``mount_offset`` when given, else the biped's. ``with_motor`` False leaves the rotor's
    inertia out (the bench model's equations).
    """
    walker = dataclasses.replace(WalkerParams.from_config(biped, pelvis), M_t=float(biped.pelvis_mass))
    limits = tray.tray.theta_limits
    coef = alpha_coefficients(tray.tray.alpha, limits, alpha_terms)
    motor = Motor.from_config(tray.motor) if (with_motor and tray.motor is not None) else None
    params = CoupledParams(
        walker=walker, ball=BallParams(tray.ball.mass, tray.ball.radius, tray.ball.K), h=float(tray.tray.h),
        c=float(tray.damping.c if c is None else c), motor=motor, n_alpha=0 if coef is None else len(coef),
        alpha_fixed=alpha_profile(tray.tray.alpha) if coef is None else None, theta_limits=limits)
    mount = tray.mount_offset if tray.mount_offset is not None else biped.mount_offset
    return params, TrayDesign(R=float(tray.tray.R), mount=float(mount), alpha=coef or ())


def _rot_x(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _rot_y(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _cross2(r, v):
    return r[0] * v[1] - r[1] * v[0]


def _function(name: str, args: list, outs: list, names_in: list, names_out: list) -> ca.Function:
    """A casadi Function ``name`` of ``args`` -> ``outs`` (named ``names_in``, ``names_out``), common
    subexpressions eliminated."""
    return ca.Function(name, args, outs, names_in, names_out, {"cse": True})


class CoupledModel:
    """Casadi functions of the coupled walker of ``params`` (SX; every function takes the tray vector
    ``p`` last).

    * ``M(q, p)``, ``Cqd(q, qd, p)``, ``G(q, p)``: ``M qdd + Cqd + G = B u - c thetadot e_theta``.
    * ``xdot(x, u, p)``; ``residual(x, qdd, u, p)`` the equations in implicit form (N, N m).
    * ``energy(x, p)`` ``T + V`` (J); ``input_power(x, u, p)`` ``qd . B u`` (W);
      ``dissipation(x, p)`` ``c thetadot^2`` (W): ``dE/dt = input_power - dissipation``.
    * ``grf(x, u, p)`` stance-foot force ``(F_T, F_N)`` (N) from Newton's law on the walker
      and the ball (sagittal components); ``grf_qdd(q, qd, qdd, p)``.
    * ``support_moment(q, qd, qdd, p)``: for ``level``, the external couple (N m, counter-
      clockwise positive) that keeps the tray's pitch at zero, from the ball's own
      Newton-Euler equations: ``-[(r_B - hip) x m (a_B + g z) + m K^2 w_dot]_y``; 0 otherwise.
    * ``momentum_about_stance_foot(x, p)``, ``momentum_about_swing_foot(x, p)`` (kg m^2/s,
      counter-clockwise positive, ball's spin included); ``com(q, p)`` (m, walker plane).
    * ``ball_position(q, p)``, ``ball_velocity(x, p)`` (world x, y, z; m, m/s); ``points(q, p)``
      the walker's points (2 x n, walker plane); ``swing_foot(q)``, ``swing_foot_velocity(x)``.
    * ``impact_<variant>(x, p) -> (x_plus, impulse, v_swing, v_trail, tilt_impulse)``:
      post-strike state (legs relabelled), the ground impulse ``(I_T, I_N)`` (N s), the swing
      foot's velocity before and the trailing foot's after (along, normal; m/s) and the
      gearbox's impulsive torque on the tilt axis (N m s; 0 for ``free_tilt``).
    """

    def __init__(self, params: CoupledParams):
        self.p = params
        W = params.walker
        self.walker = geo = WalkerGeometry(W)
        self.nw = nw = geo.nq - 1                     # walker coordinates (no rail)
        self.nq = nq = nw + 2
        self.theta_index, self.phi_index = nw, nw + 1
        Bw = geo.input_matrix[:nw, :-1]
        self.nu = nu = Bw.shape[1] + 1
        B = np.zeros((nq, nu))
        B[:nw, :nu - 1] = Bw
        B[self.phi_index, nu - 1] = 1.0
        self.B = B
        self.np = 2 + params.n_alpha

        q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("qdd", nq)
        u, p = ca.SX.sym("u", nu), ca.SX.sym("p", self.np)
        x = ca.vertcat(q, qd)
        b = self._bodies(q, qd, p, q, qd)
        T, V = b["T"], b["V"]
        M = ca.hessian(T, qd)[0]
        Cqd = ca.jtimes(ca.mtimes(M, qd), q, qd) - ca.gradient(T, q)
        G = ca.gradient(V, q)
        Qc = ca.SX.zeros(nq)
        Qc[self.theta_index] = -params.c * qd[self.theta_index]
        Bu = ca.mtimes(ca.DM(B), u)
        qdd_expr = ca.densify(ca.solve(M, Bu + Qc - Cqd - G))
        self._qdd_expr = qdd_expr
        self.M = _function("M", [q, p], [M], ["q", "p"], ["M"])
        self.Cqd = _function("Cqd", [q, qd, p], [Cqd], ["q", "qd", "p"], ["Cqd"])
        self.G = _function("G", [q, p], [G], ["q", "p"], ["G"])
        self.xdot = _function("xdot", [x, u, p], [ca.vertcat(qd, qdd_expr)], ["x", "u", "p"], ["xdot"])
        self.residual = _function("residual", [x, qdd, u, p], [ca.mtimes(M, qdd) + Cqd + G - Bu - Qc],
                                  ["x", "qdd", "u", "p"], ["r"])
        self.energy = _function("energy", [x, p], [T + V], ["x", "p"], ["E"])
        self.kinetic_potential = _function("kinetic_potential", [x, p], [T, V], ["x", "p"], ["T", "V"])
        self.input_power = _function("input_power", [x, u, p], [ca.dot(qd, Bu)], ["x", "u", "p"], ["P"])
        self.dissipation = _function("dissipation", [x, p], [params.c * qd[self.theta_index] ** 2], ["x", "p"], ["P"])
        self.alpha = _function("alpha", [q[self.theta_index], p], [b["alpha"]], ["theta", "p"], ["alpha"])

        tn = self._build_ground(b, x, q, qd, qdd, u, p, qdd_expr)
        self._build_kinematics(b, x, q, qd, p, tn)
        self._build_impacts(p, tn)

    def _build_ground(self, b: dict, x, q, qd, qdd, u, p, qdd_expr):
        """The ground frame, the stance foot's force (from the accelerations and from the inputs) and,
        for the level pelvis, the support moment, from the bodies ``b`` in the symbols ``x, q, qd,
        qdd, u, p`` (``qdd_expr``: the accelerations the inputs give); returns the frame (2 x 2)."""
        params, geo, W = self.p, self.walker, self.p.walker
        # ground frame: tangent falls towards +x, normal up (MODEL.md §3b)
        cg, sg = math.cos(W.gamma), math.sin(W.gamma)
        self.tangent, self.normal = np.array([cg, -sg]), np.array([sg, cg])
        tn = ca.DM(np.vstack([self.tangent, self.normal]))

        def acc(r):
            return ca.jtimes(ca.jtimes(r, q, qd), q, qd) + ca.jtimes(r, q, qdd)

        F = ca.SX.zeros(2)
        for key, mass in geo.masses.items():
            F += mass * (acc(b["pts"][key]) + ca.vertcat(0, W.g))
        aB = acc(b["ball"])
        F += params.ball.m * (ca.vertcat(aB[0], aB[2]) + ca.vertcat(0, W.g))
        self.grf_qdd = _function("grf_qdd", [q, qd, qdd, p], [ca.mtimes(tn, F)], ["q", "qd", "qdd", "p"], ["F_TN"])
        self.grf = _function("grf", [x, u, p], [ca.mtimes(tn, ca.substitute(F, qdd, qdd_expr))],
                             ["x", "u", "p"], ["F_TN"])

        if W.pelvis == "level":
            hip3 = ca.vertcat(b["pts"]["hip"][0], 0, b["pts"]["hip"][1])
            w = b["omega"]
            wdot = ca.jtimes(w, q, qd) + ca.mtimes(ca.jacobian(w, qd), qdd)
            moment = ca.cross(b["ball"] - hip3, params.ball.m * (aB + ca.vertcat(0, 0, W.g))) \
                + params.ball.m * params.ball.K ** 2 * wdot
            tau_s = -moment[1]
        else:
            tau_s = 0.0 * q[0]
        self.support_moment = _function("support_moment", [q, qd, qdd, p], [tau_s], ["q", "qd", "qdd", "p"],
                                        ["tau_s"])
        return tn

    def _build_kinematics(self, b: dict, x, q, qd, p, tn) -> None:
        """Points, feet, the ball, the pelvis angle, the centre of mass and the angular momenta about
        either foot, from the bodies ``b`` in the symbols ``x, q, qd, p`` (``tn``: the ground frame)."""
        params, geo = self.p, self.walker
        pts = b["pts"]
        self.point_names = tuple(pts)
        self.points = _function("points", [q, p], [ca.horzcat(*pts.values())], ["q", "p"], ["P"])
        self.hip = _function("hip", [q], [pts["hip"]], ["q"], ["p"])
        self.swing_foot = _function("swing_foot", [q], [pts["swing_foot"]], ["q"], ["p"])
        self.swing_foot_velocity = _function("swing_foot_velocity", [x],
                                             [ca.mtimes(tn, ca.jtimes(pts["swing_foot"], q, qd))], ["x"], ["v_TN"])
        self.ball_position = _function("ball_position", [q, p], [b["ball"]], ["q", "p"], ["r"])
        self.ball_velocity = _function("ball_velocity", [x, p], [ca.jtimes(b["ball"], q, qd)], ["x", "p"], ["v"])
        self.pelvis_angle = _function("pelvis_angle", [q], [b["psi"]], ["q"], ["psi"])
        mass_x = sum(mass * pts[k] for k, mass in geo.masses.items()) + params.ball.m * ca.vertcat(b["ball"][0],
                                                                                                   b["ball"][2])
        self.com = _function("com", [q, p], [mass_x / params.total_mass], ["q", "p"], ["com"])
        self.momentum_about_stance_foot = _function("H_st", [x, p], [self._momentum(b, q, qd, ca.SX.zeros(2))],
                                                    ["x", "p"], ["H"])
        self.momentum_about_swing_foot = _function("H_sf", [x, p], [self._momentum(b, q, qd, pts["swing_foot"])],
                                                   ["x", "p"], ["H"])

    # ------------------------------------------------------------------ the bodies
    def _bodies(self, q, qd, p, qc, qdc, base=None) -> dict:
        """Positions, energies and the ball's angular velocity; ``qc, qdc`` are the coordinates
        (and rates) velocities are taken with respect to (``q`` itself, or ``q`` and the stance
        foot's position in the extended model)."""
        P, geo, nw = self.p, self.walker, self.nw
        base = ca.SX.zeros(2) if base is None else base
        qf = ca.vertcat(q[:nw], 0)                   # the walker's rail at d_t = 0: pelvis mass at the hip
        pts = geo.points(qf, base)
        Tw, Vw = geo.energies(qc, qdc, pts)
        th, ph = q[self.theta_index], q[self.phi_index]
        thd, phd = qd[self.theta_index], qd[self.phi_index]
        R, mount = p[0], p[1]
        psi = geo.pelvis_angle(qf)
        psid = ca.jtimes(psi, qc, qdc)
        Ry, Rx = _rot_y(psi), _rot_x(ph)
        pt = ca.vertcat(R * ca.sin(th), R * (1 + ca.cos(th)), P.h)
        hip3 = ca.vertcat(pts["hip"][0], 0, pts["hip"][1])
        ball = hip3 + ca.mtimes(Ry, ca.vertcat(mount, 0, 0) + ca.mtimes(Rx, pt))
        vb = ca.jtimes(ball, qc, qdc)
        dp = ca.vertcat(R * ca.cos(th), -R * ca.sin(th))          # dp/dtheta of the circle
        speed = ca.sqrt(dp[0] ** 2 + dp[1] ** 2)
        n_hat = ca.vertcat(-dp[1], dp[0], 0) / speed             # z x t, tray frame
        if P.n_alpha:
            alpha = sum(p[2 + k] * ca.cos(k * th) for k in range(P.n_alpha))
        else:
            lo, hi = P.theta_limits
            alpha = P.alpha_fixed.casadi(ca.fmin(ca.fmax(th, lo), hi))
        w_rel = speed * thd / (P.ball.R_B * ca.cos(alpha))
        w_tray = ca.mtimes(Rx.T, ca.vertcat(0, psid, 0)) + ca.vertcat(phd, 0, 0) + w_rel * n_hat
        m, K = P.ball.m, P.ball.K
        Tb = 0.5 * m * ca.dot(vb, vb) + 0.5 * m * K ** 2 * ca.dot(w_tray, w_tray)
        Tr = 0.5 * P.reflected_inertia * phd ** 2
        Vb = m * P.walker.g * ball[2]
        return dict(T=Tw + Tb + Tr, V=Vw + Vb, pts=pts, ball=ball, psi=psi, alpha=alpha,
                    omega=ca.mtimes(Ry, ca.mtimes(Rx, w_tray)), qc=qc, qdc=qdc)

    def _momentum(self, b, q, qd, centre) -> ca.SX:
        """Angular momentum about ``centre`` (walker plane) about the lateral axis, counter-clockwise
        positive: the walker's point masses and torso, the ball's centre and its spin."""
        H = self.walker.momentum_about(b["qc"], b["qdc"], b["pts"], centre)
        m = self.p.ball.m
        rb = ca.vertcat(b["ball"][0], b["ball"][2])
        vb3 = ca.jtimes(b["ball"], b["qc"], b["qdc"])
        H += m * _cross2(rb - centre, ca.vertcat(vb3[0], vb3[2]))
        return H - m * self.p.ball.K ** 2 * b["omega"][1]          # counter-clockwise = -y

    # ------------------------------------------------------------------ the strike
    def relabel(self, v):
        """Swap the legs' entries of a coordinate vector ``v`` (the new stance leg is the old swing leg)."""
        perm = [1, 0] + list(range(2, self.nq))
        return ca.vertcat(*[v[i] for i in perm])

    def _build_impacts(self, p, tn):
        nq = self.nq
        q, qd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq)
        pe, pde = ca.SX.sym("pe", 2), ca.SX.sym("pde", 2)
        qe, qde = ca.vertcat(q, pe), ca.vertcat(qd, pde)
        b = self._bodies(q, qd, p, qe, qde, base=pe)
        De = ca.substitute(ca.hessian(b["T"], qde)[0], pe, ca.SX.zeros(2))
        E2 = ca.substitute(ca.jacobian(b["pts"]["swing_foot"], qe), pe, ca.SX.zeros(2))
        xm = ca.vertcat(q, qd)
        qde_m = ca.vertcat(qd, 0, 0)
        for variant in TILT_IMPACTS:
            if variant == "locked_tilt":
                row = ca.DM.zeros(1, nq + 2)
                row[self.phi_index] = 1.0
                E = ca.vertcat(E2, row)
                target = ca.vertcat(0, 0, qd[self.phi_index])
            else:
                E, target = E2, ca.vertcat(0, 0)
            nc = E.shape[0]
            K = ca.blockcat([[De, -E.T], [E, ca.SX.zeros(nc, nc)]])
            sol = ca.solve(K, ca.vertcat(ca.mtimes(De, qde_m), target))
            qde_p = sol[: nq + 2]
            impulse = ca.mtimes(tn, sol[nq + 2: nq + 4])
            tilt = sol[nq + 4] if variant == "locked_tilt" else 0.0 * q[0]
            x_plus = ca.vertcat(self.relabel(q), self.relabel(qde_p[:nq]))
            v_sw = ca.mtimes(tn, ca.mtimes(E2, qde_m))
            v_trail = ca.mtimes(tn, qde_p[nq: nq + 2])
            setattr(self, f"impact_{variant}", ca.Function(
                f"impact_{variant}", [xm, p], [x_plus, impulse, v_sw, v_trail, tilt],
                ["x_minus", "p"], ["x_plus", "impulse", "v_swing", "v_trail", "tilt_impulse"], {"cse": True}))

    def impact(self, variant: str = "locked_tilt") -> ca.Function:
        """The strike map of ``variant`` (:data:`TILT_IMPACTS`)."""
        if variant not in TILT_IMPACTS:
            raise ValueError(f"unknown tilt impact {variant!r}; expected one of {', '.join(TILT_IMPACTS)}")
        return getattr(self, f"impact_{variant}")

    # ------------------------------------------------------------------ helpers
    @property
    def nx(self) -> int:
        return 2 * self.nq

    def step_length(self, q) -> float:
        """Foot-to-foot distance along the ground (m) at coordinates ``q``."""
        pf = np.asarray(self.swing_foot(np.asarray(q, float)[: self.nq])).ravel()
        return float(pf @ self.tangent)
