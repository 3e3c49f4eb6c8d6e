"""The tilt motor behind its gearbox: reflected inertia, limits and electrical power.

A brushless DC motor (torque constant ``k_t``, terminal resistance ``R``, rotor inertia
``J_r``) drives the tray's tilt axis through an ideal gearbox of ratio ``N``. Everything
here takes the torque ``tau`` at the tray (the gearbox output, N m) and the tilt rate
``phidot`` (rad/s), and works on numbers, numpy arrays and casadi symbols alike:

    motor torque    tau_m = tau / N                 motor speed   omega_m = N phidot
    current         i = tau_m / k_t                 voltage       v = R i + k_t omega_m
    electrical power at the motor's terminals   P = tau_m omega_m + R i^2 = tau phidot + R (tau / (N k_t))^2

The rotor's inertia seen at the tray is ``N^2 J_r`` (it is in the coupled walker's mass
matrix, so ``tau`` is the torque the motor's current produces, reflected through the
gearbox, of which ``N^2 J_r phiddot`` spins the rotor).

Regeneration. ``P < 0`` when the tray drives the motor harder than the winding loses
(braking): the motor then returns power to its supply. coretray reports both the signed
electrical energy (regeneration credited in full, a battery that takes charge back) and
the energy drawn, ``integral of max(P, 0)`` (nothing credited, a supply that cannot take
charge back and burns it in a brake resistor). The drawn energy is the default cost: it
assumes nothing about the supply.

Limits (:meth:`Motor.envelope`): the peak torque, the no-load speed and the supply
voltage ``|v| <= k_t omega_0`` (the voltage that spins the unloaded motor at its no-load
speed ``omega_0``), which is the familiar torque-speed line from the stall torque
``k_t^2 omega_0 / R`` down to ``omega_0`` in each quadrant; the RMS torque over a gait is
held to the rated (continuous) torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import trapezoid


#: Relative slack of :meth:`Motor.report`'s ``within_limits`` (a converged solve's tolerance).
LIMIT_TOL = 1e-6


@dataclass(frozen=True)
class Motor:
    """Tilt motor and gearbox (SI; torques and speeds at the motor shaft, as on a datasheet).

    ``gear_ratio`` N (1), ``rated_torque`` and ``peak_torque`` (N m), ``no_load_speed``
    omega_0 (rad/s), ``torque_constant`` k_t (N m/A), ``winding_resistance`` R (ohm),
    ``rotor_inertia`` J_r (kg m^2).
    """

    gear_ratio: float
    rated_torque: float
    peak_torque: float
    no_load_speed: float
    torque_constant: float
    winding_resistance: float
    rotor_inertia: float
    name: str = ""

    @classmethod
    def from_config(cls, cfg: Any) -> "Motor":
        """From a tray config's ``motor`` block ``cfg`` (:class:`~coretray_cli.config.tray.MotorConfig`)."""
        return cls(gear_ratio=cfg.gear_ratio, rated_torque=cfg.rated_torque, peak_torque=cfg.peak_torque,
                   no_load_speed=cfg.no_load_speed, torque_constant=cfg.torque_constant,
                   winding_resistance=cfg.winding_resistance, rotor_inertia=cfg.rotor_inertia,
                   name=cfg.name)

    # --- seen from the tray -----------------------------------------------------------------
    @property
    def reflected_inertia(self) -> float:
        """``N^2 J_r`` (kg m^2): the rotor's inertia about the tilt axis."""
        return self.gear_ratio ** 2 * self.rotor_inertia

    @property
    def peak_tray_torque(self) -> float:
        """``N tau_peak`` (N m at the tray)."""
        return self.gear_ratio * self.peak_torque

    @property
    def rated_tray_torque(self) -> float:
        """``N tau_rated`` (N m at the tray): the bound on the RMS tilt torque."""
        return self.gear_ratio * self.rated_torque

    @property
    def max_tilt_rate(self) -> float:
        """``omega_0 / N`` (rad/s): the tilt rate at the motor's no-load speed."""
        return self.no_load_speed / self.gear_ratio

    @property
    def supply_voltage(self) -> float:
        """``k_t omega_0`` (V): the voltage the envelope's torque-speed line is drawn for."""
        return self.torque_constant * self.no_load_speed

    @property
    def stall_tray_torque(self) -> float:
        """``N k_t^2 omega_0 / R`` (N m at the tray): the torque-speed line at zero speed."""
        return self.gear_ratio * self.torque_constant * self.supply_voltage / self.winding_resistance

    # --- electrical side --------------------------------------------------------------------
    def current(self, tau: Any) -> Any:
        """Winding current ``i = tau / (N k_t)`` (A) for the tray torque ``tau`` (N m)."""
        return tau / (self.gear_ratio * self.torque_constant)

    def voltage(self, tau: Any, phidot: Any) -> Any:
        """Terminal voltage ``R i + k_t N phidot`` (V) for the tray torque ``tau`` (N m) and ``phidot`` (rad/s)."""
        return self.winding_resistance * self.current(tau) + self.torque_constant * self.gear_ratio * phidot

    def electrical_power(self, tau: Any, phidot: Any) -> Any:
        """``P = tau phidot + R (tau / (N k_t))^2`` (W); negative while regenerating."""
        return tau * phidot + self.winding_resistance * self.current(tau) ** 2

    def envelope(self, tau: Any, phidot: Any) -> list:
        """The motor's limits as expressions ``g <= 0`` (each normalised by its limit, 1):
        ``+-tau`` against the peak torque, ``+-v`` against the supply voltage; the tilt rate's
        bound ``|phidot| <= omega_0 / N`` is a plain box (:attr:`max_tilt_rate`)."""
        tp, vs = self.peak_tray_torque, self.supply_voltage
        v = self.voltage(tau, phidot)
        return [tau / tp - 1.0, -tau / tp - 1.0, v / vs - 1.0, -v / vs - 1.0]

    def report(self, t: np.ndarray, tau: np.ndarray, phidot: np.ndarray, integrate=None) -> dict:
        """Peak and RMS torque, peak speed, power and energy of a sampled tilt ``tau`` (N m at the tray),
        ``phidot`` (rad/s) over ``t`` (s),
        each beside its limit (SI; torques at the tray, N m; ``*_fraction`` of the limit, 1).

        ``integrate(t, v)`` integrates samples over time (default the trapezoidal rule; a
        collocated gait passes its own quadrature). ``within_limits`` allows the relative
        slack :data:`LIMIT_TOL` of a converged solve.
        """
        t, tau, phidot = (np.asarray(a, float).ravel() for a in (t, tau, phidot))
        integrate = integrate or (lambda tt, vv: float(trapezoid(vv, tt)))
        span = float(t[-1] - t[0])
        P = np.asarray(self.electrical_power(tau, phidot), float)
        v = np.asarray(self.voltage(tau, phidot), float)
        rms = float(np.sqrt(max(integrate(t, tau ** 2), 0.0) / span)) if span > 0 else float(abs(tau[0]))
        e_signed = float(integrate(t, P))
        e_drawn = float(integrate(t, np.maximum(P, 0.0)))
        out = dict(
            peak_torque=float(np.max(np.abs(tau))), rms_torque=rms,
            peak_tilt_rate=float(np.max(np.abs(phidot))),
            peak_voltage=float(np.max(np.abs(v))),
            mechanical_work=float(integrate(t, tau * phidot)),
            electrical_energy_signed=e_signed, electrical_energy_drawn=e_drawn,
            mean_power_signed=e_signed / span if span > 0 else 0.0,
            mean_power_drawn=e_drawn / span if span > 0 else 0.0,
            peak_power=float(np.max(P)),
        )
        out.update(peak_torque_fraction=out["peak_torque"] / self.peak_tray_torque,
                   rms_torque_fraction=rms / self.rated_tray_torque,
                   tilt_rate_fraction=out["peak_tilt_rate"] / self.max_tilt_rate,
                   voltage_fraction=out["peak_voltage"] / self.supply_voltage)
        out["within_limits"] = bool(max(out["peak_torque_fraction"], out["rms_torque_fraction"],
                                        out["tilt_rate_fraction"], out["voltage_fraction"]) <= 1.0 + LIMIT_TOL)
        return out
