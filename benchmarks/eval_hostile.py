"""Tracking accuracy on a synthetic run against its truth: the numbers of the README's
tracking table.

    python benchmarks/eval_hostile.py RUN_FOLDER [TRACK.h5 ...]

RUN_FOLDER holds a `coretray synth` run (truth.h5, with visible_fraction for hostile
footage); each TRACK.h5 is a `track` artifact of its video (default RUN_FOLDER/track.h5).
Printed per artifact: theta error over the found frames (rms, max, deg), the share of the
frames with >= 90 % of the ball's outline visible that were found, the frames after an
occlusion (truth < 60 % visible) until the ball is found again once >= 60 % visible, the
per-axis mean and rms of the pixel centre against the projected sphere centre over the
frames wholly visible (px), and the frames reported found with less than 60 % visible.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coretray_cli.io.artifacts import read_artifact  # noqa: E402


def evaluate(truth, track) -> dict:
    """The accuracy figures of one track artifact against the run's truth (see the module)."""
    n = min(len(truth["theta"]), len(track["theta"]))
    found = np.asarray(track["found"][:n], bool)
    err = np.degrees(np.asarray(track["theta"][:n]) - np.asarray(truth["theta"][:n]))
    vis = np.asarray(truth["visible_fraction"][:n]) if "visible_fraction" in truth else np.ones(n)
    full, whole = vis >= 0.9, vis >= 0.999
    pix = (np.asarray(track["pixel"][:n]) - np.asarray(truth["pixel"][:n]))[found & whole]
    # re-acquisition: after each stretch with < 60 % visible, frames until found again
    delays = []
    k = 0
    while k < n:
        if vis[k] < 0.6:
            while k < n and vis[k] < 0.6:
                k += 1
            d = 0
            while k + d < n and not found[k + d] and vis[k + d] >= 0.6:
                d += 1
            if k < n:
                delays.append(d)
        k += 1
    return {"frames": n, "found": float(found.mean()),
            "rms_deg": float(np.sqrt(np.mean(err[found] ** 2))), "max_deg": float(np.abs(err[found]).max()),
            "found_of_90pct_visible": float(found[full].mean()) if full.any() else float("nan"),
            "reacquired_after_frames": delays,
            "pixel_bias_px": pix.mean(axis=0).round(3).tolist(),
            "pixel_rms_px": np.sqrt((pix ** 2).mean(axis=0)).round(3).tolist(),
            "found_below_60pct_visible": int((found & (vis < 0.6)).sum()),
            "worst_below_90pct_deg": float(np.abs(err[found & ~full]).max()) if (found & ~full).any() else 0.0}


def main(argv: list[str]) -> int:
    run = Path(argv[0])
    truth = read_artifact(run / "truth.h5", "synth")
    tracks = [Path(a) for a in argv[1:]] or [run / "track.h5"]
    for path in tracks:
        art = read_artifact(path, "track")
        r = evaluate(truth, art)
        print(f"{path}: theta {r['rms_deg']:.3f} deg rms, max {r['max_deg']:.2f} deg; found {100 * r['found']:.1f} % "
              f"of {r['frames']}, {100 * r['found_of_90pct_visible']:.1f} % of those >= 90 % visible; "
              f"re-acquired after {r['reacquired_after_frames']} frames; pixel bias {r['pixel_bias_px']} px, "
              f"rms {r['pixel_rms_px']} px; found while < 60 % visible: {r['found_below_60pct_visible']}; "
              f"worst error below 90 % visible {r['worst_below_90pct_deg']:.2f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
