"""The contact rows shared by the decoupled and the coupled walker."""

from pathlib import Path

import casadi as ca
import numpy as np

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.contact import (GROUND_NAMES, STRIKE_NAMES, ground_bounds, ground_rows, strike_bounds,
                                       strike_rows)

PAPER = Path(__file__).resolve().parents[2] / "configs/biped/paper.yaml"


def _inside(rows, lo, hi):
    rows = np.asarray(rows, float).ravel()
    return bool(np.all(rows >= np.asarray(lo)) and np.all(rows <= np.asarray(hi)))


def test_ground_force_inside_and_outside_the_cone():
    lo, hi = ground_bounds(0.1)
    assert len(lo) == len(hi) == len(GROUND_NAMES) == 3
    mu = 0.6
    assert _inside(ground_rows([3.0, 10.0], mu), lo, hi)          # |F_T| = 0.3 F_N
    assert not _inside(ground_rows([7.0, 10.0], mu), lo, hi)      # F_T beyond mu F_N
    assert not _inside(ground_rows([-7.0, 10.0], mu), lo, hi)     # ... on either side
    assert not _inside(ground_rows([0.0, 0.05], mu), lo, hi)      # F_N below its bound


def test_strike_rows_name_each_condition():
    cfg = load_biped(PAPER)
    lo = strike_bounds(cfg.strike)
    assert lo.shape == (len(STRIKE_NAMES),)
    f = ca.Function("s", [v := ca.SX.sym("v", 2), i := ca.SX.sym("i", 2), w := ca.SX.sym("w", 2)],
                    [strike_rows(v, i, w, cfg.mu)])
    good = np.array(f([0.0, -0.5], [0.5, 2.0], [0.0, 0.4])).ravel()
    assert np.all(good >= lo)
    cases = {0: ([0.0, 0.5], [0.5, 2.0], [0.0, 0.4]),      # swing foot moving up
             1: ([0.0, -0.5], [0.0, -1.0], [0.0, 0.4]),    # the ground pulling
             2: ([0.0, -0.5], [3.0, 2.0], [0.0, 0.4]),     # outside the cone, forwards
             3: ([0.0, -0.5], [-3.0, 2.0], [0.0, 0.4]),    # ... backwards
             4: ([0.0, -0.5], [0.5, 2.0], [0.0, -0.4])}    # trailing foot pushed into the ground
    for row, args in cases.items():
        vals = np.array(f(*args)).ravel()
        assert vals[row] < lo[row], STRIKE_NAMES[row]
