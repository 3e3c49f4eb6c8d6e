"""The `calibrate` stage: a camera file from board views, a board on the tray, or a run.

In order: the intrinsics and distortion from the views of a board (:mod:`~coretray_cli.vision.calibrate`),
then the pose from a ChArUco board lying on the tray at a stated pose, or from a run
(:mod:`~coretray_cli.vision.selfcal`) with the intrinsics just found. The camera file is
written only when everything succeeded (atomically); anything refused is an InputError.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from coretray_cli.errors import InputError


def _intrinsics_lines(res) -> list[str]:
    K, D = res.K, res.distortion
    s = res.sigma
    lines = [f"intrinsics from {len(res.used)} views ({res.board}): fx {K[0, 0]:.2f} +- {s[0]:.2f}, "
             f"fy {K[1, 1]:.2f} +- {s[1]:.2f}, cx {K[0, 2]:.2f} +- {s[2]:.2f}, cy {K[1, 2]:.2f} +- {s[3]:.2f} px; "
             f"k1 {D[0]:.5f} k2 {D[1]:.5f} p1 {D[2]:.5f} p2 {D[3]:.5f} k3 {D[4]:.5f}; "
             f"rms reprojection {res.rms_px:.3f} px"]
    per_view = ", ".join(f"{v.name} {e:.2f}" for v, e in res.used)
    lines.append(f"per-view rms (px): {per_view}")
    for r in res.refused:
        lines.append(f"refused {r.view}: {r.reason}")
    return lines


def run_calibrate(camera: Path, output: Path, *, board: Path | None = None, views: list[Path] = (),
                  every: int = 1, fit_k3: bool = False, tray_board: Path | None = None,
                  board_pose: tuple[float, float, float, float] | None = None, tilt_deg: float = 0.0,
                  run: Path | None = None, tray: Path | None = None, hall: Path | None = None,
                  time_offset: float | None = None, fit_time_offset: bool = False, theta_free: bool = False,
                  progress: Callable[[int], None] | None = None) -> list[str]:
    """Calibrate and write ``output``; returns the report's lines (a warning's starting
    ``warning: ``). See the module's docstring; the options are those of `coretray calibrate`.

    camera : the camera YAML to start from; board : the board YAML; views : images or videos
    of the board, for the intrinsics and distortion; every : use every N-th video frame;
    fit_k3 : fit the radial term k3 too; tray_board : an image of a ChArUco board lying on
    the tray, for the pose; board_pose : where it lies, (x, y, z) m of its first square's
    outer corner in the tray frame and its yaw (deg); tilt_deg : the tray's tilt phi then
    (deg); run : a run's video, for the pose from the ball's path instead; tray, hall : its
    tray YAML and hall log, time_offset : the hall time of its first frame (s) (each None:
    from the run.yaml beside the video); fit_time_offset : fit that offset with the pose;
    theta_free : leave the run's theta free per frame instead of holding it to the tray's
    equation of motion; ``progress(1)`` after each view or frame."""
    from coretray_cli.config.board import load_board
    from coretray_cli.config.camera import PoseRecord, load_camera
    from coretray_cli.vision.board import Board
    from coretray_cli.vision.calibrate import (calibrate_intrinsics, calibrated_camera, collect_views,
                                               pose_from_board, tray_from_board, write_camera_yaml)

    base = load_camera(camera)
    report: list[str] = []
    intrinsics = None
    if views:
        b = Board(load_board(board))
        found, refused, size = collect_views(views, b, every, progress)
        intrinsics = calibrate_intrinsics(found, size, refused, source=views[0], fit_k3=fit_k3,
                                          board=b.cfg.label)
        report += _intrinsics_lines(intrinsics)
    current = calibrated_camera(base, intrinsics=intrinsics) if intrinsics is not None else base
    pose, record = None, None
    if tray_board is not None:
        b = Board(load_board(board))
        if b.cfg.kind != "charuco":
            raise InputError("the pose from a board on the tray needs a ChArUco board (a checkerboard's "
                             "orientation is ambiguous)", file=board)
        img = cv2.imread(str(tray_board), cv2.IMREAD_COLOR)
        if img is None:
            raise InputError("cannot read the image", file=tray_board)
        h, w = img.shape[:2]
        if (w, h) != (current.width, current.height):
            raise InputError(f"the image is {w}x{h} px but the camera's width x height is "
                             f"{current.width}x{current.height} px", file=tray_board, field="--tray-board")
        view, why = b.find(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), tray_board.name)
        if view is None:
            raise InputError(why, file=tray_board)
        bp = pose_from_board(current.K, current.distortion.coefficients(), view,
                             tray_from_board(*board_pose), np.radians(tilt_deg))
        pose = bp.world_from_camera
        record = PoseRecord(method="board", rotation_sigma_deg=tuple(map(float, bp.rotation_sigma_deg)),
                            position_sigma_mm=tuple(map(float, bp.position_sigma_mm)),
                            residual_rms_px=bp.rms_px, observations=bp.corners, source=tray_board.name)
        report.append(f"pose from the board on the tray ({bp.corners} corners, rms {bp.rms_px:.3f} px)")
    elif run is not None:
        pose, record, lines = _pose_from_run(current, run, tray, hall, time_offset, fit_time_offset,
                                             not theta_free, progress)
        report += lines
    if pose is not None:
        report.append(_pose_line(base, pose, record))
    cfg = calibrated_camera(base, intrinsics=intrinsics,
                            world_from_camera=pose, pose_record=record)
    header = (f"# Written by `coretray calibrate` from {camera.name}; see the calibration section for "
              f"what was measured.\n")
    write_camera_yaml(output, cfg, header)
    return report


def _pose_from_run(current, run: Path, tray: Path | None, hall: Path | None, time_offset: float | None,
                   fit_time: bool, motion: bool, progress):
    """world_from_camera (and the record) from a run; the run.yaml beside its video names the rest."""
    from coretray_cli.config.camera import PoseRecord
    from coretray_cli.config.run import MANIFEST_NAME, load_run
    from coretray_cli.config.tray import load_tray
    from coretray_cli.vision.motion import SIGMA_ACCEL
    from coretray_cli.vision.selfcal import run_pose_calibration

    manifest = run.parent / MANIFEST_NAME
    rm = load_run(manifest) if manifest.is_file() else None

    def pick(given, key):
        if given is not None:
            return given
        if rm is None:
            raise InputError(f"no {MANIFEST_NAME} beside the video; pass --{key}", file=run)
        return rm.file(key)

    tray_path, hall_path = pick(tray, "tray"), pick(hall, "hall")
    if time_offset is None:
        if rm is None:
            raise InputError(f"no {MANIFEST_NAME} beside the video; pass --time-offset", file=run)
        time_offset = rm.manifest.time_offset
    tray_cfg = load_tray(tray_path)
    fit = run_pose_calibration(run, current, tray_cfg, hall_path, float(time_offset),
                               fit_time=fit_time, motion=motion, progress=progress)
    record = PoseRecord(method="run", rotation_sigma_deg=tuple(map(float, fit.rotation_sigma_deg)),
                        position_sigma_mm=tuple(map(float, fit.position_sigma_mm)),
                        residual_rms_px=fit.residual_rms_px, observations=int(len(fit.frames)),
                        source=run.name, time_offset=fit.time_offset if fit_time else None,
                        time_offset_sigma=fit.time_offset_sigma)
    held = (f"theta held to the tray's equation of motion (c = {tray_cfg.damping.c:g} N m s/rad, sigma "
            f"{SIGMA_ACCEL:g} rad/s^2)" if motion else "theta free per frame")
    size = "" if fit.size_offset_px is None else f", outlines {-fit.size_offset_px:.2f} px smaller than the ball"
    lines = [f"pose from the ball's path over {len(fit.frames)} frames of {run.name}, {held}: residual "
             f"{fit.residual_rms_px:.3f} px rms{size}"]
    if fit.warning:
        lines.append(f"warning: {fit.warning}")
    if fit_time:
        lines.append(f"time offset {fit.time_offset:.4f} +- {fit.time_offset_sigma:.4f} s")
    return fit.world_from_camera, record, lines


def _pose_line(base, pose: np.ndarray, record) -> str:
    from coretray_cli.vision.selfcal import rotation_angle_deg

    old = np.asarray(base.world_from_camera, float)
    moved = np.linalg.norm(pose[:3, 3] - old[:3, 3]) * 1e3
    turned = rotation_angle_deg(old[:3, :3], pose[:3, :3])
    rs, ps = record.rotation_sigma_deg, record.position_sigma_mm
    return (f"camera at ({pose[0, 3]:.4f}, {pose[1, 3]:.4f}, {pose[2, 3]:.4f}) m, "
            f"{moved:.1f} mm and {turned:.2f} deg from the starting file; 1-sigma rotation "
            f"({rs[0]:.3f}, {rs[1]:.3f}, {rs[2]:.3f}) deg about x, y, z, position "
            f"({ps[0]:.2f}, {ps[1]:.2f}, {ps[2]:.2f}) mm")
