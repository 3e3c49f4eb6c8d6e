"""casadi functions as compiled C: code generation, the compiler and the disk cache.

casadi generates C for a set of functions; the system C compiler (``$CC``, else
gcc or cc; ``-O2 -ffp-contract=off``: no fused multiply-adds, whatever the target) builds it into a shared library, which casadi loads as an
``external``. Libraries are cached under :func:`cache_dir`, named by the hash of
their source, the casadi version, the compiler and its flags, so each is
compiled once per machine. A missing compiler, a failed build or
``CORETRAY_COMPILE=0`` makes every function here fall back to casadi's virtual
machine, which gives the same results to the integration tolerance.

The tilt table of a simulation changes with every tilt log, so it is not
compiled in: code generated with a placeholder constant of ``capacity``
numbers (:func:`table_capacity`) has that constant replaced by a pointer,
set with :meth:`Library.point_to` before each call. One library per tray design
then serves every tilt log.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import casadi as ca

from coretray_cli.cache import BoundedCache

#: Compiler flags of every library (part of its cache name). No FMA contraction: the
#: code rounds as written, like the virtual machine, whatever the target.
CFLAGS = ["-O2", "-ffp-contract=off", "-fPIC", "-shared"]
#: Smallest placeholder for a tilt table (numbers); see :func:`table_capacity`.
MIN_TABLE_CAPACITY = 4096

#: Libraries (or None for a failed build) by the caller's key of the functions in them.
_LIBRARIES = BoundedCache(64)
#: Compiled mapped functions by (id of the function, batch).
_FUNCTIONS = BoundedCache(64)
#: One :class:`Library` per loaded file, never evicted: the table pointer lives in the
#: file's code, so two objects for one file would disagree about where it points.
_LOADED: dict[str, "Library"] = {}
_LOCK = threading.RLock()
_TABLE_RE = r"static const casadi_real (casadi_c\d+)\[{n}\] =\s*\{{[^}}]*\}};"


@contextlib.contextmanager
def quiet_stderr() -> Iterator[None]:
    """Silence C-level stderr (casadi's one-off "Event support is experimental" notice)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def compile_enabled() -> bool:
    """Whether compiled right-hand sides may be used (``CORETRAY_COMPILE=0`` disables)."""
    flag = os.environ.get("CORETRAY_COMPILE", "1").strip().lower()
    return flag not in ("0", "no", "false", "off")


def cache_dir() -> Path:
    """Folder of the compiled libraries: ``$CORETRAY_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/coretray`` or ``~/.cache/coretray``."""
    env = os.environ.get("CORETRAY_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except RuntimeError:  # no home directory
            base = tempfile.gettempdir()
    return Path(base) / "coretray"


def compiler() -> Optional[str]:
    """Path of the C compiler (``$CC``, gcc or cc), or None if there is none."""
    for cc in (os.environ.get("CC"), "gcc", "cc"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


def table_capacity(size: int) -> int:
    """Parameter room for a tilt table of ``size`` numbers: the next power of two
    (at least :data:`MIN_TABLE_CAPACITY`), so tilt logs of similar length share one
    library."""
    return max(MIN_TABLE_CAPACITY, 1 << (int(size) - 1).bit_length())


class Library:
    """The compiled library at ``path`` holding the function ``name``: the casadi external
    ``fun`` and the pointer to the tilt table that its code reads (set with
    :meth:`point_to` before every call, under ``lock``)."""

    def __init__(self, path: Path, name: str):
        self.fun = ca.external(name, str(path))
        self._cdll = ctypes.CDLL(str(path))  # the same loaded object casadi uses
        self._set = self._cdll.coretray_set_table
        self._set.argtypes = [ctypes.c_void_p]
        self._set.restype = None
        self.lock = threading.RLock()
        self._current: Any = None

    def point_to(self, coef: Any) -> None:
        """Let the compiled code read ``coef`` (a float64 numpy array kept alive by the
        caller)."""
        if self._current is not coef:
            self._set(coef.ctypes.data)
            self._current = coef


def _generate(functions: list[ca.Function], name: str) -> str:
    """C source of ``functions`` in one file ``name``.c."""
    with tempfile.TemporaryDirectory(prefix="coretray-cg-") as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return (Path(tmp) / f"{name}.c").read_text()


def _table_as_pointer(source: str, capacity: int) -> Optional[str]:
    """``source`` with its placeholder constant(s) of ``capacity`` numbers made a pointer
    set by ``coretray_set_table``; None if the source has no such constant."""
    pattern = _TABLE_RE.format(n=capacity)
    names = sorted(set(re.findall(pattern, source)))
    if not names:
        return None
    source = re.sub(pattern, lambda m: f"static const casadi_real* {m.group(1)} = 0;", source)
    return source + ("\nCASADI_SYMBOL_EXPORT void coretray_set_table(const casadi_real* p) {\n"
                     + "".join(f"  {n} = p;\n" for n in names) + "}\n")


def compiled_library(make: Callable[[], list[ca.Function]], name: str, capacity: int,
                     key: Any, owner: Any) -> Optional[Library]:
    """Functions ``make()`` (the first one named ``name``) as C code, compiled on first
    use and cached on disk; None if no compiler is found or the build fails. Their
    constant of ``capacity`` numbers (the tilt-table placeholder) becomes a pointer
    set at run time. ``key`` identifies the functions in this process (a repeat
    skips code generation; ``owner``, the dynamics, is kept so ids in the key stay
    unique)."""
    hit = _LIBRARIES.get(key, owner, default=_LIBRARIES)
    if hit is not _LIBRARIES:
        return hit
    cc = compiler()
    if cc is None:
        return None
    source = _table_as_pointer(_generate(make(), name), capacity)
    if source is None:
        return None
    with _LOCK:
        path = build(source, name, cc)
        try:
            lib = _LOADED.get(str(path)) if path is not None else None
            if path is not None and lib is None:
                lib = _LOADED[str(path)] = Library(path, name)
        except (OSError, RuntimeError, AttributeError):
            lib = None
    return _LIBRARIES.put(key, lib, owner)


def build(source: str, name: str, cc: str) -> Optional[Path]:
    """The shared library ``name`` of C ``source`` in the cache, compiled by ``cc`` if
    missing (named by the hash of source, casadi version, compiler and flags); None on
    failure."""
    digest = hashlib.sha256((source + repr((ca.__version__, cc, CFLAGS))).encode()).hexdigest()
    path = cache_dir() / f"{name}_{digest[:24]}.so"
    if path.exists():
        return path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(source)
            out = Path(tmp) / path.name
            subprocess.run([cc, *CFLAGS, str(src), "-o", str(out), "-lm"], check=True,
                           capture_output=True, timeout=120)
            os.replace(out, path)  # atomic: a concurrent build never sees half a file
    except (OSError, subprocess.SubprocessError):
        return None
    return path


def compiled_function(fun: ca.Function, batch: int = 1) -> ca.Function:
    """``fun.map(batch)`` (``fun`` an SX Function) as compiled C code, cached like the
    DAE libraries: a C loop over ``batch`` columns. Falls back to the casadi
    ``fun.map(batch)`` when compilation is disabled or fails."""
    return _FUNCTIONS.get_or_make((id(fun), batch), lambda: _compile_mapped(fun, batch),
                                  owner=fun)


def _compile_mapped(fun: ca.Function, batch: int) -> ca.Function:
    mapped = fun.map(batch) if batch > 1 else fun
    name = f"{fun.name()}_x{batch}"
    ins = mapped.mx_in()
    out = ca.Function(name, ins, mapped.call(ins), mapped.name_in(),
                      mapped.name_out()) if batch > 1 else fun
    cc = compiler() if compile_enabled() else None
    if cc is None:
        return out
    source = _generate([out], name)
    with _LOCK:
        path = build(source, name, cc)
    if path is None:
        return out
    try:
        return ca.external(name, str(path))
    except RuntimeError:
        return out


__all__ = ["CFLAGS", "Library", "cache_dir", "compile_enabled", "compiled_function",
           "compiled_library", "compiler", "quiet_stderr", "table_capacity"]
