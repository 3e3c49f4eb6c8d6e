"""The gait artifact seen as a walker: select a step length, kinematics of docs/model.md, walker.

A ``solve-gait`` artifact holds one group per step length TL
(``gaits/TL_0.300/{time, x, u, grf}`` with attrs ``feasible``, ``t_f``, ...)
and a ``summary/`` table. This module picks a gait, turns its state
``x = [q_st, q_sw, d_t, qd_st, qd_sw, qd_t]`` into points in the sagittal plane,
and chains the periodic step into a multi-step walk.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.report import sources

_GROUP = re.compile(r"^(?P<root>(?:.*/)?gaits)/TL_(?P<tl>[-+0-9.eE]+)$")
#: Table II leg length (m), used when the artifact records none.
DEFAULT_LEG_LENGTH = 1.0


@dataclass
class Gait:
    """One periodic step: time (s), x (N,6), u (N,2: u1 N m, u2 N), grf (N,2: F_T, F_N in N)."""

    tl: float                    # step length TL (m)
    time: np.ndarray
    x: np.ndarray
    u: np.ndarray
    grf: np.ndarray | None
    feasible: bool
    attrs: dict = field(default_factory=dict)
    r: float = DEFAULT_LEG_LENGTH    # leg length (m)
    gamma: float = 0.0               # ground slope (rad), falling towards +x
    group: str = ""
    source: str = ""                 # the artifact it came from (for titles)
    biped: str = ""                  # name of the biped config
    ps_source: str = ""              # the fit-ps artifact the gait follows
    a: float | None = None           # leg-mass distance from the foot (m)
    d_t_des: np.ndarray | None = None  # mount_offset + PS(t / t_f) at ``time`` (m), if recorded

    @property
    def t_f(self) -> float:
        """Step time t_f (s)."""
        return float(self.time[-1] - self.time[0])


def _truthy(value: Any) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("1", "true", "yes")
    return bool(value)


def gait_groups(art) -> dict[float, str]:
    """TL (m) -> group name of every gait stored in the solve-gait artifact ``art``."""
    groups: dict[float, str] = {}
    for name in art.group_attrs:
        m = _GROUP.match(name)
        if m:
            tl = art.group_attrs[name].get("TL", art.group_attrs[name].get("tl"))
            try:
                tl = float(tl) if isinstance(tl, (int, float)) else float(m.group("tl"))
            except ValueError:
                continue
            groups[tl] = name
    if not groups:
        raise InputError("no gait groups (gaits/TL_<value>/) in this artifact",
                         file=art.path, field="gaits")
    return groups


def leg_length(art) -> float:
    """Leg length r (m) from the biped config recorded in ``art``, else Table II's 1 m."""
    value = sources.find_key(art.config, "leg_length", "r")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
        return float(value)
    return DEFAULT_LEG_LENGTH


def slope(art) -> float:
    """Ground slope gamma (rad) from the config recorded in ``art`` (keys ``*_deg`` are degrees)."""
    value = sources.find_key(art.config, "slope_deg", "gamma_deg")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(np.deg2rad(value))
    value = sources.find_key(art.config, "slope", "gamma")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return 0.0


def _describe(art) -> dict:
    config = art.config if isinstance(art.config, dict) else {}
    biped = config.get("biped") if isinstance(config.get("biped"), dict) else config
    name = biped.get("name") if isinstance(biped.get("name"), str) else ""
    a = biped.get("a")
    ps_source = next((sources.short_path(e["path"], 3) for e in art.inputs
                      if str(e.get("path", "")).endswith(".h5")), "")
    return {"biped": name, "ps_source": ps_source,
            "a": float(a) if isinstance(a, (int, float)) and not isinstance(a, bool) else None}


def load_gait(source: Any, tl: float, feasible_only: bool = True) -> Gait:
    """The gait of the solve-gait artifact ``source`` whose step length is nearest ``tl`` (m).

    With ``feasible_only`` the nearest *feasible* gait is taken; if none is
    feasible, :class:`NoSolutionError`.
    """
    art = sources.load(source, "solve-gait")
    groups = gait_groups(art)
    tls = np.array(sorted(groups))
    feasible = np.array([_truthy(art.group_attrs[groups[v]].get("feasible", True)) for v in tls])
    candidates = tls[feasible] if feasible_only else tls
    if candidates.size == 0:
        raise NoSolutionError("no feasible gait in this artifact", file=art.path, field="gaits")
    chosen = float(candidates[np.argmin(np.abs(candidates - tl))])
    g = groups[chosen]
    t = sources.finite_time(art, f"{g}/time")
    x = np.asarray(art[f"{g}/x"], float)
    u = np.asarray(art[f"{g}/u"], float)
    if x.ndim != 2 or x.shape != (t.size, 6):
        raise InputError(f"expected shape ({t.size}, 6), got {x.shape}", file=art.path, field=f"{g}/x")
    if u.ndim != 2 or u.shape[1] != 2 or u.shape[0] not in (t.size, t.size - 1):
        raise InputError(f"expected shape ({t.size}, 2), got {u.shape}", file=art.path, field=f"{g}/u")
    grf = np.asarray(art[f"{g}/grf"], float) if f"{g}/grf" in art else None
    d_t_des = None
    coeffs, offset = art.attrs.get("ps_coefficients"), art.attrs.get("mount_offset")
    if coeffs is not None and isinstance(offset, (int, float)):
        s = (t - t[0]) / (t[-1] - t[0])               # phase s = t / t_f
        d_t_des = offset + np.polynomial.polynomial.polyval(s, np.ravel(coeffs).astype(float))
    return Gait(tl=chosen, time=t, x=x, u=u, grf=grf,
                feasible=_truthy(art.group_attrs[g].get("feasible", True)),
                attrs=dict(art.group_attrs[g]), r=leg_length(art), gamma=slope(art), group=g,
                source=sources.short_path(art.path, 2), d_t_des=d_t_des, **_describe(art))


def points(x: np.ndarray, r: float, stance_foot=(0.0, 0.0)) -> dict[str, np.ndarray]:
    """Sagittal-plane points (m) of the walker, docs/model.md, walker, for states ``x`` (N,>=3).

    hip = foot + r (sin q_st, cos q_st), the foot at ``stance_foot`` (m);
    swing foot = hip - r (sin q_sw, cos q_sw);
    pelvis mass = hip + (d_t, 0). Returns arrays (N,2) ``stance``, ``hip``,
    ``swing``, ``pelvis``.
    """
    x = np.atleast_2d(np.asarray(x, float))
    q_st, q_sw, d_t = x[:, 0], x[:, 1], x[:, 2]
    foot = np.broadcast_to(np.asarray(stance_foot, float), (x.shape[0], 2))
    hip = foot + r * np.stack([np.sin(q_st), np.cos(q_st)], 1)
    swing = hip - r * np.stack([np.sin(q_sw), np.cos(q_sw)], 1)
    pelvis = hip + np.stack([d_t, np.zeros_like(d_t)], 1)
    return {"stance": np.array(foot), "hip": hip, "swing": swing, "pelvis": pelvis}


@dataclass
class Walk:
    """A multi-step walk sampled at frame times: positions (F,2) in metres."""

    time: np.ndarray          # s, continuous over the walk
    step: np.ndarray          # index of the step each frame belongs to
    foot_a: np.ndarray        # the leg that is stance on even steps
    foot_b: np.ndarray
    hip: np.ndarray
    pelvis: np.ndarray
    stance_feet: np.ndarray   # (n_steps + 1, 2): where each step's stance foot stands


def walk(gait: Gait, n_steps: int = 4, fps: float = 25.0) -> Walk:
    """Chain the periodic step ``n_steps`` times, sampled at ``fps`` frames per second.

    Step k stands on the foot where step k-1's swing foot struck; legs swap
    roles at each strike (leg A is the stance leg on even steps). The state is
    interpolated linearly between the gait's nodes. The last frame is the
    final strike.
    """
    if n_steps < 1 or fps <= 0:
        raise ValueError("n_steps must be >= 1 and fps > 0")
    t0, tf = gait.time[0], gait.t_f
    n_per = max(2, int(round(tf * fps)))
    local = tf * np.arange(n_per) / n_per
    xs = np.column_stack([np.interp(t0 + local, gait.time, gait.x[:, j]) for j in range(3)])
    end = points(gait.x[-1:, :3], gait.r)["swing"][0]
    feet = np.array([k * end for k in range(n_steps + 1)])
    rows: dict[str, list] = {k: [] for k in ("time", "step", "a", "b", "hip", "pelvis")}

    def add(k: int, xk: np.ndarray, tk: np.ndarray) -> None:
        p = points(xk, gait.r, feet[k])
        stance, swing = p["stance"], p["swing"]
        a, b = (stance, swing) if k % 2 == 0 else (swing, stance)
        rows["time"].append(k * tf + tk)
        rows["step"].append(np.full(tk.size, k))
        rows["a"].append(a)
        rows["b"].append(b)
        rows["hip"].append(p["hip"])
        rows["pelvis"].append(p["pelvis"])

    for k in range(n_steps):
        add(k, xs, local)
    add(n_steps - 1, gait.x[-1:, :3], np.array([tf]))
    cat = {k: np.concatenate(v) for k, v in rows.items()}
    return Walk(cat["time"], cat["step"], cat["a"], cat["b"], cat["hip"], cat["pelvis"], feet)
