"""The whitelisting alpha formula parser: right values, identical casadi/numpy, no escapes."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from coretray_cli.tray.formula import Formula, FormulaError

THETA = np.linspace(-1.4, 1.4, 57)


@pytest.mark.parametrize("text, expected", [
    ("0.5", lambda th: 0.5 + 0 * th),
    ("0.5 + 0.1*cos(theta)", lambda th: 0.5 + 0.1 * np.cos(th)),
    ("-theta**2/4 + pi/6", lambda th: -th ** 2 / 4 + math.pi / 6),
    ("abs(sin(theta))*exp(-theta) + sqrt(2) - tan(theta/3)",
     lambda th: np.abs(np.sin(th)) * np.exp(-th) + math.sqrt(2) - np.tan(th / 3)),
    ("2**-1 * +theta", lambda th: 0.5 * th),
    ("1/2/2", lambda th: 0.25 + 0 * th),
])
def test_values_match_numpy(text, expected):
    f = Formula(text)
    np.testing.assert_allclose(f.numpy(THETA), expected(THETA), rtol=1e-15, atol=1e-15)
    assert f.numpy(THETA).shape == THETA.shape


def test_casadi_expression_equals_numpy_and_differentiates():
    f = Formula("0.5 + 0.1*cos(theta) - abs(theta)**3/7")
    th = ca.SX.sym("th")
    expr = f.casadi(th)
    g = ca.Function("g", [th], [expr, ca.jacobian(expr, th)])
    for x in (-0.9, -0.2, 0.3, 1.1):
        val, der = (float(v) for v in g(x))
        assert val == pytest.approx(float(f.numpy(x)), abs=1e-15)
        assert der == pytest.approx(-0.1 * math.sin(x) - 3 * abs(x) * x / 7, abs=1e-14)


@pytest.mark.parametrize("text", [
    "__import__('os').system('echo hi')",
    "theta.real",
    "open('x')",
    "phi + 1",
    "x",
    "[1, 2][0]",
    "(lambda: 1)()",
    "theta if theta > 0 else 0",
    "theta > 0",
    "sin(theta, 1)",
    "sin(x=theta)",
    "sin()",
    "'text'",
    "True",
    "1j",
    "theta % 2",
    "theta // 2",
    "~1",
    "not theta",
    "theta @ theta",
    "math.sin(theta)",
    "np.sin(theta)",
    "getattr(theta, 'x')",
    "",
    "   ",
    "1 +",
    "theta; 1",
    "a = 1",
])
def test_anything_outside_the_whitelist_is_refused(text):
    with pytest.raises(FormulaError):
        Formula(text)


def test_overlong_and_deep_formulas_are_refused():
    with pytest.raises(FormulaError, match="longer"):
        Formula("+".join(["1"] * 400))
    with pytest.raises(FormulaError, match="deeper"):
        Formula("-" * 60 + "1")


def test_huge_powers_do_not_hang_and_give_inf():
    assert math.isinf(float(Formula("9**9**9").numpy(0.0)))
