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


def _ps(sigma):
    """The synthetic tray path PS(sigma) (m): periodic in the phase sigma."""
    return 0.05 * np.sin(2 * np.pi * sigma)


def cycle_states(tl: float, pelvis: str = "bisecting", K: int = 1, t_f: float = 1.0, s_0: float = 0.3,
                 offset: float = 0.2, n: int = 33, r: float = 1.0, deviation: float = 0.0):
    """A kinematically periodic cycle of ``K`` steps of length ``tl`` (m) in the solve-gait layout.

    Each step runs q_st from -q* to q* and q_sw from q* to -q* (q* = asin(TL / 2 r)): both
    feet are on level ground at its start and its strike; step k swings the leg by a
    different amount (0.15 + 0.1 k rad back), so the steps of a stride differ. The torso
    leans 0.05 sin(2 pi s) - 0.02 rad. d_des = offset + PS(s_0 + (k + s) / K) and
    d_t = d_des + deviation sin(pi s). Returns time, step, x, u, grf, d_des (samples of
    every step, the strike between steps twice).
    """
    s = np.linspace(0.0, 1.0, n)
    qs = np.arcsin(tl / (2 * r))
    parts = {k: [] for k in ("t", "step", "x", "u", "grf", "d")}
    for k in range(K):
        t = t_f * (k + s)
        q_st = -qs + 2 * qs * s
        q_sw = qs * np.cos(np.pi * s) - (0.15 + 0.1 * k) * np.sin(np.pi * s)
        d_des = offset + _ps((s_0 + (k + s) / K) % 1.0)
        d_t = d_des + deviation * np.sin(np.pi * s)
        q = [q_st, q_sw] + ([0.05 * np.sin(2 * np.pi * s) - 0.02] if pelvis == "torso" else []) + [d_t]
        q = np.stack(q, 1)
        x = np.hstack([q, np.gradient(q, t, axis=0)])
        hip = [3.0 * np.sin(2 * np.pi * s)] if pelvis != "torso" else [2.0 * np.sin(2 * np.pi * s), -1.0 + s]
        u = np.stack(hip + [-5.0 + 10.0 * s], 1)
        parts["t"].append(t)
        parts["step"].append(np.full(n, k))
        parts["x"].append(x)
        parts["u"].append(u)
        parts["grf"].append(np.stack([0.5 * np.cos(np.pi * s), 20.0 + 2 * s + k], 1))
        parts["d"].append(d_des)
    return (np.concatenate(parts["t"]), np.concatenate(parts["step"]), np.vstack(parts["x"]),
            np.vstack(parts["u"]), np.vstack(parts["grf"]), np.concatenate(parts["d"]))


def write_gait_run(path: Path, pelvis: str = "bisecting", K: int = 1, tls=(0.2, 0.3), no_gait=(),
                   step_time="cycle", phase="free", s_0: float = 0.3, T_c: float = 2.0,
                   r: float = 1.0, l_T: float = 0.3, deviation_needed: float = 0.04,
                   elastic_gait: bool = True) -> Path:
    """A solve-gait artifact in the layout of the pelvis models (gait/result.py): per TL
    ``gaits/TL_x/{time, step, x, u, grf, d_des, mesh}`` (+ ``support_moment`` for level);
    TLs in ``no_gait`` carry an elastic answer (``ps_deviation_needed`` m) and, with
    ``elastic_gait``, its gait under ``elastic/``. Step time: T_c / K (``cycle``) or
    0.4 + TL (``free``)."""
    nq = 4 if pelvis == "torso" else 3
    x_units = ", ".join(["rad"] * (nq - 1) + ["m"] + ["rad/s"] * (nq - 1) + ["m/s"])
    u_units = "N m, N m, N" if pelvis == "torso" else "N m, N"
    data, gattrs, rows = {}, {}, []

    def trajectory(g, tl, t_f, deviation=0.0):
        t, step, x, u, grf, d = cycle_states(tl, pelvis, K, t_f, s_0, r=r, deviation=deviation)
        data.update({f"{g}/time": Dataset(t, "s"), f"{g}/step": Dataset(step, "1"),
                     f"{g}/x": Dataset(x, x_units), f"{g}/u": Dataset(u, u_units),
                     f"{g}/grf": Dataset(grf, "N"), f"{g}/d_des": Dataset(d, "m"),
                     f"{g}/mesh": Dataset(np.linspace(0, 1, 17), "1")})
        support = 1.0 + np.sin(np.pi * (t - t[0]) / t_f)
        if pelvis == "level":
            data[f"{g}/support_moment"] = Dataset(support, "N m")
        return u, grf, support

    for tl in tls:
        t_f = T_c / K if step_time == "cycle" else 0.4 + tl
        g = f"gaits/TL_{tl:.3f}"
        u, grf, support = trajectory(g, tl, t_f)
        ok = tl not in no_gait
        a = {"TL": tl, "feasible": ok, "valid": ok, "t_f": t_f, "time_scale": T_c / (K * t_f), "s_0": s_0,
             "mount_offset": 0.2, "solver_status": "Solve_Succeeded" if ok else "Infeasible_Problem_Detected",
             "strike_valid": ok, "swing_valid": ok}
        if pelvis == "level":
            a.update(externally_supported=True, support_moment_peak=float(support.max()))
        if not ok:
            a.update(ps_deviation_needed=deviation_needed, elastic_verified=True,
                     active_constraints=["q_sw upper bound (3 points, s 0.30-0.40)"])
            if elastic_gait:
                trajectory(f"{g}/elastic", tl, t_f, deviation=deviation_needed)
                gattrs[f"{g}/elastic"] = {"ps_deviation_needed": deviation_needed,
                                          "ps_tolerance": 1.01 * deviation_needed, "verified": True,
                                          "t_f": t_f, "s_0": s_0, "mount_offset": 0.2, "strike_valid": True,
                                          "swing_valid": True}
        gattrs[g] = a
        rows.append({"TL": tl, "feasible": ok, "strikes_valid": ok, "swing_valid": ok, "valid": ok,
                     "t_f": t_f, "time_scale": T_c / (K * t_f), "s_0": s_0, "mount_offset": 0.2,
                     "peak_u1": float(np.abs(u[:, :-1]).max()), "peak_u2": float(np.abs(u[:, -1]).max()),
                     "min_FN": float(grf[:, 1].min()),
                     "ps_deviation_needed": float("nan") if ok else deviation_needed,
                     "elastic_verified": not ok,
                     "support_moment_peak": float(support.max()) if pelvis == "level" else 0.0,
                     "support_moment_impulse": 1.0 if pelvis == "level" else 0.0,
                     "active_constraints": "" if ok else "q_sw upper bound (3 points, s 0.30-0.40)"})
    units = {"TL": "m", "t_f": "s", "mount_offset": "m", "peak_u1": "N m", "peak_u2": "N", "min_FN": "N",
             "ps_deviation_needed": "m", "support_moment_peak": "N m", "support_moment_impulse": "N m s",
             "active_constraints": "text"}
    for key in rows[0]:
        vals = [row[key] for row in rows]
        data[f"summary/{key}"] = Dataset(np.array(vals, dtype=object if key == "active_constraints" else None),
                                         units.get(key, "1"))
    config = {"name": "paper", "M_t": 1.089, "m": 0.544, "r": r, "a": 0.5, "slope_deg": 0.0,
              "mount_offset": 0.2, "pelvis": {"model": "bisecting", "torso": {
                  "mass": 1.0, "length": l_T, "inertia": 0.03}}}
    attrs = {"pelvis": pelvis, "externally_supported": pelvis == "level", "objective": "effort",
             "step_time": step_time, "phase": phase, "steps_per_cycle": K,
             # a PS the gaits do not follow: d_des, not these coefficients, is the path drawn
             "ps_coefficients": [0.3, 0.0, 0.0, 0.0, 0.0, 0.0], "ps_cycle_duration": T_c,
             "mount_offset": 0.2, "ps": "ps.h5"}
    return write_artifact(path, "solve-gait", data, attrs=attrs, group_attrs=gattrs, config=config,
                          command=f"coretray solve-gait --pelvis {pelvis}")
