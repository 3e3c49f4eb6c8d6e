"""Checks of a returned gait that the NLP's own constraints do not make certain.

* :class:`StrikeCheck`: the heel strike is one a real walker makes (docs/model.md): swing
  foot moving down, normal impulse >= 0 inside the friction cone, trailing foot lifting off;
* :class:`SwingCheck` (:func:`swing_check`): the swing foot passes the stance foot once,
  in one forward movement.

Both are computed from the answer alone, so the summary counts them for every gait,
also for problems that do not constrain them (``--paper-constraints``, ``--multi-swing``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Slack on the strike checks of a returned answer (m/s, N s).
STRIKE_TOL = 1e-7


@dataclass(frozen=True)
class StrikeCheck:
    """The heel strike at t_f (docs/model.md).

    ``descent_speed``: swing foot speed into the ground just before (m/s, > 0 valid);
    ``normal_impulse``, ``tangential_impulse``: ground impulse at the striking foot
    (N s); ``friction_ratio`` = |I_T| / I_N; ``liftoff_speed``: trailing foot speed
    away from the ground just after (m/s, > 0 valid).
    """

    descent_speed: float
    normal_impulse: float
    tangential_impulse: float
    liftoff_speed: float
    mu: float

    @property
    def friction_ratio(self) -> float:
        return abs(self.tangential_impulse) / self.normal_impulse if self.normal_impulse > 0 else float("inf")

    @property
    def valid(self) -> bool:
        """Swing foot moving down, normal impulse >= 0 inside the friction cone, trailing foot lifting off."""
        return bool(self.descent_speed > 0.0 and self.normal_impulse >= -STRIKE_TOL
                    and abs(self.tangential_impulse) <= self.mu * self.normal_impulse + STRIKE_TOL
                    and self.liftoff_speed > 0.0)

    def as_attrs(self) -> dict:
        return {"strike_valid": self.valid, "strike_descent_speed": self.descent_speed,
                "strike_normal_impulse": self.normal_impulse,
                "strike_tangential_impulse": self.tangential_impulse,
                "strike_friction_ratio": self.friction_ratio, "strike_liftoff_speed": self.liftoff_speed}


#: Smallest travel (m) of the swing foot that counts as a move forward or back in a swing check.
SWING_TRAVEL_TOL = 0.01


@dataclass(frozen=True)
class SwingCheck:
    """The swing of one step, from the swing foot's path relative to the stance foot.

    ``crossings``: how often the swing foot passes the stance foot (sign changes of its
    position along the ground; 1 for a proper step); ``forward_swings``: how many
    separate forward movements of the foot, each of more than ``SWING_TRAVEL_TOL`` m
    (1 for a proper step; a late retraction, the foot moving back just before the
    strike, is allowed); ``backward_travel``: total backward travel of the foot (m);
    ``min_height``: lowest swing-foot height above the ground between lift-off and
    strike (m; a walker without knees dips below 0 near mid-stance, as every
    compass-gait model does); ``time_below``: fraction of the step with the foot below
    the ground.
    """

    crossings: int
    forward_swings: int
    backward_travel: float
    min_height: float
    time_below: float

    @property
    def valid(self) -> bool:
        """One forward swing that passes the stance foot once."""
        return self.crossings == 1 and self.forward_swings == 1

    def as_attrs(self) -> dict:
        return {"swing_valid": self.valid, "swing_crossings": self.crossings,
                "swing_forward_swings": self.forward_swings, "swing_backward_travel": self.backward_travel,
                "swing_min_height": self.min_height, "swing_time_below": self.time_below}


def swing_check(x_sw: np.ndarray, h_sw: np.ndarray, tol: float = SWING_TRAVEL_TOL) -> SwingCheck:
    """Count crossings and forward swings of a swing-foot path sampled over the step.

    ``x_sw``: position along the ground relative to the stance foot (m), from ``-TL``
    at lift-off to ``+TL`` at the strike; ``h_sw``: height above the ground (m).
    Moves shorter than ``tol`` (m) are not counted as swings.
    """
    x = np.asarray(x_sw, float).ravel()
    h = np.asarray(h_sw, float).ravel()
    sign = np.sign(x)
    sign = sign[sign != 0]
    crossings = int(np.count_nonzero(np.diff(sign)))
    # runs of forward / backward motion, with hysteresis tol: a run ends once the foot has
    # turned back by more than tol from the run's extreme
    runs, direction, extreme = [], 0, x[0]
    for xi in x[1:]:
        if direction == 0:
            if abs(xi - extreme) > tol:
                direction = 1 if xi > extreme else -1
                runs.append(direction)
                extreme = xi
        elif direction * (xi - extreme) > 0:
            extreme = xi
        elif direction * (extreme - xi) > tol:
            direction = -direction
            runs.append(direction)
            extreme = xi
    forward = runs.count(1)
    back = float(np.clip(-np.diff(x), 0.0, None).sum())
    inner = h[1:-1] if h.size > 2 else h
    return SwingCheck(crossings, forward, back, float(inner.min()), float(np.mean(inner < 0.0)))
