"""The rolling resistance c from a release of the ball at constant tilt (paper Sec. V).

The ball is held at rest at ``theta0`` in a tray tilted to a constant ``phi < 0``
and released at an instant ``t0`` shortly after the recording starts. The model
(docs/model.md, tray, simulated by :func:`coretray_cli.tray.simulate.simulate_tray`) is

    theta(t) = theta0                                   for t <= t0
    theta(t) = theta_sim(t - t0; theta0, thetadot = 0, c)   for t > t0

and ``(c, theta0, t0)`` are the least-squares fit (:func:`scipy.optimize.least_squares`)
of it to the measured theta(t); frames where the ball was not found (NaN) are
left out. With a constant tilt the model is time invariant, so ``t0`` only shifts
the simulated trajectory and ``d theta / d t0 = -thetadot``; the other two
Jacobian columns are central differences of the simulation.

The 95 % interval of c is ``c +- t_{0.975, n-3} sqrt([(J^T J)^-1]_cc s^2)`` with
``s^2`` the residual variance. It assumes independent residuals: tracking errors
correlated over frames make it optimistic, so a second interval widened for
AR(1) residuals (lag-1 autocorrelation rho: variance times (1 + rho) / (1 - rho))
is reported beside it.

Refused (:class:`InputError`): a tilt that is not constant or has no stable rest
point, a ball that never moves, data shorter than one swing period after the
release, and a fit whose interval of c is wider than c itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import t as student_t

from coretray_cli import defaults
from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.io.artifacts import Dataset, read_artifact
from coretray_cli.robust import MAD_TO_SIGMA

#: Largest spread of the tilt (max - min, rad) accepted as "constant" (0.25 deg).
DEFAULT_MAX_TILT_VARIATION = np.radians(defaults.MAX_TILT_VARIATION_DEG)
#: Smallest theta excursion (rad) that counts as the ball moving (1 deg).
MIN_MOTION = np.radians(1.0)
#: The ball moves if theta's span (rad) between these percentiles (robust to glitches) ...
MOTION_PERCENTILES = (1, 99)
#: ... exceeds this many noise sigmas (1): white noise alone spans about 4.7 sigma there.
MOTION_SIGMAS = 8
#: The release shows where theta first leaves the rest angle by this many noise sigmas (1;
#: a Gaussian false alarm per frame has probability 6e-7) or this fraction of the motion.
RELEASE_SIGMAS, RELEASE_FRACTION = 5, 0.05
#: Rest angle: median of the first n // 20 frames (1), at least 3 and at most 10.
REST_FRAMES = (3, 10, 20)
#: Tilts above -0.1 deg (rad) are refused: the rest point at theta = 0 is then too weak
#: (a swing period above ~27 s on the hardware tray) for a release to show c.
MIN_TILT = np.radians(0.1)
#: Samples of the probe release (over at least PROBE_HORIZON s): 7.5 ms apart, which
#: places the release delay and the period well inside one video frame (33 ms).
PROBE_SAMPLES = 4001
#: Earliest release considered: this many model periods (1) before the first frame.
EARLIEST_RELEASE_PERIODS = 0.5
#: Parameter scales of the least squares: theta0 (rad, at least) and t0 (s).
THETA0_SCALE_FLOOR, T0_SCALE = 1e-3, 1e-2
#: Stopping rules of the least squares (scipy's relative tolerances) and its budget.
LSQ_TOLERANCES = {"xtol": 1e-10, "ftol": 1e-12, "gtol": 1e-10, "max_nfev": 200}
#: Fewest valid samples for a fit of three parameters.
MIN_SAMPLES = 20
#: Least-squares starts for c, as multiples of the first guess.
C_START_FACTORS = (0.1, 0.3, 1.0, 3.0, 10.0)
#: Central-difference steps: c (relative, with a floor in N m s/rad) and theta0 (rad).
C_STEP_REL, C_STEP_FLOOR, THETA0_STEP = 1e-3, 1e-6, 1e-5
#: Largest lag-1 residual autocorrelation used to widen the interval.
MAX_LAG1 = 0.99
#: Horizon (s) of the probe release that gives the model's swing period.
PROBE_HORIZON = 30.0
#: First guess of c (N m s/rad) when the tray config has none (or zero).
C_DEFAULT = 0.01


@dataclass(frozen=True)
class ConstantTilt:
    """A constant tilt ``phi`` (rad): a tilt input for :func:`simulate_tray`."""

    value: float

    def phi(self, t):
        return np.full(np.shape(t), self.value, dtype=float)

    def phi_dot(self, t):
        return np.zeros(np.shape(t), dtype=float)

    def phi_ddot(self, t):
        return np.zeros(np.shape(t), dtype=float)


@dataclass
class DampingFit:
    """Result of :func:`fit_damping`.

    ``c`` (N m s/rad) with ``c_ci95`` (2,), ``theta0`` (rad) and ``release_time``
    (s) with their standard errors, ``phi`` (rad) the tilt used, ``residual_rms``
    (rad) over the ``n_used`` fitted samples, and the trajectories ``time`` (s),
    ``theta_measured``, ``theta_fitted`` (rad; measured NaN where not found);
    ``covariance`` (3, 3) of the estimates (c, theta0, t0) in (N m s/rad, rad, s).
    ``c_ci95`` assumes independent residuals (the textbook interval);
    ``c_ci95_ar1`` widens it by ``sqrt((1 + rho) / (1 - rho))`` for the lag-1
    autocorrelation ``residual_lag1`` = rho of the residuals, the honest one for
    tracked video, whose errors persist over frames.
    """

    c: float
    c_ci95: np.ndarray
    c_ci95_ar1: np.ndarray
    residual_lag1: float
    c_std: float
    theta0: float
    theta0_std: float
    release_time: float
    release_time_std: float
    phi: float
    residual_rms: float
    noise_estimate: float
    n_used: int
    nfev: int
    time: np.ndarray
    theta_measured: np.ndarray
    theta_fitted: np.ndarray
    covariance: np.ndarray
    dof: int = 0
    tilt_spread: float = 0.0
    optimizer_status: int = 0

    def datasets(self) -> dict[str, Dataset]:
        """The ``fit-damping`` artifact's datasets."""
        return {
            "c": Dataset(self.c, "N m s/rad", "viscous rolling resistance on theta"),
            "c_ci95": Dataset(np.asarray(self.c_ci95), "N m s/rad", "95 % confidence interval of c"),
            "c_ci95_ar1": Dataset(np.asarray(self.c_ci95_ar1), "N m s/rad",
                                  "95 % interval of c allowing for AR(1)-correlated residuals"),
            "c_std": Dataset(self.c_std, "N m s/rad", "standard error of c"),
            "theta0": Dataset(self.theta0, "rad", "angle the ball was released from"),
            "release_time": Dataset(self.release_time, "s", "instant of release t0"),
            "phi": Dataset(self.phi, "rad", "constant tilt used in the fit (median of the log)"),
            "residual_rms": Dataset(self.residual_rms, "rad", "RMS of measured minus fitted theta"),
            "time": Dataset(self.time, "s"),
            "theta_measured": Dataset(self.theta_measured, "rad", "NaN where the ball was not found"),
            "theta_fitted": Dataset(self.theta_fitted, "rad", "simulated theta with the fitted c"),
            "theta0_std": Dataset(self.theta0_std, "rad", "standard error of theta0"),
            "release_time_std": Dataset(self.release_time_std, "s", "standard error of t0"),
            "parameter_correlation": Dataset(self.correlation, "1",
                                             "correlation of the estimates (c, theta0, t0)"),
        }

    @property
    def correlation(self) -> np.ndarray:
        """Correlation matrix of the estimates of (c, theta0, t0)."""
        d = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(d, d)

    def attrs(self) -> dict:
        """The ``fit-damping`` artifact's attributes."""
        return {"noise_estimate": self.noise_estimate,
                "residual_lag1_autocorrelation": self.residual_lag1, "n_used": self.n_used,
                "nfev": self.nfev, "dof": self.dof, "tilt_spread": self.tilt_spread,
                "optimizer_status": self.optimizer_status}


def constant_tilt_spline(phi: float, horizon: float):
    """The constant tilt ``phi`` (rad) as one spline on [0, horizon] s.

    Built once per fit: :func:`simulate_tray` keeps its compiled integrators
    on the tilt spline, so every simulation of the fit reuses them.
    """
    from coretray_cli.tray.tilt import TiltSpline
    return TiltSpline.from_profile(ConstantTilt(phi), 0.0, horizon, dt=max(horizon / 200.0, 1e-3))


def _simulate(cfg, tilt, tau: np.ndarray, theta0: float, c: float):
    """The project's tray simulation released from rest at tau = 0 (tau in s)."""
    from coretray_cli.tray.simulate import simulate_tray
    return simulate_tray(cfg, tilt, tau, theta0, 0.0, c)


class _ReleaseModel:
    """theta(t; c, theta0, t0) of a release at constant tilt, and its Jacobian."""

    def __init__(self, cfg, tilt, t: np.ndarray):
        self.cfg, self.tilt, self.t = cfg, tilt, t
        self.nsim = 0
        self._last: tuple | None = None

    def trajectory(self, p, with_rate: bool = False):
        """theta (rad) at the sample times, and thetadot (rad/s) if ``with_rate``."""
        key = tuple(float(v) for v in p)
        if self._last is None or self._last[0] != key:
            c, theta0, t0 = key
            after = self.t > t0
            tau = np.concatenate([[0.0], self.t[after] - t0])
            res = _simulate(self.cfg, self.tilt, tau, theta0, max(c, 0.0))
            self.nsim += 1
            theta = np.full(self.t.size, theta0, dtype=float)
            theta[after] = np.asarray(res.theta, float)[1:]
            rate = np.zeros(self.t.size)
            rate[after] = np.asarray(res.theta_dot, float)[1:]
            self._last = (key, theta, rate)
        _, theta, rate = self._last
        return (theta.copy(), rate.copy()) if with_rate else theta.copy()

    def jacobian(self, p) -> np.ndarray:
        """Columns d theta / d (c, theta0, t0) at the sample times."""
        _, rate = self.trajectory(p, with_rate=True)     # cached: least_squares just evaluated p
        c, theta0, _ = p
        hc = max(C_STEP_REL * abs(c), C_STEP_FLOOR)
        lo = max(c - hc, 0.0)
        dc = (self.trajectory([c + hc, theta0, p[2]]) - self.trajectory([lo, theta0, p[2]])) / (c + hc - lo)
        dth = (self.trajectory([c, theta0 + THETA0_STEP, p[2]])
               - self.trajectory([c, theta0 - THETA0_STEP, p[2]])) / (2 * THETA0_STEP)
        return np.column_stack([dc, dth, -rate])


def noise_scale(theta: np.ndarray) -> float:
    """Robust white-noise level (rad) of a smooth signal ``theta`` (rad) from its second
    differences."""
    d2 = np.diff(theta, 2)
    if d2.size < 3:
        return 0.0
    # second differences of white noise of std sigma have variance 6 sigma^2
    return float(MAD_TO_SIGMA * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def lag1_autocorrelation(r: np.ndarray) -> float:
    """Lag-1 autocorrelation (1) of the residuals ``r`` in sample order."""
    r = np.asarray(r, float) - np.mean(r)
    den = float(r @ r)
    return float(r[1:] @ r[:-1] / den) if den > 0 and r.size > 2 else 0.0


def _period(t: np.ndarray, theta: np.ndarray, equilibrium: float = 0.0) -> float | None:
    """Time between alternate crossings of ``equilibrium`` (one period, s), if seen."""
    side = np.sign(theta - equilibrium)
    idx = np.flatnonzero(side[1:] * side[:-1] < 0)
    if idx.size < 3:
        return None
    return float(t[idx[2]] - t[idx[0]])


@dataclass
class _Release:
    """A release record: every frame (``t_all`` s, ``theta_all`` rad, NaN where not
    found), the mask ``ok`` of the found ones and those frames ``t``, ``theta``."""

    t_all: np.ndarray
    theta_all: np.ndarray
    ok: np.ndarray
    t: np.ndarray
    theta: np.ndarray


@dataclass
class _Guess:
    """Where the fit starts: c0 (N m s/rad), theta0 (rad), t0 (s) with the bounds of t0
    (s), the model's swing period (s, None if no full swing) and the tilt spline."""

    c0: float
    theta0: float
    t0: float
    t0_bounds: tuple[float, float]
    period: float | None
    tilt: object


def fit_damping(cfg, t, theta, phi, *, c_guess: float | None = None,
                max_tilt_variation: float = DEFAULT_MAX_TILT_VARIATION,
                source=None) -> DampingFit:
    """Fit c (N m s/rad), theta0 (rad) and the release instant t0 (s) to a release.

    Parameters
    ----------
    cfg : the :class:`~coretray_cli.config.tray.TrayConfig` of the tray.
    t : frame times (s), increasing.
    theta : ball angle per frame (rad), NaN where not found.
    phi : tilt per frame (rad); its median is the tilt used.
    c_guess : first guess of c (N m s/rad); default the config's ``damping.c``.
    max_tilt_variation : largest spread of ``phi`` (rad) accepted as constant.
    source : the file the data came from (named in errors).
    """
    rec = _release_record(t, theta, phi, source)
    phi0, spread = release_tilt(phi, max_tilt_variation, source)
    sigma, motion = _check_motion(rec.theta, source)
    guess = _first_guess(cfg, rec, phi0, sigma, motion, c_guess, source)
    model = _ReleaseModel(cfg, guess.tilt, rec.t)
    sol = _least_squares(model, rec.theta, cfg, guess, sigma, source)
    c, theta0, t0 = (float(v) for v in sol.x)
    cov, q, dof = _covariance(model, sol)
    std = np.sqrt(np.clip(np.diag(cov), 0, np.inf))
    ci = np.array([c - q * std[0], c + q * std[0]])
    if not np.isfinite(std[0]) or ci[1] - ci[0] > c:
        raise InputError(f"c = {c:.3g} N m s/rad but its 95 % interval is [{ci[0]:.3g}, "
                         f"{ci[1]:.3g}]: the record does not identify c (too short, too noisy "
                         f"or too little damping to see)", file=source, field="theta")
    # tracking errors are correlated from frame to frame: the interval for AR(1) residuals
    rho = min(lag1_autocorrelation(sol.fun), MAX_LAG1)
    inflate = np.sqrt((1 + rho) / (1 - rho)) if rho > 0 else 1.0
    ci_ar1 = np.array([c - q * inflate * std[0], c + q * inflate * std[0]])
    fitted = model.trajectory(sol.x) if rec.t_all.size == rec.t.size else _ReleaseModel(
        cfg, guess.tilt, rec.t_all).trajectory(sol.x)
    return DampingFit(
        c=c, c_ci95=ci, c_ci95_ar1=ci_ar1, residual_lag1=rho, c_std=float(std[0]),
        theta0=theta0, theta0_std=float(std[1]), release_time=t0,
        release_time_std=float(std[2]), phi=phi0,
        residual_rms=float(np.sqrt(np.mean(sol.fun ** 2))), noise_estimate=sigma,
        n_used=sol.fun.size, nfev=model.nsim, time=rec.t_all,
        theta_measured=np.where(rec.ok, rec.theta_all, np.nan), theta_fitted=fitted,
        covariance=cov, dof=dof, tilt_spread=spread, optimizer_status=int(sol.status))


def _release_record(t, theta, phi, source) -> _Release:
    """The frames as arrays, checked: equal lengths, increasing time, enough found."""
    t_all = np.asarray(t, float).ravel()
    th_all = np.asarray(theta, float).ravel()
    n_phi = np.asarray(phi).size
    if not (t_all.size == th_all.size == n_phi):
        raise InputError(f"time, theta and phi have {t_all.size}, {th_all.size} and "
                         f"{n_phi} samples", file=source, field="theta")
    if t_all.size > 1 and np.any(np.diff(t_all) <= 0):
        raise InputError("time must increase", file=source, field="time")
    ok = np.isfinite(t_all) & np.isfinite(th_all)
    if ok.sum() < MIN_SAMPLES:
        raise InputError(f"only {ok.sum()} frames with the ball found; the fit needs at least "
                         f"{MIN_SAMPLES}", file=source, field="theta")
    return _Release(t_all, th_all, ok, t_all[ok], th_all[ok])


def release_tilt(phi, max_variation: float, source=None) -> tuple[float, float]:
    """The tilt phi0 (rad, median of ``phi``) of a release and its spread (rad).

    Refused (:class:`InputError`, naming the file ``source``): a spread above
    ``max_variation`` (rad), or a tilt above ``-MIN_TILT``, which leaves the ball no
    stable rest point.
    """
    ph = np.asarray(phi, float).ravel()
    ph = ph[np.isfinite(ph)]
    if ph.size == 0:
        raise InputError("no finite tilt samples", file=source, field="phi")
    phi0 = float(np.median(ph))
    spread = float(ph.max() - ph.min())
    if spread > max_variation:
        raise InputError(f"the tilt varies by {np.degrees(spread):.3f} deg (limit "
                         f"{np.degrees(max_variation):.3f} deg): a damping release needs a "
                         f"constant tilt", file=source, field="phi")
    if not phi0 < -MIN_TILT:
        raise InputError(f"tilt phi = {np.degrees(phi0):.3f} deg: the ball has no stable rest "
                         f"point at theta = 0 (a release needs phi < 0; docs/model.md)",
                         file=source, field="phi")
    return phi0, spread


def _check_motion(theta: np.ndarray, source) -> tuple[float, float]:
    """The noise level sigma (rad) and the motion (rad, the 1st to 99th percentile
    span) of the found theta; refused if the ball never moves beyond the noise."""
    sigma = noise_scale(theta)
    lo, hi = np.percentile(theta, MOTION_PERCENTILES)
    motion = hi - lo
    if motion < max(MIN_MOTION, MOTION_SIGMAS * sigma):
        raise InputError(f"the ball never moves: theta spans only {np.degrees(motion):.2f} deg "
                         f"(noise {np.degrees(sigma):.2f} deg); nothing to fit", file=source,
                         field="theta")
    return sigma, motion


def _first_guess(cfg, rec: _Release, phi0: float, sigma: float, motion: float,
                 c_guess: float | None, source) -> _Guess:
    """Rest angle from the first frames, release from the first clear motion less the
    time a model release takes to show it; refused if the record is shorter than one
    swing period of the model after the release."""
    t, th = rec.t, rec.theta
    th_lo, th_hi = cfg.tray.theta_limits
    n_rest = max(REST_FRAMES[0], min(REST_FRAMES[1], t.size // REST_FRAMES[2]))
    theta0 = min(max(float(np.median(th[:n_rest])), th_lo), th_hi)
    thresh = max(RELEASE_SIGMAS * sigma, RELEASE_FRACTION * motion)
    moved = np.flatnonzero(np.abs(th - theta0) > thresh)
    if moved.size == 0:
        raise InputError("the ball never leaves its initial angle", file=source, field="theta")
    t_moved = float(t[moved[0]])
    c_cfg = getattr(getattr(cfg, "damping", None), "c", None)
    c0 = float(c_guess if c_guess is not None else (c_cfg if c_cfg else C_DEFAULT))
    # a model release from theta0: how long it takes to move by `thresh`, and its period
    span = max(t[-1] - t[0], 1.0)
    tilt = constant_tilt_spline(phi0, max(2.0 * span, PROBE_HORIZON))
    tau = np.linspace(0.0, max(span, PROBE_HORIZON), PROBE_SAMPLES)
    th_probe = np.asarray(_simulate(cfg, tilt, tau, theta0, c0).theta, float)
    left = np.flatnonzero(np.abs(th_probe - theta0) > thresh)
    t0 = t_moved - (float(tau[left[0]]) if left.size else 0.0)
    period = _period(tau, th_probe)
    if period is not None and t[-1] - t0 < period:
        raise InputError(f"the record covers {t[-1] - t0:.2f} s after the release but one swing "
                         f"period is {period:.2f} s: too short to identify c", file=source,
                         field="time")
    t_lo = t[0] - EARLIEST_RELEASE_PERIODS * (period if period is not None else span)
    return _Guess(c0=c0, theta0=theta0, t0=min(max(t0, t_lo), t_moved), t0_bounds=(t_lo, t_moved),
                  period=period, tilt=tilt)


def _least_squares(model: _ReleaseModel, theta: np.ndarray, cfg, guess: _Guess, sigma: float,
                   source):
    """scipy's trust-region least squares of the model against theta over (c, theta0, t0),
    from the best of the starts ``C_START_FACTORS`` x c0."""
    def resid(p):
        return model.trajectory(p) - theta

    th_lo, th_hi = cfg.tray.theta_limits
    t_lo, t_hi = guess.t0_bounds
    bounds = ([0.0, th_lo, t_lo], [np.inf, th_hi, t_hi])
    starts = [np.array([guess.c0 * f, guess.theta0, guess.t0]) for f in C_START_FACTORS]
    costs = [float(np.sum(resid(p) ** 2)) for p in starts]
    scale = np.array([max(guess.c0, C_STEP_FLOOR), max(sigma, THETA0_SCALE_FLOOR), T0_SCALE])
    sol = least_squares(resid, starts[int(np.argmin(costs))], jac=lambda p: model.jacobian(p),
                        bounds=bounds, x_scale=scale, method="trf", **LSQ_TOLERANCES)
    if not sol.success:
        raise NoSolutionError(f"the least-squares fit did not converge ({sol.message})",
                              file=source, field="theta")
    return sol


def _covariance(model: _ReleaseModel, sol) -> tuple[np.ndarray, float, int]:
    """Covariance (3, 3) of (c, theta0, t0) from the Jacobian and the residual variance,
    the Student t quantile of the 95 % interval and the degrees of freedom."""
    r = sol.fun
    dof = r.size - 3
    s2 = float(r @ r) / dof
    J = model.jacobian(sol.x)
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    return cov, float(student_t.ppf(0.975, dof)), dof


def read_release(path: str | Path, cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(time [s], theta [rad], phi [rad])`` of the ``track`` or ``simulate-tray``
    artifact at ``path``.

    theta is NaN where the ball was not found (``found`` false); the tilt of a
    ``track`` artifact comes through :func:`coretray_cli.tray.tilt.read_tilt_log`
    with the tray config ``cfg``.
    """
    art = read_artifact(path, ("track", "simulate-tray"), required=["time", "theta", "phi"])
    t = np.asarray(art["time"], float).ravel()
    th = np.asarray(art["theta"], float).ravel().copy()
    if art.stage == "track":
        from coretray_cli.tray.tilt import read_tilt_log
        ph = np.asarray(read_tilt_log(path, cfg).phi, float).ravel()
    else:
        ph = np.asarray(art["phi"], float).ravel()
    for name, arr in (("theta", th), ("phi", ph)):
        if arr.size != t.size:
            raise InputError(f"{arr.size} samples for {t.size} times", file=path, field=name)
    th[~art.found_mask(t.size)] = np.nan
    return t, th, ph


def run_fit_damping(path: str | Path, cfg, *,
                    max_tilt_variation_deg: float = defaults.MAX_TILT_VARIATION_DEG,
                    c_guess: float | None = None) -> DampingFit:
    """The ``fit-damping`` stage on an artifact file (see :func:`fit_damping`).

    Parameters
    ----------
    path : a ``track`` or ``simulate-tray`` artifact of the release.
    cfg : the tray config.
    max_tilt_variation_deg : largest spread of the logged tilt (deg) taken as constant, > 0.
    c_guess : first guess of c (N m s/rad), > 0; default the config's ``damping.c``.
    """
    if not max_tilt_variation_deg > 0:
        raise InputError("must be > 0 deg", field="--max-tilt-variation-deg")
    if c_guess is not None and not c_guess > 0:
        raise InputError("must be > 0 N m s/rad", field="--c-guess")
    t, th, ph = read_release(path, cfg)
    return fit_damping(cfg, t, th, ph, c_guess=c_guess, source=path,
                       max_tilt_variation=np.radians(max_tilt_variation_deg))
