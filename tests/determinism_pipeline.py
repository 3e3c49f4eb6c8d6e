"""Every stage of coretray, small, on the bundled sample runs: run it in a folder.

``python tests/determinism_pipeline.py FOLDER`` runs the same commands as
:func:`run_pipeline` in a fresh process (tests/test_determinism.py compares the two).
Outputs are written with paths relative to the folder, inputs come from the repository,
so both runs record the same command lines and input paths.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SR = REPO / "sample_runs"
CFG = REPO / "configs"

#: (stage, arguments) in order; each writes what the next ones read.
STAGES = [
    ("synth", ["synth", "--tray", f"{CFG}/trays/hardware.yaml", "--camera",
               f"{CFG}/camera/kinect_v1.yaml", "--tilt", f"{CFG}/tilt/end_to_end.yaml",
               "-o", "synth", "--duration", "1"]),
    ("track", ["track", f"{SR}/end_to_end/video.mp4", "-o", "track_e2e.h5"]),
    ("track", ["track", f"{SR}/release/video.mp4", "-o", "track_release.h5"]),
    ("fit-damping", ["fit-damping", "track_release.h5", "--tray", f"{SR}/release/tray.yaml",
                     "-o", "damping.h5"]),
    ("simulate-tray", ["simulate-tray", "--tray", f"{SR}/reversing/tray.yaml", "--tilt",
                       f"{SR}/reversing/hall.csv", "--initial", "track_e2e.h5", "--damping",
                       "damping.h5", "-o", "sim.h5"]),
    ("fit-ps", ["fit-ps", "track_e2e.h5", "-o", "ps.h5"]),
    ("solve-gait", ["solve-gait", "--tl", "0.3", "--ps", "ps.h5", "--intervals", "16",
                    "--defect-tol", "0", "-o", "gait.h5"]),
    ("export", ["export", "sim.h5", "-o", "sim_csv"]),
    ("export", ["export", "gait.h5", "-o", "gait.mat", "--format", "mat"]),
]
#: Artifacts the stages write (relative to the folder), by stage.
ARTIFACTS = {"synth": ["synth/truth.h5"], "track": ["track_e2e.h5", "track_release.h5"],
             "fit-damping": ["damping.h5"], "simulate-tray": ["sim.h5"], "fit-ps": ["ps.h5"],
             "solve-gait": ["gait.h5"]}


def run_pipeline(folder: str | Path) -> None:
    """Run :data:`STAGES` in ``folder`` in this process (``sys.argv`` as the shell would set it)."""
    from coretray_cli.cli import app

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cwd, argv = os.getcwd(), sys.argv
    os.chdir(folder)
    try:
        for _, args in STAGES:
            sys.argv = ["coretray", *args]
            try:
                app(args=args, prog_name="coretray", standalone_mode=False)
            except SystemExit as exc:
                if exc.code:
                    raise RuntimeError(f"coretray {' '.join(args)} exited {exc.code}") from None
    finally:
        os.chdir(cwd)
        sys.argv = argv


if __name__ == "__main__":
    run_pipeline(sys.argv[1])
