"""Initial state of a simulation from a tracked run.

A video rarely starts with the ball at rest, so a simulation that is to be
compared with a tracked run must start from the ball's measured angle *and*
rate at the first found frame. Differentiating the noisy track is not good
enough: the tray's dynamics are sensitive to the initial rate (a 0.04 rad/s
error grows to about 0.5 deg RMS over a 14 s end-to-end run). So
:func:`estimate_initial_state` fits the model itself: it simulates the first
``window`` seconds under the logged tilt and adjusts ``(theta0, thetadot0)`` by
least squares against the tracked angles, starting from a cubic fitted to the
same frames (:func:`polynomial_initial_state`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from scipy.optimize import least_squares

from coretray_cli.errors import InputError

#: Frames used to estimate the initial state: those within this time (s) of the first.
DEFAULT_WINDOW_S = 1.0
#: Span (s) and degree of the polynomial that gives the starting guess.
GUESS_WINDOW_S = 0.4
GUESS_DEGREE = 3


@dataclass(frozen=True)
class InitialState:
    """Start of a simulation: time t0 (s), angle theta0 (rad), rate thetadot0 (rad/s)."""

    t0: float
    theta0: float
    thetadot0: float
    samples: int
    residual_rms: float = float("nan")   # rad, model fit over the window


def _found(time, theta, found, source):
    time = np.asarray(time, dtype=float)
    theta = np.asarray(theta, dtype=float)
    ok = np.isfinite(theta) & np.isfinite(time)
    if found is not None:
        ok &= np.asarray(found, dtype=bool)
    if not ok.any():
        raise InputError("no frame with the ball found: no initial state", file=source,
                         field="theta")
    return time[ok], theta[ok]


def polynomial_initial_state(time, theta, found=None, *, window: float = GUESS_WINDOW_S,
                             degree: int = GUESS_DEGREE, source: str = "<track>"
                             ) -> InitialState:
    """theta0 (rad), thetadot0 (rad/s) at the first found frame from a local polynomial.

    ``time`` (s) and ``theta`` (rad) per frame; frames not found (``found`` false or
    theta NaN) are left out. The polynomial of ``degree`` is fitted over the first
    ``window`` s of found frames; ``source`` is the file named in errors.
    """
    t_ok, th_ok = _found(time, theta, found, source)
    t0 = float(t_ok[0])
    sel = t_ok <= t0 + window + 1e-9
    if sel.sum() < degree + 2:
        raise InputError(f"fewer than {degree + 2} found frames within {window:g} s of the "
                         f"first one: cannot estimate the ball's initial rate",
                         file=source, field="theta")
    coef = np.polynomial.polynomial.polyfit(t_ok[sel] - t0, th_ok[sel], degree)
    return InitialState(t0=t0, theta0=float(coef[0]), thetadot0=float(coef[1]),
                        samples=int(sel.sum()))


def estimate_initial_state(cfg: Any, tilt: Any, time, theta, found=None, *,
                           c: Optional[float] = None, window: float = DEFAULT_WINDOW_S,
                           source: str = "<track>") -> InitialState:
    """theta0 (rad) and thetadot0 (rad/s) at the first found frame, fitted through the model.

    Simulates ``window`` seconds from the first found frame under ``tilt`` (with
    rolling resistance ``c``, N m s/rad, on the tray of the config ``cfg``) and fits
    the initial state to the found frames in that span by least squares. ``time`` (s),
    ``theta`` (rad) and ``found`` per frame as for :func:`polynomial_initial_state`;
    ``source`` is the file named in errors.
    """
    from coretray_cli.tray.simulate import simulate_tray

    guess = polynomial_initial_state(time, theta, found, source=source)
    t_ok, th_ok = _found(time, theta, found, source)
    sel = t_ok <= guess.t0 + window + 1e-9
    t_fit, th_fit = t_ok[sel], th_ok[sel]
    lo, hi = cfg.tray.theta_limits
    margin = 1e-6

    def residual(p):
        th0 = float(np.clip(p[0], lo + margin, hi - margin))
        sim = simulate_tray(cfg, tilt, t_fit, th0, float(p[1]), c=c, derived=False)
        return sim.theta - th_fit

    x0 = np.array([np.clip(guess.theta0, lo + margin, hi - margin), guess.thetadot0])
    fit = least_squares(residual, x0, x_scale=np.array([0.01, 0.05]), diff_step=1e-6,
                        bounds=([lo + margin, -np.inf], [hi - margin, np.inf]))
    rms = float(np.sqrt(np.mean(fit.fun ** 2)))
    return InitialState(t0=guess.t0, theta0=float(fit.x[0]), thetadot0=float(fit.x[1]),
                        samples=int(sel.sum()), residual_rms=rms)
