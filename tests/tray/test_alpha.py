"""alpha(theta) profiles: numpy and casadi agree, tables interpolate smoothly."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from coretray_cli.tray.alpha import (ConstantAlpha, CosineSeriesAlpha, FormulaAlpha, TableAlpha)

THETA = np.linspace(-1.5, 1.5, 301)
TABLE_T = np.radians([-80, -40, -10, 20, 50, 80])
TABLE_A = np.radians([20, 28, 33, 31, 26, 18])


def _casadi_values(profile, theta):
    th = ca.SX.sym("th")
    expr = profile.casadi(th)
    f = ca.Function("f", [th], [expr, ca.jacobian(expr, th), ca.hessian(expr, th)[0]])
    out = [np.asarray(v).ravel() for v in f.map(theta.size)(theta[None, :])]
    return out


@pytest.mark.parametrize("profile", [
    ConstantAlpha(math.radians(30)),
    CosineSeriesAlpha([0.2, 0.5, -0.1]),
    TableAlpha(TABLE_T, TABLE_A),
    FormulaAlpha("0.5 + 0.1*cos(theta)"),
])
def test_casadi_equals_numpy(profile):
    val, _, _ = _casadi_values(profile, THETA)
    np.testing.assert_allclose(val, profile.numpy(THETA), rtol=0, atol=1e-14)


def test_cosine_series_definition():
    prof = CosineSeriesAlpha([0.2, 0.5, -0.1])
    np.testing.assert_allclose(prof.numpy(THETA),
                               0.2 + 0.5 * np.cos(THETA) - 0.1 * np.cos(2 * THETA), atol=1e-15)


def test_table_passes_through_nodes_and_is_c2():
    prof = TableAlpha(TABLE_T, TABLE_A)
    np.testing.assert_allclose(prof.numpy(TABLE_T), TABLE_A, atol=1e-15)
    # first and second derivatives by AD are continuous across the interior nodes
    eps = 1e-9
    for node in TABLE_T[1:-1]:
        _, d1, d2 = _casadi_values(prof, np.array([node - eps, node + eps]))
        assert abs(d1[0] - d1[1]) < 1e-7
        assert abs(d2[0] - d2[1]) < 1e-6
    # and equal to scipy's not-a-knot cubic spline derivatives
    ref = CubicSpline(TABLE_T, TABLE_A, bc_type="not-a-knot")
    _, d1, d2 = _casadi_values(prof, THETA)
    np.testing.assert_allclose(d1, ref(THETA, 1), atol=1e-12)
    np.testing.assert_allclose(d2, ref(THETA, 2), atol=1e-10)


def test_two_point_table_is_linear():
    prof = TableAlpha([-1.0, 1.0], [0.2, 0.6])
    np.testing.assert_allclose(prof.numpy([-1.0, 0.0, 0.5]), [0.2, 0.4, 0.5], atol=1e-15)
