"""The pelvis path PS: a ``fit-ps`` artifact as ``d_t_des(s) = mount_offset + PS(s)``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import read_artifact

#: The PS of the bundled sample run, used when no ``--ps`` is given (relative to the
#: working directory, else to the coretray checkout).
DEFAULT_PS = Path("sample_runs/end_to_end/ps.h5")
_CHECKOUT = Path(__file__).resolve().parents[2]
#: Harmonics of the smooth periodic path through a periodic PS (:meth:`PelvisPath.periodic_series`):
#: on the sample PS 12 harmonics stay within 3e-5 m of it (the quintic's own fit residual is mm).
PERIODIC_HARMONICS = 12


@dataclass(frozen=True)
class PelvisPath:
    """``PS(s) = sum_k c_k s^k`` on the normalised phase ``s in [0, 1]`` (m).

    ``cycle_duration`` (s) is the duration of the tray's round trip it was fitted
    to; ``form`` is the fit's form ("periodic" | "unconstrained").
    """

    coefficients: np.ndarray
    cycle_duration: float = float("nan")
    form: str = "periodic"
    source: str = "<ps>"

    def __call__(self, s, order: int = 0):
        """``d^order PS / ds^order`` at ``s`` (m); works on numbers and casadi symbols."""
        c = np.polynomial.polynomial.polyder(np.asarray(self.coefficients, float), order) if order else \
            np.asarray(self.coefficients, float)
        out = 0.0 * s
        for ck in c[::-1]:
            out = out * s + float(ck)
        return out

    def periodic_series(self, n_harmonics: int = PERIODIC_HARMONICS) -> tuple[np.ndarray, np.ndarray, float]:
        """The smooth periodic path through PS: a Fourier series ``a_0 + sum a_k cos(2 pi k s) + b_k
        sin(2 pi k s)`` fitted by least squares to PS on [0, 1] (``n_harmonics`` harmonics).

        A periodic 5th-order PS matches value and slope at its wrap but not its second
        derivative, and a ball's acceleration has no such jump; following PS modulo 1 would put a
        step in the rail force wherever the path's phase wraps. Returns ``(a, b, err)``: cosine
        coefficients ``a[0..n]`` and sine coefficients ``b[1..n]`` (``b[0] = 0``), m, and the
        largest distance from PS over the phase (m).
        """
        s = np.linspace(0.0, 1.0, 2001)[:-1]
        k = np.arange(1, n_harmonics + 1)
        A = np.hstack([np.ones((s.size, 1)), np.cos(2 * np.pi * np.outer(s, k)), np.sin(2 * np.pi * np.outer(s, k))])
        c = np.linalg.lstsq(A, self(s), rcond=None)[0]
        a = c[: n_harmonics + 1]
        b = np.r_[0.0, c[n_harmonics + 1:]]
        err = float(np.abs(A @ c - self(s)).max())
        return a, b, err

    def periodic(self, s, order: int = 0, n_harmonics: int = PERIODIC_HARMONICS):
        """``d^order / ds^order`` of :meth:`periodic_series` (``n_harmonics`` harmonics) at ``s`` (m per
        unit phase^order), any real ``s``; works on numbers and casadi symbols."""
        a, b, _ = self._series(n_harmonics)
        out = float(a[0]) if order == 0 else 0.0
        cos, sin = (np.cos, np.sin) if isinstance(s, (int, float, np.ndarray)) else (ca.cos, ca.sin)
        for k in range(1, len(a)):
            w = 2 * np.pi * k
            # d^n/ds^n of a cos(w s) + b sin(w s) = w^n [a cos(w s + n pi/2) + b sin(w s + n pi/2)]
            ph = order * np.pi / 2
            out = out + w ** order * (a[k] * cos(w * s + ph) + b[k] * sin(w * s + ph))
        return out

    def _series(self, n_harmonics: int):
        cache = self.__dict__.setdefault("_series_cache", {})
        if n_harmonics not in cache:
            cache[n_harmonics] = self.periodic_series(n_harmonics)
        return cache[n_harmonics]

    def mismatch(self) -> tuple[float, float]:
        """``(PS(1) - PS(0), PS'(1) - PS'(0))`` (m, m per unit phase)."""
        return float(self(1.0) - self(0.0)), float(self(1.0, 1) - self(0.0, 1))

    def range(self, n: int = 2001) -> tuple[float, float]:
        """Smallest and largest PS over the phase (m), on ``n`` samples."""
        v = self(np.linspace(0.0, 1.0, n))
        return float(v.min()), float(v.max())


def load_ps(path: str | Path) -> PelvisPath:
    """Read ``coefficients`` (6, ascending powers of s, m), ``cycle_duration`` and ``form`` from the
    fit-ps artifact at ``path``."""
    art = read_artifact(path, "fit-ps", required=["coefficients"])
    c = np.asarray(art["coefficients"], dtype=float).ravel()
    if c.size != 6:
        raise InputError(f"expected 6 coefficients of a 5th-order PS, got {c.size}",
                         file=path, field="coefficients")
    if not np.all(np.isfinite(c)):
        raise InputError("coefficients are not all finite", file=path, field="coefficients")
    if art.units.get("coefficients", "m") not in ("m", ""):
        raise InputError(f"coefficients must be in m, not {art.units['coefficients']!r}",
                         file=path, field="coefficients")
    duration = float(np.asarray(art["cycle_duration"])) if "cycle_duration" in art else float("nan")
    return PelvisPath(c, duration, str(art.attrs.get("form", "unknown")), str(path))


def resolve_ps_path(path: str | Path | None) -> tuple[Path, bool]:
    """The PS file to use (``path``, or the bundled one when None) and whether it is the bundled
    default (InputError if absent)."""
    if path is not None:
        return Path(path), False
    if DEFAULT_PS.exists():
        return DEFAULT_PS, True
    if (_CHECKOUT / DEFAULT_PS).exists():
        return _CHECKOUT / DEFAULT_PS, True
    raise InputError("no --ps given and the bundled sample PS does not exist; make one with "
                     "`coretray synth` + `coretray track` + `coretray fit-ps`, or pass --ps",
                     file=DEFAULT_PS)
