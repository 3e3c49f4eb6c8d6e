"""Benchmark: `simulate_tray` (casadi CVODES) against scipy `solve_ivp` with a numpy rhs.

    python benchmarks/bench_simulate_tray.py [--repeats N]

Two 60 s hall logs at 200 Hz (quantised to hall counts, with sub-count noise)
drive the hardware tray: "swing", a tilt that rocks the ball without reaching
the ends, and "end to end", a tilt at twice the swing frequency that pumps the
ball into the end stops (about 30 bounces). The reference is `simulate_tray` at
rtol = atol = 1e-12 (cross-checked against scipy DOP853 at 1e-12). Each solver
is tuned to the loosest tolerance whose theta stays within 1e-6 rad of the
reference on all 12 000 output samples, then timed (CPU time of this process,
best of N runs; wall time is in the notes).

The scipy baseline integrates the same equations (MODEL.md §1, typed by hand in
numpy/math for the circular tray with constant alpha), the same smoothed tilt
spline and the same tray-end events (terminal events, restart with
thetadot -> -e thetadot).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from coretray_cli.config.tray import load_tray  # noqa: E402
from coretray_cli.tray.dynamics import tray_dynamics  # noqa: E402
from coretray_cli.tray.simulate import simulate_tray  # noqa: E402
from coretray_cli.tray.tilt import SmoothTilt, counts_to_phi, phi_to_counts  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ACCURACY = 1e-6  # rad
TOLERANCES = [1e-6, 5e-7, 2e-7, 1e-7, 5e-8, 2e-8, 1e-8, 5e-9, 2e-9, 1e-9, 5e-10, 2e-10, 1e-10]


SCENARIOS = {
    # name: (mean tilt (rad), amplitude (rad), tilt frequency / swing frequency)
    "swing": (-0.12, 0.03, 0.7),
    "end to end": (-0.1, 0.1, 2.0),
}


def make_log(cfg, scenario="end to end", duration=60.0, rate=200.0, seed=7):
    """Hall-count tilt log ``(t, phi)`` of a scenario (see SCENARIOS)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    phi0, amp, ratio = SCENARIOS[scenario]
    omega = tray_dynamics(cfg).small_oscillation_omega(phi0)
    phi = phi0 + amp * np.sin(ratio * omega * t)
    counts = phi_to_counts(phi + rng.normal(0.0, 0.3 * cfg.hall.rad_per_count, t.size), cfg.hall)
    return t, counts_to_phi(counts, cfg.hall)


class NumpyTray:
    """MODEL.md §1 for the circular tray and constant alpha, in plain numpy/math."""

    def __init__(self, cfg, tilt):
        self.m, self.R_B, self.K = cfg.ball.mass, cfg.ball.radius, cfg.ball.K
        self.R, self.h, self.g = cfg.tray.R, cfg.tray.h, cfg.gravity
        self.sec = 1.0 / math.cos(math.radians(cfg.tray.alpha.value_deg))
        self.e = cfg.tray.restitution
        self.lo, self.hi = cfg.tray.theta_limits
        self.s0, self.s1, self.s2 = tilt.spline, tilt._d1, tilt._d2
        m, R, R_B, K = self.m, self.R, self.R_B, self.K
        self.M11 = m * R * R * (R_B * R_B + K * K * self.sec ** 2) / (R_B * R_B)
        self.k12 = m * R * (self.h + K * K * self.sec / R_B)

    def rhs(self, t, y, c):
        th, thd = y
        phi, phid, phidd = float(self.s0(t)), float(self.s1(t)), float(self.s2(t))
        s, co = math.sin(th), math.cos(th)
        m, R, g = self.m, self.R, self.g
        M12 = self.k12 * s
        dM22 = -2.0 * m * R * R * (1.0 + co) * s
        G1 = -m * g * R * s * math.sin(phi)
        return [thd, (-c * thd + 0.5 * dM22 * phid * phid - G1 - M12 * phidd) / self.M11]

    def simulate(self, t_eval, theta0, c, tol, method):
        lo, hi = self.lo, self.hi

        def ev_lo(t, y, c):
            return y[0] - lo

        def ev_hi(t, y, c):
            return y[0] - hi

        ev_lo.terminal = ev_hi.terminal = True
        ev_lo.direction, ev_hi.direction = -1, 1
        t0, y0 = t_eval[0], [theta0, 0.0]
        out_t, out_y, n_events, nfev = [t_eval[:1]], [np.array([[theta0], [0.0]])], 0, 0
        while True:
            sel = t_eval[t_eval > t0]
            r = solve_ivp(self.rhs, (t0, t_eval[-1]), y0, method=method, t_eval=sel, rtol=tol,
                          atol=tol, events=[ev_lo, ev_hi], args=(c,))
            nfev += r.nfev
            out_t.append(r.t)
            out_y.append(r.y)
            if r.status != 1:
                break
            k = 0 if len(r.t_events[0]) else 1
            t0, ye = float(r.t_events[k][0]), r.y_events[k][0]
            y0 = [lo if k == 0 else hi, -self.e * ye[1]]
            n_events += 1
        return np.concatenate(out_y, axis=1)[0], n_events, nfev


def best_time(fn, repeats):
    """Best CPU and wall time (s) of ``repeats`` runs, and the last result."""
    cpu, wall, out = [], [], None
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return min(cpu), min(wall), out


def _ours_best(rows):
    return min(r[3] for r in rows if r[0].startswith("simulate_tray"))


def tune(run, ref, tolerances=TOLERANCES):
    """Loosest tolerance whose max |theta - ref| <= ACCURACY."""
    err = math.inf
    for tol in tolerances:
        theta = run(tol)[0]
        err = float(np.max(np.abs(theta - ref)))
        if err <= ACCURACY:
            return tol, err
    return tolerances[-1], err


def scenario(cfg, name, repeats):
    """Time every solver on one scenario; return the table rows and a summary line."""
    t, phi = make_log(cfg, name)
    c, theta0 = cfg.damping.c, 0.1
    c0 = time.process_time()
    tilt = SmoothTilt(t, phi)
    t_smooth = time.process_time() - c0
    c0 = time.process_time()
    ref = simulate_tray(cfg, tilt, t, theta0, c=c, rtol=1e-12, atol=1e-12)
    t_first = time.process_time() - c0
    kinds = {e.kind for e in ref.events}
    assert kinds <= {"bounce"}, kinds  # the scipy baseline models bounces only
    numpy_tray = NumpyTray(cfg, tilt)
    check, _, _ = numpy_tray.simulate(t, theta0, c, 1e-12, "DOP853")
    cross = float(np.max(np.abs(check - ref.theta)))

    rows = []
    for method in ("auto", "rosenbrock", "adams", "bdf"):
        def run(tol, method=method, derived=False):
            r = simulate_tray(cfg, tilt, t, theta0, c=c, rtol=tol, atol=tol, method=method,
                              derived=derived)
            return r.theta, len(r.events)
        tol, err = tune(run, ref.theta)
        cpu, wall, (_, n_ev) = best_time(lambda: run(tol), repeats)
        cpu_all, _, _ = best_time(lambda: run(tol, derived=True), repeats)
        label = {"auto": "erk (default auto)", "rosenbrock": "rosenbrock",
                 "adams": "CVODES adams", "bdf": "CVODES bdf"}[method]
        rows.append((f"simulate_tray {label}", tol, err, cpu, n_ev,
                     f"wall {wall * 1e3:.1f} ms; {cpu_all * 1e3:.1f} ms with tau, position"))
    for method in ("RK45", "DOP853", "LSODA"):
        def run(tol, method=method):
            return numpy_tray.simulate(t, theta0, c, tol, method)
        tol, err = tune(run, ref.theta)
        cpu, wall, (_, n_ev, nfev) = best_time(lambda: run(tol), max(1, repeats // 2))
        rows.append((f"solve_ivp {method} numpy rhs", tol, err, cpu, n_ev,
                     f"wall {wall * 1e3:.1f} ms; {nfev} rhs calls"))
    head = (f"{name}: {t.size} samples, {len(ref.events)} bounces, theta in "
            f"[{math.degrees(ref.theta.min()):.0f}, {math.degrees(ref.theta.max()):.0f}] deg; "
            f"smoothing {t_smooth * 1e3:.1f} ms; reference (first call, casadi build included) "
            f"{t_first:.2f} s; reference vs scipy DOP853 at 1e-12: {cross:.1e} rad")
    return rows, head


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per solver (best is kept)")
    args = ap.parse_args(argv)
    cfg = load_tray(ROOT / "configs" / "trays" / "hardware.yaml")
    print(f"accuracy target: max |theta - theta_ref| <= {ACCURACY:g} rad over all samples; "
          f"CPU time, best of {args.repeats} runs\n")
    for name in SCENARIOS:
        rows, head = scenario(cfg, name, args.repeats)
        print(head)
        title = (f"{'solver':30s} {'tol':>7s} {'max err (rad)':>14s} {'cpu (ms)':>9s} "
                 f"{'x slower':>9s} {'events':>7s}  note")
        print(title)
        print("-" * len(title))
        ours = min(r[3] for r in rows if r[0].startswith("simulate_tray"))
        theirs = min(r[3] for r in rows if r[0].startswith("solve_ivp"))
        for solver, tol, err, cpu, n_ev, note in rows:
            print(f"{solver:30s} {tol:7.0e} {err:14.2e} {cpu * 1e3:9.1f} {cpu / ours:9.1f} "
                  f"{n_ev:7d}  {note}")
        print(f"speed-up of simulate_tray over the fastest solve_ivp: {theirs / ours:.1f}x\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
