"""One family of floating-point kernels on every x86-64 machine with AVX2 and FMA.

OpenBLAS (inside numpy, scipy, casadi's Ipopt and OpenCV) and numpy choose their
kernels when they load, from the CPU they find: an AVX-512 machine gets OpenBLAS's
SkylakeX kernels and numpy's ``X86_V4`` loops, an AVX2 machine the Haswell kernels and
the ``X86_V3`` loops. Both are correct, but they round differently, by about one unit
in the last place (ulp). On its own that is harmless, yet the step-size control of an
adaptive integrator is not a smooth function of rounding: a one-ulp change of the tilt
spline (built by LAPACK's banded solver) moved the synthetic truth of the pumped
sample runs by 1.6e-7 rad, and the renderer and the mp4v encoder turned that into 27
frames that decode up to 23 DN apart.

:func:`pin_cpu_kernels` (called when :mod:`coretray_cli` is imported, so before numpy
loads in the ``coretray`` command) therefore asks both libraries for the AVX2 kernels
on any CPU that has AVX2 and FMA. Variables the user has set are left alone, and
``CORETRAY_NATIVE_KERNELS=1`` turns the pinning off. Once numpy is loaded, setting the
variables changes nothing in that process (only in the processes it starts).
"""

from __future__ import annotations

import os
from typing import MutableMapping, Optional

#: Set to 1 to let OpenBLAS and numpy pick the kernels of the CPU (may change results
#: in the last digits from one machine to the next).
OPT_OUT = "CORETRAY_NATIVE_KERNELS"
#: OpenBLAS kernel family used on every AVX2 + FMA CPU (what AVX2 machines pick).
OPENBLAS_CORE = "Haswell"
#: numpy's AVX-512 dispatch targets (numpy >= 2.0 names) that are switched off.
NUMPY_DISABLED = "X86_V4 AVX512_ICL AVX512_SPR"
#: CPU flags the Haswell kernels need.
REQUIRED_FLAGS = frozenset({"avx2", "fma"})


def cpu_flags(path: str = "/proc/cpuinfo") -> frozenset[str]:
    """The feature flags of the first CPU listed in ``path`` (empty if unreadable)."""
    try:
        with open(path, encoding="ascii", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() == "flags":
                    return frozenset(value.split())
    except OSError:
        pass
    return frozenset()


def pin_cpu_kernels(environ: Optional[MutableMapping[str, str]] = None,
                    flags: Optional[frozenset[str]] = None) -> dict[str, str]:
    """Ask OpenBLAS and numpy for their AVX2 kernels; return the variables set.

    Sets ``OPENBLAS_CORETYPE`` and ``NPY_DISABLE_CPU_FEATURES`` in ``environ`` (default
    ``os.environ``) unless either is already set, ``CORETRAY_NATIVE_KERNELS`` is 1, or
    the CPU (``flags``, default :func:`cpu_flags`) lacks AVX2 or FMA.
    """
    env = os.environ if environ is None else environ
    if env.get(OPT_OUT, "").strip().lower() in ("1", "yes", "true", "on"):
        return {}
    if "OPENBLAS_CORETYPE" in env or "NPY_DISABLE_CPU_FEATURES" in env:
        return {}
    if not REQUIRED_FLAGS <= (cpu_flags() if flags is None else flags):
        return {}
    chosen = {"OPENBLAS_CORETYPE": OPENBLAS_CORE, "NPY_DISABLE_CPU_FEATURES": NUMPY_DISABLED}
    env.update(chosen)
    return chosen


__all__ = ["pin_cpu_kernels", "cpu_flags", "OPT_OUT", "OPENBLAS_CORE", "NUMPY_DISABLED"]
