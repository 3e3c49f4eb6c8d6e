"""Calibration boards and the calibration videos `coretray synth --board` renders.

A board (``configs/calibration/*.yaml``, ``board`` section)::

    board:
      kind: charuco            # charuco | checkerboard
      columns: 7               # squares along the board's x axis
      rows: 5                  # squares along its y axis
      square: 0.030            # m, side of a square
      marker: 0.022            # m, side of an ArUco marker (charuco only)
      dictionary: DICT_4X4_50  # OpenCV's predefined ArUco dictionary (charuco only)

Board frame: origin at the outer corner of the first square, x along the columns, y along
the rows, z into the board (OpenCV's); the inner corners are at multiples of ``square``.
A checkerboard's inner corners are ``(columns - 1) x (rows - 1)``; OpenCV finds it only
whole, and cannot tell its orientation when both counts are even or both odd. A ChArUco
board's markers name each corner, so it may be partly out of view and its orientation is
known: use it for the board-on-the-tray pose.

A calibration video (the rest of the file)::

    views: 18                  # poses of the board, each held for `hold` frames
    hold: 2
    distance: [0.35, 0.65]     # m, board centre from the camera
    tilt_deg: 40               # largest tilt of the board from facing the camera
    plan: stratified           # stratified | random: how the poses are chosen
    video: {fps: 30, noise: 4.0, optical_blur: 0.7, seed: 3, footage: {...}}
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, model_validator

from coretray_cli.config.base import StrictModel, load_config
from coretray_cli.config.footage import FootageSettings

#: OpenCV's predefined ArUco dictionaries that a board may use.
ARUCO_DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_5X5_50", "DICT_5X5_100",
                      "DICT_5X5_250", "DICT_6X6_50", "DICT_6X6_250", "DICT_ARUCO_ORIGINAL")


class BoardConfig(StrictModel):
    """A printed calibration board: checkerboard or ChArUco, squares of ``square`` m."""

    kind: Literal["charuco", "checkerboard"]
    columns: int = Field(ge=3, le=40)
    rows: int = Field(ge=3, le=40)
    square: float = Field(gt=0, le=1, description="m")
    marker: Optional[float] = Field(None, gt=0, description="m")
    dictionary: str = "DICT_4X4_50"

    @model_validator(mode="after")
    def _charuco(self) -> "BoardConfig":
        if self.kind == "charuco":
            if self.marker is None:
                raise ValueError("a charuco board needs marker (m)")
            if not self.marker < self.square:
                raise ValueError("marker must be smaller than square (m)")
            if self.dictionary not in ARUCO_DICTIONARIES:
                raise ValueError(f"dictionary must be one of {', '.join(ARUCO_DICTIONARIES)}")
        return self

    @property
    def label(self) -> str:
        """A short description, e.g. ``charuco 7x5, 30 mm squares``."""
        return f"{self.kind} {self.columns}x{self.rows}, {1000 * self.square:g} mm squares"


class BoardVideoSettings(StrictModel):
    """The calibration video's clock and what degrades it (see VideoSettings of a synth
    profile): fps (Hz), noise (DN), optical_blur (px), seed, footage (the lamp and sensor)."""

    fps: float = Field(30.0, gt=0, le=240)
    noise: float = Field(4.0, ge=0, le=50)
    optical_blur: float = Field(0.7, ge=0, le=5)
    seed: int = 0
    footage: FootageSettings = FootageSettings()


class BoardVideo(StrictModel):
    """A calibration video: a board shown to the camera in ``views`` poses, each held for
    ``hold`` frames, its centre ``distance`` m from the camera, tilted up to ``tilt_deg``;
    ``plan``: the poses laid out as a careful calibration shows the board (``stratified``:
    near, filling the frame: steep tilts about four axes, the image's quadrants, and views
    nearly facing the camera, each jittered from the seed; see
    :func:`coretray_cli.vision.board.planned_board_poses`), or drawn at random (``random``);
    ``images``: each view also as a lossless PNG still (``views/view_NN.png``)."""

    name: str = "calibration"
    board: BoardConfig
    views: int = Field(18, ge=1, le=500)
    hold: int = Field(2, ge=1, le=100)
    distance: tuple[float, float] = (0.35, 0.65)
    tilt_deg: float = Field(40.0, ge=0, le=75)
    plan: Literal["stratified", "random"] = "stratified"
    images: bool = False
    video: BoardVideoSettings = BoardVideoSettings()

    @model_validator(mode="after")
    def _distance(self) -> "BoardVideo":
        if not 0 < self.distance[0] <= self.distance[1]:
            raise ValueError("distance: [near, far] with 0 < near <= far (m)")
        return self


def load_board_video(path: str | Path) -> BoardVideo:
    """Read and validate the calibration video file at ``path``."""
    return load_config(path, BoardVideo)


class BoardFile(StrictModel):
    """A file that names a board (its ``board`` section; other keys ignored by this model
    are refused, so a calibration video file is read as a :class:`BoardVideo`)."""

    board: BoardConfig


def load_board(path: str | Path) -> BoardConfig:
    """The board of the board file or calibration video file at ``path``."""
    from coretray_cli.config.base import read_yaml, parse_config

    data = read_yaml(path)
    if isinstance(data, dict) and set(data) - {"board"}:
        return parse_config(data, BoardVideo, source=path).board
    return parse_config(data, BoardFile, source=path).board
