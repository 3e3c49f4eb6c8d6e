"""The `synth` stage: a synthetic experiment with known truth.

theta(t) is simulated (:func:`coretray_cli.tray.simulate.simulate_tray`) under the
profile's tilt; each frame renders the ball at ``Rx(phi) p(theta)`` through the camera
(:mod:`coretray_cli.vision.render`); the hall log is phi(t) sampled at its own rate and
quantised to whole hall counts, exactly what the tilt motor would report. Everything is on
the hall clock: the tilt starts at t = 0, frame k is at ``time_offset + k / fps`` and shows
the ball at that instant (the middle of its exposure).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np
import yaml

from coretray_cli.config.camera import CameraConfig
from coretray_cli.config.run import MANIFEST_NAME
from coretray_cli.config.tilt_profile import CsvTilt, TiltProfile
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset
from coretray_cli.tray.geometry import TrayGeometry
from coretray_cli.tray.simulate import TraySimResult, simulate_tray
from coretray_cli.tray.tilt import phi_to_counts, read_tilt_log
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.footage import FootageRenderer
from coretray_cli.vision.render import Renderer, RenderOptions, TrayScene

#: The hall log runs this long past the last frame (s), so that tracking never extrapolates.
HALL_TAIL = 0.5
#: A stop impact faster than this (rad/s) is "slamming the stops".
STOP_SPEED = 0.05
#: Integrator tolerances of the truth (rad, rad/s): at simulate_tray's 1e-9 a one-ulp
#: change of the tilt moves theta of the pumped runs by up to 5e-7 rad through the step-size
#: control, at 1e-13 by 5e-11 rad; the truth should not depend on rounding.
TRUTH_RTOL, TRUTH_ATOL = 1e-13, 1e-14


def tilt_input(profile: TiltProfile, tray_cfg: Any, base: Path | None = None):
    """The profile's tilt as an object with vectorised ``phi``, ``phi_dot``, ``phi_ddot`` (rad).

    tray_cfg : the tray config (its hall section converts a CSV log's counts); base : the
    folder a relative CSV path is taken from (the profile file's)."""
    if isinstance(profile.tilt, CsvTilt):
        p = Path(profile.tilt.path)
        if not p.is_absolute() and base is not None:
            p = base / p
        return read_tilt_log(p, tray_cfg).smooth()
    return profile.tilt


@dataclass
class SynthTruth:
    """Ground truth of a synthetic run, per frame (N) on the hall clock."""

    time: np.ndarray           # (N,) s
    theta: np.ndarray          # (N,) rad
    theta_dot: np.ndarray      # (N,) rad/s
    phi: np.ndarray            # (N,) rad
    pixel: np.ndarray          # (N,2) px, true projection of the ball centre
    ball_position: np.ndarray  # (N,3) m, world
    stop_events: list          # TrayEvent of the simulation (bounces, rests)
    visible_fraction: np.ndarray | None = None       # (N,) 1, share of the outline's arc seen
    visible_area_fraction: np.ndarray | None = None  # (N,) 1, share of the image disc seen

    def attrs(self) -> dict[str, Any]:
        """The truth's own attributes: the number of end-stop events of the simulation."""
        return {"stop_events": len(self.stop_events)}

    def datasets(self) -> dict[str, Dataset]:
        """Name -> :class:`Dataset` with units, as written to ``truth.h5``."""
        extra = {}
        if self.visible_fraction is not None:
            extra = {"visible_fraction": Dataset(self.visible_fraction, "1",
                                                 "share of the ball's true outline arc not hidden "
                                                 "(occluders, image border) at the frame time"),
                     "visible_area_fraction": Dataset(self.visible_area_fraction, "1",
                                                      "share of the ball's image disc not hidden")}
        return {**extra, **{
            "time": Dataset(self.time, "s", "frame time on the hall log's clock"),
            "theta": Dataset(self.theta, "rad", "true ball angle theta"),
            "theta_dot": Dataset(self.theta_dot, "rad/s", "true ball rate"),
            "phi": Dataset(self.phi, "rad", "true tray tilt (before hall quantisation)"),
            "pixel": Dataset(self.pixel, "px", "projection of the true ball centre (u, v)"),
            "ball_position": Dataset(self.ball_position, "m", "true ball centre, world"),
        }}


def simulate_profile(profile: TiltProfile, tray_cfg: Any, times: np.ndarray, tilt=None) -> TraySimResult:
    """theta at ``times`` (s, increasing): held at theta0 until ``release_time``, then free.

    profile : the tilt profile (theta0, thetadot0, release_time, tilt); tray_cfg : the tray
    config; tilt : the profile's tilt from :func:`tilt_input` (None: made here)."""
    tilt = tilt if tilt is not None else tilt_input(profile, tray_cfg)
    release = profile.release_time
    if release is None:
        t_sim = np.concatenate([[0.0], times[times > 0]]) if times[0] > 0 else times
        res = simulate_tray(tray_cfg, tilt, t_sim, profile.theta0, profile.thetadot0,
                           rtol=TRUTH_RTOL, atol=TRUTH_ATOL)
        return _subset(res, np.searchsorted(t_sim, times))
    held = times < release
    t_sim = np.concatenate([[release], times[~held]])
    t_sim = np.unique(t_sim)
    res = simulate_tray(tray_cfg, tilt, t_sim, profile.theta0, 0.0, rtol=TRUTH_RTOL, atol=TRUTH_ATOL)
    idx = np.searchsorted(t_sim, times[~held])
    theta = np.concatenate([np.full(held.sum(), profile.theta0), res.theta[idx]])
    theta_dot = np.concatenate([np.zeros(held.sum()), res.theta_dot[idx]])
    phi = np.asarray(tilt.phi(times), float)
    geom = TrayGeometry(tray_cfg)
    return TraySimResult(time=times, theta=theta, theta_dot=theta_dot,
                         theta_ddot=np.full(len(times), np.nan), phi=phi,
                         phi_dot=np.asarray(tilt.phi_dot(times), float),
                         phi_ddot=np.asarray(tilt.phi_ddot(times), float),
                         tilt_torque=np.full(len(times), np.nan),
                         ball_position=geom.ball_center_world(theta, phi),
                         events=res.events, c=res.c, stats=res.stats)


def _subset(res: TraySimResult, idx: np.ndarray) -> TraySimResult:
    pick = lambda a: np.asarray(a)[idx]
    return TraySimResult(time=pick(res.time), theta=pick(res.theta), theta_dot=pick(res.theta_dot),
                         theta_ddot=pick(res.theta_ddot), phi=pick(res.phi), phi_dot=pick(res.phi_dot),
                         phi_ddot=pick(res.phi_ddot), tilt_torque=pick(res.tilt_torque),
                         ball_position=pick(res.ball_position), events=res.events, c=res.c,
                         stats=res.stats)


def stop_impacts(events: list, min_speed: float = STOP_SPEED) -> list:
    """The simulation's end-stop bounces among ``events`` (its TrayEvents) faster than
    ``min_speed`` (rad/s)."""
    return [e for e in events if e.kind == "bounce" and abs(e.theta_dot_before) > min_speed]


@dataclass
class SynthResult:
    """What `synth` wrote."""

    folder: Path
    video: Path
    hall: Path
    truth: SynthTruth
    n_frames: int
    impacts: list


def render_options(profile: TiltProfile) -> RenderOptions:
    """The renderer's settings from the profile's ``video`` section."""
    v = profile.video
    return RenderOptions(noise=v.noise, optical_blur=v.optical_blur,
                         uneven_lighting=v.uneven_lighting, distractor=v.distractor)


def run_synth(tray_cfg: Any, camera_cfg: CameraConfig, profile: TiltProfile, out: str | Path, *,
              profile_path: str | Path | None = None, tray_path: str | Path | None = None,
              camera_path: str | Path | None = None, allow_stops: bool = False,
              render_camera: CameraConfig | None = None,
              progress: Callable[[int], None] | None = None) -> SynthResult:
    """Simulate, render and write ``video.mp4``, ``hall.csv``, ``tray.yaml``, ``camera.yaml``
    and ``run.yaml`` in ``out``; returns the truth for ``truth.h5`` (written by the caller).

    tray_cfg, camera_cfg, profile : the tray, the camera and the tilt profile; profile_path :
        the profile's file (a relative tilt CSV is read beside it; named in errors);
        tray_path, camera_path : the files copied as ``tray.yaml`` and ``camera.yaml`` (None:
        the configs written out); ``progress(1)`` after each frame.
    render_camera : film with this camera instead of ``camera_cfg``, which is still the
        ``camera.yaml`` of the run (a camera whose file is wrong, for calibration tests);
        the truth's pixels are the rendering camera's.
    A profile that drives the ball into a tray end faster than STOP_SPEED rad/s raises
    InputError unless ``allow_stops``.
    """
    out = Path(out)
    v = profile.video
    n = profile.n_frames
    if n < 2:
        raise InputError("the video needs at least 2 frames (duration * fps)", file=profile_path,
                         field="video.duration")
    t_frames = v.time_offset + np.arange(n) / v.fps
    offsets = (np.linspace(-0.5, 0.5, v.blur_samples) * v.exposure) if v.exposure > 0 else np.zeros(1)
    t_sub = (t_frames[:, None] + offsets[None, :])
    if t_sub.min() < 0:
        raise InputError("the first exposure starts before t = 0; raise video.time_offset",
                         file=profile_path, field="video.time_offset")
    base = Path(profile_path).parent if profile_path is not None else None
    tilt = tilt_input(profile, tray_cfg, base)
    t_all = np.unique(np.concatenate([t_frames, t_sub.ravel()]))
    sim = simulate_profile(profile, tray_cfg, t_all, tilt)
    impacts = stop_impacts(sim.events)
    if impacts and not allow_stops:
        e = impacts[0]
        raise InputError(f"the ball hits the {e.end} stop at t = {e.time:.2f} s at "
                         f"{abs(e.theta_dot_before):.2f} rad/s ({len(impacts)} impacts); "
                         f"change the tilt or pass --allow-stops", file=profile_path, field="tilt")
    if render_camera is not None and (render_camera.width, render_camera.height) != (camera_cfg.width, camera_cfg.height):
        raise InputError(f"the rendering camera is {render_camera.width}x{render_camera.height} px, "
                         f"the run's camera {camera_cfg.width}x{camera_cfg.height} px", field="render_camera")
    geom = TrayGeometry(tray_cfg)
    camera = PinholeCamera(render_camera if render_camera is not None else camera_cfg)
    idx_frame = np.searchsorted(t_all, t_frames)
    idx_sub = np.searchsorted(t_all, t_sub)
    truth = SynthTruth(time=t_frames, theta=sim.theta[idx_frame], theta_dot=sim.theta_dot[idx_frame],
                       phi=sim.phi[idx_frame], pixel=camera.project(sim.ball_position[idx_frame]),
                       ball_position=sim.ball_position[idx_frame], stop_events=sim.events)

    out.mkdir(parents=True, exist_ok=True)
    scene = TrayScene.from_geometry(geom)
    rng = np.random.default_rng(v.seed)
    video = out / "video.mp4"
    tmp = out / ".video.tmp.mp4"
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), v.fps,
                             (camera.width, camera.height))
    if not writer.isOpened():
        raise InputError("OpenCV cannot write mp4v video here", file=video)
    try:
        if v.footage is None:
            renderer = Renderer(camera, scene, render_options(profile))
            for k in range(n):
                writer.write(renderer.render(sim.ball_position[idx_sub[k]], sim.phi[idx_frame[k]], rng))
                if progress is not None:
                    progress(1)
        else:
            truth.visible_fraction, truth.visible_area_fraction = _film_footage(
                writer, FootageRenderer(camera, scene, v.footage, v.noise, v.optical_blur),
                sim, idx_frame, idx_sub, t_frames, t_sub, rng, progress)
    finally:
        writer.release()
    tmp.replace(video)

    hall = _write_run_files(out, video, tilt, tray_cfg, camera_cfg, profile, sim, n, t_frames,
                            tray_path, camera_path, render_camera)
    return SynthResult(out, video, hall, truth, n, impacts)


def _write_run_files(out: Path, video: Path, tilt, tray_cfg: Any, camera_cfg: CameraConfig,
                     profile: TiltProfile, sim: TraySimResult, n: int, t_frames: np.ndarray,
                     tray_path, camera_path, render_camera: CameraConfig | None) -> Path:
    """The run's hall log, copies of its tray and camera configs, and run.yaml; returns the
    hall log's path."""
    hall = out / "hall.csv"
    write_hall_csv(hall, tilt, tray_cfg, profile.hall_rate, t_frames[-1] + HALL_TAIL)
    names = {"tray": "tray.yaml", "camera": "camera.yaml"}
    for key, src, model in (("tray", tray_path, tray_cfg), ("camera", camera_path, camera_cfg)):
        dst = out / names[key]
        if src is not None:
            if not (dst.exists() and os.path.samefile(src, dst)):      # -o may hold it already
                shutil.copyfile(src, dst)
        else:
            dst.write_text(yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False))
    manifest = {
        "video": video.name, "hall": hall.name, "tray": names["tray"], "camera": names["camera"],
        "time_offset": float(profile.video.time_offset), "kind": profile.kind,
        "description": profile.description, "truth": "truth.h5",
        "synth": {"profile": _profile_record(profile), "frames": n,
                  "stop_events": len(sim.events)},
    }
    if render_camera is not None:
        manifest["synth"]["render_camera"] = render_camera.model_dump(mode="json")
    (out / MANIFEST_NAME).write_text(yaml.safe_dump(manifest, sort_keys=False))
    return hall


def _profile_record(profile: TiltProfile) -> dict:
    """The profile as recorded in run.yaml (without a ``footage`` key when there is none, so
    that the manifests of default runs read as before footage existed)."""
    data = profile.model_dump(mode="json")
    if data["video"].get("footage") is None:
        data["video"].pop("footage", None)
    return data


def _film_footage(writer, renderer: FootageRenderer, sim: TraySimResult, idx_frame: np.ndarray,
                  idx_sub: np.ndarray, t_frames: np.ndarray, t_sub: np.ndarray,
                  rng: np.random.Generator, progress: Callable[[int], None] | None):
    """Render and write the frames of hostile footage; returns the truth's visible
    fractions of the outline's arc and of the image disc, per frame (1)."""
    n = len(t_frames)
    arc, area = np.empty(n), np.empty(n)
    for k in range(n):
        centres = sim.ball_position[idx_sub[k]]
        writer.write(renderer.render(centres, sim.phi[idx_frame[k]], t_sub[k], rng))
        seen = renderer.visibility(sim.ball_position[idx_frame[k]], float(t_frames[k]))
        arc[k], area[k] = seen.visible_fraction, seen.visible_area_fraction
        if progress is not None:
            progress(1)
    return arc, area


def write_hall_csv(path: Path, tilt, tray_cfg: Any, rate: float, t_end: float) -> None:
    """``t, counts`` at ``rate`` Hz from 0 to ``t_end`` s, counts rounded to whole hall counts,
    written to ``path``: the ``tilt`` (its ``phi``, rad) in the hall counts of ``tray_cfg``."""
    t = np.arange(0.0, t_end + 0.5 / rate, 1.0 / rate)
    counts = np.asarray(phi_to_counts(np.asarray(tilt.phi(t), float), tray_cfg.hall, quantize=True))
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# tilt motor hall log: t (s), counts (hall counts; phi = 2 pi counts / "
                 f"({tray_cfg.hall.counts_per_motor_rev} * {tray_cfg.hall.gear_ratio}))\n")
        fh.write("t,counts\n")
        for ti, ci in zip(t, counts):
            fh.write(f"{ti:.6f},{int(round(ci))}\n")


@dataclass
class BoardSynthResult:
    """What ``synth --board`` wrote: the video, the true camera file, and per frame the
    board's pose camera_from_board (N,4,4, m)."""

    folder: Path
    video: Path
    camera: Path
    camera_from_board: np.ndarray
    n_frames: int


def run_board_synth(spec: Any, camera_cfg: CameraConfig, out: str | Path, *,
                    camera_path: str | Path | None = None, spec_path: str | Path | None = None,
                    progress: Callable[[int], None] | None = None) -> BoardSynthResult:
    """Render a calibration video of a board (:class:`~coretray_cli.config.board.BoardVideo`)
    shown to the camera in the poses of its ``plan``: ``video.mp4``, the true ``camera.yaml`` and the
    board file ``board.yaml`` in ``out``; returns the poses for ``truth.h5``.

    spec : the board video; camera_cfg : the camera that films it; camera_path : its file,
    copied as ``camera.yaml`` (None: ``camera_cfg`` written out); spec_path : the spec's file
    (not used); ``progress(1)`` after each frame."""
    from coretray_cli.vision.board import Board, planned_board_poses, random_board_poses

    out = Path(out)
    v = spec.video
    camera = PinholeCamera(camera_cfg)
    board = Board(spec.board)
    texture, extent = board.texture()
    rng = np.random.default_rng(v.seed)
    pick = planned_board_poses if spec.plan == "stratified" else random_board_poses
    poses = pick(spec.views, camera, board, spec.distance, spec.tilt_deg, rng)
    renderer = FootageRenderer(camera, None, v.footage, v.noise, v.optical_blur)
    world_from_camera = np.asarray(camera_cfg.world_from_camera, float)
    out.mkdir(parents=True, exist_ok=True)
    video, tmp = out / "video.mp4", out / ".video.tmp.mp4"
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), v.fps,
                             (camera.width, camera.height))
    if not writer.isOpened():
        raise InputError("OpenCV cannot write mp4v video here", file=video)
    per_frame = []
    if spec.images:
        (out / "views").mkdir(exist_ok=True)
    try:
        for i, T in enumerate(poses):
            for j in range(spec.hold):
                img = renderer.render_board(texture, extent, world_from_camera @ T, rng)
                writer.write(img)
                if spec.images and j == 0:
                    cv2.imwrite(str(out / "views" / f"view_{i:02d}.png"), img)
                per_frame.append(T)
                if progress is not None:
                    progress(1)
    finally:
        writer.release()
    tmp.replace(video)
    cam_file = out / "camera.yaml"
    if camera_path is not None:
        shutil.copyfile(camera_path, cam_file)
    else:
        cam_file.write_text(yaml.safe_dump(camera_cfg.model_dump(mode="json", exclude_none=True), sort_keys=False))
    (out / "board.yaml").write_text(yaml.safe_dump({"board": spec.board.model_dump(mode="json", exclude_none=True)},
                                                   sort_keys=False))
    return BoardSynthResult(out, video, cam_file, np.array(per_frame), len(per_frame))
