"""simulate_tray: conservation, small oscillations, dissipation, power balance, end stops."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, solve_ivp

from coretray_cli.config.tray import TrayConfig
from coretray_cli.errors import InputError
from coretray_cli.tray.dynamics import tray_dynamics
from coretray_cli.tray.simulate import simulate_tray
from coretray_cli.tray.tilt import SmoothTilt
from tray_data import base_tray

BASE = base_tray()


def make_cfg(restitution=0.3, alpha=None, c=0.01):
    data = copy.deepcopy(BASE)
    data["tray"]["restitution"] = restitution
    data["damping"]["c"] = c
    if alpha is not None:
        data["tray"]["alpha"] = alpha
    return TrayConfig.model_validate(data)


class ConstantTilt:
    """phi(t) = value (rad)."""

    def __init__(self, value):
        self.value = value

    def phi(self, t):
        return np.full(np.shape(t), self.value)

    def phi_dot(self, t):
        return np.zeros(np.shape(t))

    def phi_ddot(self, t):
        return np.zeros(np.shape(t))


class SineTilt:
    """phi(t) = phi0 + A sin(w t)."""

    def __init__(self, phi0, amp, w):
        self.phi0, self.amp, self.w = phi0, amp, w

    def phi(self, t):
        return self.phi0 + self.amp * np.sin(self.w * np.asarray(t))

    def phi_dot(self, t):
        return self.amp * self.w * np.cos(self.w * np.asarray(t))

    def phi_ddot(self, t):
        return -self.amp * self.w ** 2 * np.sin(self.w * np.asarray(t))


#: every integration path: in-integrator events (explicit and Rosenbrock) and CVODES
METHODS = ["auto", "rosenbrock", "bdf", "adams"]


def _energy(cfg, res):
    return tray_dynamics(cfg).energy_num(res.theta, res.theta_dot, res.phi, res.phi_dot)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("alpha", [None, {"coefficients": [0.0, 1.0471975511965976]}])
def test_energy_is_conserved_without_damping_at_constant_tilt(alpha, method):
    cfg = make_cfg(alpha=alpha)
    phi = -0.12
    t = np.linspace(0.0, 10.0, 2001)
    res = simulate_tray(cfg, ConstantTilt(phi), t, theta0=1.0, thetadot0=0.5, c=0.0,
                        rtol=1e-12, atol=1e-12, method=method)
    assert not res.events and np.max(np.abs(res.theta)) < math.radians(80)
    E = _energy(cfg, res)
    # relative to the energy of the swing above the bottom of the potential well
    bottom = tray_dynamics(cfg).energy_num(0.0, 0.0, phi, 0.0)[0]
    drift = np.max(np.abs(E - E[0])) / abs(E[0] - bottom)
    assert drift < 1e-8
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-8


@pytest.mark.parametrize("method", ["auto", "bdf"])
def test_small_oscillation_frequency_matches_model_md(method):
    cfg = make_cfg()
    phi = math.radians(-8)
    omega = tray_dynamics(cfg).small_oscillation_omega(phi)
    assert omega == pytest.approx(2.10998258, rel=1e-8)
    t = np.linspace(0.0, 30.0, 30001)
    res = simulate_tray(cfg, ConstantTilt(phi), t, theta0=1e-3, c=0.0, rtol=1e-12, atol=1e-15,
                        method=method)
    # upward zero crossings of theta, located by linear interpolation
    th = res.theta
    k = np.flatnonzero((th[:-1] < 0) & (th[1:] >= 0))
    tz = t[k] - th[k] * (t[k + 1] - t[k]) / (th[k + 1] - th[k])
    measured = 2 * math.pi * (len(tz) - 1) / (tz[-1] - tz[0])
    assert len(tz) >= 9
    assert measured == pytest.approx(omega, rel=1e-3)
    assert measured == pytest.approx(omega, rel=2e-5)  # amplitude 1 mrad: tiny nonlinearity


@pytest.mark.parametrize("method", ["auto", "bdf"])
def test_damping_dissipates_monotonically_at_the_viscous_rate(method):
    cfg = make_cfg()
    phi, c = -0.12, 0.01
    t = np.linspace(0.0, 10.0, 4001)
    res = simulate_tray(cfg, ConstantTilt(phi), t, theta0=1.0, c=c, rtol=1e-12, atol=1e-12,
                        method=method)
    E = _energy(cfg, res)
    assert np.all(np.diff(E) < 1e-13)
    assert E[-1] < E[0] - 1e-3
    # power balance: dE/dt = -c thetadot^2
    loss = np.concatenate([[0.0], np.cumsum(0.5 * (res.theta_dot[1:] ** 2 + res.theta_dot[:-1] ** 2)
                                             * np.diff(t))]) * c
    np.testing.assert_allclose(E[0] - E, loss, rtol=0, atol=1e-6 * (E[0] - E[-1]))


@pytest.mark.parametrize("method", ["auto", "bdf"])
def test_tilt_torque_closes_the_power_balance(method):
    """With a moving tilt dE/dt = tau phidot - c thetadot^2 (checks tau and its sign)."""
    cfg = make_cfg()
    c = 0.01
    t = np.linspace(0.0, 6.0, 6001)
    res = simulate_tray(cfg, SineTilt(-0.1, 0.08, 4.0), t, theta0=0.3, c=c,
                        rtol=1e-12, atol=1e-12, method=method)
    assert not res.events
    E = _energy(cfg, res)
    power = res.tilt_torque * res.phi_dot - c * res.theta_dot ** 2
    work = cumulative_simpson(power, x=t, initial=0.0)
    np.testing.assert_allclose(E - E[0], work, rtol=0, atol=1e-8 * np.ptp(E))
    assert np.ptp(E) > 1e-2  # the tilt really does work on the ball


def _scipy_bounce(cfg, phi, c, thetadot0, t_end):
    """Independent answer: scipy DOP853 on the same theta equation from theta = 0, the
    upper end located by scipy. Returns the event time, the state there and a solver
    of the rebound from it."""
    dyn = tray_dynamics(cfg)
    hi = cfg.tray.theta_limits[1]

    def rhs(tt, y):
        return [y[1], dyn.theta_ddot_num(y[0], y[1], phi, 0.0, 0.0, c)[0]]

    def hit(tt, y):
        return y[0] - hi
    hit.terminal, hit.direction = True, 1
    a = solve_ivp(rhs, (0, t_end), [0.0, thetadot0], method="DOP853", rtol=1e-12, atol=1e-12,
                  events=hit)

    def rebound(v0, t_eval):
        return solve_ivp(rhs, (a.t_events[0][0], t_end), [hi, v0], method="DOP853",
                         rtol=1e-12, atol=1e-12, t_eval=t_eval).y[0]
    return a.t_events[0][0], a.y_events[0][0], rebound


@pytest.mark.parametrize("method", METHODS)
def test_bounce_reverses_and_scales_thetadot_and_matches_independent_solution(method):
    e = 0.5
    cfg = make_cfg(restitution=e)
    phi, c = -0.15, 0.01
    t = np.linspace(0.0, 1.5, 1501)
    res = simulate_tray(cfg, ConstantTilt(phi), t, theta0=0.0, thetadot0=6.0, c=c,
                        rtol=1e-12, atol=1e-12, method=method)
    ev = res.events[0]
    hi = math.radians(80)
    assert (ev.kind, ev.end) == ("bounce", "upper")
    assert ev.theta == hi
    assert ev.theta_dot_before > 0
    assert ev.theta_dot_after == pytest.approx(-e * ev.theta_dot_before, rel=1e-15)
    assert np.all(res.theta <= hi + 1e-12)

    t_ev, y_ev, rebound = _scipy_bounce(cfg, phi, c, 6.0, 1.5)
    assert ev.time == pytest.approx(t_ev, abs=1e-9)
    assert ev.theta_dot_before == pytest.approx(y_ev[1], rel=1e-8)
    t_next = res.events[1].time if len(res.events) > 1 else t[-1] + 1
    after = (t > t_ev) & (t < t_next)
    assert after.sum() > 100
    np.testing.assert_allclose(res.theta[after], rebound(-e * y_ev[1], t[t > t_ev])[:after.sum()],
                               atol=1e-8)


@pytest.mark.parametrize("method", ["auto", "erk", "rosenbrock", "bdf", "adams"])
def test_event_tol_is_honoured_by_every_method(method):
    """The event time lies within event_tol (s) of the independent one, and the tolerance
    is checked and recorded, whatever the method. (Every engine locates a bounce to
    rounding at little cost, on the dense output or the quintic interpolant, so a
    loose event_tol caps the error rather than sets it.)"""
    cfg = make_cfg(restitution=0.5)
    phi, c = -0.15, 0.01
    t = np.linspace(0.0, 0.6, 121)
    t_ev, _, _ = _scipy_bounce(cfg, phi, c, 6.0, 0.6)
    for tol in (1e-5, 1e-11):
        res = simulate_tray(cfg, ConstantTilt(phi), t, theta0=0.0, thetadot0=6.0, c=c,
                            rtol=1e-12, atol=1e-12, method=method, event_tol=tol)
        assert res.stats["event_tol"] == tol
        assert abs(res.events[0].time - t_ev) <= tol + 1e-11   # + the integration error
    for bad in (0.0, -1e-6, float("nan"), float("inf")):
        with pytest.raises(InputError) as err:
            simulate_tray(cfg, ConstantTilt(phi), t, theta0=0.0, thetadot0=6.0, method=method,
                          event_tol=bad)
        assert err.value.field == "event_tol"


@pytest.mark.parametrize("method", METHODS)
def test_ball_comes_to_rest_at_an_end_and_leaves_when_the_tilt_reverses(method):
    cfg = make_cfg(restitution=0.0)

    class Reversing:  # tilt pushing the ball to the upper end, then back
        def phi(self, t):
            return -0.15 * np.tanh(2.0 * (np.asarray(t) - 1.0)) - 0.05

        def phi_dot(self, t):
            return -0.3 / np.cosh(2.0 * (np.asarray(t) - 1.0)) ** 2

        def phi_ddot(self, t):
            x = 2.0 * (np.asarray(t) - 1.0)
            return 1.2 * np.tanh(x) / np.cosh(x) ** 2

    t = np.linspace(0.0, 4.0, 801)
    res = simulate_tray(cfg, Reversing(), t, theta0=0.9, thetadot0=3.0, method=method)
    kinds = [(e.kind, e.end) for e in res.events]
    assert kinds[:3] == [("bounce", "upper"), ("rest", "upper"), ("leave", "upper")]
    t_rest, t_leave = res.events[1].time, res.events[2].time
    assert t_rest < t_leave
    resting = (t > t_rest + 1e-9) & (t < t_leave - 1e-9)
    assert resting.sum() > 10
    np.testing.assert_array_equal(res.theta[resting], math.radians(80))
    np.testing.assert_array_equal(res.theta_dot[resting], 0.0)
    np.testing.assert_array_equal(res.theta_ddot[resting], 0.0)
    # at the moment of leaving, the free acceleration changes sign (points away)
    dyn = tray_dynamics(cfg)
    tilt = Reversing()
    acc = dyn.theta_ddot_num(math.radians(80), 0.0, tilt.phi(t_leave), tilt.phi_dot(t_leave),
                             tilt.phi_ddot(t_leave), cfg.damping.c)[0]
    assert abs(acc) < 1e-6
    assert res.theta[-1] < math.radians(80) - 0.1


def test_results_carry_tilt_world_position_and_smooth_tilt_input():
    cfg = make_cfg()
    t_log = np.linspace(0.0, 5.0, 1001)
    tilt = SmoothTilt(t_log, -0.1 + 0.05 * np.sin(3.0 * t_log))
    t = np.linspace(0.5, 4.5, 401)
    res = simulate_tray(cfg, tilt, t, theta0=0.2)
    np.testing.assert_allclose(res.phi, tilt.phi(t))
    np.testing.assert_allclose(res.phi_ddot, tilt.phi_ddot(t))
    geom = tray_dynamics(cfg).geometry
    np.testing.assert_allclose(res.ball_position, geom.ball_center_world(res.theta, res.phi))
    assert res.ball_position.shape == (401, 3)
    assert res.theta[0] == 0.2
    np.testing.assert_array_equal(res.time, t)


def test_repeated_calls_reuse_the_integrators_and_agree():
    cfg = make_cfg()
    t_log = np.linspace(0.0, 5.0, 1001)
    tilt = SmoothTilt(t_log, -0.1 + 0.05 * np.sin(3.0 * t_log))
    a = simulate_tray(cfg, tilt, t_log, theta0=0.2, c=0.01, derived=False)
    cached = tilt.__dict__["_integrators"].keys()
    b = simulate_tray(cfg, tilt, t_log, theta0=0.2, c=0.02, derived=False)
    assert tilt.__dict__["_integrators"].keys() == cached
    assert b.tilt_torque is None and a.theta_ddot is None
    assert not np.allclose(a.theta, b.theta)
    c = simulate_tray(cfg, tilt, t_log, theta0=0.2, c=0.01, derived=False)
    np.testing.assert_array_equal(a.theta, c.theta)


@pytest.mark.parametrize("kwargs, field", [
    (dict(theta0=math.radians(85)), "theta0"),
    (dict(theta0=0.0, t_eval=np.linspace(0, 6, 10)), "t_eval"),
    (dict(theta0=0.0, t_eval=np.array([0.0, 1.0, 1.0])), "t_eval"),
    (dict(theta0=0.0, c=-1.0), "c"),
])
def test_bad_arguments_are_input_errors(kwargs, field):
    cfg = make_cfg()
    t_log = np.linspace(0.0, 5.0, 101)
    tilt = SmoothTilt(t_log, np.zeros(101))
    kwargs.setdefault("t_eval", t_log)
    with pytest.raises(InputError) as err:
        simulate_tray(cfg, tilt, **kwargs)
    assert err.value.field == field


def test_decaying_bounces_end_in_rest_with_every_event_recorded():
    """Several bounces inside one output interval are all recovered (refinement)."""
    cfg = make_cfg(restitution=0.5)
    coarse = np.linspace(0.0, 3.0, 31)           # 10 Hz output
    fine = np.linspace(0.0, 3.0, 30001)          # 10 kHz output
    tilt = ConstantTilt(0.1)                     # theta = 0 is a hilltop: rolls to the end
    runs = {name: simulate_tray(cfg, tilt, grid, theta0=0.5, rtol=1e-11, atol=1e-11,
                                method=method)
            for name, grid, method in (("coarse", coarse, "auto"), ("fine", fine, "auto"),
                                       ("cvodes", coarse, "bdf"))}
    ev = runs["coarse"].events
    kinds = [e.kind for e in ev]
    assert kinds[-1] == "rest" and kinds.count("bounce") >= 5
    assert all(e.end == "upper" for e in ev)
    bounces = [e for e in ev if e.kind == "bounce"]
    for b in bounces:
        assert b.theta_dot_after == pytest.approx(-0.5 * b.theta_dot_before, rel=1e-14)
    assert abs(bounces[-1].theta_dot_after) < 1e-3 <= abs(bounces[-2].theta_dot_after)
    times = [e.time for e in ev]
    assert times == sorted(times)
    for other in ("fine", "cvodes"):
        assert [e.kind for e in runs[other].events] == kinds
        np.testing.assert_allclose([e.time for e in runs[other].events], times, atol=1e-7)
    rest = runs["coarse"].time > ev[-1].time
    np.testing.assert_array_equal(runs["coarse"].theta[rest], math.radians(80))


def test_integration_paths_agree_end_to_end():
    cfg = make_cfg()
    dyn = tray_dynamics(cfg)
    w = 2 * dyn.small_oscillation_omega(-0.1)
    t = np.linspace(0.0, 20.0, 4001)
    tilt = SineTilt(-0.1, 0.1, w)
    runs = [simulate_tray(cfg, tilt, t, theta0=0.1, rtol=1e-10, atol=1e-10, method=m)
            for m in METHODS]
    assert len(runs[0].events) >= 3
    for r in runs[1:]:
        assert [e.kind for e in r.events] == [e.kind for e in runs[0].events]
        np.testing.assert_allclose(r.theta, runs[0].theta, atol=2e-7)


def test_non_uniform_output_times():
    cfg = make_cfg()
    rng = np.random.default_rng(5)
    t = np.r_[0.0, np.sort(rng.uniform(0.0, 4.0, 300)), 4.0]
    t = np.unique(t)
    tilt = SineTilt(-0.1, 0.1, 4.2)
    a = simulate_tray(cfg, tilt, t, theta0=0.2, thetadot0=2.5, rtol=1e-10, atol=1e-10)
    b = simulate_tray(cfg, tilt, t, theta0=0.2, thetadot0=2.5, rtol=1e-10, atol=1e-10,
                      method="bdf")
    uniform = np.linspace(0.0, 4.0, 4001)
    c = simulate_tray(cfg, tilt, uniform, theta0=0.2, thetadot0=2.5, rtol=1e-10, atol=1e-10)
    assert len(a.events) >= 1
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-7)
    # the 1 kHz uniform run passes through the same trajectory (cubic Hermite between
    # its samples, away from the bounces where thetadot jumps)
    k = np.clip(np.searchsorted(uniform, t) - 1, 0, uniform.size - 2)
    h = uniform[1] - uniform[0]
    u = (t - uniform[k]) / h
    herm = ((2 * u ** 3 - 3 * u ** 2 + 1) * c.theta[k] + (u ** 3 - 2 * u ** 2 + u) * h * c.theta_dot[k]
            + (-2 * u ** 3 + 3 * u ** 2) * c.theta[k + 1] + (u ** 3 - u ** 2) * h * c.theta_dot[k + 1])
    ev = np.array([e.time for e in c.events])
    clear = np.all(np.abs(t[:, None] - ev[None, :]) > 2 * h, axis=1)
    assert clear.sum() > 250
    np.testing.assert_allclose(a.theta[clear], herm[clear], atol=1e-7)


def test_auto_falls_back_to_rosenbrock_when_the_explicit_pair_fails(monkeypatch):
    from coretray_cli.errors import NoSolutionError
    from coretray_cli.tray import onestep

    original = onestep._Integrators.integrate

    def failing(self, x0, t, c, event_tol):
        if self.plugin == "erk":
            raise NoSolutionError("step budget exhausted")
        return original(self, x0, t, c, event_tol)

    monkeypatch.setattr(onestep._Integrators, "integrate", failing)
    cfg = make_cfg()
    t = np.linspace(0.0, 2.0, 401)
    res = simulate_tray(cfg, ConstantTilt(-0.1), t, theta0=0.3)
    assert res.stats["method"] == "rosenbrock"
    ref = simulate_tray(cfg, ConstantTilt(-0.1), t, theta0=0.3, method="bdf")
    np.testing.assert_allclose(res.theta, ref.theta, atol=1e-7)
    with pytest.raises(NoSolutionError):
        simulate_tray(cfg, ConstantTilt(-0.1), t, theta0=0.3, method="erk")


@pytest.mark.parametrize("method", ["auto", "bdf"])
def test_start_resting_at_an_end_then_leave(method):
    cfg = make_cfg()
    tilt = SineTilt(0.05, 0.1, 1.5)   # first pushes the ball into the upper end, then away
    t = np.linspace(0.0, 3.0, 601)
    res = simulate_tray(cfg, tilt, t, theta0=math.radians(80), method=method)
    assert [(e.kind, e.end) for e in res.events[:2]] == [("rest", "upper"), ("leave", "upper")]
    assert res.events[0].time == 0.0
    t_leave = res.events[1].time
    # leaves when the free acceleration at rest changes sign, as phi(t) dictates
    dyn = tray_dynamics(cfg)
    acc = dyn.theta_ddot_num(math.radians(80), 0.0, tilt.phi(t_leave), tilt.phi_dot(t_leave),
                             tilt.phi_ddot(t_leave), cfg.damping.c)[0]
    assert abs(acc) < 1e-6
    assert np.all(res.theta[t < t_leave] == math.radians(80))


def test_the_fig3b_designs_give_different_trajectories(repo):
    from coretray_cli.config.tray import load_tray
    names = ["fig3b_constant", "fig3b_cosine_30", "fig3b_cosine_60", "fig3b_large_radius"]
    t = np.linspace(0.0, 10.0, 2001)
    tilt = SineTilt(-0.1, 0.1, 4.2)
    theta = {n: simulate_tray(load_tray(repo / "configs" / "trays" / f"{n}.yaml"), tilt, t,
                              theta0=0.2).theta for n in names}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert np.max(np.abs(theta[a] - theta[b])) > math.radians(5), (a, b)
