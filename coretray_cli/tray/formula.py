"""A whitelisting parser for rail-angle formulas ``alpha(theta)``.

A tray config may give the contact half-angle as a formula string in ``theta``
(rad), e.g. ``"0.5 + 0.1*cos(theta)"`` (result in rad). The string is parsed
with :mod:`ast` and only this grammar is accepted:

* numbers (int or float literals), the name ``theta`` and the constant ``pi``;
* the binary operators ``+ - * / **`` and unary ``-`` / ``+``;
* calls of ``sin cos tan exp sqrt abs`` with exactly one positional argument.

Anything else (attributes, other names, subscripts, comparisons, keywords,
lambdas, ...) is refused with :class:`FormulaError`. Nothing is ever passed to
``eval``: the tree is compiled into nested closures that evaluate with either
numpy (arrays) or casadi (SX/MX symbols), so the same formula drives the
numeric geometry and the automatic differentiation of the dynamics.
"""

from __future__ import annotations

import ast
import math
import operator
from types import SimpleNamespace
from typing import Any, Callable

import casadi as ca
import numpy as np

#: Longest formula accepted (characters); keeps parsing trivially cheap.
MAX_LENGTH = 500
#: Deepest expression tree accepted.
MAX_DEPTH = 50

FUNCTIONS = ("sin", "cos", "tan", "exp", "sqrt", "abs")

#: The math backends a compiled formula can evaluate with.
#: ``const`` wraps literals (numpy floats overflow to inf instead of raising).
NUMPY = SimpleNamespace(sin=np.sin, cos=np.cos, tan=np.tan, exp=np.exp, sqrt=np.sqrt,
                        abs=np.abs, const=np.float64)
CASADI = SimpleNamespace(sin=ca.sin, cos=ca.cos, tan=ca.tan, exp=ca.exp, sqrt=ca.sqrt,
                         abs=ca.fabs, const=float)

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}

Node = Callable[[Any, SimpleNamespace], Any]


class FormulaError(ValueError):
    """The formula is not in the accepted grammar (message says where)."""


def _compile(node: ast.AST, depth: int) -> Node:
    if depth > MAX_DEPTH:
        raise FormulaError(f"formula nests deeper than {MAX_DEPTH} levels")
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise FormulaError(f"only numbers are allowed as constants, not {value!r}")
        const = float(value)
        return lambda theta, xp: xp.const(const)
    if isinstance(node, ast.Name):
        if node.id == "theta":
            return lambda theta, xp: theta
        if node.id == "pi":
            return lambda theta, xp: xp.const(math.pi)
        raise FormulaError(f"unknown name {node.id!r} (use theta, pi and "
                           f"{', '.join(FUNCTIONS)})")
    if isinstance(node, ast.BinOp):
        op = _BINARY.get(type(node.op))
        if op is None:
            raise FormulaError(f"operator {type(node.op).__name__} is not allowed "
                               "(use + - * / **)")
        left, right = _compile(node.left, depth + 1), _compile(node.right, depth + 1)
        return lambda theta, xp: op(left(theta, xp), right(theta, xp))
    if isinstance(node, ast.UnaryOp):
        op = _UNARY.get(type(node.op))
        if op is None:
            raise FormulaError(f"operator {type(node.op).__name__} is not allowed")
        operand = _compile(node.operand, depth + 1)
        return lambda theta, xp: op(operand(theta, xp))
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            raise FormulaError(f"function {name!r} is not allowed (use {', '.join(FUNCTIONS)})")
        if node.keywords or len(node.args) != 1:
            raise FormulaError(f"{node.func.id}() takes exactly one argument")
        fname = node.func.id
        arg = _compile(node.args[0], depth + 1)
        return lambda theta, xp: getattr(xp, fname)(arg(theta, xp))
    raise FormulaError(f"{type(node).__name__} is not allowed in a formula")


class Formula:
    """A parsed formula ``f(theta)``; call with numpy arrays or casadi symbols.

    Parameters
    ----------
    text : the formula, e.g. ``"0.5 + 0.1*cos(theta)"``; ``theta`` in rad.

    Raises
    ------
    FormulaError : the text is empty, too long, not valid syntax or uses
        anything outside the whitelist.
    """

    def __init__(self, text: str):
        if not isinstance(text, str) or not text.strip():
            raise FormulaError("formula is empty")
        if len(text) > MAX_LENGTH:
            raise FormulaError(f"formula is longer than {MAX_LENGTH} characters")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise FormulaError(f"invalid formula syntax at column {exc.offset}: {exc.msg}") from None
        self.text = text
        self._root = _compile(tree.body, 0)

    def numpy(self, theta: Any) -> np.ndarray:
        """Evaluate on an array of theta (rad); the result broadcasts to theta's shape."""
        theta = np.asarray(theta, dtype=float)
        with np.errstate(all="ignore"):
            out = self._root(theta, NUMPY)
        return np.broadcast_to(np.asarray(out, dtype=float), theta.shape).copy()

    def casadi(self, theta: Any) -> Any:
        """Build the expression on the casadi symbol ``theta`` (SX or MX)."""
        out = self._root(theta, CASADI)
        return out if isinstance(out, (ca.SX, ca.MX)) else out + 0 * theta

    def __call__(self, theta: Any) -> Any:
        if isinstance(theta, (ca.SX, ca.MX)):
            return self.casadi(theta)
        return self.numpy(theta)

    def __repr__(self) -> str:
        return f"Formula({self.text!r})"

