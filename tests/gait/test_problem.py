"""The gait problem: PS checks, options refused before any solve, the formulations of d_t, timing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.errors import InputError
from coretray_cli.gait.problem import GaitProblem, Timing, check_step_lengths, reachable_step_length
from coretray_cli.gait.ps import PelvisPath, load_ps
from coretray_cli.gait.solver import GaitSolver
from gait_checks import check_gait

REPO = Path(__file__).resolve().parents[2]
PAPER_VARIANT = dict(pelvis="level", timing=Timing("free", 0.0))


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/paper.yaml")


def test_load_ps_reads_fit_ps(ps_file):
    ps = load_ps(ps_file)
    assert ps.form == "periodic" and ps.cycle_duration == 2.5
    np.testing.assert_allclose(ps.mismatch(), (0.0, 0.0), atol=1e-9)
    s = np.linspace(0, 1, 11)
    np.testing.assert_allclose(ps(s), np.polynomial.polynomial.polyval(s, ps.coefficients), atol=1e-14)
    # a 5th-order periodic fit of -0.17 cos(2 pi s) follows it to ~1 cm
    assert np.abs(ps(s) + 0.17 * np.cos(2 * np.pi * s)).max() < 0.03


def test_load_ps_refuses_bad_files(tmp_path):
    from coretray_cli.io.artifacts import Dataset, write_artifact
    bad = write_artifact(tmp_path / "bad.h5", "fit-ps", {"coefficients": Dataset(np.ones(4), "m")})
    with pytest.raises(InputError, match="6 coefficients") as exc:
        load_ps(bad)
    assert exc.value.field == "coefficients"
    other = write_artifact(tmp_path / "other.h5", "track", {"theta": Dataset(np.ones(4), "rad")})
    with pytest.raises(InputError, match="expected fit-ps"):
        load_ps(other)


def test_non_periodic_ps_is_refused_with_the_tolerance_that_admits_it(cfg, tmp_path, ps_writer):
    ps = load_ps(ps_writer(tmp_path / "u.h5", periodic=False))
    dpos, dvel = ps.mismatch()
    assert abs(dpos) > 0.01
    # a free phase needs a periodic PS at all
    with pytest.raises(InputError, match="free phase needs a periodic PS"):
        GaitProblem(cfg, ps)
    with pytest.raises(InputError) as exc:
        GaitProblem(cfg, ps, timing=Timing("cycle", 0.0))
    msg = exc.value.message
    assert "PS(1) - PS(0)" in msg and "--ps-tolerance" in msg and str(tmp_path / "u.h5") in msg
    tol = float(msg.split("--ps-tolerance ")[1].split()[0])
    assert tol >= abs(dpos) / 2
    GaitProblem(cfg, ps, ps_tolerance=tol, timing=Timing("cycle", 0.0))              # admitted


def test_rate_mismatch_needs_tolerance_only_with_the_locked_rail(cfg, ps_fit):
    c2 = ps_fit(0.17) + np.array([0.0, 0.05, -0.05, 0, 0, 0])       # equal ends, unequal end slopes
    ps = PelvisPath(c2, 2.5, "unconstrained", "rate.h5")
    assert ps.mismatch()[0] == pytest.approx(0.0, abs=1e-12) and abs(ps.mismatch()[1]) > 0.09
    with pytest.raises(InputError, match="PS'\\(1\\) - PS'\\(0\\)"):
        GaitProblem(cfg, ps, timing=Timing("cycle", 0.0))
    GaitProblem(cfg, ps, impact="free_rail", timing=Timing("cycle", 0.0))


def test_ps_outside_rail_bounds_is_refused_unless_the_mount_is_free(cfg, ps_fit):
    ps = PelvisPath(ps_fit(0.28), 2.5, "periodic", "big.h5")
    with pytest.raises(InputError, match="outside the d_t bounds"):
        GaitProblem(cfg, ps)
    prob = GaitProblem(cfg, ps, mount="free")
    ex = prob.extras[prob.extra_index("offset")]
    lo, hi = ps.range()
    assert ex.lo == pytest.approx(cfg.bounds.d_t[0] - lo) and ex.hi == pytest.approx(cfg.bounds.d_t[1] - hi)
    with pytest.raises(InputError, match="more than the rail's range"):
        GaitProblem(cfg, PelvisPath(ps_fit(0.45), 2.5, "periodic", "huge.h5"), mount="free")


@pytest.mark.parametrize("kw, field, words", [
    ({"objective": "speed"}, "--objective", "unknown objective"),
    ({"pelvis": "spine"}, "--pelvis", "unknown pelvis model"),
    ({"timing": Timing(20.0)}, "--step-time", "outside the config's step_time"),
    ({"timing": Timing("cycle", 1.2)}, "--phase", "outside [0, 1)"),
    ({"timing": Timing("cycle", -0.1)}, "--phase", "outside [0, 1)"),
    ({"timing": Timing("cycle", "free", 3)}, "--steps-per-cycle", "1 or 2"),
    ({"ps_tolerance": -0.01}, "--ps-tolerance", ">= 0"),
    ({"ps_tolerance": 0.9}, "--ps-tolerance", "whole range"),
    ({"mount": "loose"}, "--mount", "config or free"),
    ({"impact": "sticky"}, "--impact", "locked_rail"),
])
def test_bad_options_are_refused_before_the_model_is_built(cfg, ps_file, kw, field, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")) as exc:
        GaitProblem(cfg, load_ps(ps_file), **kw)
    assert exc.value.field == field


def test_cycle_step_time_outside_the_bounds(cfg, ps_writer, tmp_path):
    ps = load_ps(ps_writer(tmp_path / "slow.h5", duration=25.0))
    with pytest.raises(InputError, match=r"T_c / K = 25 s is outside"):
        GaitProblem(cfg, ps)
    # two steps per round trip halve it, but 12.5 s is still beyond the 10 s bound
    with pytest.raises(InputError, match=r"T_c / K = 12.5 s"):
        GaitProblem(cfg, ps, timing=Timing("cycle", "free", 2))


def test_torso_needs_its_block(cfg, ps_file):
    bare = cfg.model_copy(update={"pelvis": cfg.pelvis.model_copy(update={"torso": None})})
    with pytest.raises(InputError, match="torso block") as exc:
        GaitProblem(bare, load_ps(ps_file), pelvis="torso")
    assert exc.value.field == "pelvis.torso"


def test_ps_none(cfg):
    with pytest.raises(InputError, match="no cycle"):
        GaitProblem(cfg, None)
    prob = GaitProblem(cfg, None, timing=Timing("free"))
    assert prob.extras == [] or all(e.name.startswith("s_") and e.name != "s_0" for e in prob.extras)
    assert prob.objective_name == "fastest"


def test_step_lengths_beyond_reach(cfg):
    assert reachable_step_length(cfg) == pytest.approx(2.0)
    with pytest.raises(InputError, match=r"0 < TL <= 2 m") as exc:
        check_step_lengths(cfg, [0.3, 5.0])
    assert exc.value.field == "--tl"
    slope = cfg.model_copy(update={"slope_deg": 10.0, "bounds": cfg.bounds.model_copy(update={"q_deg": (-60, 60)})})
    assert reachable_step_length(slope) == pytest.approx(2 * np.sin(np.radians(50)))
    check_step_lengths(slope, [1.5])
    with pytest.raises(InputError, match="beyond reach"):
        check_step_lengths(slope, [1.6])


def test_timing_and_phase(cfg, ps_file):
    ps = load_ps(ps_file)
    prob = GaitProblem(cfg, ps)
    assert prob.fixed_step_time == 2.5 and prob.objective_name == "effort" and prob.wraps
    assert [e.name for e in prob.extras] == ["s_0", "s_a0", "s_r0"]
    e = np.array([0.7, 0.0, 1.0])
    # the path's phase runs on from s_0 and wraps at 1, on the smooth periodic path through PS
    assert float(prob.sigma(0.5, 0, e)) == pytest.approx(1.2)
    assert float(prob.d_des(1.2, e)) == pytest.approx(cfg.mount_offset + ps.periodic(0.2), abs=1e-12)
    assert float(prob.d_des(1.2, e)) == pytest.approx(cfg.mount_offset + ps(0.2), abs=1e-4)
    # C2 through the wrap, also where a quintic's second derivative jumps (the sample PS's by 0.28)
    assert ps.periodic(1.0 - 1e-9, 2) == pytest.approx(ps.periodic(1e-9, 2), abs=1e-6)
    jumpy = PelvisPath(ps.coefficients + 0.05 * np.array([0, 0, 0, 1, -2, 1]), 2.5, "periodic", "j")   # + s^3 (1 - s)^2
    assert abs(jumpy(1.0, 2) - jumpy(0.0, 2)) > 0.09 and jumpy.mismatch() == pytest.approx((0, 0), abs=1e-12)
    assert jumpy.periodic(1.0 - 1e-9, 2) == pytest.approx(jumpy.periodic(1e-9, 2), abs=1e-6)
    assert jumpy.periodic_series()[2] < 1e-3
    two = GaitProblem(cfg, ps, timing=Timing("cycle", "free", 2))
    assert two.fixed_step_time == 1.25 and [x.name for x in two.extras][-4:] == ["s_a0", "s_r0", "s_a1", "s_r1"]
    assert float(two.sigma(0.5, 1, np.r_[0.1, np.zeros(4)])) == pytest.approx(0.1 + 0.75)
    assert two.time_scale(1.25) == pytest.approx(1.0) and prob.time_scale(1.25) == pytest.approx(2.0)
    free = GaitProblem(cfg, ps, **PAPER_VARIANT)
    assert free.fixed_step_time is None and free.objective_name == "fastest" and not free.wraps


@pytest.mark.parametrize("pelvis", ["level", "bisecting", "torso"])
def test_implicit_dynamics_and_rail_force(cfg, ps_file, pelvis):
    """The residual vanishes at the explicit accelerations with the rail force the prescribed path
    needs, and these drive the full model along the path."""
    prob = GaitProblem(cfg, load_ps(ps_file), pelvis=pelvis)
    fn, mdl = prob.functions, prob.model
    rng = np.random.default_rng(3)
    e = np.array([0.3, 0.0, 1.0])
    for _ in range(5):
        x = rng.uniform(-0.5, 0.5, prob.nx)
        u_hip = rng.uniform(-5, 5, prob.nu - 1)
        s, tf = rng.uniform(0, 1), 2.5
        sig = 0.3 + s                  # the free phase: the smooth periodic path through PS
        d = [cfg.mount_offset + prob.ps.periodic(sig), prob.ps.periodic(sig, 1) / tf,
             prob.ps.periodic(sig, 2) / tf ** 2]
        zdot, u2, _ = (np.asarray(v).ravel() for v in mdl.rail(x, u_hip, d))
        u = np.r_[u_hip, u2]
        f = np.asarray(fn["f"](x, u, s, tf, e, 0)).ravel()
        np.testing.assert_allclose(f, zdot, atol=1e-12)
        a = f[prob.na:]
        np.testing.assert_allclose(np.asarray(fn["dynamics"](x, u, a, s, tf, e, 0)).ravel(), 0.0, atol=1e-9)
        # a wrong rail force leaves the rail's equation unbalanced
        assert np.abs(np.asarray(fn["dynamics"](x, u + np.r_[np.zeros(prob.nu - 1), 1.0], a, s, tf, e, 0))).max() > 0.5
        xf, uf, _, _, dd, qdd = (np.asarray(v).ravel() for v in fn["full"](x, u, a, s, tf, e, 0))
        xdot = np.asarray(mdl.xdot(xf, uf)).ravel()
        np.testing.assert_allclose(xdot[prob.nq:], qdd, atol=1e-8)
        assert xdot[-1] == pytest.approx(d[2], abs=1e-8)
        assert dd[0] == pytest.approx(d[0], abs=1e-12)


def test_tolerance_formulation_solves_within_the_band(cfg, tmp_path, ps_writer):
    ps = load_ps(ps_writer(tmp_path / "u.h5", periodic=False))
    prob = GaitProblem(cfg, ps, ps_tolerance=0.02, **PAPER_VARIANT, single_swing=False, objective="regularised")
    sol = GaitSolver(prob, 16).solve(0.3, checks=False)
    assert sol.feasible and sol.strike.valid
    check_gait(prob, sol)


def test_free_rail_gait(cfg, ps_file):
    fast = cfg.model_copy(update={"step_time": (0.2, 4.0)})
    prob = GaitProblem(fast, load_ps(ps_file), impact="free_rail", single_swing=False, objective="regularised",
                       **PAPER_VARIANT)
    sol = GaitSolver(prob, 32).solve(0.3)
    assert sol.feasible and sol.strike.valid
    assert sol.local_defect < 1e-2                 # a real motion of the model, not of the transcription
    check_gait(prob, sol)


def test_initial_guesses(cfg, ps_file):
    prob = GaitProblem(cfg, load_ps(ps_file), **PAPER_VARIANT)
    x0, xf, tf = prob.initial_guess()
    np.testing.assert_allclose(x0, [-0.17, 0.34, 0.25, 1.45, 0.53, -0.39])
    np.testing.assert_allclose(xf, [0.34, -0.17, 0.25, 1.66, -3.25, -0.42])
    assert tf == pytest.approx(0.51 / 1.555)
    # the mirrored postures of a step length, at the ball's clock; a torso upright
    torso = GaitProblem(cfg, load_ps(ps_file), pelvis="torso")
    x0, xf, tf = torso.initial_guess(0.3)
    a = np.arcsin(0.15)
    np.testing.assert_allclose(x0[:4], [-a, a, 0.0, cfg.mount_offset])
    np.testing.assert_allclose(xf[:4], [a, -a, 0.0, cfg.mount_offset])
    np.testing.assert_allclose(x0[4:6], [2 * a / tf, -2 * a / tf])
    assert tf == pytest.approx(2.5)


def test_a_fixed_phase_that_wraps_needs_a_periodic_ps(cfg, tmp_path, ps_writer):
    """A phase other than 0 runs the path past its end within the step: a PS whose ends differ
    would be replaced by its smooth periodic fit, a path the user never gave."""
    ps = load_ps(ps_writer(tmp_path / "u.h5", periodic=False))
    dpos, _ = ps.mismatch()
    with pytest.raises(InputError, match="a phase of 0.3 needs a periodic PS"):
        GaitProblem(cfg, ps, ps_tolerance=abs(dpos), timing=Timing("cycle", 0.3))


def test_the_elastic_check_of_a_non_periodic_ps_keeps_the_users_tolerance(cfg, tmp_path, ps_writer):
    """The check problem is built with the tolerance that admitted the PS, not a smaller one."""
    from coretray_cli.gait.collocation import HermiteSimpson
    from coretray_cli.gait.elastic import ElasticSolver
    from coretray_cli.gait.refine import MeshRefinement

    ps = load_ps(ps_writer(tmp_path / "u.h5", periodic=False))
    tol = 0.55 * abs(ps.mismatch()[0])
    prob = GaitProblem(cfg, ps, ps_tolerance=tol, timing=Timing("cycle", 0.0))
    es = ElasticSolver(prob, HermiteSimpson(8), MeshRefinement())
    assert es.check.problem.ps_tolerance == pytest.approx(tol)


def test_free_rail_rate_condition_is_the_next_steps_start(cfg, ps_fit):
    """With d_t prescribed exactly and the free-rail impact, the rail's rate after the strike is the
    path's rate where the next step starts: PS'(0) for a phase-0 cycle, not PS'(1)."""
    base = ps_fit(0.17) + np.array([0.0, 0.05, -0.05, 0, 0, 0])       # PS'(1) != PS'(0)
    delta = 0.03
    moved = base + np.array([0.0, delta, -2 * delta, delta, 0, 0])  # same PS(1), PS'(1); PS'(0) + delta
    out = []
    for c in (base, moved):
        prob = GaitProblem(cfg, PelvisPath(c, 2.5, "unconstrained", "rate.h5"), impact="free_rail",
                           timing=Timing("cycle", 0.0))
        B = prob.boundary
        x0, xf = np.zeros(B.size1_in(0)), np.zeros(B.size1_in(1))
        xf[:prob.nx // 2] = [-0.15, 0.15][: prob.nx // 2]
        xf[prob.nx // 2:] = [0.5, -0.3][: prob.nx - prob.nx // 2]
        g, _ = B(x0, xf, 2.5, 0.3, np.zeros(B.size1_in(4)), 0)
        out.append(float(np.array(g).ravel()[-1]))
    # the pre-strike state is the same, so only the next start's path rate differs: delta / t_f
    assert out[1] - out[0] == pytest.approx(delta / 2.5, rel=1e-9)
