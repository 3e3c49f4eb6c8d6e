"""The pelvis path PS: a ``fit-ps`` artifact as ``d_t_des(s) = mount_offset + PS(s)``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import read_artifact

#: The PS of the bundled sample run, used when no ``--ps`` is given (relative to the
#: working directory, else to the coretray checkout).
DEFAULT_PS = Path("sample_runs/end_to_end/ps.h5")
_CHECKOUT = Path(__file__).resolve().parents[2]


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
