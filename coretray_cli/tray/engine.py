"""What every integration engine of the ball-tray simulation shares.

An engine integrates theta(t) of one simulation between the tray's end stops
(:mod:`coretray_cli.tray.endstop`) and returns an :class:`EngineResult`.
Engines are classes behind the ``METHODS`` table of
:mod:`coretray_cli.tray.simulate`, one module per kind:

* :mod:`coretray_cli.tray.onestep`: casadi's one-step methods ``erk`` and
  ``rosenbrock`` with the events located inside the integrator;
* :mod:`coretray_cli.tray.cvodes`: SUNDIALS CVODES (``bdf``, ``adams``) with the
  events located between integrator calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, TypeVar

import numpy as np

from coretray_cli.cache import BoundedCache
from coretray_cli.tray.endstop import EndStops, TrayEvent

T = TypeVar("T")

#: Output times count as uniformly spaced where consecutive spacings agree to this (1).
UNIFORM_RTOL = 1e-9
#: Integrator sets kept per tilt spline (methods, tolerances, tray designs).
INTEGRATORS_PER_TILT = 8


@dataclass
class EngineResult:
    """theta (rad), thetadot (rad/s) and the resting mask at the output times, the events,
    the integrator calls made, the events that could not be resolved and whether the
    right-hand side ran as compiled code."""

    theta: np.ndarray
    theta_dot: np.ndarray
    resting: np.ndarray
    events: list[TrayEvent] = field(default_factory=list)
    n_calls: int = 0
    events_unresolved: int = 0
    compiled: bool = False


@dataclass(frozen=True)
class Settings:
    """An engine's settings: tolerances ``rtol`` (1) and ``atol`` (rad, rad/s), the
    event-time tolerance ``event_tol`` (s), ``max_events`` (1) and the longest span
    integrated per call by the engines that integrate in chunks, ``chunk_s`` (s)."""

    rtol: float
    atol: float
    event_tol: float
    max_events: int
    chunk_s: float


class Engine:
    """Base of the integration engines; a subclass sets ``name`` and :meth:`run`.

    Parameters
    ----------
    dyn : the tray's :class:`~coretray_cli.tray.dynamics.TrayDynamics`.
    spline : the tilt (:class:`~coretray_cli.tray.tilt.TiltSpline`).
    stops : the tray's :class:`~coretray_cli.tray.endstop.EndStops`.
    settings : tolerances and limits (:class:`Settings`).
    """

    name = ""

    def __init__(self, dyn: Any, spline: Any, stops: EndStops, settings: Settings):
        self.dyn, self.spline, self.stops, self.settings = dyn, spline, stops, settings

    def run(self, t_eval: np.ndarray, theta0: float, thetadot0: float, c: float) -> EngineResult:
        """Integrate from theta0 (rad), thetadot0 (rad/s) at ``t_eval[0]`` over ``t_eval`` (s)
        with rolling resistance c (N m s/rad)."""
        raise NotImplementedError


def cached_on_spline(spline: Any, key: tuple, dyn: Any, make: Callable[[], T]) -> T:
    """The object ``make()`` built for ``key``, cached on the tilt spline itself.

    Integrators live as long as the tilt they read; an entry built for another
    ``dyn`` (an ``id`` in the key reused after garbage collection) is rebuilt.
    """
    per = spline.__dict__.setdefault("_integrators", BoundedCache(INTEGRATORS_PER_TILT))
    return per.get_or_make(key, make, owner=dyn)


def tau_tolerance(event_tol: float, unit: float) -> float:
    """An event tolerance of ``event_tol`` s in integrator time whose unit is ``unit`` s,
    rounded down to a power of ten (so that nearby output spacings share one
    integrator and one compiled library)."""
    return 10.0 ** math.floor(math.log10(event_tol / unit))


__all__ = ["Engine", "EngineResult", "Settings", "UNIFORM_RTOL", "cached_on_spline", "tau_tolerance"]
