"""The tray's end stops and what the ball does there (docs/model.md, tray).

At an end ``theta = lower`` or ``upper`` (rad) the ball's rate is reversed and
scaled by the coefficient of restitution ``e``: ``thetadot+ = -e thetadot-``.
When the rebound speed falls below ``rest_speed`` (rad/s) while the free
acceleration of a ball at rest there pushes it into the end, the ball rests
(theta at the limit, thetadot = 0), so a decaying sequence of bounces cannot
stall the integration. It leaves when that acceleration turns away from the
end. Every bounce, rest and leave is a :class:`TrayEvent`.

The rule is written once, here, on a math backend: :data:`NUMBERS` for the
engine that applies it between integrator calls
(:mod:`coretray_cli.tray.cvodes`), :data:`CASADI` for the one whose integrator
applies it in generated code (:mod:`coretray_cli.tray.onestep`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Callable

import casadi as ca

#: A theta within this of a limit (rad) is at that end, and one beyond it by no more
#: is not yet outside: the rounding left when a state is set on a limit and integrated.
SLACK = 1e-12

#: Math backends of the rule: plain floats, or casadi symbols (generated code).
NUMBERS = SimpleNamespace(fabs=abs, logic_and=lambda a, b: bool(a) and bool(b))
CASADI = SimpleNamespace(fabs=ca.fabs, logic_and=ca.logic_and)

#: The ends by side: -1 lower, +1 upper.
END_NAMES = {-1: "lower", 1: "upper"}


@dataclass
class TrayEvent:
    """A tray-end event: ``kind`` is "bounce", "rest" or "leave"; ``end`` is "lower"/"upper";
    time (s), theta (rad), the rates before and after (rad/s)."""

    time: float
    theta: float
    kind: str
    end: str
    theta_dot_before: float
    theta_dot_after: float


def pushes(side: Any, acc_rest: Any) -> Any:
    """``side * acc_rest``: >= 0 while the free acceleration (rad/s^2) of a ball at rest
    at the end ``side`` (-1 lower, +1 upper) pushes it into that end."""
    return side * acc_rest


def rebound(v_in: Any, acc_rest: Any, side: Any, e: Any, rest_speed: Any,
            xp: SimpleNamespace = NUMBERS) -> tuple[Any, Any]:
    """Rate after hitting the end ``side`` at ``v_in`` (rad/s), and whether the ball rests.

    ``v_out = -e v_in``; the ball rests when ``|v_out| < rest_speed`` (rad/s) and
    ``acc_rest`` (rad/s^2, its free acceleration at rest at the end) pushes it in.
    ``xp`` is the math backend: :data:`NUMBERS` or :data:`CASADI`.
    """
    v_out = -e * v_in
    rests = xp.logic_and(xp.fabs(v_out) < rest_speed, pushes(side, acc_rest) >= 0)
    return v_out, rests


@dataclass(frozen=True)
class EndStops:
    """The tray ends ``lower`` < ``upper`` (rad), the restitution ``e`` (1) and the
    rebound speed ``rest_speed`` (rad/s) below which a ball pushed into an end rests."""

    lower: float
    upper: float
    e: float
    rest_speed: float

    def limit(self, side: int) -> float:
        """theta (rad) of the end ``side`` (-1 lower, +1 upper)."""
        return self.lower if side < 0 else self.upper

    def outside(self, theta: float) -> int:
        """-1 / +1 if theta (rad) lies beyond the lower / upper end by more than SLACK, else 0."""
        return -1 if theta < self.lower - SLACK else (1 if theta > self.upper + SLACK else 0)

    def at_end(self, theta: float) -> int:
        """-1 / +1 if theta (rad) is within SLACK of the lower / upper end, else 0."""
        if abs(theta - self.lower) <= SLACK:
            return -1
        return 1 if abs(theta - self.upper) <= SLACK else 0

    def contains(self, theta: float) -> bool:
        """Whether theta (rad) is finite and within the ends (give or take SLACK)."""
        return math.isfinite(theta) and self.lower - SLACK <= theta <= self.upper + SLACK

    def hit(self, t: float, v_in: float, side: int,
            acc_rest: float) -> tuple[float, bool, list[TrayEvent]]:
        """The ball reaches the end ``side`` at time t (s) with rate ``v_in`` (rad/s), its
        free acceleration at rest there ``acc_rest`` (rad/s^2): its rate after, whether it
        rests, and the events (a bounce, and a rest)."""
        v_out, rests = rebound(v_in, acc_rest, side, self.e, self.rest_speed)
        return v_out, rests, self.events(t, side, v_in, v_out, rests)

    def events(self, t: float, side: int, v_in: float, v_out: float,
               rests: bool) -> list[TrayEvent]:
        """The events of a bounce at the end ``side`` at time t (s): the bounce from
        ``v_in`` to ``v_out`` (rad/s), and a rest if the ball ``rests``."""
        end, theta = END_NAMES[side], self.limit(side)
        out = [TrayEvent(t, theta, "bounce", end, v_in, v_out)]
        if rests:
            out.append(TrayEvent(t, theta, "rest", end, v_out, 0.0))
        return out

    def leave(self, t: float, side: int) -> TrayEvent:
        """The event of the ball leaving the end ``side`` at time t (s)."""
        return TrayEvent(t, self.limit(side), "leave", END_NAMES[side], 0.0, 0.0)

    def start(self, t0: float, theta0: float, thetadot0: float,
              acc_rest: Callable[[float], float]) -> tuple[float, float, int, list[TrayEvent]]:
        """theta (rad), thetadot (rad/s), the end the ball rests at (0 if free) and the
        events at the start t0 (s) from theta0 (rad), thetadot0 (rad/s);
        ``acc_rest(theta)`` is the free acceleration (rad/s^2) of a ball at rest at theta
        at t0.

        A ball starting at an end is put exactly on it; moving into it, it bounces
        at once; at rest and pushed into it, it rests.
        """
        side = self.at_end(theta0)
        if not side:
            return theta0, thetadot0, 0, []
        theta = self.limit(side)
        if thetadot0 * side > 0:
            v_out, rests, events = self.hit(t0, thetadot0, side, acc_rest(theta))
            return theta, 0.0 if rests else v_out, side if rests else 0, events
        if thetadot0 == 0 and pushes(side, acc_rest(theta)) >= 0:
            return theta, 0.0, side, [TrayEvent(t0, theta, "rest", END_NAMES[side], 0.0, 0.0)]
        return theta, thetadot0, 0, []


__all__ = ["SLACK", "TrayEvent", "EndStops", "rebound", "pushes", "NUMBERS", "CASADI"]
