"""The ball-tray equation of motion as soft residuals on theta per frame.

Over consecutive frames (frame interval Delta) the second difference of theta must match
the theta equation of docs/model.md (the tray's Lagrangian,
:class:`~coretray_cli.tray.dynamics.TrayDynamics`) in Numerov's form, exact to O(Delta^4):

    (theta_{k+1} - 2 theta_k + theta_{k-1}) / Delta^2 = (a_{k-1} + 10 a_k + a_{k+1}) / 12,

a_j the equation's acceleration at theta_j, the rate (theta_{j+1} - theta_{j-1}) / (2 Delta)
and the logged tilt phi, phi', phi'' at frame j's time; a row spans frames k-2..k+2. The
miss, divided by a stated sigma (rad/s^2), is one residual row per frame. Over a run these
rows tie theta's zero to the direction of gravity through the hall's phi: a constant shift
of theta makes the model's acceleration miss by about omega^2 times the shift in every frame.

The plain central difference against a_k alone misses by its truncation error,
Delta^2 / 12 times the fourth derivative of theta: 0.0085 rad/s^2 rms for the true theta of
the 10 s hostile swing at 30 fps, which moved the pose fitted to exact cones by 0.8 mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

#: The equation of motion's sigma (rad/s^2): what the model may miss by in a real run
#: (rolling resistance that is not viscous, rail joints, the tilt's smoothing), well above
#: what it misses by for a simulated ball (below 0.01 rad/s^2 at 30 fps) and well below the
#: ball's accelerations (about 6 rad/s^2 rms on a pumped swing).
SIGMA_ACCEL = 0.1
#: The outline centre's error (px) a miss of one sigma counts as much as: the rows are in
#: px like the centres' (whose residuals are 0.1-0.2 px rms).
WEIGHT_PX = 0.15
#: Frames within this much (rad) of a tray end carry no equation-of-motion row: an impact
#: or a ball resting at the end is not in the smooth model.
END_MARGIN = np.radians(3.0)
#: Frames missing from the fit's observations are carried by the model's rows only across
#: gaps of at most this many frames (1); a longer gap starts a new stretch.
MAX_GAP_FRAMES = 15


@dataclass
class MotionPrior:
    """The theta equation of motion of one tray under a logged tilt, as residual rows.

    dynamics : the tray's :class:`~coretray_cli.tray.dynamics.TrayDynamics`; tilt : phi,
    phi_dot, phi_ddot (rad, rad/s, rad/s^2) of hall-clock time (s), e.g. a
    :class:`~coretray_cli.tray.tilt.SmoothTilt`; t_range : the times (s) the tilt is known
    over (clipped to it); c : rolling resistance (N m s/rad); frame_interval : Delta (s);
    sigma : rad/s^2 (see SIGMA_ACCEL); weight_px : px (see WEIGHT_PX).
    """

    dynamics: Any
    tilt: Any
    t_range: tuple[float, float]
    c: float
    frame_interval: float
    sigma: float = SIGMA_ACCEL
    weight_px: float = WEIGHT_PX

    def __post_init__(self):
        self._tilt_at: tuple[np.ndarray, tuple[np.ndarray, ...]] | None = None

    def _tilt(self, times: np.ndarray) -> tuple[np.ndarray, ...]:
        """phi, phi_dot, phi_ddot at ``times`` (s), the last times' values kept: a fit
        evaluates the same frame times over and over."""
        if self._tilt_at is None or not np.array_equal(self._tilt_at[0], times):
            t = np.clip(times, *self.t_range)
            self._tilt_at = (times.copy(), (self.tilt.phi(t), self.tilt.phi_dot(t), self.tilt.phi_ddot(t)))
        return self._tilt_at[1]

    def accelerations(self, before: np.ndarray, theta: np.ndarray, after: np.ndarray,
                      times: np.ndarray) -> np.ndarray:
        """The model's theta'' (rad/s^2) at frames with theta (rad) at hall-clock times (s),
        the rate from theta one frame before and after (rad); arrays alike."""
        rate = (after - before) / (2 * self.frame_interval)
        return self.dynamics.theta_ddot_num(theta, rate, *self._tilt(times), self.c)

    def acceleration_miss(self, theta: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The miss (rad/s^2) of Numerov's form at the middle frames k of theta (5,n) rad at
        frames k-2..k+2; times (n,) the hall-clock times of frames k (s)."""
        d = self.frame_interval
        n = theta.shape[1]
        a = self.accelerations(theta[:3].ravel(), theta[1:4].ravel(), theta[2:].ravel(),
                               (times[None, :] + d * np.arange(-1, 2)[:, None]).ravel()).reshape(3, n)
        second = (theta[3] - 2 * theta[2] + theta[1]) / d ** 2
        return second - (a[0] + 10 * a[1] + a[2]) / 12

    def rows(self, theta: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The residual rows (px, see WEIGHT_PX) at the middle frames of theta (5,n) rad at
        frames k-2..k+2; times (n,) the hall-clock times of frames k (s)."""
        return self.weight_px / self.sigma * self.acceleration_miss(theta, times)


def frame_stretches(frames: np.ndarray, max_gap: int = MAX_GAP_FRAMES) -> list[np.ndarray]:
    """Runs of consecutive frame numbers covering the sorted observed ``frames`` (ints), a
    gap of at most ``max_gap`` frames filled in; stretches of fewer than 5 frames dropped."""
    frames = np.asarray(frames, int)
    if len(frames) == 0:
        return []
    cuts = np.flatnonzero(np.diff(frames) > max_gap + 1) + 1
    return [np.arange(part[0], part[-1] + 1) for part in np.split(frames, cuts) if part[-1] - part[0] >= 4]
