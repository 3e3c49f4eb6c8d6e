"""Tray design configs (``configs/trays/*.yaml``).

A tray config fixes the ball (mass ``m``, radius ``R_B``, radius of gyration
``K``), the path (radius ``R``, offset ``h`` of the plane of ball centres from
the tilt axis), the end stops (theta limits, coefficient of restitution), the
rail profile ``alpha(theta)``, the rolling resistance ``c``, gravity and the
tilt motor's hall sensor and, optionally, the tilt motor itself (``motor``: its limits,
torque constant, winding resistance and rotor inertia, used by the coupled walker) and
the mount of the tray on a walker (``mount_offset``). See docs/model.md, tray for the
conventions.

Unphysical values are refused with the key and the reason:
``R <= 0``, ``radius <= 0``, ``mass <= 0``, ``K <= 0`` or ``K > R_B``,
``|alpha| >= 90 deg`` (or a non-finite alpha) anywhere on the theta range
(checked on a dense grid), limits outside (-180, 180) deg or not increasing,
restitution outside [0, 1], ``c < 0``, ``gravity <= 0``, a table that does not
cover the theta range, a formula outside the whitelist, a motor value that is not
positive or a motor gear ratio that differs from the hall sensor's.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from coretray_cli.config.base import StrictModel, load_config
from coretray_cli.tray.alpha import alpha_profile
from coretray_cli.tray.formula import Formula, FormulaError

#: Number of theta samples on which |alpha| < 90 deg is checked.
ALPHA_CHECK_SAMPLES = 4001


def _finite(value: float, what: str = "value") -> float:
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite")
    return value


def _positive(value: float, what: str, unit: str = "") -> float:
    """``value`` if finite and > 0, else the ValueError pydantic reports for the key."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{what} must be > 0 {unit}".rstrip())
    return value


class BallConfig(StrictModel):
    """The ball: ``mass`` m (kg), ``radius`` R_B (m), ``radius_of_gyration`` K (m)."""

    mass: float = Field(description="ball mass m, kg")
    radius: float = Field(description="ball radius R_B, m")
    radius_of_gyration: Optional[float] = Field(
        default=None, description="radius of gyration K, m; null = solid sphere sqrt(2/5) R_B")

    @field_validator("mass", "radius")
    @classmethod
    def _positive(cls, v: float, info: ValidationInfo) -> float:
        return _positive(v, info.field_name, {"mass": "kg", "radius": "m"}[info.field_name])

    @field_validator("radius_of_gyration")
    @classmethod
    def _gyration(cls, v: Optional[float], info: ValidationInfo) -> Optional[float]:
        if v is None:
            return v
        _positive(v, "radius_of_gyration", "m")
        r_b = info.data.get("radius")
        if r_b is not None and v > r_b:
            raise ValueError(f"radius_of_gyration K = {v} m exceeds the ball radius "
                             f"R_B = {r_b} m (no mass distribution inside the ball gives that)")
        return v

    @property
    def K(self) -> float:
        """Radius of gyration K (m); solid sphere sqrt(2/5) R_B when not given."""
        if self.radius_of_gyration is None:
            return math.sqrt(2.0 / 5.0) * self.radius
        return self.radius_of_gyration


class AlphaTableConfig(StrictModel):
    """alpha(theta) as a table, interpolated by a C2 cubic spline (degrees)."""

    theta_deg: list[float] = Field(description="theta nodes, strictly increasing, deg")
    alpha_deg: list[float] = Field(description="alpha at the nodes, deg")

    @model_validator(mode="after")
    def _shape(self) -> "AlphaTableConfig":
        if len(self.theta_deg) < 2:
            raise ValueError("table needs at least 2 points")
        if len(self.theta_deg) != len(self.alpha_deg):
            raise ValueError(f"theta_deg has {len(self.theta_deg)} entries but alpha_deg "
                             f"has {len(self.alpha_deg)}")
        if not all(math.isfinite(v) for v in self.theta_deg + self.alpha_deg):
            raise ValueError("table values must be finite")
        if any(b <= a for a, b in zip(self.theta_deg, self.theta_deg[1:])):
            raise ValueError("theta_deg must be strictly increasing")
        return self


class AlphaConfig(StrictModel):
    """Rail contact half-angle alpha(theta): exactly one of the four forms."""

    value_deg: Optional[float] = Field(default=None, description="constant alpha, deg")
    coefficients: Optional[list[float]] = Field(
        default=None, description="rad; alpha = a0 + a1 cos(theta) + a2 cos(2 theta) + ...")
    table: Optional[AlphaTableConfig] = Field(default=None, description="theta_deg/alpha_deg")
    formula: Optional[str] = Field(default=None, description="expression in theta (rad) giving rad")

    @field_validator("coefficients")
    @classmethod
    def _coefficients(cls, v: Optional[list[float]]) -> Optional[list[float]]:
        if v is not None:
            if not v:
                raise ValueError("coefficients must not be empty")
            if not all(math.isfinite(a) for a in v):
                raise ValueError("coefficients must be finite")
        return v

    @field_validator("formula")
    @classmethod
    def _formula(cls, v: Optional[str]) -> Optional[str]:
        if v is not None:
            try:
                Formula(v)
            except FormulaError as exc:
                raise ValueError(str(exc)) from None
        return v

    @model_validator(mode="after")
    def _one_form(self) -> "AlphaConfig":
        given = [k for k in ("value_deg", "coefficients", "table", "formula")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of value_deg, coefficients, table, formula"
                             + (f" (got {', '.join(given)})" if given else ""))
        return self


class TrayShapeConfig(StrictModel):
    """The tray: circular path of radius R at height h, end stops and rails."""

    R: float = Field(description="radius of the path of ball centres, m")
    h: float = Field(description="tilt axis to plane of ball centres, m")
    theta_limits_deg: tuple[float, float] = Field(description="tray ends [lower, upper], deg")
    restitution: float = Field(description="coefficient of restitution at the ends, 1")
    alpha: AlphaConfig

    @field_validator("R")
    @classmethod
    def _R(cls, v: float) -> float:
        return _positive(v, "R", "m")

    @field_validator("h")
    @classmethod
    def _h(cls, v: float) -> float:
        return _finite(v, "h")

    @field_validator("theta_limits_deg")
    @classmethod
    def _limits(cls, v: tuple[float, float]) -> tuple[float, float]:
        lo, hi = v
        if not all(math.isfinite(x) and -180.0 < x < 180.0 for x in v):
            raise ValueError("theta limits must lie inside (-180, 180) deg")
        if not lo < hi:
            raise ValueError(f"theta limits must be increasing (got [{lo}, {hi}])")
        return v

    @field_validator("restitution")
    @classmethod
    def _restitution(cls, v: float) -> float:
        if not (math.isfinite(v) and 0.0 <= v <= 1.0):
            raise ValueError("restitution must lie in [0, 1]")
        return v

    @field_validator("alpha")
    @classmethod
    def _alpha_range(cls, v: AlphaConfig, info: ValidationInfo) -> AlphaConfig:
        limits = info.data.get("theta_limits_deg")
        if limits is None:
            return v
        lo, hi = (math.radians(x) for x in limits)
        if v.table is not None:
            t_lo, t_hi = math.radians(v.table.theta_deg[0]), math.radians(v.table.theta_deg[-1])
            if t_lo > lo + 1e-12 or t_hi < hi - 1e-12:
                raise ValueError(f"table covers theta [{v.table.theta_deg[0]}, "
                                 f"{v.table.theta_deg[-1]}] deg but the tray ends are at "
                                 f"{list(limits)} deg")
        theta = np.linspace(lo, hi, ALPHA_CHECK_SAMPLES)
        if v.table is not None:
            nodes = np.radians(v.table.theta_deg)
            theta = np.union1d(theta, nodes[(nodes >= lo) & (nodes <= hi)])
        alpha = alpha_profile(v).numpy(theta)
        bad = ~np.isfinite(alpha)
        if bad.any():
            raise ValueError(f"alpha is not finite at theta = "
                             f"{math.degrees(theta[bad][0]):.6g} deg")
        worst = int(np.argmax(np.abs(alpha)))
        if abs(alpha[worst]) >= math.pi / 2:
            raise ValueError(f"|alpha| = {math.degrees(abs(alpha[worst])):.6g} deg >= 90 deg at "
                             f"theta = {math.degrees(theta[worst]):.6g} deg (the ball would fall "
                             "between the rails)")
        return v

    @property
    def theta_limits(self) -> tuple[float, float]:
        """Tray ends (rad)."""
        return math.radians(self.theta_limits_deg[0]), math.radians(self.theta_limits_deg[1])


class DampingConfig(StrictModel):
    """Viscous rolling resistance on theta."""

    c: float = Field(description="rolling resistance c, N m s/rad")

    @field_validator("c")
    @classmethod
    def _c(cls, v: float) -> float:
        if not (math.isfinite(v) and v >= 0):
            raise ValueError("c must be >= 0 N m s/rad")
        return v


class HallConfig(StrictModel):
    """Tilt motor hall sensor: phi = 2 pi counts / (counts_per_motor_rev * gear_ratio)."""

    counts_per_motor_rev: float = Field(description="hall counts per motor revolution, 1")
    gear_ratio: float = Field(description="motor revolutions per tray revolution (264), 1")

    @field_validator("counts_per_motor_rev", "gear_ratio")
    @classmethod
    def _positive(cls, v: float, info: ValidationInfo) -> float:
        return _positive(v, info.field_name)

    @property
    def rad_per_count(self) -> float:
        """Tilt per hall count (rad)."""
        return 2.0 * math.pi / (self.counts_per_motor_rev * self.gear_ratio)


class MotorConfig(StrictModel):
    """The tilt motor and its gearbox (coupled walker, ``coretray design``).

    Torques and speeds at the motor shaft as a datasheet gives them; the tray sees
    ``gear_ratio`` times the torque at ``1 / gear_ratio`` of the speed (an ideal gearbox).
    Every key is required: there is no default motor.
    """

    name: str = Field(default="", description="make and model, free text")
    gear_ratio: float = Field(description="motor revolutions per tray revolution, 1")
    rated_torque: float = Field(description="continuous torque at the motor shaft, N m")
    peak_torque: float = Field(description="peak (intermittent) torque at the motor shaft, N m")
    no_load_speed: float = Field(description="no-load speed at the rated voltage (at the motor shaft), rad/s")
    torque_constant: float = Field(description="k_t (equal to the back-EMF constant in V s/rad), N m/A")
    winding_resistance: float = Field(description="terminal (line-to-line) resistance R, Ohm")
    rotor_inertia: float = Field(description="rotor inertia J_r about its axis, kg m^2")

    @field_validator("gear_ratio", "rated_torque", "peak_torque", "no_load_speed",
                     "torque_constant", "winding_resistance", "rotor_inertia")
    @classmethod
    def _positive(cls, v: float, info: ValidationInfo) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{info.field_name} must be > 0")
        return v

    @model_validator(mode="after")
    def _peak(self) -> "MotorConfig":
        if self.peak_torque < self.rated_torque:
            raise ValueError(f"peak_torque {self.peak_torque} N m is below rated_torque "
                             f"{self.rated_torque} N m")
        return self


class TrayConfig(StrictModel):
    """A complete tray design (the ``configs/trays/*.yaml`` files)."""

    name: str = Field(description="short name of the design")
    description: str = Field(default="", description="free text")
    ball: BallConfig
    tray: TrayShapeConfig
    damping: DampingConfig
    gravity: float = Field(description="gravitational acceleration g, m/s^2")
    hall: HallConfig
    motor: Optional[MotorConfig] = Field(
        default=None, description="the tilt motor (needed by the coupled walker and design)")
    mount_offset: Optional[float] = Field(
        default=None, description="from the hip along the pelvis to the tilt axis's x = 0 on a walker "
                                  "(null: the biped config's mount_offset), m")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("name must not be empty")
        return v

    @field_validator("gravity")
    @classmethod
    def _gravity(cls, v: float) -> float:
        return _positive(v, "gravity", "m/s^2")

    @field_validator("mount_offset")
    @classmethod
    def _mount(cls, v: Optional[float]) -> Optional[float]:
        return v if v is None else _finite(v, "mount_offset")

    @field_validator("motor")
    @classmethod
    def _motor_gear(cls, v: Optional[MotorConfig], info: ValidationInfo) -> Optional[MotorConfig]:
        hall = info.data.get("hall")
        if v is not None and hall is not None and abs(v.gear_ratio - hall.gear_ratio) > 1e-9:
            raise ValueError(f"gear_ratio {v.gear_ratio:g} differs from hall.gear_ratio "
                             f"{hall.gear_ratio:g} (one gearbox drives the tilt)")
        return v

    def dynamics_key(self) -> str:
        """A string identifying everything the equations of motion depend on (not c)."""
        return self.model_dump_json(include={"ball", "tray", "gravity"})


def load_tray(path: str | Path) -> TrayConfig:
    """Load and validate the tray config YAML at ``path``; errors are InputError naming
    file and key."""
    return load_config(path, TrayConfig)
