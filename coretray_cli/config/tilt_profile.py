"""Synthetic experiment profiles for `coretray synth`: the tilt phi(t), the ball's start and
the video to make.

Times are on the hall log's clock (s): the tilt starts at t = 0, the first video frame is
at ``video.time_offset``. Example (``configs/tilt/release.yaml``)::

    name: release
    kind: release                 # end_to_end | reversing | release | custom
    theta0_deg: 45                # ball start (deg)
    release_time: 1.0             # s; ball held at theta0 until then (null: free from t = 0)
    tilt: {kind: constant, phi_deg: -8}
    hall_rate: 200                # Hz
    video: {duration: 16, time_offset: 0.5, fps: 30, noise: 2.5}

Tilt forms (``tilt.kind``), each giving phi, phidot, phiddot analytically:

* ``constant``: ``phi_deg``.
* ``sinusoid``: ``phi = offset + A e(t) sin(2 pi f t + phase)``, ``offset_deg``,
  ``amplitude_deg`` (A), ``frequency`` (Hz), ``phase_deg``, ``ramp`` (s; e(t) rises from 0 to 1
  over [0, ramp] along a quintic smoothstep; 0 = full amplitude at once).
* ``steps``: ``phi_deg`` (n + 1 levels), ``times`` (n step centres, s), ``transition`` (s):
  each step is a quintic smoothstep (C2) of that duration centred at its time.
* ``csv``: ``path`` (relative to the profile) of a CSV with ``t`` (s) and ``phi`` (rad) or
  hall ``counts``; smoothed like a hall log.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Field, model_validator

from coretray_cli.config.base import StrictModel, load_config
from coretray_cli.config.footage import FootageSettings

RUN_KINDS = ("end_to_end", "reversing", "release", "custom")


def smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep S(x) = 10x^3 - 15x^4 + 6x^5 on [0, 1] (0 before, 1 after),
    with S' and S''; C2 at both ends."""
    x = np.clip(x, 0.0, 1.0)
    s = x ** 3 * (10 - 15 * x + 6 * x * x)
    ds = 30 * x * x * (1 - x) ** 2
    dds = 60 * x * (1 - x) * (1 - 2 * x)
    return s, ds, dds


class ConstantTilt(StrictModel):
    """phi(t) = phi_deg (deg in YAML; rad out)."""

    kind: Literal["constant"]
    phi_deg: float = Field(ge=-45, le=45)

    def phi(self, t):
        return np.full(np.shape(t), math.radians(self.phi_deg))

    def phi_dot(self, t):
        return np.zeros(np.shape(t))

    def phi_ddot(self, t):
        return np.zeros(np.shape(t))


class SinusoidTilt(StrictModel):
    """phi(t) = offset + A e(t) sin(2 pi f t + phase) (rad), e a smooth ramp-in over ``ramp`` s."""

    kind: Literal["sinusoid"]
    offset_deg: float = Field(0.0, ge=-45, le=45)
    amplitude_deg: float = Field(ge=0, le=45)
    frequency: float = Field(gt=0, le=20, description="Hz")
    phase_deg: float = 0.0
    ramp: float = Field(0.0, ge=0, description="s")

    def _parts(self, t):
        t = np.asarray(t, dtype=float)
        A, w = math.radians(self.amplitude_deg), 2 * math.pi * self.frequency
        arg = w * t + math.radians(self.phase_deg)
        if self.ramp > 0:
            e, de, dde = smoothstep(t / self.ramp)
            de, dde = de / self.ramp, dde / self.ramp ** 2
        else:
            e, de, dde = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        return A, w, arg, e, de, dde

    def phi(self, t):
        A, w, arg, e, _, _ = self._parts(t)
        return math.radians(self.offset_deg) + A * e * np.sin(arg)

    def phi_dot(self, t):
        A, w, arg, e, de, _ = self._parts(t)
        return A * (de * np.sin(arg) + e * w * np.cos(arg))

    def phi_ddot(self, t):
        A, w, arg, e, de, dde = self._parts(t)
        return A * (dde * np.sin(arg) + 2 * de * w * np.cos(arg) - e * w * w * np.sin(arg))

    @model_validator(mode="after")
    def _range(self) -> "SinusoidTilt":
        if abs(self.offset_deg) + self.amplitude_deg > 45:
            raise ValueError("|offset_deg| + amplitude_deg exceeds 45 deg of tilt")
        return self


class StepsTilt(StrictModel):
    """Smooth steps between levels ``phi_deg`` centred at ``times`` (s), each ``transition`` s long."""

    kind: Literal["steps"]
    phi_deg: list[float] = Field(min_length=1)
    times: list[float] = Field(default_factory=list, description="s")
    transition: float = Field(0.3, gt=0, description="s")

    @model_validator(mode="after")
    def _shape(self) -> "StepsTilt":
        if len(self.phi_deg) != len(self.times) + 1:
            raise ValueError(f"phi_deg needs one more level than there are times "
                             f"({len(self.phi_deg)} levels, {len(self.times)} times)")
        if any(abs(p) > 45 for p in self.phi_deg):
            raise ValueError("phi_deg levels must lie within +-45 deg")
        gaps = np.diff(self.times)
        if np.any(gaps < self.transition):
            raise ValueError("times must increase by at least one transition (s) so steps do not overlap")
        if self.times and self.times[0] - self.transition / 2 < 0:
            raise ValueError("the first step must start at t >= 0 (times[0] >= transition / 2)")
        return self

    def _sum(self, t, order: int):
        t = np.asarray(t, dtype=float)
        lv = np.radians(self.phi_deg)
        out = np.full(t.shape, lv[0]) if order == 0 else np.zeros(t.shape)
        T = self.transition
        for ti, a, b in zip(self.times, lv[:-1], lv[1:]):
            parts = smoothstep((t - ti + T / 2) / T)
            out = out + (b - a) * parts[order] / T ** order
        return out

    def phi(self, t):
        return self._sum(t, 0)

    def phi_dot(self, t):
        return self._sum(t, 1)

    def phi_ddot(self, t):
        return self._sum(t, 2)


class CsvTilt(StrictModel):
    """A tilt record (``t`` s and ``phi`` rad, or hall ``counts``) from a CSV file."""

    kind: Literal["csv"]
    path: str


TiltForm = Annotated[Union[ConstantTilt, SinusoidTilt, StepsTilt, CsvTilt], Field(discriminator="kind")]


class VideoSettings(StrictModel):
    """The synthetic video: its clock, length and what degrades it.

    duration : video length (s). time_offset : hall-clock time of frame 0 (s).
    fps : frame rate (Hz). noise : sensor noise std (DN). exposure : shutter time (s;
    > 0 renders motion blur from ``blur_samples`` sub-frames). uneven_lighting : depth of
    the illumination gradient (1). distractor : a small ball-coloured blob [u, v, r] (px) or null.
    seed : noise seed. footage : hostile footage (a lamp from the side, sensor, occluders;
    :mod:`coretray_cli.config.footage`), rendered by another renderer; null: the default.
    """

    duration: float = Field(16.0, gt=0, le=600)
    time_offset: float = Field(0.5, ge=0)
    fps: float = Field(30.0, gt=0, le=240)
    noise: float = Field(2.5, ge=0, le=50)
    optical_blur: float = Field(0.5, ge=0, le=5)
    exposure: float = Field(0.0, ge=0)
    blur_samples: int = Field(5, ge=2, le=32)
    uneven_lighting: float = Field(0.0, ge=0, lt=1)
    distractor: Optional[tuple[float, float, float]] = None
    seed: int = 0
    footage: Optional[FootageSettings] = None

    @model_validator(mode="after")
    def _exposure(self) -> "VideoSettings":
        if self.exposure > 1.0 / self.fps:
            raise ValueError("exposure (s) cannot exceed the frame period 1 / fps")
        return self


class TiltProfile(StrictModel):
    """A synthetic experiment: tilt phi(t), ball start, hall log rate and video."""

    name: str = "profile"
    kind: Literal["end_to_end", "reversing", "release", "custom"] = "custom"
    description: str = ""
    theta0_deg: float = Field(ge=-180, le=180)
    thetadot0: float = Field(0.0, description="rad/s")
    release_time: Optional[float] = Field(None, ge=0, description="s, hall clock")
    tilt: TiltForm
    hall_rate: float = Field(200.0, gt=0, le=10000, description="Hz")
    video: VideoSettings = VideoSettings()

    @model_validator(mode="after")
    def _release_at_rest(self) -> "TiltProfile":
        if self.release_time is not None and self.thetadot0 != 0.0:
            raise ValueError("a held ball starts at rest: thetadot0 must be 0 with release_time")
        return self

    @property
    def theta0(self) -> float:
        """Initial ball angle (rad)."""
        return math.radians(self.theta0_deg)

    @property
    def end_time(self) -> float:
        """Hall-clock time of the last video frame (s)."""
        v = self.video
        return v.time_offset + (self.n_frames - 1) / v.fps

    @property
    def n_frames(self) -> int:
        return int(round(self.video.duration * self.video.fps))


def load_tilt_profile(path: str | Path) -> TiltProfile:
    """Read and validate the synth profile YAML at ``path``."""
    return load_config(path, TiltProfile)
