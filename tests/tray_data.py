"""The tray the tests build configs from: the hardware tray of configs/trays/hardware.yaml
(1.1 kg candlepin ball, R = 0.20 m, h = 0.05 m, alpha = 30 deg) as a plain mapping.

Importable from every test module: pytest puts ``tests/`` on ``sys.path`` for the
root ``conftest.py``.
"""

from __future__ import annotations

import copy

_TRAY = {
    "name": "t",
    "ball": {"mass": 1.1, "radius": 0.05715, "radius_of_gyration": None},
    "tray": {"R": 0.2, "h": 0.05, "theta_limits_deg": [-80, 80], "restitution": 0.3,
             "alpha": {"value_deg": 30}},
    "damping": {"c": 0.01},
    "gravity": 9.81,
    "hall": {"counts_per_motor_rev": 24, "gear_ratio": 264},
}


def base_tray(**top_level) -> dict:
    """A fresh deep copy of the test tray's config mapping, top-level keys overridden."""
    data = copy.deepcopy(_TRAY)
    data.update(top_level)
    return data
