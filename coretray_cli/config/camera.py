"""Camera config: pinhole intrinsics, lens distortion, pose and ball detection settings.

Frames (docs/model.md, camera): ``world_from_camera`` maps camera coordinates (OpenCV
axes: x right, y down, z forward, metres) to the world frame of docs/model.md, tray
(x forward along the tilt axis, y lateral, z up, origin on the tilt axis):
``X_world = R X_cam + t`` with the 4x4 matrix ``[[R, t], [0, 0, 0, 1]]``; ``t`` is
the camera's optical centre in the world.

Example (``configs/camera/kinect_v1.yaml``)::

    schema_version: 2
    name: kinect_v1
    width: 640
    height: 480
    fx: 525.0
    fy: 525.0
    cx: 319.5
    cy: 239.5
    distortion: {k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0}   # optional
    world_from_camera: [[...4 numbers...], [...], [...], [0, 0, 0, 1]]
    response: srgb            # the camera's tone curve: srgb | linear
    ball_colour: {hsv_lower: [5, 120, 50], hsv_upper: [25, 255, 255]}
    detection: {radius_tolerance: 0.3, min_visible_fraction: 0.6}
    calibration: {...}        # written by `coretray calibrate`: what it measured

``schema_version``: 2 since `coretray calibrate` writes camera files (1, the format before
it, is what a file without the key is read as). A file that `calibrate` wrote (it has a
``calibration`` section) must carry the version this coretray writes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

import numpy as np
from pydantic import Field, field_validator, model_validator

from coretray_cli.config.base import StrictModel, load_config


class Distortion(StrictModel):
    """OpenCV's radial (k1, k2, k3) and tangential (p1, p2) lens distortion, dimensionless."""

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    def coefficients(self) -> np.ndarray:
        """The OpenCV vector ``(k1, k2, p1, p2, k3)``."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3], dtype=float)

    @property
    def is_zero(self) -> bool:
        return not np.any(self.coefficients())


class BallColour(StrictModel):
    """The ball's colour range in OpenCV HSV (H in 0..179, S and V in 0..255).

    ``hsv_lower[0] > hsv_upper[0]`` is a hue range that wraps through red (e.g.
    ``[170, ...]`` to ``[10, ...]``). The default suits an orange ball under
    indoor light.
    """

    hsv_lower: tuple[int, int, int] = (5, 120, 50)
    hsv_upper: tuple[int, int, int] = (25, 255, 255)

    @model_validator(mode="after")
    def _ranges(self) -> "BallColour":
        for name, vec in (("hsv_lower", self.hsv_lower), ("hsv_upper", self.hsv_upper)):
            if not 0 <= vec[0] <= 179:
                raise ValueError(f"{name}: hue must be in 0..179 (OpenCV HSV)")
            if not (0 <= vec[1] <= 255 and 0 <= vec[2] <= 255):
                raise ValueError(f"{name}: saturation and value must be in 0..255")
        if self.hsv_lower[1] > self.hsv_upper[1] or self.hsv_lower[2] > self.hsv_upper[2]:
            raise ValueError("hsv_lower saturation/value must not exceed hsv_upper's")
        return self


class Detection(StrictModel):
    """Settings of the ball detector.

    radius_tolerance : accepted relative deviation of the measured ball radius (angular, from
        the silhouette) from the radius expected for a ball centred on the tray's plane of
        ball centres (1 = dimensionless; 0.3 accepts 0.7x..1.3x).
    path_tolerance : accepted distance of the recovered centre from the ball's path, in units
        of the ball radius R_B (1).
    min_area_px : smallest mask blob taken as a ball (px^2).
    morph_kernel_px : size of the elliptical opening/closing kernel (px, odd).
    roi_scale : half-size of the search window around the predicted position, in units of
        the previous radius (1), plus 1.5 times the last frame-to-frame motion; the whole frame
        is searched when the ball was lost.
    min_visible_fraction : a frame's ball is found only if at least this fraction (1) of
        its outline's arc is seen (the rest hidden by an occluder, the image border, or too
        dark against what lies behind it).
    """

    radius_tolerance: float = Field(0.3, gt=0, lt=1)
    path_tolerance: float = Field(0.5, gt=0)
    min_area_px: int = Field(30, ge=1)
    morph_kernel_px: int = Field(3, ge=1, le=31)
    roi_scale: float = Field(1.2, ge=1.05)
    min_visible_fraction: float = Field(0.6, gt=0, le=1)

    @field_validator("morph_kernel_px")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError("must be odd (px)")
        return v


#: The camera file format this coretray writes (see the module's docstring).
CAMERA_SCHEMA_VERSION = 2


class ViewRecord(StrictModel):
    """One calibration view: its name (file, or file and frame), the board corners found
    (1) and their rms reprojection error (px), or why it was refused."""

    view: str
    corners: int = 0
    rms_px: Optional[float] = None
    refused: Optional[str] = None


class IntrinsicsRecord(StrictModel):
    """Intrinsics and distortion measured from views of a calibration board (OpenCV's
    calibrateCamera): the board, the overall rms reprojection error (px), the views."""

    board: str
    rms_px: float
    fx_sigma: float = 0.0
    fy_sigma: float = 0.0
    cx_sigma: float = 0.0
    cy_sigma: float = 0.0
    views: list[ViewRecord] = Field(default_factory=list)


class PoseRecord(StrictModel):
    """How world_from_camera was measured: ``board`` (a board on the tray at a stated
    pose) or ``run`` (the ball's outline over a run against its known path), the 1-sigma
    uncertainty of the rotation (deg, about the world x, y, z axes) and of the position
    (mm, world), the rms residual (px) and what it used."""

    method: Literal["board", "run"]
    rotation_sigma_deg: tuple[float, float, float]
    position_sigma_mm: tuple[float, float, float]
    residual_rms_px: float
    observations: int
    source: str = ""
    time_offset: Optional[float] = None
    time_offset_sigma: Optional[float] = None


class CalibrationRecord(StrictModel):
    """What `coretray calibrate` measured, with its version and the time (UTC)."""

    coretray_version: str
    created: str
    intrinsics: Optional[IntrinsicsRecord] = None
    pose: Optional[PoseRecord] = None


class CameraConfig(StrictModel):
    """A calibrated pinhole camera looking at the tray (all lengths in metres, pixels in px)."""

    schema_version: int = 1
    name: str = "camera"
    description: str = ""
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: Distortion = Distortion()
    world_from_camera: tuple[tuple[float, float, float, float], ...]
    response: Literal["srgb", "linear"] = "srgb"
    ball_colour: BallColour = BallColour()
    detection: Detection = Detection()
    calibration: Optional[CalibrationRecord] = None

    @field_validator("schema_version")
    @classmethod
    def _schema(cls, v: int) -> int:
        if v > CAMERA_SCHEMA_VERSION:
            raise ValueError(f"{v} is newer than this coretray reads ({CAMERA_SCHEMA_VERSION}); "
                             f"update coretray")
        if v < 1:
            raise ValueError(f"must be 1..{CAMERA_SCHEMA_VERSION}")
        return v

    @field_validator("fx", "fy")
    @classmethod
    def _focal(cls, v: float) -> float:
        if not v > 0:
            raise ValueError("focal length must be > 0 px")
        return v

    @model_validator(mode="after")
    def _check(self) -> "CameraConfig":
        if self.calibration is not None and self.schema_version < CAMERA_SCHEMA_VERSION:
            raise ValueError(f"schema_version {self.schema_version}: written by an older coretray "
                             f"calibrate (this one writes {CAMERA_SCHEMA_VERSION}); run "
                             f"`coretray calibrate` again")
        if not (-0.5 <= self.cx <= self.width - 0.5 and -0.5 <= self.cy <= self.height - 0.5):
            raise ValueError("principal point (cx, cy) must lie inside the image (px)")
        T = np.asarray(self.world_from_camera, dtype=float)
        if T.shape != (4, 4):
            raise ValueError("world_from_camera must be a 4x4 matrix (4 rows of 4 numbers)")
        if not np.all(np.isfinite(T)):
            raise ValueError("world_from_camera must be finite")
        if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9):
            raise ValueError("world_from_camera: last row must be [0, 0, 0, 1]")
        R = T[:3, :3]
        err = np.abs(R.T @ R - np.eye(3)).max()
        if err > 1e-6:
            raise ValueError(f"world_from_camera: rotation block is not orthonormal "
                             f"(max |R^T R - I| = {err:.2e}; give at least 6 decimals)")
        if np.linalg.det(R) < 0:
            raise ValueError("world_from_camera: rotation block has det -1 (a reflection)")
        return self

    # -- derived quantities ---------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix (px)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def rotation(self) -> np.ndarray:
        """World-from-camera rotation (3x3): its columns are the camera axes in the world."""
        return np.asarray(self.world_from_camera, dtype=float)[:3, :3]

    @property
    def position(self) -> np.ndarray:
        """Optical centre in the world frame (m)."""
        return np.asarray(self.world_from_camera, dtype=float)[:3, 3]


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> list[list[float]]:
    """``world_from_camera`` (4x4, as nested lists) of a camera at ``position`` (m, world)
    whose optical axis points at ``target`` (m), with image 'up' as close to ``up`` as possible."""
    c = np.asarray(position, dtype=float)
    z = np.asarray(target, dtype=float) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("up is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, c
    return T.tolist()


def load_camera(path: str | Path) -> CameraConfig:
    """Read and validate the camera YAML file at ``path``."""
    return load_config(path, CameraConfig)
