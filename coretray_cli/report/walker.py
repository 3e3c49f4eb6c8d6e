"""The gait artifact seen as a walker: select a step length, kinematics of MODEL.md §3/§3a, walk.

A ``solve-gait`` artifact holds one group per step length TL
(``gaits/TL_0.300/{time, step, x, u, grf, d_des, mesh}``, ``support_moment`` for the
``level`` pelvis, and for a TL without a gait ``elastic/`` with the checked gait at
1.01 times ``ps_deviation_needed``) and a ``summary/`` table. ``time`` runs over one
cycle of K steps (``step`` says which; with K = 2 the strike between them appears
twice, pre- and post-strike). The state is

    level, bisecting:  x = [q_st, q_sw, d_t, rates]          u = [u1, u2]
    torso:             x = [q_st, q_sw, q_T, d_t, rates]     u = [u_st, u_sw, u2]

This module picks a gait, turns its states into points in the sagittal plane
(:func:`points`) and chains the cycle's steps into a walk over several steps
(:func:`walk`). Artifacts written before the pelvis models (no ``pelvis`` attr, no
``step``, no ``d_des``) are read as ``level`` single-step gaits.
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
#: Pelvis models of MODEL.md §3a (what holds the pelvis mass's rail).
PELVIS_MODELS = ("level", "bisecting", "torso")
#: Pelvis model of artifacts that record none (written before the models existed).
LEGACY_PELVIS = "level"


def n_coordinates(pelvis: str) -> int:
    """Number of generalised coordinates nq of the ``pelvis`` model: 4 for ``torso``, else 3."""
    return 4 if pelvis == "torso" else 3


def input_labels(pelvis: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and units of the inputs u of the ``pelvis`` model."""
    if pelvis == "torso":
        return ("u_st", "u_sw", "u2"), ("N m", "N m", "N")
    return ("u1", "u2"), ("N m", "N")


@dataclass
class Gait:
    """One periodic cycle of K steps as stored by solve-gait.

    time (P,) s over the cycle; x (P, 2 nq) [q, qdot]; u (P, nu) hip torque(s) in N m and
    the rail force u2 in N; grf (P, 2) F_T, F_N in N; step (P,) step index in the cycle.
    """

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
    d_t_des: np.ndarray | None = None  # the tray's path for d_t at ``time`` (m), if recorded
    step: np.ndarray | None = None   # step of the cycle each sample belongs to (None: one step)
    pelvis: str = LEGACY_PELVIS      # pelvis model (MODEL.md §3a)
    l_T: float | None = None         # torso: hip to the torso's centre of mass (m)
    support_moment: np.ndarray | None = None   # level: the external couple tau_s (N m)
    elastic: bool = False            # the elastic answer's gait (d_t within ps_tolerance of d_t_des)
    run: dict = field(default_factory=dict)    # file attrs: step_time, phase, steps_per_cycle, ...

    def __post_init__(self):
        if self.step is None:
            self.step = np.zeros(self.time.size, dtype=int)
        self.step = np.asarray(self.step, dtype=int)

    @property
    def nq(self) -> int:
        """Number of generalised coordinates (3, or 4 with the torso)."""
        return n_coordinates(self.pelvis)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return ("q_st", "q_sw", "q_T", "d_t") if self.pelvis == "torso" else ("q_st", "q_sw", "d_t")

    @property
    def d_t(self) -> np.ndarray:
        """Pelvis-mass position on its rail, d_t (m)."""
        return self.x[:, self.nq - 1]

    @property
    def input_names(self) -> tuple[str, ...]:
        return input_labels(self.pelvis)[0]

    @property
    def input_units(self) -> tuple[str, ...]:
        return input_labels(self.pelvis)[1]

    @property
    def K(self) -> int:
        """Steps in the stored cycle (1, or 2 for a stride)."""
        return int(self.step.max()) + 1

    def step_index(self, k: int) -> np.ndarray:
        """Indices of the samples of step ``k`` of the cycle."""
        return np.flatnonzero(self.step == k)

    def step_duration(self, k: int = 0) -> float:
        """Duration of step ``k`` (s)."""
        t = self.time[self.step_index(k)]
        return float(t[-1] - t[0])

    @property
    def t_f(self) -> float:
        """Step time t_f (s): the recorded one, else the first step's duration."""
        value = self.attrs.get("t_f")
        if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value):
            return float(value)
        return self.step_duration(0)

    @property
    def cycle_time(self) -> float:
        """Duration of the stored cycle of K steps (s)."""
        return float(self.time[-1] - self.time[0])

    @property
    def externally_supported(self) -> bool:
        """A ``level`` rail is held by an external couple no body of the walker supplies."""
        return self.pelvis == "level"

    @property
    def valid(self) -> bool:
        """Feasible and passing every recorded check (strikes, one swing, local defect)."""
        if "valid" in self.attrs:
            return _truthy(self.attrs["valid"])
        ok = self.feasible
        for key in ("strike_valid", "swing_valid"):
            if key in self.attrs:
                ok = ok and _truthy(self.attrs[key])
        return bool(ok)

    def number(self, key: str) -> float:
        """The numeric group attr ``key`` (``nan`` when absent)."""
        value = self.attrs.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        return float("nan")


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


def pelvis_model(art) -> str:
    """The pelvis model the gaits of ``art`` were solved with (file attr ``pelvis``; ``level`` if absent)."""
    model = art.attrs.get("pelvis", LEGACY_PELVIS)
    if model not in PELVIS_MODELS:
        raise InputError(f"unknown pelvis model {model!r}; expected one of {', '.join(PELVIS_MODELS)}",
                         file=art.path, field="pelvis")
    return str(model)


def torso_length(art) -> float:
    """l_T (m): hip to the torso's centre of mass, from the biped config recorded in ``art``
    (``pelvis.torso.length``)."""
    config = art.config if isinstance(art.config, dict) else {}
    biped = config.get("biped") if isinstance(config.get("biped"), dict) else config
    pelvis = biped.get("pelvis") if isinstance(biped.get("pelvis"), dict) else {}
    torso = pelvis.get("torso") if isinstance(pelvis.get("torso"), dict) else {}
    value = torso.get("length")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
        return float(value)
    raise InputError("a torso gait needs the torso length l_T > 0 (m) in the recorded biped config",
                     file=art.path, field="config: pelvis.torso.length")


def run_attrs(art) -> dict:
    """The file attrs of ``art`` that say how its gaits were posed (for titles and legends)."""
    keys = ("pelvis", "externally_supported", "objective", "step_time", "phase", "steps_per_cycle",
            "ps", "ps_cycle_duration", "mount", "impact")
    out = {k: art.attrs[k] for k in keys if k in art.attrs}
    out.setdefault("pelvis", LEGACY_PELVIS)
    return out


def _describe(art) -> dict:
    config = art.config if isinstance(art.config, dict) else {}
    biped = config.get("biped") if isinstance(config.get("biped"), dict) else config
    name = biped.get("name") if isinstance(biped.get("name"), str) else ""
    a = biped.get("a")
    ps_source = next((sources.short_path(e["path"], 3) for e in art.inputs
                      if str(e.get("path", "")).endswith(".h5")), "")
    return {"biped": name, "ps_source": ps_source,
            "a": float(a) if isinstance(a, (int, float)) and not isinstance(a, bool) else None}


def _cycle_time(art, g: str) -> tuple[np.ndarray, np.ndarray]:
    """``time`` (s) and ``step`` of a gait group, checked: finite, steps 0..K-1 in order,
    time strictly increasing within each step and not decreasing from one step to the next."""
    t = np.asarray(art[f"{g}/time"], dtype=float).ravel()
    if f"{g}/step" in art:
        step = np.asarray(art[f"{g}/step"]).ravel()
        if step.shape != t.shape or not np.all(np.isfinite(step)) or step.size == 0:
            raise InputError(f"expected {t.size} finite step indices, got shape {step.shape}",
                             file=art.path, field=f"{g}/step")
        step = step.astype(int)
        d = np.diff(step)
        if step[0] != 0 or np.any((d != 0) & (d != 1)):
            raise InputError("step indices must run 0, 1, ... in order", file=art.path, field=f"{g}/step")
    else:
        step = np.zeros(t.size, dtype=int)
    if not np.all(np.isfinite(t)):
        raise InputError("time must be finite", file=art.path, field=f"{g}/time")
    for k in range(int(step.max()) + 1):
        tk = t[step == k]
        if tk.size < 2 or np.any(np.diff(tk) <= 0):
            raise InputError(f"time must increase strictly with >= 2 samples in step {k}",
                             file=art.path, field=f"{g}/time")
    if np.any(np.diff(t) < 0):
        raise InputError("time must not run back from one step to the next", file=art.path, field=f"{g}/time")
    return t, step


def _read_gait(art, g: str, tl: float, attrs: dict, elastic: bool = False) -> Gait:
    """The gait stored under group ``g`` (its trajectory datasets), checked for shape."""
    pelvis = pelvis_model(art)
    nq = n_coordinates(pelvis)
    names, _ = input_labels(pelvis)
    t, step = _cycle_time(art, g)
    x = np.asarray(art[f"{g}/x"], float)
    u = np.asarray(art[f"{g}/u"], float)
    if x.ndim != 2 or x.shape != (t.size, 2 * nq):
        raise InputError(f"expected shape ({t.size}, {2 * nq}) for the {pelvis} pelvis "
                         f"[{', '.join(('q_st', 'q_sw', 'q_T', 'd_t') if nq == 4 else ('q_st', 'q_sw', 'd_t'))}"
                         f" and rates], got {x.shape}", file=art.path, field=f"{g}/x")
    if u.ndim != 2 or u.shape[1] != len(names) or u.shape[0] not in (t.size, t.size - 1):
        raise InputError(f"expected shape ({t.size}, {len(names)}) [{', '.join(names)}], got {u.shape}",
                         file=art.path, field=f"{g}/u")
    grf = np.asarray(art[f"{g}/grf"], float) if f"{g}/grf" in art else None
    if f"{g}/d_des" in art:
        d_t_des = sources.column(art, f"{g}/d_des", t.size)
    else:           # artifacts before the ball's phase: mount offset + PS(t / t_f), one step
        d_t_des = None
        coeffs, offset = art.attrs.get("ps_coefficients"), art.attrs.get("mount_offset")
        if coeffs is not None and np.size(coeffs) and isinstance(offset, (int, float)) and step.max() == 0:
            s = (t - t[0]) / (t[-1] - t[0])               # phase s = t / t_f
            d_t_des = offset + np.polynomial.polynomial.polyval(s, np.ravel(coeffs).astype(float))
    support = None
    if f"{g}/support_moment" in art:
        support = sources.column(art, f"{g}/support_moment", t.size)
    feasible = _truthy(attrs.get("feasible", True))
    return Gait(tl=tl, time=t, x=x, u=u, grf=grf, feasible=feasible, attrs=attrs, r=leg_length(art),
                gamma=slope(art), group=g, source=sources.short_path(art.path, 2), d_t_des=d_t_des,
                step=step, pelvis=pelvis, l_T=torso_length(art) if pelvis == "torso" else None,
                support_moment=support, elastic=elastic, run=run_attrs(art), **_describe(art))


def _elastic_attrs(art, g: str) -> dict:
    """Attrs of the elastic gait of group ``g``: its own, over the TL's (feasible: it is stored
    only when it is), with ``valid`` from its checks."""
    own = dict(art.group_attrs.get(f"{g}/elastic", {}))
    base = {k: v for k, v in art.group_attrs[g].items() if not k.startswith(("strike_", "swing_"))}
    base.update(own)
    base["feasible"] = True
    base["valid"] = _truthy(own.get("strike_valid", True)) and _truthy(own.get("swing_valid", True))
    if "time_scale" not in own:
        base.pop("time_scale", None)
    return base


def has_elastic_gait(art, g: str) -> bool:
    """The TL group ``g`` of ``art`` stores the checked gait of its elastic answer."""
    return f"{g}/elastic/x" in art


def load_gait(source: Any, tl: float, feasible_only: bool = True) -> Gait:
    """The gait of the solve-gait artifact ``source`` whose step length is nearest ``tl`` (m).

    With ``feasible_only`` the nearest *feasible* gait is taken; when no TL has one,
    the nearest elastic answer's gait (``Gait.elastic``: d_t within 1.01 times
    ``ps_deviation_needed`` of the tray's path); with neither, :class:`NoSolutionError`.
    """
    art = sources.load(source, "solve-gait")
    groups = gait_groups(art)
    tls = np.array(sorted(groups))
    feasible = np.array([_truthy(art.group_attrs[groups[v]].get("feasible", True)) for v in tls])
    candidates = tls[feasible] if feasible_only else tls
    if candidates.size == 0:
        elastic = np.array([has_elastic_gait(art, groups[v]) for v in tls])
        if not elastic.any():
            raise NoSolutionError("no feasible gait and no elastic answer's gait in this artifact",
                                  file=art.path, field="gaits")
        chosen = float(tls[elastic][np.argmin(np.abs(tls[elastic] - tl))])
        g = groups[chosen]
        return _read_gait(art, f"{g}/elastic", chosen, _elastic_attrs(art, g), elastic=True)
    chosen = float(candidates[np.argmin(np.abs(candidates - tl))])
    g = groups[chosen]
    return _read_gait(art, g, chosen, dict(art.group_attrs[g]))


def load_elastic_gait(source: Any, tl: float) -> Gait | None:
    """The elastic answer's gait at the TL of ``source`` nearest ``tl`` (m), or None if it has none."""
    art = sources.load(source, "solve-gait")
    groups = gait_groups(art)
    chosen = min(groups, key=lambda v: abs(v - tl))
    g = groups[chosen]
    if not has_elastic_gait(art, g):
        return None
    return _read_gait(art, f"{g}/elastic", chosen, _elastic_attrs(art, g), elastic=True)


def pelvis_angle(x: np.ndarray, pelvis: str) -> np.ndarray:
    """Rail angle psi (rad, clockwise from forward) at states ``x`` of the ``pelvis`` model:
    0 (level), (q_st + q_sw) / 2 (bisecting), q_T (torso); the rail's direction is
    e = (cos psi, -sin psi)."""
    x = np.atleast_2d(np.asarray(x, float))
    if pelvis == "level":
        return np.zeros(x.shape[0])
    if pelvis == "bisecting":
        return 0.5 * (x[:, 0] + x[:, 1])
    if pelvis == "torso":
        return x[:, 2]
    raise ValueError(f"unknown pelvis model {pelvis!r}; expected one of {', '.join(PELVIS_MODELS)}")


def points(x: np.ndarray, r: float, stance_foot=(0.0, 0.0), pelvis: str = LEGACY_PELVIS,
           l_T: float | None = None) -> dict[str, np.ndarray]:
    """Sagittal-plane points (m) of the walker (MODEL.md §3, §3a) for states ``x`` (N, >= nq).

    hip = foot + r (sin q_st, cos q_st); swing foot = hip - r (sin q_sw, cos q_sw);
    pelvis mass = hip + d_t e with e = (cos psi, -sin psi) (:func:`pelvis_angle`);
    torso centre = hip + l_T (sin q_T, cos q_T); the stance foot at ``stance_foot`` (m),
    leg length ``r`` (m), the ``pelvis`` model, torso length ``l_T`` (m). Returns arrays
    (N, 2) ``stance``, ``hip``, ``swing``, ``pelvis``, ``rail`` (the unit vector e) and, for
    the torso, ``torso``.
    """
    x = np.atleast_2d(np.asarray(x, float))
    nq = n_coordinates(pelvis)
    q_st, q_sw, d_t = x[:, 0], x[:, 1], x[:, nq - 1]
    foot = np.broadcast_to(np.asarray(stance_foot, float), (x.shape[0], 2))
    hip = foot + r * np.stack([np.sin(q_st), np.cos(q_st)], 1)
    swing = hip - r * np.stack([np.sin(q_sw), np.cos(q_sw)], 1)
    psi = pelvis_angle(x, pelvis)
    rail = np.stack([np.cos(psi), -np.sin(psi)], 1)
    out = {"stance": np.array(foot), "hip": hip, "swing": swing, "pelvis": hip + d_t[:, None] * rail,
           "rail": rail}
    if pelvis == "torso":
        if l_T is None:
            raise ValueError("the torso model needs the torso length l_T (m)")
        q_T = x[:, 2]
        out["torso"] = hip + l_T * np.stack([np.sin(q_T), np.cos(q_T)], 1)
    return out


def gait_points(gait: Gait, x: np.ndarray, stance_foot=(0.0, 0.0)) -> dict[str, np.ndarray]:
    """:func:`points` of states ``x`` with the leg length, pelvis model and torso of ``gait``,
    the stance foot at ``stance_foot`` (m)."""
    return points(x, gait.r, stance_foot, gait.pelvis, gait.l_T)


def sample_step(gait: Gait, k: int, t_local: np.ndarray) -> np.ndarray:
    """The coordinates q (n, nq) of step ``k`` of ``gait`` at times ``t_local`` (s from the
    step's start), linear between the stored samples."""
    idx = gait.step_index(k)
    t = gait.time[idx] - gait.time[idx[0]]
    return np.column_stack([np.interp(t_local, t, gait.x[idx, j]) for j in range(gait.nq)])


@dataclass
class Walk:
    """A multi-step walk sampled at frame times: positions (F,2) in metres."""

    time: np.ndarray          # s, continuous over the walk
    step: np.ndarray          # index of the step each frame belongs to (0, 1, 2, ... over the walk)
    foot_a: np.ndarray        # the leg that is stance on even steps
    foot_b: np.ndarray
    hip: np.ndarray
    pelvis: np.ndarray
    stance_feet: np.ndarray   # (n_steps + 1, 2): where each step's stance foot stands
    rail: np.ndarray = None   # (F, 2) unit direction e of the rail
    torso: np.ndarray | None = None   # (F, 2) torso centre (torso model)
    cycle_step: np.ndarray = None     # step of the stored cycle each frame shows (step % K)


def walk(gait: Gait, n_steps: int = 4, fps: float = 25.0) -> Walk:
    """Chain the steps of the cycle of ``gait`` (0, 1, ..., K-1, 0, ...) over ``n_steps`` steps,
    sampled at ``fps`` frames/s.

    Step j stands on the foot where step j-1's swing foot struck; legs swap
    roles at each strike (leg A is the stance leg on even steps). The state is
    interpolated linearly between the stored samples of each step. The last frame
    is the final strike.
    """
    if n_steps < 1 or fps <= 0:
        raise ValueError("n_steps must be >= 1 and fps > 0")
    K = gait.K
    rows: dict[str, list] = {k: [] for k in ("time", "step", "a", "b", "hip", "pelvis", "rail",
                                              "torso", "cycle")}
    feet = [np.zeros(2)]
    start = 0.0

    def add(j: int, q: np.ndarray, tk: np.ndarray) -> None:
        p = gait_points(gait, q, feet[j])
        a, b = (p["stance"], p["swing"]) if j % 2 == 0 else (p["swing"], p["stance"])
        rows["time"].append(start + tk)
        rows["step"].append(np.full(tk.size, j))
        rows["cycle"].append(np.full(tk.size, j % K))
        rows["a"].append(a)
        rows["b"].append(b)
        for key in ("hip", "pelvis", "rail"):
            rows[key].append(p[key])
        rows["torso"].append(p.get("torso", np.full_like(p["hip"], np.nan)))

    for j in range(n_steps):
        k = j % K
        tf = gait.step_duration(k)
        n_per = max(2, int(round(tf * fps)))
        local = tf * np.arange(n_per) / n_per
        add(j, sample_step(gait, k, local), local)
        end = gait.x[gait.step_index(k)[-1:], :]
        feet.append(feet[j] + gait_points(gait, end)["swing"][0])
        if j == n_steps - 1:                       # the final strike
            add(j, end, np.array([tf]))
        start += tf
    cat = {k: np.concatenate(v) for k, v in rows.items()}
    return Walk(cat["time"], cat["step"], cat["a"], cat["b"], cat["hip"], cat["pelvis"], np.array(feet),
                rail=cat["rail"], torso=cat["torso"] if gait.pelvis == "torso" else None,
                cycle_step=cat["cycle"])
