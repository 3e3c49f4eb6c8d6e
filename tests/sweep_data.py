"""Sweep YAMLs for the tests, written with absolute paths to the repository's configs.

Importable from every test module, like ``tray_data``.
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]

#: Pumping at 2.12 times each tray's small-oscillation frequency (7 deg): on the hardware
#: tray this is configs/tilt/end_to_end.yaml's 0.87 Hz, which drives the ball end to end.
PUMP = {"ratio": 2.12, "amplitude_deg": 7, "offset_deg": -12, "phase_deg": -90}
#: A weaker, detuned pump whose ball never completes a round trip (no PS).
WEAK = {"ratio": 2.2, "amplitude_deg": 5, "offset_deg": -12, "phase_deg": -90}

#: A small sweep: 2 radii x (a pump that travels end to end, one that does not) x 2 TL,
#: on a coarse mesh without the single-swing constraint or elastic answers, so that a run
#: takes seconds.
SMALL = {
    "name": "small",
    "tray": str(REPO / "configs/trays/hardware.yaml"),
    "biped": str(REPO / "configs/biped/paper.yaml"),
    "axes": {"tray.R": [0.18, 0.2]},
    "tilt": [{"name": "pump", "pump": PUMP}, {"name": "weak", "pump": WEAK}],
    "simulate": {"duration": 10, "theta0_deg": -72, "rate": 50},
    "tl": [0.25, 0.3],
    "gait": {"intervals": 16, "defect_tol": 0, "second_pass": False, "multi_swing": True,
             "elastic": False},
}


def small_spec(**changes) -> dict:
    """A deep copy of :data:`SMALL` with top-level keys replaced."""
    data = copy.deepcopy(SMALL)
    data.update(changes)
    return data


def write_spec(folder: Path, data: dict, name: str = "sweep.yaml") -> Path:
    """Write a sweep YAML into ``folder`` and return its path."""
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path

