"""Comparing what coretray wrote: artifacts, videos and text, provenance set aside.

Two runs from the same inputs write the same artifacts apart from their wall-clock
times (:data:`WALL_CLOCK`): the ``created`` stamp and, in ``solve-gait``, how long the
solver took. An artifact's ``inputs`` lists the SHA-256 of each input file; for an input
that is itself an artifact that hash covers its ``created`` stamp, so it is not compared
(the path still is). Outputs written to another folder, by another command line or with
other library versions also differ in :data:`PLACE` (``command``, ``inputs``,
``software``), which :func:`compare_artifacts` then leaves out with ``place=False``.

Numbers agree when ``|new - ref| <= atol + rtol max|ref|``, the maximum taken over the
dataset (a normwise bound: rounding moves a least-squares fit's small coefficients by
as much as its large ones), with NaN where the reference has NaN; integers, booleans,
strings, shapes and dtypes must be equal. Videos are compared
as decoded frames (BGR, 8 bit): equal when no pixel differs by more than ``max_dn``.

``python -m coretray_cli.io.compare REF NEW`` compares two folders of sample runs
(``make check-sample-data``).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Optional, Sequence

import h5py
import numpy as np

from coretray_cli.errors import InputError

#: Names (attributes or datasets, at any depth; ``attr/key`` for a key of a JSON attribute)
#: whose values are wall-clock times and differ between two runs of the same inputs.
WALL_CLOCK = ("created", "build_time_s", "solve_time_s", "elastic_solve_time_s",
              "second_pass/time_s", "elastic/time_s")
#: Provenance that says where, by which command line and with which library versions an
#: artifact was made.
PLACE = ("command", "inputs", "software")
#: Tolerance of ``make check-sample-data``: |new - ref| <= ATOL + RTOL max|ref|.
SAMPLE_RTOL = SAMPLE_ATOL = 1e-12


@dataclass
class Tolerance:
    """Numbers agree when ``|new - ref| <= atol + rtol max|ref|``, the maximum over the
    dataset (0, 0: bit for bit)."""

    rtol: float = 0.0
    atol: float = 0.0

    def describe(self) -> str:
        if self.rtol == 0 and self.atol == 0:
            return "bit for bit"
        return f"|new - ref| <= {self.atol:g} + {self.rtol:g} max|ref| (per dataset)"


def _items(h5: h5py.File) -> Iterator[tuple[str, Any]]:
    yield "/", h5
    out: list[tuple[str, Any]] = []
    h5.visititems(lambda name, obj: out.append((name, obj)))
    yield from out


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.generic):
        return value.item()
    return value


def _json(value: Any) -> Any:
    if isinstance(value, str) and value[:1] in ("{", "["):
        try:
            return json.loads(value)
        except ValueError:
            return value
    return value


def _numbers_differ(ref: np.ndarray, new: np.ndarray, tol: Tolerance) -> Optional[str]:
    """None if equal (within tol for floats), else a short reason."""
    if ref.shape != new.shape:
        return f"shape {new.shape} != {ref.shape}"
    if ref.dtype.kind != new.dtype.kind or (ref.dtype.kind != "f" and ref.dtype != new.dtype):
        return f"dtype {new.dtype} != {ref.dtype}"
    if ref.dtype.kind in "fc":
        a, b = np.asarray(new), np.asarray(ref)
        nan_a, nan_b = np.isnan(a), np.isnan(b)
        if np.any(nan_a != nan_b):
            return f"NaN at {int(np.count_nonzero(nan_a != nan_b))} other places"
        ok = ~nan_b
        err = np.abs(a[ok] - b[ok])
        scale = float(np.max(np.abs(b[ok]))) if err.size else 0.0
        bad = err > tol.atol + tol.rtol * scale
        if np.any(bad):
            return (f"{int(np.count_nonzero(bad))} of {b.size} values differ, "
                    f"max |new - ref| = {float(np.max(err)):.3g}")
        return None
    if ref.dtype.kind in "OSU":
        same = np.array_equal(np.asarray(ref, dtype=object).astype(str),
                              np.asarray(new, dtype=object).astype(str))
        return None if same else "text differs"
    return None if np.array_equal(ref, new) else \
        f"{int(np.count_nonzero(ref != new))} of {ref.size} values differ"


def _value_differs(ref: Any, new: Any, tol: Tolerance, skip: set[str], where: str) -> Optional[str]:
    """Compare attribute values (scalars, arrays, parsed JSON), skipping keys in ``skip``."""
    if isinstance(ref, dict) and isinstance(new, dict):
        for key in sorted(set(ref) | set(new)):
            if f"{where}/{key}" in skip:
                continue
            if key not in ref or key not in new:
                return f"key {key!r} only in {'new' if key in new else 'ref'}"
            why = _value_differs(ref[key], new[key], tol, skip, f"{where}/{key}")
            if why:
                return f"{key}: {why}"
        return None
    if isinstance(ref, list) and isinstance(new, list):
        if len(ref) != len(new):
            return f"{len(new)} entries != {len(ref)}"
        for i, (r, n) in enumerate(zip(ref, new)):
            why = _value_differs(r, n, tol, skip, where)
            if why:
                return f"[{i}]: {why}"
        return None
    if isinstance(ref, str) or isinstance(new, str):
        return None if ref == new else f"{new!r} != {ref!r}"
    if ref is None or new is None:
        return None if ref is new else f"{new!r} != {ref!r}"
    return _numbers_differ(np.asarray(ref), np.asarray(new), tol)


def comparable_inputs(inputs: str) -> list[dict]:
    """An ``inputs`` attribute (JSON) without the SHA-256 of inputs that are artifacts
    (``.h5``: their hash covers their ``created`` stamp)."""
    out = []
    for entry in json.loads(inputs):
        if str(entry.get("path", "")).endswith(".h5"):
            entry = {k: v for k, v in entry.items() if k != "sha256"}
        out.append(entry)
    return out


def _inputs_differ(ref: str, new: str, place: bool) -> Optional[str]:
    """``inputs`` attribute: paths (if ``place``) and the SHA-256 of inputs that are not
    artifacts (an artifact's hash covers its ``created`` stamp)."""
    try:
        a, b = comparable_inputs(ref), comparable_inputs(new)
    except (ValueError, AttributeError):
        return None if ref == new else "inputs differ"
    if len(a) != len(b):
        return f"{len(b)} inputs != {len(a)}"
    for x, y in zip(a, b):
        if place and x.get("path") != y.get("path"):
            return f"input {y.get('path')} != {x.get('path')}"
        if x.get("sha256") != y.get("sha256"):
            return f"input {x.get('path')}: other content (SHA-256)"
    return None


def compare_artifacts(ref: str | Path, new: str | Path, tol: Tolerance = Tolerance(), *,
                      place: bool = True, ignore: Sequence[str] = WALL_CLOCK) -> list[str]:
    """Differences between two HDF5 artifacts ``ref`` and ``new`` (empty: the same), one
    line each; numbers agree within ``tol`` (:class:`Tolerance`).

    Every group, dataset and attribute is compared except the names in ``ignore``
    (default :data:`WALL_CLOCK`); ``place=False`` also skips :data:`PLACE` (the
    ``inputs`` hashes of non-artifact inputs are compared either way).
    """
    skip = set(ignore)
    names = {n for n in skip if "/" not in n}  # "attr/key" entries are keys of JSON attributes
    if not place:
        names |= {"command", "software"}
    out: list[str] = []
    try:
        with h5py.File(ref, "r") as fa, h5py.File(new, "r") as fb:
            items_a, items_b = dict(_items(fa)), dict(_items(fb))
            for name in sorted(set(items_a) | set(items_b)):
                if name.split("/")[-1] in names and name != "/":
                    continue
                if name not in items_a or name not in items_b:
                    out.append(f"{name}: only in {'new' if name in items_b else 'reference'}")
                    continue
                oa, ob = items_a[name], items_b[name]
                if isinstance(oa, h5py.Dataset) != isinstance(ob, h5py.Dataset):
                    out.append(f"{name}: a dataset in one file, a group in the other")
                    continue
                if isinstance(oa, h5py.Dataset):
                    why = _numbers_differ(np.asarray(oa[()]), np.asarray(ob[()]), tol)
                    if why:
                        out.append(f"{name}: {why}")
                for key in sorted(set(oa.attrs) | set(ob.attrs)):
                    if key in names:
                        continue
                    label = f"{name if name != '/' else ''}@{key}"
                    if key not in oa.attrs or key not in ob.attrs:
                        out.append(f"{label}: only in {'new' if key in ob.attrs else 'reference'}")
                        continue
                    va, vb = _plain(oa.attrs[key]), _plain(ob.attrs[key])
                    if key == "inputs" and name == "/":
                        why = _inputs_differ(va, vb, place)
                    else:
                        why = _value_differs(_json(va), _json(vb), tol, skip, key)
                    if why:
                        out.append(f"{label}: {why}")
    except OSError as exc:
        raise InputError(f"not a readable HDF5 file: {exc}", file=new) from None
    return out


def decoded_frames(path: str | Path) -> Iterator[np.ndarray]:
    """The frames of the video at ``path`` as OpenCV decodes them (BGR uint8)."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError("cannot open the video", file=path)
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                return
            yield frame
    finally:
        cap.release()


def compare_videos(ref: str | Path, new: str | Path, max_dn: int = 0) -> list[str]:
    """Differences between the decoded frames of the videos ``ref`` and ``new`` (empty: none
    beyond ``max_dn``)."""
    n = n_bad = worst = 0
    first: Optional[int] = None
    frames_b = decoded_frames(new)
    for k, a in enumerate(decoded_frames(ref)):
        b = next(frames_b, None)
        if b is None:
            return [f"{k} frames, the reference has more"]
        if a.shape != b.shape:
            return [f"frame {k}: shape {b.shape} != {a.shape}"]
        d = int(np.max(np.abs(a.astype(np.int16) - b.astype(np.int16))))
        if d > max_dn:
            n_bad += 1
            first = k if first is None else first
        worst = max(worst, d)
        n += 1
    if next(frames_b, None) is not None:
        return [f"more frames than the reference's {n}"]
    if n_bad:
        return [f"{n_bad} of {n} decoded frames differ by more than {max_dn} DN "
                f"(up to {worst} DN, first at frame {first})"]
    return []


def compare_text(ref: str | Path, new: str | Path) -> list[str]:
    """Differences between the text files ``ref`` and ``new`` (the first differing line)."""
    a = Path(ref).read_text(encoding="utf-8").splitlines()
    b = Path(new).read_text(encoding="utf-8").splitlines()
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return [f"line {i + 1}: {y!r} != {x!r}"]
    if len(a) != len(b):
        return [f"{len(b)} lines != {len(a)}"]
    return []


@dataclass
class FileResult:
    """One compared file: its path relative to the folders and what differs."""

    name: str
    kind: str
    differences: list[str] = field(default_factory=list)


def compare_runs(ref: str | Path, new: str | Path, tol: Tolerance = Tolerance(SAMPLE_RTOL, SAMPLE_ATOL),
                 max_dn: int = 0) -> list[FileResult]:
    """Compare every file a sample-run generator wrote into ``new`` (``out/`` folders
    aside: intermediate results) with the same file under ``ref``, and report the files
    of ``ref``'s run folders it did not write. Artifacts agree within ``tol``, videos
    within ``max_dn`` (8-bit levels)."""
    ref, new = Path(ref), Path(new)
    results: list[FileResult] = []
    written = sorted(p.relative_to(new) for p in new.rglob("*")
                     if p.is_file() and "out" not in p.relative_to(new).parts[:-1])
    runs = {p.parts[0] for p in written if len(p.parts) > 1}
    for rel in written:
        a, b = ref / rel, new / rel
        suffix = rel.suffix.lower()
        kind = {".h5": "artifact", ".mp4": "video"}.get(suffix, "text")
        res = FileResult(str(rel), kind)
        if not a.is_file():
            res.differences.append("not in the reference")
        elif kind == "artifact":
            res.differences = compare_artifacts(a, b, tol, place=False)
        elif kind == "video":
            res.differences = compare_videos(a, b, max_dn)
        else:
            res.differences = compare_text(a, b)
        results.append(res)
    for run in sorted(runs):
        for p in sorted((ref / run).glob("*")):
            if p.is_file() and Path(run, p.name) not in written:
                results.append(FileResult(str(Path(run, p.name)), "missing", ["not regenerated"]))
    return results


def software_notes(ref: Path, new: Path, results: list[FileResult]) -> list[str]:
    """Library versions and CPU kernels that differ between the reference artifacts under
    ``ref`` and their regeneration under ``new`` over the compared ``results`` (one line
    per difference, with the number of files)."""
    seen: dict[tuple[str, str, str], int] = {}
    for r in results:
        if r.kind != "artifact" or not (ref / r.name).is_file():
            continue
        try:
            with h5py.File(ref / r.name, "r") as fa, h5py.File(new / r.name, "r") as fb:
                sa = json.loads(_plain(fa.attrs.get("software", "{}")))
                sb = json.loads(_plain(fb.attrs.get("software", "{}")))
        except (OSError, ValueError):
            continue
        for key in sorted(set(sa) & set(sb)):
            if sa[key] != sb[key]:
                k = (key, json.dumps(sb[key]), json.dumps(sa[key]))
                seen[k] = seen.get(k, 0) + 1
    return [f"{key}: {here} here, {there} in the reference ({n} artifacts)"
            for (key, here, there), n in seen.items()]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m coretray_cli.io.compare REF NEW`` (``argv`` default: sys.argv[1:]): exit 0
    if every file agrees, 1 if not, 2 on bad input."""
    parser = argparse.ArgumentParser(
        prog="python -m coretray_cli.io.compare",
        description="Compare regenerated sample runs (NEW) with the reference (REF): artifacts' "
                    "datasets and attributes (wall-clock times, command, input paths and library "
                    "versions aside), decoded video frames, and text files (hall log, run.yaml, "
                    "configs).")
    parser.add_argument("ref", type=Path, help="reference folder (e.g. sample_runs)")
    parser.add_argument("new", type=Path, help="regenerated folder")
    parser.add_argument("--rtol", type=float, default=SAMPLE_RTOL, help="relative tolerance of numbers")
    parser.add_argument("--atol", type=float, default=SAMPLE_ATOL,
                        help="absolute tolerance of numbers (their SI units)")
    parser.add_argument("--max-dn", type=int, default=0,
                        help="largest accepted difference of a decoded pixel (DN, 8 bit)")
    args = parser.parse_args(argv)
    for folder in (args.ref, args.new):
        if not folder.is_dir():
            print(f"compare: error: {folder}: not a folder", file=sys.stderr)
            return 2
    tol = Tolerance(args.rtol, args.atol)
    try:
        results = compare_runs(args.ref, args.new, tol, args.max_dn)
    except InputError as exc:
        print(f"compare: error: {exc}", file=sys.stderr)
        return 2
    print(f"numbers: {tol.describe()}; decoded frames: within {args.max_dn} DN; text: equal")
    for r in results:
        status = "ok  " if not r.differences else "DIFF"
        print(f"{status} {r.name}")
        for d in r.differences[:8]:
            print(f"       {d}")
        if len(r.differences) > 8:
            print(f"       ... {len(r.differences) - 8} more")
    for note in software_notes(args.ref, args.new, results):
        print(f"note: {note}")
    bad = sum(bool(r.differences) for r in results)
    print(f"{len(results)} files compared, {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
