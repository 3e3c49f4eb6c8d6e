"""Biped (pelvis-mass compass walker) config: the paper's Table II and the gait options.

The walker of docs/model.md: stance leg, swing leg (point masses ``m`` at distance
``a`` from the foot, legs of length ``r``) and a pelvis mass ``M_t`` on a rail
through the hip at displacement ``d_t``. What holds the rail is the ``pelvis``
block (docs/model.md, pelvis models: ``level``, ``bisecting`` (default) or ``torso`` with its link).
``mount_offset`` is the rail position of the tray's ``x = 0``, so that
``d_t_des(s) = mount_offset + PS(s)``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from coretray_cli.config.base import StrictModel, load_config


def _interval(v: tuple[float, float], what: str) -> tuple[float, float]:
    lo, hi = v
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{what} bounds must be finite")
    if lo >= hi:
        raise ValueError(f"{what} lower bound {lo} must be below the upper bound {hi}")
    return v


def _upright(v: tuple[float, float], what: str, where: str) -> tuple[float, float]:
    """Angle bounds (deg) within +-90 deg: beyond, ``what`` is upside down (``where``)."""
    if v[0] < -90.0 or v[1] > 90.0:
        raise ValueError(f"{what} angles beyond +-90 deg put {where}")
    return v


def _radians(v: tuple[float, float]) -> tuple[float, float]:
    return (math.radians(v[0]), math.radians(v[1]))


class Bounds(StrictModel):
    """Box bounds of Table II (states and inputs)."""

    q_deg: tuple[float, float] = (-90.0, 90.0)        #: leg angles q_st, q_sw (deg)
    qdot: tuple[float, float] = (-5.0, 5.0)           #: leg angle rates (rad/s)
    d_t: tuple[float, float] = (-0.1, 0.5)            #: pelvis displacement (m)
    d_t_dot: tuple[float, float] = (-5.0, 5.0)        #: pelvis velocity (m/s)
    u1: tuple[float, float] = (-100.0, 100.0)         #: hip torque (N m)
    u2: tuple[float, float] = (-100.0, 100.0)         #: rail force on the pelvis mass (N)

    @field_validator("q_deg", "qdot", "d_t", "d_t_dot", "u1", "u2")
    @classmethod
    def _check(cls, v, info):
        return _interval(v, info.field_name)

    @field_validator("q_deg")
    @classmethod
    def _q_range(cls, v):
        return _upright(v, "leg", "the hip below the foot")

    @property
    def q(self) -> tuple[float, float]:
        """Leg angle bounds (rad)."""
        return _radians(self.q_deg)


class StrikeMargins(StrictModel):
    """Margins of the physically valid heel strike (docs/model.md)."""

    min_descent_speed: float = Field(1e-3, ge=0.0)   #: swing foot normal speed into the ground (m/s)
    min_liftoff_speed: float = Field(1e-3, ge=0.0)   #: trailing foot normal speed away after impact (m/s)
    min_normal_impulse: float = Field(0.0, ge=0.0)   #: normal ground impulse (N s)


class InitialGuess(StrictModel):
    """The paper's initial states; ``t_f`` null estimates it from the stance-leg swing."""

    x0: tuple[float, float, float, float, float, float] = (-0.17, 0.34, 0.25, 1.45, 0.53, -0.39)
    xf: tuple[float, float, float, float, float, float] = (0.34, -0.17, 0.25, 1.66, -3.25, -0.42)
    t_f: float | None = Field(None, gt=0.0)          #: s


class TorsoConfig(StrictModel):
    """Torso link of the ``torso`` pelvis model (docs/model.md, pelvis models); the rail is fixed perpendicular to it."""

    mass: float = Field(..., gt=0.0)                 #: m_T (kg)
    length: float = Field(..., gt=0.0)               #: l_T, hip to the torso's centre of mass (m)
    inertia: float = Field(..., gt=0.0)              #: J_T about the torso's centre of mass (kg m^2)
    torque_bounds: tuple[float, float] = (-100.0, 100.0)   #: each hip torque, torso to leg (N m)
    angle_deg: tuple[float, float] = (-90.0, 90.0)   #: torso angle q_T from the vertical (deg)

    @field_validator("torque_bounds", "angle_deg")
    @classmethod
    def _check(cls, v, info):
        return _interval(v, info.field_name)

    @field_validator("angle_deg")
    @classmethod
    def _angle(cls, v):
        return _upright(v, "torso", "the torso below the hip")

    @property
    def angle(self) -> tuple[float, float]:
        """Torso angle bounds (rad)."""
        return _radians(self.angle_deg)


class PelvisConfig(StrictModel):
    """What holds the pelvis mass's rail (docs/model.md, pelvis models)."""

    model: Literal["level", "bisecting", "torso"] = "bisecting"
    torso: TorsoConfig | None = None                 #: required by the torso model

    @model_validator(mode="after")
    def _torso(self):
        if self.model == "torso" and self.torso is None:
            raise ValueError("the torso model needs a torso block (mass, length, inertia)")
        return self


class BipedConfig(StrictModel):
    """Walker parameters, Table II bounds and the gait problem's options (SI units)."""

    name: str = "biped"
    description: str = ""
    M_t: float = Field(..., gt=0.0)                  #: pelvis mass (kg)
    m: float = Field(..., gt=0.0)                    #: mass of each leg (kg)
    r: float = Field(..., gt=0.0)                    #: leg length (m)
    a: float = Field(..., ge=0.0)                    #: leg mass distance from the foot (m)
    gravity: float = Field(9.81, gt=0.0)             #: m/s^2
    slope_deg: float = Field(0.0, gt=-30.0, lt=30.0) #: ground slope gamma, falling towards +x (deg)
    mu: float = Field(0.6, gt=0.0)                   #: friction coefficient at the feet
    mount_offset: float = 0.2                        #: rail position of the tray's x = 0 (m)
    impact: Literal["locked_rail", "free_rail"] = "locked_rail"
    pelvis: PelvisConfig = PelvisConfig()
    step_time: tuple[float, float] = (0.2, 4.0)      #: bounds on the step time t_f (s)
    min_normal_force: float = Field(0.1, ge=0.0)     #: margin of F_N > 0 (N)
    bounds: Bounds = Bounds()
    strike: StrikeMargins = StrikeMargins()
    initial_guess: InitialGuess = InitialGuess()

    @field_validator("step_time")
    @classmethod
    def _step_time(cls, v):
        _interval(v, "step_time")
        if v[0] <= 0.0:
            raise ValueError("step time must be positive")
        return v

    @model_validator(mode="after")
    def _geometry(self):
        if self.a > self.r:
            raise ValueError(f"a = {self.a} m puts the leg mass beyond the leg length r = {self.r} m")
        lo, hi = self.bounds.d_t
        if not lo <= self.mount_offset <= hi:
            raise ValueError(f"mount_offset {self.mount_offset} m lies outside the d_t bounds [{lo}, {hi}] m")
        return self

    @property
    def gamma(self) -> float:
        """Ground slope (rad)."""
        return math.radians(self.slope_deg)


def load_biped(path: str | Path) -> BipedConfig:
    """Load and validate the biped YAML file at ``path`` (errors as InputError naming the key)."""
    return load_config(path, BipedConfig)
