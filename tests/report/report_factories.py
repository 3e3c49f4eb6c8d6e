"""Small artifacts in the stage layouts, with known content, for the report tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coretray_cli.io.artifacts import Dataset, write_artifact

R_TRAY = 0.20


def tray_config(name: str, c: float = 0.01) -> dict:
    """A tray config as simulate-tray records it (docs/model.md, tray keys)."""
    return {"name": name, "description": f"{name} test tray",
            "ball": {"mass": 1.1, "radius": 0.05715, "radius_of_gyration": None},
            "tray": {"R": R_TRAY, "h": 0.05, "theta_limits_deg": [-80, 80],
                     "restitution": 0.3, "alpha": {"value_deg": 30}},
            "damping": {"c": c}, "gravity": 9.81,
            "hall": {"counts_per_motor_rev": 24, "gear_ratio": 264}}


def ball_world(theta: np.ndarray, phi: np.ndarray, R: float = R_TRAY, h: float = 0.05):
    """Ball centre in world coordinates: Rx(phi) p(theta), docs/model.md, tray."""
    p = np.stack([R * np.sin(theta), R * (1 + np.cos(theta)), np.full_like(theta, h)], 1)
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([p[:, 0], c * p[:, 1] - s * p[:, 2], s * p[:, 1] + c * p[:, 2]], 1)


def write_sim(path: Path, t, theta, phi, name="hardware", c=0.01, tilt="tilt.csv") -> Path:
    """A simulate-tray artifact with the given theta(t), phi(t) (rad)."""
    t, theta, phi = (np.asarray(a, float) for a in (t, theta, phi))
    z = np.zeros_like(t)
    tilt_path = path.parent / tilt
    tilt_path.write_text("t,phi\n0,0\n")
    return write_artifact(path, "simulate-tray", {
        "time": Dataset(t, "s"), "theta": Dataset(theta, "rad"),
        "theta_dot": Dataset(np.gradient(theta, t), "rad/s"), "phi": Dataset(phi, "rad"),
        "phi_dot": Dataset(np.gradient(phi, t), "rad/s"), "phi_ddot": Dataset(z, "rad/s^2"),
        "tilt_torque": Dataset(z, "N m"), "ball_position": Dataset(ball_world(theta, phi), "m"),
        "events/time": Dataset(np.zeros(0), "s"),
    }, attrs={"c": c}, config=tray_config(name, c), inputs=[tilt_path], command="coretray simulate-tray")


def write_track(path: Path, t, theta, phi, found=None, kind: str | None = None) -> Path:
    """A track artifact; theta is set to NaN where not found."""
    t, theta, phi = (np.asarray(a, float) for a in (t, theta, phi))
    found = np.ones(t.size, bool) if found is None else np.asarray(found, bool)
    theta = np.where(found, theta, np.nan)
    pos = ball_world(np.nan_to_num(theta), phi)
    pos[~found] = np.nan
    return write_artifact(path, "track", {
        "time": Dataset(t, "s"), "pixel": Dataset(np.zeros((t.size, 2)), "px"),
        "radius_px": Dataset(np.full(t.size, 20.0), "px"), "found": Dataset(found, "1"),
        "theta": Dataset(theta, "rad"), "phi": Dataset(phi, "rad"),
        "ball_position": Dataset(pos, "m"),
    }, config={"tray": tray_config("hardware")}, command="coretray track",
        attrs={} if kind is None else {"kind": kind})


def gait_states(tl: float, t_f: float = 0.8, n: int = 41, r: float = 1.0):
    """A kinematically periodic step of length ``tl`` (m): x(0) = swap(x(t_f)) in positions.

    q_st runs from -q* to q* and q_sw from q* to -q* (q* = asin(TL / 2 r)), so at
    t_f the swing foot is on level ground TL ahead; d_t = 0.25 + 0.05 sin(2 pi s).
    """
    s = np.linspace(0.0, 1.0, n)
    qs = np.arcsin(tl / (2 * r))
    q_st = -qs + 2 * qs * s
    q_sw = qs * np.cos(np.pi * s) - 0.15 * np.sin(np.pi * s)
    d_t = 0.25 + 0.05 * np.sin(2 * np.pi * s)
    t = t_f * s
    q = np.stack([q_st, q_sw, d_t], 1)
    x = np.hstack([q, np.gradient(q, t, axis=0)])
    u = np.stack([3.0 * np.sin(2 * np.pi * s), -5.0 + 10.0 * s], 1)
    grf = np.stack([0.5 * np.cos(np.pi * s), 20.0 + 2 * s], 1)
    return t, x, u, grf


def write_gait(path: Path, tls=(0.1, 0.2, 0.3, 0.4), infeasible=(0.4,), r: float = 1.0,
               ps: Path | None = None) -> Path:
    """A solve-gait artifact: one group per TL plus the summary table."""
    data, gattrs = {}, {}
    rows = {k: [] for k in ("TL", "feasible", "strikes_valid", "t_f", "peak_u1", "peak_u2",
                            "min_FN", "iterations", "solve_time_s")}
    for k, tl in enumerate(tls):
        t_f = 0.6 + 0.5 * tl
        t, x, u, grf = gait_states(tl, t_f=t_f, r=r)
        g = f"gaits/TL_{tl:.3f}"
        data.update({f"{g}/time": Dataset(t, "s"), f"{g}/x": Dataset(x, "rad, rad, m, rad/s, rad/s, m/s"),
                     f"{g}/u": Dataset(u, "N m, N"), f"{g}/grf": Dataset(grf, "N")})
        feas = tl not in infeasible
        gattrs[g] = {"TL": tl, "feasible": feas, "t_f": t_f, "solver_status": "Solve_Succeeded"}
        for key, val in zip(rows, (tl, feas, feas and k != 0, t_f, np.abs(u[:, 0]).max(),
                                   np.abs(u[:, 1]).max(), grf[:, 1].min(), 20 + k, 0.1 * k)):
            rows[key].append(val)
    for key, vals in rows.items():
        units = {"TL": "m", "t_f": "s", "peak_u1": "N m", "peak_u2": "N", "min_FN": "N",
                 "solve_time_s": "s"}.get(key, "1")
        data[f"summary/{key}"] = Dataset(np.array(vals), units)
    config = {"biped": {"name": "paper", "r": r, "a": 0.5, "M_t": 1.089, "m": 0.544, "slope_deg": 0.0}}
    return write_artifact(path, "solve-gait", data, group_attrs=gattrs, config=config,
                          inputs=[] if ps is None else [ps],
                          command="coretray solve-gait --tl 0.1:0.4:0.1")


def write_ps(path: Path, source: Path, coefficients, t_start: float, duration: float,
             cycles=None, cycle_index: int = 0, form: str = "periodic") -> Path:
    """A fit-ps artifact fitted to ``source`` over [t_start, t_start + duration]."""
    s = np.linspace(0, 1, 60)
    x = np.polynomial.polynomial.polyval(s, coefficients) + 0.001 * np.sin(37 * s)
    data = {"coefficients": Dataset(np.asarray(coefficients, float), "m"),
            "cycle_duration": Dataset(duration, "s"), "s": Dataset(s, "1"), "x": Dataset(x, "m"),
            "r_squared": Dataset(0.99, "1"), "rms_residual": Dataset(0.001, "m")}
    if cycles is not None:
        data["round_trips/start_time"] = Dataset(np.array([c[0] for c in cycles]), "s")
        data["round_trips/end_time"] = Dataset(np.array([c[1] for c in cycles]), "s")
    return write_artifact(path, "fit-ps", data, attrs={"form": form, "cycle_index": cycle_index,
                                                       "cycle_start_time": t_start,
                                                       "cycle_end_time": t_start + duration},
                          inputs=[source], command="coretray fit-ps")


def assert_png(path: Path, size_in=None, dpi: int = 120) -> np.ndarray:
    """Check ``path`` is a PNG of the expected pixel size with real content; return its pixels."""
    from PIL import Image

    path = Path(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        rgb = np.asarray(im.convert("RGB"), dtype=float)
    h, w = rgb.shape[:2]
    if size_in is not None:
        assert (w, h) == (round(size_in[0] * dpi), round(size_in[1] * dpi))
    else:
        assert 500 <= w <= 1600 and 300 <= h <= 1200, (w, h)
    ink = np.mean(rgb.min(axis=2) < 200)      # fraction of pixels that are not near white
    assert 0.01 < ink < 0.6, f"{path}: {ink:.3f} of the picture is drawn"
    return rgb
