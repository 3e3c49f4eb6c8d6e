"""Pelvis-mass compass walker: Lagrangian dynamics, ground force, impact map.

Conventions of MODEL.md §3. ``q = [q_st, q_sw, d_t]``, ``x = [q, qdot]``. The
stance foot is a pivot at the origin; both leg angles are measured from the
vertical so that a positive angle puts the foot behind the hip::

    hip          = r (sin q_st, cos q_st)
    swing foot   = hip - r (sin q_sw, cos q_sw)
    pelvis mass  = hip + d_t (1, 0)
    leg masses   = m at distance a from each foot

Inputs ``u = [u1, u2]``: hip torque between the legs (on the swing leg, reaction
on the stance leg; generalised force ``[-u1, u1, 0]``, so that u1 > 0
speeds q_sw up) and the rail force on the
pelvis mass. Everything is derived from ``T`` and ``V`` by casadi automatic
differentiation; the functions are casadi ``Function`` objects that accept
numbers or symbols.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from coretray_cli.config.biped import BipedConfig

IMPACTS = ("locked_rail", "free_rail")


@dataclass(frozen=True)
class WalkerParams:
    """Physical parameters: ``M_t, m`` (kg), ``r, a`` (m), ``g`` (m/s^2), slope ``gamma`` (rad)."""

    M_t: float
    m: float
    r: float
    a: float
    g: float = 9.81
    gamma: float = 0.0

    @classmethod
    def from_config(cls, cfg: BipedConfig) -> "WalkerParams":
        return cls(M_t=cfg.M_t, m=cfg.m, r=cfg.r, a=cfg.a, g=cfg.gravity, gamma=cfg.gamma)

    @property
    def total_mass(self) -> float:
        return self.M_t + 2.0 * self.m


class WalkerModel:
    """Casadi functions of the walker (all SX, evaluated numerically or symbolically).

    Attributes (``casadi.Function``):

    * ``M(q)`` 3x3 mass matrix; ``C(q, qd)`` Christoffel matrix with ``C qd`` the
      velocity terms; ``Cqd(q, qd)``; ``G(q)`` gravity vector.
    * ``xdot(x, u)`` state derivative; ``grf(x, u)`` stance-foot force ``(F_T, F_N)``
      (N) along and normal to the ground, from Newton's law on the whole body.
    * ``energy(x)`` ``T + V`` (J).
    * ``impact_<variant>(x)`` -> ``(x_plus, impulse, v_swing_minus, v_trail_plus)``:
      post-impact state (legs relabelled), ground impulse at the striking foot
      ``(I_T, I_N)`` (N s), swing-foot velocity before and trailing-foot velocity
      after the strike, both as ``(along, normal)`` to the ground (m/s).
    """

    def __init__(self, params: WalkerParams):
        self.p = params
        P = params
        q = ca.SX.sym("q", 3)
        qd = ca.SX.sym("qd", 3)
        qdd = ca.SX.sym("qdd", 3)
        u = ca.SX.sym("u", 2)
        # extended coordinates: stance foot position (px, pz) free
        pe = ca.SX.sym("pe", 2)
        pde = ca.SX.sym("pde", 2)

        def points(qv, base):
            hip = base + P.r * ca.vertcat(ca.sin(qv[0]), ca.cos(qv[0]))
            swing_foot = hip - P.r * ca.vertcat(ca.sin(qv[1]), ca.cos(qv[1]))
            pelvis = hip + qv[2] * ca.vertcat(1, 0)
            m_st = base + P.a * ca.vertcat(ca.sin(qv[0]), ca.cos(qv[0]))
            m_sw = hip - (P.r - P.a) * ca.vertcat(ca.sin(qv[1]), ca.cos(qv[1]))
            return dict(hip=hip, swing_foot=swing_foot, pelvis=pelvis, m_st=m_st, m_sw=m_sw)

        masses = dict(pelvis=P.M_t, m_st=P.m, m_sw=P.m)

        def lagrangian(coords, rates, pts):
            T = 0
            V = 0
            for key, mass in masses.items():
                pos = pts[key]
                vel = ca.jtimes(pos, coords, rates)
                T += 0.5 * mass * ca.dot(vel, vel)
                V += mass * P.g * pos[1]
            return T, V

        pts = points(q, ca.SX.zeros(2))
        T, V = lagrangian(q, qd, pts)
        M = ca.hessian(T, qd)[0]
        G = ca.gradient(V, q)
        Cqd = ca.jtimes(ca.mtimes(M, qd), q, qd) - ca.gradient(T, q)
        # Christoffel symbols: C_ij = sum_k c_ijk qd_k
        dM = [ca.jacobian(M[:, j], q) for j in range(3)]   # dM[j][i, k] = dM_ij/dq_k
        C = ca.SX.zeros(3, 3)
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    C[i, j] += 0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i]) * qd[k]
        B = ca.SX([[-1, 0], [1, 0], [0, 1]])
        Gam = ca.mtimes(B, u)
        qdd_expr = ca.solve(M, Gam - Cqd - G)
        x = ca.vertcat(q, qd)

        self.M = ca.Function("M", [q], [M], ["q"], ["M"])
        self.C = ca.Function("C", [q, qd], [C], ["q", "qd"], ["C"])
        self.Cqd = ca.Function("Cqd", [q, qd], [Cqd], ["q", "qd"], ["Cqd"])
        self.G = ca.Function("G", [q], [G], ["q"], ["G"])
        self.B = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        self.xdot = ca.Function("xdot", [x, u], [ca.vertcat(qd, qdd_expr)], ["x", "u"], ["xdot"])
        self.energy = ca.Function("energy", [x], [T + V], ["x"], ["E"])
        self.inverse_dynamics = ca.Function(
            "inverse_dynamics", [q, qd, qdd], [ca.mtimes(M, qdd) + Cqd + G], ["q", "qd", "qdd"], ["Gamma"])

        # ground frame: tangent falls towards +x, normal up
        c, s = np.cos(P.gamma), np.sin(P.gamma)
        self.tangent = np.array([c, -s])
        self.normal = np.array([s, c])
        tn = ca.DM(np.vstack([self.tangent, self.normal]))   # rows: t, n

        # ground reaction from Newton's law: F = sum m_i (a_i + g e_z)
        F = ca.SX.zeros(2)
        for key, mass in masses.items():
            pos = pts[key]
            vel = ca.jtimes(pos, q, qd)
            acc = ca.jtimes(vel, q, qd) + ca.jtimes(pos, q, qdd)
            F += mass * (acc + ca.vertcat(0, P.g))
        self.grf_qdd = ca.Function("grf_qdd", [q, qd, qdd], [ca.mtimes(tn, F)], ["q", "qd", "qdd"], ["F_TN"])
        self.grf = ca.Function("grf", [x, u], [ca.mtimes(tn, ca.substitute(F, qdd, qdd_expr))],
                               ["x", "u"], ["F_TN"])

        # positions / velocities of points (stance foot at origin)
        self.swing_foot = ca.Function("swing_foot", [q], [pts["swing_foot"]], ["q"], ["p"])
        self.swing_foot_velocity = ca.Function(
            "swing_foot_velocity", [x], [ca.mtimes(tn, ca.jtimes(pts["swing_foot"], q, qd))], ["x"], ["v_TN"])
        self.hip = ca.Function("hip", [q], [pts["hip"]], ["q"], ["p"])

        # extended model: q_e = [q, px, pz]
        qe = ca.vertcat(q, pe)
        qde = ca.vertcat(qd, pde)
        ptse = points(q, pe)
        Te, Ve = lagrangian(qe, qde, ptse)
        De = ca.hessian(Te, qde)[0]
        E2 = ca.jacobian(ptse["swing_foot"], qe)           # 2 x 5
        self.De = ca.Function("De", [q], [ca.substitute(De, pe, ca.SX.zeros(2))], ["q"], ["De"])
        self.E2 = ca.Function("E2", [q], [ca.substitute(E2, pe, ca.SX.zeros(2))], ["q"], ["E2"])
        # constrained dynamics of the extended model with the stance foot held: constraint force
        E1 = ca.jacobian(pe, qe)
        Ge = ca.gradient(Ve, qe)
        Cqde = ca.jtimes(ca.mtimes(De, qde), qe, qde) - ca.gradient(Te, qe)
        Be = ca.vertcat(B, ca.SX.zeros(2, 2))
        K = ca.blockcat([[De, -E1.T], [E1, ca.SX.zeros(2, 2)]])
        rhs = ca.vertcat(ca.mtimes(Be, u) - Cqde - Ge, ca.SX.zeros(2))   # E1 qdd_e = 0 (E1 const)
        sol = ca.solve(K, rhs)
        lam = ca.substitute(ca.substitute(sol[5:7], pe, ca.SX.zeros(2)), pde, ca.SX.zeros(2))
        self.constraint_force = ca.Function("constraint_force", [x, u], [ca.mtimes(tn, lam)], ["x", "u"], ["F_TN"])
        self._build_prescribed_rail(q, qd, M, Cqd, G)
        self._build_momentum(q, qd, pts, masses)

        xm = ca.SX.sym("xm", 6)
        for variant in IMPACTS:
            setattr(self, f"impact_{variant}", self._impact_function(variant, xm, tn))

    def _build_prescribed_rail(self, q, qd, M, Cqd, G):
        """Dynamics with d_t(t) prescribed: legs' accelerations and the rail force u2.

        ``rail(z, u1, d) -> (zdot, u2, qdd)`` with ``z = [q_st, q_sw, qd_st, qd_sw]``
        and ``d = [d_t, d_t_dot, d_t_ddot]`` (m, m/s, m/s^2): the first two equations of
        motion give the legs' accelerations, the third the rail force that realises
        the prescribed pelvis motion.
        """
        z = ca.SX.sym("z", 4)
        u1 = ca.SX.sym("u1")
        d = ca.SX.sym("d", 3)
        qq = ca.vertcat(z[0], z[1], d[0])
        qqd = ca.vertcat(z[2], z[3], d[1])
        Ms = ca.substitute(M, ca.vertcat(q, qd), ca.vertcat(qq, qqd))
        h = ca.substitute(Cqd + G, ca.vertcat(q, qd), ca.vertcat(qq, qqd))
        gam12 = ca.vertcat(-u1, u1)
        b = gam12 - h[:2] - Ms[:2, 2] * d[2]
        det = Ms[0, 0] * Ms[1, 1] - Ms[0, 1] * Ms[1, 0]        # 2x2 solve, explicit (cheaper Hessians)
        qdd12 = ca.vertcat(Ms[1, 1] * b[0] - Ms[0, 1] * b[1], Ms[0, 0] * b[1] - Ms[1, 0] * b[0]) / det
        qdd = ca.vertcat(qdd12, d[2])
        u2 = ca.mtimes(Ms[2, :], qdd) + h[2]
        self.rail = ca.Function("rail", [z, u1, d], [ca.vertcat(z[2:], qdd12), u2, qdd],
                                ["z", "u1", "d"], ["zdot", "u2", "qdd"])

    def _build_momentum(self, q, qd, pts, masses):
        """Momenta (2-D cross product ``r_x v_z - r_z v_x``, kg m^2/s) used to check the impact."""
        sf = pts["swing_foot"]
        H_sf = 0
        for key, mass in masses.items():
            rel = pts[key] - sf
            v = ca.jtimes(pts[key], q, qd)
            H_sf += mass * (rel[0] * v[1] - rel[1] * v[0])
        H_st = 0
        for key, mass in masses.items():
            v = ca.jtimes(pts[key], q, qd)
            H_st += mass * (pts[key][0] * v[1] - pts[key][1] * v[0])

        def leg_about_hip(key):
            rel = pts[key] - pts["hip"]
            v = ca.jtimes(pts[key], q, qd)
            return self.p.m * (rel[0] * v[1] - rel[1] * v[0])

        x = ca.vertcat(q, qd)
        lin = sum(mass * ca.jtimes(pts[key], q, qd) for key, mass in masses.items())
        self.momentum_about_swing_foot = ca.Function("H_sf", [x], [H_sf], ["x"], ["H"])
        self.momentum_about_stance_foot = ca.Function("H_st", [x], [H_st], ["x"], ["H"])
        self.linear_momentum = ca.Function("p_lin", [x], [lin], ["x"], ["p"])
        self.stance_leg_momentum_about_hip = ca.Function("H_st_hip", [x], [leg_about_hip("m_st")], ["x"], ["H"])
        self.swing_leg_momentum_about_hip = ca.Function("H_sw_hip", [x], [leg_about_hip("m_sw")], ["x"], ["H"])
        self.pelvis_velocity = ca.Function("v_pelvis", [x], [ca.jtimes(pts["pelvis"], q, qd)], ["x"], ["v"])

    def _impact_function(self, variant: str, xm: ca.SX, tn: ca.DM) -> ca.Function:
        """Extended-coordinate impulse model (plastic, no slip, legs swap)."""
        q, qd = xm[:3], xm[3:]
        De = self.De(q)
        E2 = self.E2(q)
        qde_m = ca.vertcat(qd, 0, 0)
        if variant == "locked_rail":
            E = ca.vertcat(E2, ca.horzcat(0, 0, 1, 0, 0))
            target = ca.vertcat(0, 0, qd[2])
        else:
            E = E2
            target = ca.vertcat(0, 0)
        nc = E.shape[0]
        K = ca.blockcat([[De, -E.T], [E, ca.SX.zeros(nc, nc)]])
        rhs = ca.vertcat(ca.mtimes(De, qde_m), target)
        sol = ca.solve(K, rhs)
        qde_p = sol[:5]
        impulse = ca.mtimes(tn, sol[5:7])
        x_plus = ca.vertcat(q[1], q[0], q[2], qde_p[1], qde_p[0], qde_p[2])
        v_sw = ca.mtimes(tn, ca.mtimes(E2, qde_m))
        v_trail = ca.mtimes(tn, qde_p[3:5])
        return ca.Function(f"impact_{variant}", [xm], [x_plus, impulse, v_sw, v_trail],
                           ["x_minus"], ["x_plus", "impulse", "v_swing", "v_trail"])

    def impact(self, variant: str) -> ca.Function:
        """The impact map Delta of ``variant`` ("locked_rail" | "free_rail")."""
        if variant not in IMPACTS:
            raise ValueError(f"unknown impact variant {variant!r}; expected one of {IMPACTS}")
        return getattr(self, f"impact_{variant}")

    def step_length(self, q) -> float:
        """Foot-to-foot distance along the ground, ``r (sin q_st - sin q_sw)`` on level ground (m)."""
        p = np.asarray(self.swing_foot(np.asarray(q, float)[:3])).ravel()
        return float(p @ self.tangent)


def model_from_config(cfg: BipedConfig) -> WalkerModel:
    """Build the walker's casadi functions from a biped config."""
    return WalkerModel(WalkerParams.from_config(cfg))
