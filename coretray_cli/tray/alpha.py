"""Rail contact half-angle profiles ``alpha(theta)`` (rad).

``alpha`` is the angle between the tray normal and the line from the ball
centre to either rail contact (docs/model.md, tray). Four forms, matching the tray
config's ``alpha`` key:

* :class:`ConstantAlpha`      ``value_deg``
* :class:`CosineSeriesAlpha`  ``coefficients`` ``[a0, a1, ...]`` (rad):
  ``alpha = a0 + a1 cos(theta) + a2 cos(2 theta) + ...``
* :class:`TableAlpha`         ``table`` of ``theta_deg`` / ``alpha_deg``, a C2
  cubic spline (not-a-knot ends; linear for two points)
* :class:`FormulaAlpha`       ``formula`` in ``theta`` (rad), see
  :mod:`coretray_cli.tray.formula`

Every profile evaluates with numpy (``.numpy(theta)``) and builds casadi
expressions (``.casadi(theta_sym)``) with identical values, so the dynamics can
differentiate it automatically.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, Sequence

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from coretray_cli.tray.formula import Formula


class AlphaProfile(Protocol):
    """Anything giving alpha(theta) in rad for numpy arrays and casadi symbols."""

    def numpy(self, theta: Any) -> np.ndarray: ...

    def casadi(self, theta: Any) -> Any: ...


class ConstantAlpha:
    """alpha(theta) = value (rad)."""

    def __init__(self, value: float):
        self.value = float(value)

    def numpy(self, theta: Any) -> np.ndarray:
        return np.full(np.shape(theta), self.value)

    def casadi(self, theta: Any) -> Any:
        return self.value + 0 * theta


class CosineSeriesAlpha:
    """alpha(theta) = sum_k a_k cos(k theta) (rad), ``coefficients`` a_k (rad)."""

    def __init__(self, coefficients: Sequence[float]):
        self.coefficients = [float(a) for a in coefficients]
        if not self.coefficients:
            raise ValueError("coefficients must not be empty")

    def numpy(self, theta: Any) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        return sum(a * np.cos(k * theta) for k, a in enumerate(self.coefficients)) + 0 * theta

    def casadi(self, theta: Any) -> Any:
        out = 0 * theta
        for k, a in enumerate(self.coefficients):
            out = out + a * ca.cos(k * theta)
        return out


class TableAlpha:
    """alpha interpolated from a table by a C2 cubic spline (rad in, rad out).

    Outside the table the end polynomials are continued; the config requires
    the table to cover the tray's theta limits.
    """

    def __init__(self, theta: Sequence[float], alpha: Sequence[float]):
        theta = np.asarray(theta, dtype=float)
        alpha = np.asarray(alpha, dtype=float)
        if theta.ndim != 1 or theta.shape != alpha.shape or theta.size < 2:
            raise ValueError("table needs at least two (theta, alpha) pairs of equal length")
        if np.any(np.diff(theta) <= 0):
            raise ValueError("table theta must be strictly increasing")
        self.theta, self.alpha = theta, alpha
        self._spline = CubicSpline(theta, alpha, bc_type="not-a-knot", extrapolate=True)

    def numpy(self, theta: Any) -> np.ndarray:
        return np.asarray(self._spline(np.asarray(theta, dtype=float)), dtype=float)

    def casadi(self, theta: Any) -> Any:
        knots, coef = self._spline.x, self._spline.c  # coef[:, i]: cubic on [x_i, x_i+1]

        def piece(i: int) -> Any:
            d = theta - knots[i]
            return ((coef[0, i] * d + coef[1, i]) * d + coef[2, i]) * d + coef[3, i]

        n = coef.shape[1]
        expr = piece(n - 1)
        for i in range(n - 2, -1, -1):
            expr = ca.if_else(theta < knots[i + 1], piece(i), expr)
        return expr


class FormulaAlpha:
    """alpha(theta) from the whitelisted formula ``text`` (theta and result in rad)."""

    def __init__(self, text: str):
        self.formula = Formula(text)

    def numpy(self, theta: Any) -> np.ndarray:
        return self.formula.numpy(theta)

    def casadi(self, theta: Any) -> Any:
        return self.formula.casadi(theta)


def alpha_profile(spec: Any) -> AlphaProfile:
    """Build the profile from ``spec``, a tray config's ``alpha`` section (an ``AlphaConfig``)."""
    if spec.value_deg is not None:
        return ConstantAlpha(math.radians(spec.value_deg))
    if spec.coefficients is not None:
        return CosineSeriesAlpha(spec.coefficients)
    if spec.table is not None:
        return TableAlpha(np.radians(spec.table.theta_deg), np.radians(spec.table.alpha_deg))
    if spec.formula is not None:
        return FormulaAlpha(spec.formula)
    raise ValueError("alpha needs one of value_deg, coefficients, table, formula")
