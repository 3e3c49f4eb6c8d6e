"""Pelvis-mass compass walker: Lagrangian dynamics, ground force, impact map.

Conventions of docs/model.md (compass walker, pelvis models). The stance foot is a pivot at the origin; every
link angle is measured from the vertical, positive leaning forward (clockwise in the
walker's plane, x forward, y up), so that a positive leg angle puts the foot behind
the hip::

    hip          = r (sin q_st, cos q_st)
    swing foot   = hip - r (sin q_sw, cos q_sw)
    leg masses   = m at distance a from each foot
    pelvis mass  = hip + d_t e,    e = (cos psi, -sin psi)
    torso centre = hip + l_T (sin q_T, cos q_T)          (torso model only)

The pelvis model (:data:`PELVIS_MODELS`) fixes the rail's angle ``psi``: ``level``
``psi = 0`` (held level by nothing in the model: an external support moment),
``bisecting`` ``psi = (q_st + q_sw) / 2`` (a bisecting-hip mechanism), ``torso``
``psi = q_T`` (the rail fixed perpendicular to a torso link). Coordinates::

    level, bisecting: q = [q_st, q_sw, d_t],        u = [u1, u2]
    torso:            q = [q_st, q_sw, q_T, d_t],   u = [u_st, u_sw, u2]

``u1`` is the hip torque between the legs (generalised force ``[-u1, u1, 0]``: it
speeds ``q_sw`` up, its reaction acts on the stance leg); ``u_st``, ``u_sw`` act
between the torso and each leg (``+u`` on the leg's angle, ``-u`` on ``q_T``); ``u2``
is the rail force on the pelvis mass along ``e``. Everything is derived from ``T``
and ``V`` by casadi automatic differentiation; the functions are casadi
``Function`` objects that accept numbers or symbols.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from coretray_cli.config.biped import BipedConfig

IMPACTS = ("locked_rail", "free_rail")
#: Pelvis models of docs/model.md, pelvis models: what holds the rail of the pelvis mass.
PELVIS_MODELS = ("level", "bisecting", "torso")


@dataclass(frozen=True)
class TorsoParams:
    """Torso link: mass ``m_T`` (kg) with its centre ``l_T`` (m) above the hip, inertia ``J_T``
    (kg m^2) about that centre."""

    m_T: float
    l_T: float
    J_T: float


@dataclass(frozen=True)
class WalkerParams:
    """Physical parameters: ``M_t, m`` (kg), ``r, a`` (m), ``g`` (m/s^2), slope ``gamma`` (rad),
    the pelvis model and, for ``torso``, the torso link."""

    M_t: float
    m: float
    r: float
    a: float
    g: float = 9.81
    gamma: float = 0.0
    pelvis: str = "bisecting"
    torso: TorsoParams | None = None

    def __post_init__(self):
        if self.pelvis not in PELVIS_MODELS:
            raise ValueError(f"unknown pelvis model {self.pelvis!r}; expected one of {', '.join(PELVIS_MODELS)}")
        if self.pelvis == "torso" and self.torso is None:
            raise ValueError("the torso pelvis model needs the torso's mass, length and inertia")

    @classmethod
    def from_config(cls, cfg: BipedConfig, pelvis: str | None = None) -> "WalkerParams":
        """Parameters of the biped config ``cfg``; ``pelvis`` overrides the config's pelvis model."""
        model = pelvis or cfg.pelvis.model
        t = cfg.pelvis.torso
        torso = TorsoParams(t.mass, t.length, t.inertia) if t is not None else None
        return cls(M_t=cfg.M_t, m=cfg.m, r=cfg.r, a=cfg.a, g=cfg.gravity, gamma=cfg.gamma, pelvis=model,
                   torso=torso if model == "torso" else None)

    @property
    def has_torso(self) -> bool:
        return self.pelvis == "torso"

    @property
    def total_mass(self) -> float:
        """Mass of the whole walker (kg)."""
        return self.M_t + 2.0 * self.m + (self.torso.m_T if self.has_torso else 0.0)


def _cross(r, v):
    """Planar cross product ``r_x v_y - r_y v_x`` (counter-clockwise positive)."""
    return r[0] * v[1] - r[1] * v[0]


class WalkerGeometry:
    """Positions of the walker's points for the pelvis model of ``params`` (numbers or casadi symbols).

    ``nq`` coordinates; ``rail`` is the index of ``d_t`` (always the last), ``legs`` the
    indices of the other coordinates (the leg angles and, for ``torso``, ``q_T``).
    """

    def __init__(self, params: WalkerParams):
        self.p = params
        self.nq = 4 if params.has_torso else 3
        self.rail = self.nq - 1
        self.legs = list(range(self.nq - 1))

    def pelvis_angle(self, q):
        """Rail angle ``psi`` (rad, clockwise from the walker's forward axis) at coordinates ``q``:
        ``e = (cos psi, -sin psi)``."""
        if self.p.pelvis == "level":
            return 0.0 * q[0]
        if self.p.pelvis == "bisecting":
            return 0.5 * (q[0] + q[1])
        return q[2]

    def points(self, q, base=None) -> dict:
        """``hip, swing_foot, pelvis, m_st, m_sw`` (and ``torso``), each a 2-vector (m), at coordinates
        ``q`` with the stance foot at ``base`` (default the origin)."""
        P = self.p
        base = ca.SX.zeros(2) if base is None else base
        up_st = ca.vertcat(ca.sin(q[0]), ca.cos(q[0]))
        up_sw = ca.vertcat(ca.sin(q[1]), ca.cos(q[1]))
        hip = base + P.r * up_st
        psi = self.pelvis_angle(q)
        out = dict(hip=hip, swing_foot=hip - P.r * up_sw,
                   pelvis=hip + q[self.rail] * ca.vertcat(ca.cos(psi), -ca.sin(psi)),
                   m_st=base + P.a * up_st, m_sw=hip - (P.r - P.a) * up_sw)
        if P.has_torso:
            out["torso"] = hip + P.torso.l_T * ca.vertcat(ca.sin(q[2]), ca.cos(q[2]))
        return out

    @property
    def masses(self) -> dict:
        """Point masses (kg) by the keys of :meth:`points`."""
        P = self.p
        out = dict(pelvis=P.M_t, m_st=P.m, m_sw=P.m)
        if P.has_torso:
            out["torso"] = P.torso.m_T
        return out

    @property
    def input_matrix(self) -> np.ndarray:
        """``B`` (nq x nu): generalised forces ``B u`` of the inputs."""
        if self.p.has_torso:
            return np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, -1.0, 0], [0, 0, 1.0]])
        return np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

    def energies(self, q, qd, pts: dict) -> tuple:
        """Kinetic and potential energy ``(T, V)`` (J) with the coordinates ``q`` moving at ``qd``
        (``pts``: :meth:`points` at ``q``)."""
        T, V = 0, 0
        for key, mass in self.masses.items():
            vel = ca.jtimes(pts[key], q, qd)
            T += 0.5 * mass * ca.dot(vel, vel)
            V += mass * self.p.g * pts[key][1]
        if self.p.has_torso:
            T += 0.5 * self.p.torso.J_T * qd[2] ** 2
        return T, V

    def momentum_about(self, q, qd, pts: dict, centre) -> ca.SX:
        """Angular momentum about the point ``centre`` (kg m^2/s, counter-clockwise positive) at
        coordinates ``q``, rates ``qd`` (``pts``: :meth:`points` at ``q``)."""
        H = 0
        for key, mass in self.masses.items():
            H += mass * _cross(pts[key] - centre, ca.jtimes(pts[key], q, qd))
        if self.p.has_torso:
            H += -self.p.torso.J_T * qd[2]           # q_T is clockwise positive
        return H


class WalkerModel:
    """Casadi functions of the walker of ``params`` (all SX, evaluated numerically or symbolically).

    Attributes (``casadi.Function``):

    * ``M(q)`` mass matrix; ``C(q, qd)`` Christoffel matrix with ``C qd`` the
      velocity terms; ``Cqd(q, qd)``; ``G(q)`` gravity vector.
    * ``xdot(x, u)`` state derivative; ``grf(x, u)`` stance-foot force ``(F_T, F_N)``
      (N) along and normal to the ground, from Newton's law on the whole body.
    * ``energy(x)`` ``T + V`` (J); ``power(x, u)`` input power ``qd . B u`` (W).
    * ``inverse_dynamics(q, qd, qdd)`` the generalised forces ``M qdd + C qd + G`` that produce
      an acceleration: the collocation's implicit dynamics ``= B u``.
    * ``rail(z, u_hip, d)`` the dynamics with ``d_t`` prescribed (:meth:`_build_prescribed_rail`).
    * ``support_moment(q, qd, qdd)``: the external couple that holds a ``level`` rail,
      ``tau_s = M_t d_t (g + y_hip'')`` (N m, counter-clockwise positive; 0 for the other
      models), so that about the stance foot ``dH/dt = -g sum m_i x_i + tau_s``.
    * ``impact_<variant>(x)`` -> ``(x_plus, impulse, v_swing_minus, v_trail_plus)``:
      post-impact state (legs relabelled), ground impulse at the striking foot
      ``(I_T, I_N)`` (N s), swing-foot velocity before and trailing-foot velocity
      after the strike, both as ``(along, normal)`` to the ground (m/s).
    """

    def __init__(self, params: WalkerParams):
        self.p = params
        geo = self.geometry = WalkerGeometry(params)
        nq, nu = geo.nq, geo.input_matrix.shape[1]
        self.nq, self.nu = nq, nu
        q = ca.SX.sym("q", nq)
        qd = ca.SX.sym("qd", nq)
        qdd = ca.SX.sym("qdd", nq)
        u = ca.SX.sym("u", nu)
        pts = geo.points(q)
        T, V = geo.energies(q, qd, pts)
        M = ca.hessian(T, qd)[0]
        G = ca.gradient(V, q)
        Cqd = ca.jtimes(ca.mtimes(M, qd), q, qd) - ca.gradient(T, q)
        # Christoffel symbols: C_ij = sum_k c_ijk qd_k
        dM = [ca.jacobian(M[:, j], q) for j in range(nq)]   # dM[j][i, k] = dM_ij/dq_k
        C = ca.SX.zeros(nq, nq)
        for i in range(nq):
            for j in range(nq):
                for k in range(nq):
                    C[i, j] += 0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i]) * qd[k]
        self.B = geo.input_matrix
        Gam = ca.mtimes(ca.DM(self.B), u)
        qdd_expr = ca.solve(M, Gam - Cqd - G)
        x = ca.vertcat(q, qd)

        self.M = ca.Function("M", [q], [M], ["q"], ["M"])
        self.C = ca.Function("C", [q, qd], [C], ["q", "qd"], ["C"])
        self.Cqd = ca.Function("Cqd", [q, qd], [Cqd], ["q", "qd"], ["Cqd"])
        self.G = ca.Function("G", [q], [G], ["q"], ["G"])
        self.xdot = ca.Function("xdot", [x, u], [ca.vertcat(qd, qdd_expr)], ["x", "u"], ["xdot"])
        self.energy = ca.Function("energy", [x], [T + V], ["x"], ["E"])
        self.power = ca.Function("power", [x, u], [ca.dot(qd, Gam)], ["x", "u"], ["P"])
        self.inverse_dynamics = ca.Function("inverse_dynamics", [q, qd, qdd], [ca.mtimes(M, qdd) + Cqd + G],
                                            ["q", "qd", "qdd"], ["Gamma"])

        # ground frame: tangent falls towards +x, normal up
        c, s = np.cos(params.gamma), np.sin(params.gamma)
        self.tangent = np.array([c, -s])
        self.normal = np.array([s, c])
        tn = ca.DM(np.vstack([self.tangent, self.normal]))   # rows: t, n

        # ground reaction from Newton's law: F = sum m_i (a_i + g e_y)
        F = ca.SX.zeros(2)
        for key, mass in geo.masses.items():
            vel = ca.jtimes(pts[key], q, qd)
            acc = ca.jtimes(vel, q, qd) + ca.jtimes(pts[key], q, qdd)
            F += mass * (acc + ca.vertcat(0, params.g))
        self.grf_qdd = ca.Function("grf_qdd", [q, qd, qdd], [ca.mtimes(tn, F)], ["q", "qd", "qdd"], ["F_TN"])
        self.grf = ca.Function("grf", [x, u], [ca.mtimes(tn, ca.substitute(F, qdd, qdd_expr))],
                               ["x", "u"], ["F_TN"])

        hip_v = ca.jtimes(pts["hip"], q, qd)
        hip_a = ca.jtimes(hip_v, q, qd) + ca.jtimes(pts["hip"], q, qdd)
        tau_s = params.M_t * q[geo.rail] * (params.g + hip_a[1]) if params.pelvis == "level" else 0.0 * q[0]
        self.support_moment = ca.Function("support_moment", [q, qd, qdd], [tau_s], ["q", "qd", "qdd"], ["tau_s"])

        # positions / velocities of points (stance foot at origin)
        self.swing_foot = ca.Function("swing_foot", [q], [pts["swing_foot"]], ["q"], ["p"])
        self.swing_foot_velocity = ca.Function(
            "swing_foot_velocity", [x], [ca.mtimes(tn, ca.jtimes(pts["swing_foot"], q, qd))], ["x"], ["v_TN"])
        self.hip = ca.Function("hip", [q], [pts["hip"]], ["q"], ["p"])
        self.points = ca.Function("points", [q], [ca.horzcat(*pts.values())], ["q"], ["P"])
        self.point_names = tuple(pts)
        self.pelvis_angle = ca.Function("pelvis_angle", [q], [geo.pelvis_angle(q)], ["q"], ["psi"])
        self._build_extended(q, qd, u, tn)
        self._build_prescribed_rail(q, qd, M, Cqd, G)
        self._build_momentum(q, qd, pts)

        xm = ca.SX.sym("xm", 2 * nq)
        for variant in IMPACTS:
            setattr(self, f"impact_{variant}", self._impact_function(variant, xm, tn))

    # ------------------------------------------------------------------ pieces
    @property
    def nx(self) -> int:
        return 2 * self.nq

    @property
    def rail_index(self) -> int:
        """Index of ``d_t`` in ``q``."""
        return self.geometry.rail

    def _build_extended(self, q, qd, u, tn):
        """Extended model ``q_e = [q, p_x, p_y]`` (stance foot free): impact matrices and constraint force."""
        nq = self.nq
        pe, pde = ca.SX.sym("pe", 2), ca.SX.sym("pde", 2)
        qe, qde = ca.vertcat(q, pe), ca.vertcat(qd, pde)
        ptse = self.geometry.points(q, pe)
        Te, Ve = self.geometry.energies(qe, qde, ptse)
        De = ca.hessian(Te, qde)[0]
        E2 = ca.jacobian(ptse["swing_foot"], qe)
        zero = ca.SX.zeros(2)
        self.De = ca.Function("De", [q], [ca.substitute(De, pe, zero)], ["q"], ["De"])
        self.E2 = ca.Function("E2", [q], [ca.substitute(E2, pe, zero)], ["q"], ["E2"])
        # stance foot held: the constraint force of the extended model equals Newton's ground force
        E1 = ca.jacobian(pe, qe)
        Ge = ca.gradient(Ve, qe)
        Cqde = ca.jtimes(ca.mtimes(De, qde), qe, qde) - ca.gradient(Te, qe)
        Be = ca.vertcat(ca.DM(self.B), ca.DM.zeros(2, self.nu))
        K = ca.blockcat([[De, -E1.T], [E1, ca.SX.zeros(2, 2)]])
        rhs = ca.vertcat(ca.mtimes(Be, u) - Cqde - Ge, ca.SX.zeros(2))
        lam = ca.solve(K, rhs)[nq + 2: nq + 4]
        lam = ca.substitute(ca.substitute(lam, pe, zero), pde, zero)
        self.constraint_force = ca.Function("constraint_force", [ca.vertcat(q, qd), u], [ca.mtimes(tn, lam)],
                                            ["x", "u"], ["F_TN"])

    def _build_prescribed_rail(self, q, qd, M, Cqd, G):
        """Dynamics with d_t(t) prescribed: the other coordinates' accelerations and the rail force u2.

        ``rail(z, u_hip, d) -> (zdot, u2, qdd)`` with ``z`` the coordinates other than d_t
        and their rates (``[q_st, q_sw, qd_st, qd_sw]``; with a torso ``q_T`` and its rate
        too), ``u_hip`` the hip torque(s) and ``d = [d_t, d_t_dot, d_t_ddot]`` (m, m/s,
        m/s^2): the leg equations give the accelerations, the rail's equation the force that
        realises the prescribed pelvis motion.
        """
        legs, r = self.geometry.legs, self.geometry.rail
        nl = len(legs)
        z = ca.SX.sym("z", 2 * nl)
        uh = ca.SX.sym("u_hip", self.nu - 1)
        d = ca.SX.sym("d", 3)
        qq = ca.SX.zeros(self.nq)
        qqd = ca.SX.zeros(self.nq)
        for i, j in enumerate(legs):
            qq[j], qqd[j] = z[i], z[nl + i]
        qq[r], qqd[r] = d[0], d[1]
        Ms = ca.substitute(M, ca.vertcat(q, qd), ca.vertcat(qq, qqd))
        h = ca.substitute(Cqd + G, ca.vertcat(q, qd), ca.vertcat(qq, qqd))
        B = ca.DM(self.B)
        gam = ca.mtimes(B[legs, : self.nu - 1], uh)
        b = gam - h[legs] - Ms[legs, r] * d[2]
        A = Ms[legs, legs]
        if nl == 2:       # explicit 2x2 solve: cheaper Hessians
            det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
            qdd_l = ca.vertcat(A[1, 1] * b[0] - A[0, 1] * b[1], A[0, 0] * b[1] - A[1, 0] * b[0]) / det
        else:
            qdd_l = ca.solve(A, b)
        qdd = ca.SX.zeros(self.nq)
        for i, j in enumerate(legs):
            qdd[j] = qdd_l[i]
        qdd[r] = d[2]
        u2 = ca.mtimes(Ms[r, :], qdd) + h[r]
        self.rail = ca.Function("rail", [z, uh, d], [ca.vertcat(z[nl:], qdd_l), u2, qdd],
                                ["z", "u_hip", "d"], ["zdot", "u2", "qdd"])

    def _build_momentum(self, q, qd, pts):
        """Momenta (kg m^2/s, counter-clockwise positive; linear in kg m/s) used to check the impact."""
        geo = self.geometry
        x = ca.vertcat(q, qd)
        H_sf = geo.momentum_about(q, qd, pts, pts["swing_foot"])
        H_st = geo.momentum_about(q, qd, pts, ca.SX.zeros(2))
        lin = sum(mass * ca.jtimes(pts[key], q, qd) for key, mass in geo.masses.items())

        def leg_about_hip(key):
            return self.p.m * _cross(pts[key] - pts["hip"], ca.jtimes(pts[key], q, qd))

        self.momentum_about_swing_foot = ca.Function("H_sf", [x], [H_sf], ["x"], ["H"])
        self.momentum_about_stance_foot = ca.Function("H_st", [x], [H_st], ["x"], ["H"])
        self.linear_momentum = ca.Function("p_lin", [x], [lin], ["x"], ["p"])
        self.stance_leg_momentum_about_hip = ca.Function("H_st_hip", [x], [leg_about_hip("m_st")], ["x"], ["H"])
        self.swing_leg_momentum_about_hip = ca.Function("H_sw_hip", [x], [leg_about_hip("m_sw")], ["x"], ["H"])
        self.pelvis_velocity = ca.Function("v_pelvis", [x], [ca.jtimes(pts["pelvis"], q, qd)], ["x"], ["v"])

    def relabel(self, v):
        """Swap the legs' entries of a coordinate vector ``v`` (the new stance leg is the old swing leg)."""
        perm = [1, 0] + list(range(2, self.nq))
        return ca.vertcat(*[v[i] for i in perm])

    def _impact_function(self, variant: str, xm: ca.SX, tn: ca.DM) -> ca.Function:
        """Extended-coordinate impulse model (plastic, no slip, no impulsive hip torque, legs swap)."""
        nq = self.nq
        q, qd = xm[:nq], xm[nq:]
        De = self.De(q)
        E2 = self.E2(q)
        qde_m = ca.vertcat(qd, 0, 0)
        if variant == "locked_rail":
            row = ca.DM.zeros(1, nq + 2)
            row[self.rail_index] = 1.0
            E = ca.vertcat(E2, row)
            target = ca.vertcat(0, 0, qd[self.rail_index])
        else:
            E = E2
            target = ca.vertcat(0, 0)
        nc = E.shape[0]
        K = ca.blockcat([[De, -E.T], [E, ca.SX.zeros(nc, nc)]])
        rhs = ca.vertcat(ca.mtimes(De, qde_m), target)
        sol = ca.solve(K, rhs)
        qde_p = sol[: nq + 2]
        impulse = ca.mtimes(tn, sol[nq + 2: nq + 4])
        x_plus = ca.vertcat(self.relabel(q), self.relabel(qde_p[:nq]))
        v_sw = ca.mtimes(tn, ca.mtimes(E2, qde_m))
        v_trail = ca.mtimes(tn, qde_p[nq: nq + 2])
        return ca.Function(f"impact_{variant}", [xm], [x_plus, impulse, v_sw, v_trail],
                           ["x_minus"], ["x_plus", "impulse", "v_swing", "v_trail"])

    def impact(self, variant: str) -> ca.Function:
        """The impact map Delta of ``variant`` ("locked_rail" | "free_rail")."""
        if variant not in IMPACTS:
            raise ValueError(f"unknown impact variant {variant!r}; expected one of {IMPACTS}")
        return getattr(self, f"impact_{variant}")

    def step_length(self, q) -> float:
        """Foot-to-foot distance along the ground at coordinates ``q``, ``r (sin q_st - sin q_sw)`` on
        level ground (m)."""
        p = np.asarray(self.swing_foot(np.asarray(q, float)[: self.nq])).ravel()
        return float(p @ self.tangent)


def max_step_length(r: float, q_max: float, gamma: float = 0.0) -> float:
    """Longest step along a slope ``gamma`` (rad) legs of length ``r`` (m) within ``|q| <= q_max`` (rad)
    reach with both feet on the ground: ``2 r sin(q_max - |gamma|)`` (m)."""
    return float(2.0 * r * np.sin(max(q_max - abs(gamma), 0.0)))


def model_from_config(cfg: BipedConfig, pelvis: str | None = None) -> WalkerModel:
    """Build the walker's casadi functions from the biped config ``cfg`` (``pelvis`` overrides its model)."""
    return WalkerModel(WalkerParams.from_config(cfg, pelvis))
