"""Ball-tray equations of motion from the Lagrangian by automatic differentiation.

Generalised coordinates ``q = [theta, phi]`` (docs/model.md, tray). The ball centre is
``r = Rx(phi) p(theta)`` with ``p = (x(theta), y(theta), h)`` in the tray frame
(its velocity is formed in tray-frame components, ``p' thetadot + phidot e_x x p``);
its angular velocity is ``w = phidot e_x + w_rel n`` with ``n = z x t`` (``t`` the
unit tangent of the path) and the no-slip spin on two rails
``w_rel = |p'(theta)| thetadot / (R_B cos alpha(theta))``. Then

    T = 1/2 m |rdot|^2 + 1/2 m K^2 |w|^2,      V = m g z_world,

and casadi differentiates ``L = T - V`` symbolically:

    M(q) = d^2 T / dqdot^2,
    h(q, qdot) = (d/dq dT/dqdot) qdot - dT/dq        (Coriolis/centripetal),
    G(q) = dV/dq,

    M qddot + h + G = [-c thetadot, tau].

phi(t) is prescribed, so the first row gives thetaddot and the second the
tilt torque ``tau`` the motor must supply. Nothing here is specific to the
circular tray or a constant alpha: any :class:`~coretray_cli.tray.geometry.TrayPath`
and alpha(theta) work. The casadi Functions are built once per tray design
(:func:`tray_dynamics` caches them by the config's dynamics key).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from coretray_cli.cache import BoundedCache
from coretray_cli.tray.geometry import TrayGeometry, TrayPath


class TrayDynamics:
    """Compiled casadi functions of the ball-tray dynamics for one tray design: the tray
    config ``cfg`` and its ``path`` (default: the config's circle).

    Attributes (casadi Functions, SX, scalar arguments unless noted)
    ----------------------------------------------------------------
    terms(q[2], qdot[2]) -> M[2x2], h[2], G[2]
    theta_ddot(theta, thetadot, phi, phidot, phiddot, c) -> thetaddot (rad/s^2)
    tilt_torque(theta, thetadot, thetaddot, phi, phidot, phiddot) -> tau (N m)
    energy(q[2], qdot[2]) -> T, V (J)
    """

    def __init__(self, cfg: Any, path: TrayPath | None = None):
        self.cfg = cfg
        self.geometry = TrayGeometry(cfg, path)
        m, R_B, K, g = cfg.ball.mass, cfg.ball.radius, cfg.ball.K, cfg.gravity
        self.m, self.R_B, self.K, self.g = m, R_B, K, g
        h = self.geometry.h

        th, ph, thd, phd = (ca.SX.sym(n) for n in ("theta", "phi", "thetadot", "phidot"))
        thdd, phdd, c = ca.SX.sym("thetaddot"), ca.SX.sym("phiddot"), ca.SX.sym("c")
        q, qd = ca.vertcat(th, ph), ca.vertcat(thd, phd)

        xy = self.geometry.path.point(th)
        p = ca.vertcat(xy[0], xy[1], h)
        dp = ca.jacobian(p, th)
        # Velocity of the centre in tray-frame components, Rx(phi)^T rdot = p' thetadot +
        # phidot e_x x p (same |v| as in the world frame, without sin^2 + cos^2 terms).
        v = dp * thd + ca.cross(ca.vertcat(phd, 0, 0), p)
        speed = ca.norm_2(dp)
        n_hat = ca.vertcat(-dp[1], dp[0], 0) / speed  # z x t, in the tray frame
        # alpha is validated on the tray's theta range; the integrator may step a
        # little past an end before the event is located, so clamp its argument.
        lo, hi = self.geometry.theta_limits
        alpha = self.geometry.alpha_profile.casadi(ca.fmin(ca.fmax(th, lo), hi))
        w_rel = speed * thd / (R_B * ca.cos(alpha))
        w = ca.vertcat(phd, 0, 0) + w_rel * n_hat  # tray frame; e_x is the same in both

        T = 0.5 * m * ca.dot(v, v) + 0.5 * m * K ** 2 * ca.dot(w, w)
        V = m * g * (ca.sin(ph) * p[1] + ca.cos(ph) * p[2])  # m g z_world, r = Rx(phi) p
        M = ca.hessian(T, qd)[0]
        dT_dqd = ca.gradient(T, qd)
        hv = ca.mtimes(ca.jacobian(dT_dqd, q), qd) - ca.gradient(T, q)
        G = ca.gradient(V, q)

        # phi prescribed: theta row gives thetaddot, phi row gives the tilt torque.
        acc = (-c * thd - hv[0] - G[0] - M[0, 1] * phdd) / M[0, 0]
        tau = M[1, 0] * thdd + M[1, 1] * phdd + hv[1] + G[1]

        fopts = {"cse": True}
        self.terms = ca.Function("terms", [q, qd], [M, hv, G], ["q", "qdot"], ["M", "h", "G"],
                                 fopts)
        self.theta_ddot = ca.Function("theta_ddot", [th, thd, ph, phd, phdd, c], [acc],
                                      ["theta", "thetadot", "phi", "phidot", "phiddot", "c"],
                                      ["thetaddot"], fopts)
        self.tilt_torque = ca.Function("tilt_torque", [th, thd, thdd, ph, phd, phdd], [tau],
                                       ["theta", "thetadot", "thetaddot", "phi", "phidot",
                                        "phiddot"], ["tau"], fopts)
        self.energy = ca.Function("energy", [q, qd], [T, V], ["q", "qdot"], ["T", "V"], fopts)
        # thetaddot (zero while the ball rests at an end) and the torque in one pass
        rest = ca.SX.sym("resting")
        acc_r = ca.if_else(rest > 0.5, 0, acc)
        self.accel_and_torque = ca.Function(
            "accel_and_torque", [th, thd, ph, phd, phdd, c, rest],
            [acc_r, ca.substitute(tau, thdd, acc_r)],
            ["theta", "thetadot", "phi", "phidot", "phiddot", "c", "resting"],
            ["thetaddot", "tau"], fopts)
        self._maps = BoundedCache(64)   # mapped functions by (name, sample count)

    def _mapped(self, name: str, n: int) -> ca.Function:
        return self._maps.get_or_make((name, n), lambda: getattr(self, name).map(n))

    def _eval(self, name: str, *args: Any) -> list[np.ndarray]:
        arrays = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in args])
        n = arrays[0].size
        out = self._mapped(name, n)(*[a.reshape(1, n) for a in arrays])
        out = out if isinstance(out, (list, tuple)) else [out]
        return [np.asarray(o).reshape(-1, n) for o in out]

    # Numeric, vectorised evaluation (arrays broadcast against each other).
    def theta_ddot_num(self, theta: Any, thetadot: Any, phi: Any, phidot: Any, phiddot: Any,
                       c: float) -> np.ndarray:
        """thetaddot (rad/s^2) from the theta equation at theta (rad), thetadot (rad/s),
        phi (rad), phidot (rad/s), phiddot (rad/s^2), rolling resistance c (N m s/rad)."""
        return self._eval("theta_ddot", theta, thetadot, phi, phidot, phiddot, c)[0].ravel()

    def tilt_torque_num(self, theta: Any, thetadot: Any, thetaddot: Any, phi: Any,
                        phidot: Any, phiddot: Any) -> np.ndarray:
        """Tilt torque tau (N m) the motor applies, from the phi equation at theta (rad),
        thetadot (rad/s), thetaddot (rad/s^2), phi (rad), phidot (rad/s), phiddot (rad/s^2)."""
        return self._eval("tilt_torque", theta, thetadot, thetaddot, phi, phidot,
                          phiddot)[0].ravel()

    def accel_and_torque_num(self, theta: Any, thetadot: Any, phi: Any, phidot: Any,
                             phiddot: Any, c: float, resting: Any = 0.0
                             ) -> tuple[np.ndarray, np.ndarray]:
        """thetaddot (rad/s^2; 0 where ``resting``) and tilt torque tau (N m) together, at
        theta (rad), thetadot (rad/s), phi (rad), phidot (rad/s), phiddot (rad/s^2) and
        rolling resistance c (N m s/rad)."""
        acc, tau = self._eval("accel_and_torque", theta, thetadot, phi, phidot, phiddot, c,
                              np.asarray(resting, dtype=float))
        return acc.ravel(), tau.ravel()

    def energy_num(self, theta: Any, thetadot: Any, phi: Any, phidot: Any) -> np.ndarray:
        """Total energy T + V (J) of the ball at theta (rad), thetadot (rad/s), phi (rad),
        phidot (rad/s)."""
        arrays = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in
                                       (theta, thetadot, phi, phidot)])
        n = arrays[0].size
        q = np.vstack([arrays[0].ravel(), arrays[2].ravel()])
        qd = np.vstack([arrays[1].ravel(), arrays[3].ravel()])
        T, V = self._mapped("energy", n)(q, qd)
        return (np.asarray(T) + np.asarray(V)).ravel()

    def mass_matrix(self, theta: float, phi: float = 0.0) -> np.ndarray:
        """M(q) (kg m^2) at one configuration q = (theta, phi) (rad)."""
        M, _, _ = self.terms([theta, phi], [0.0, 0.0])
        return np.asarray(M)

    def small_oscillation_omega(self, phi: float) -> float:
        """docs/model.md's omega (rad/s) about theta = 0 at constant phi < 0 (circular tray)."""
        R = self.cfg.tray.R
        alpha0 = float(self.geometry.alpha(0.0))
        return float(np.sqrt(self.g * abs(np.sin(phi)) /
                             (R * (1 + self.K ** 2 / (np.cos(alpha0) ** 2 * self.R_B ** 2)))))


#: Tray designs whose dynamics are kept.
_DESIGNS = BoundedCache(32)


def tray_dynamics(cfg: Any) -> TrayDynamics:
    """The (cached) dynamics of the tray config ``cfg``'s circular path; built once per design."""
    return _DESIGNS.get_or_make(cfg.dynamics_key(), lambda: TrayDynamics(cfg))


__all__ = ["TrayDynamics", "tray_dynamics"]
