"""Benchmark of `solve-gait`: one solve at TL = 0.3 m and the 45-point sweep, warm vs cold.

    python benchmarks/bench_solve_gait.py [--repeats 5] [--intervals 50] [--ps ps.h5]

Two problems: eq. (5) with valid strikes but without the single-swing constraint
(``--multi-swing --objective regularised``, t_f in [0.2, 4] s: the transcription's
speed, repeats and warm vs cold), and the default problem (one forward swing per
step, fastest step, the config's step-time bounds), one warm sweep with its
feasible count, t_f range and the time spent on step lengths that have no gait, on
the fixed mesh and with the default defect-driven mesh refinement (from N = 64 to
local_defect <= 1e-3: final N, rounds, defect, NLP sizes built and their build time).

Uses the bundled sample PS when it exists, else a periodic 5th-order fit of the
ball's round trip -0.17 cos(2 pi s) m (says which). Times are wall-clock seconds
of Ipopt (NLP evaluations included), medians over the repeats; the NLP is built
once (its build time is reported apart). Targets on 2 cores: warm sweep < 5 s at
N = 50 and >= 3x faster than cold.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from coretray_cli.config.biped import load_biped  # noqa: E402
from coretray_cli.gait.problem import GaitProblem  # noqa: E402
from coretray_cli.gait.ps import DEFAULT_PS, PelvisPath, load_ps  # noqa: E402
from coretray_cli.gait.collocation import DEFAULT_INTERVALS  # noqa: E402
from coretray_cli.gait.refine import MeshRefinement  # noqa: E402
from coretray_cli.gait.solve import GaitSolver, local_defect, parse_tl  # noqa: E402


def synthetic_ps(A: float = 0.17) -> PelvisPath:
    s = np.linspace(0.0, 1.0, 200)
    V = np.vander(s, 6, increasing=True)
    C = np.array([[0, 1, 1, 1, 1, 1], [0, 0, 2, 3, 4, 5]], float)
    K = np.block([[V.T @ V, C.T], [C, np.zeros((2, 2))]])
    c = np.linalg.solve(K, np.concatenate([V.T @ (-A * np.cos(2 * np.pi * s)), [0.0, 0.0]]))[:6]
    return PelvisPath(c, float("nan"), "periodic", f"synthetic -{A} cos(2 pi s)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cold-repeats", type=int, default=3)
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--ps", type=Path, default=None)
    args = ap.parse_args(argv)
    ps_path = args.ps or (REPO / DEFAULT_PS)
    ps = load_ps(ps_path) if ps_path.exists() else synthetic_ps()
    print(f"PS: {ps.source}")
    cfg_default = load_biped(REPO / "configs/biped/paper.yaml")
    cfg = cfg_default.model_copy(update={"step_time": (0.2, 4.0)})
    prob = GaitProblem(cfg, ps, single_swing=False, objective="regularised")
    t0 = time.perf_counter()
    gs = GaitSolver(prob, args.intervals)
    build = time.perf_counter() - t0
    tls = parse_tl("0.01:0.45:0.01")

    single = []
    for _ in range(args.repeats):
        sol = gs.solve(0.3, checks=False)
        single.append(sol.solve_time_s)
    sol03 = gs.solve(0.3)

    def sweep(warm: bool):
        t = time.perf_counter()
        sols = gs.sweep(tls, warm=warm, checks=False)
        return time.perf_counter() - t, sols

    warm_runs = [sweep(True) for _ in range(args.repeats)]
    cold_runs = [sweep(False) for _ in range(args.cold_repeats)]
    warm_t = statistics.median(r[0] for r in warm_runs)
    cold_t = statistics.median(r[0] for r in cold_runs)
    sols = warm_runs[-1][1]
    ok = [s.TL for s in sols if s.feasible and s.strike.valid]
    t_def = time.perf_counter()
    defects = [local_defect(prob, gs.tr, s.w) for s in sols]
    t_def = time.perf_counter() - t_def
    iters_w = [s.iterations for s in sols]
    gd = GaitSolver(prob, DEFAULT_INTERVALS)
    dflt = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        dsols = gd.sweep(tls, warm=True, checks=False)
        dflt.append(time.perf_counter() - t)
    ddef = max(local_defect(prob, gd.tr, s.w) for s in dsols)
    iters_c = [s.iterations for s in cold_runs[-1][1]]
    # the default problem: one forward swing, fastest step
    pd = GaitProblem(cfg_default, ps)
    gdd = GaitSolver(pd, args.intervals)
    t = time.perf_counter()
    dd = gdd.sweep(tls, warm=True, checks=False)
    dd_t = time.perf_counter() - t
    dd_ok = [s for s in dd if s.physically_valid]
    dd_bad = sum(s.solve_time_s for s in dd if not s.feasible)
    dd_tf = [s.t_f for s in dd_ok]
    dd_def = [local_defect(pd, gdd.tr, s.w) for s in dd_ok]
    # the default problem with the default mesh refinement (what `solve-gait` runs)
    gr = GaitSolver(pd, DEFAULT_INTERVALS, refinement=MeshRefinement())
    t = time.perf_counter()
    rr = gr.sweep(tls, warm=True)
    rr_t = time.perf_counter() - t
    rr_ok = [s for s in rr if s.physically_valid]
    rr_feas = [s for s in rr if s.feasible]
    rr_def = [s.local_defect for s in rr_feas]
    rr_n = [s.n_intervals for s in rr_feas]

    rows = [
        ("problem (rows up to targets)", "eq. (5) + valid strikes, no single-swing constraint, regularised, "
                                         "t_f in [0.2, 4] s"),
        ("mesh", f"N = {args.intervals} intervals, Hermite-Simpson, {gs.tr.nlp['x'].shape[0]} variables, "
                 f"{gs.tr.nlp['g'].shape[0]} constraints"),
        ("NLP build (once)", f"{build:.2f} s"),
        ("single solve TL = 0.3 (cold)", f"{statistics.median(single):.3f} s median of {args.repeats}, "
                                         f"{sol03.iterations} iterations, t_f = {sol03.t_f:.3f} s, "
                                         f"local_defect = {sol03.local_defect:.1e}"),
        ("45-point sweep, warm", f"{warm_t:.2f} s median of {args.repeats} "
                                 f"(iterations median {statistics.median(iters_w):.0f}, total {sum(iters_w)})"),
        ("45-point sweep, cold", f"{cold_t:.2f} s median of {args.cold_repeats} "
                                 f"(iterations median {statistics.median(iters_c):.0f}, total {sum(iters_c)})"),
        ("cold / warm", f"{cold_t / warm_t:.1f}x"),
        ("feasible with valid strikes", f"{len(ok)}/45" + (f", TL {min(ok):.2f}..{max(ok):.2f} m" if ok else "")),
        ("local_defect over the sweep", f"max {max(defects):.1e}, median {statistics.median(defects):.1e}, "
                                        f"< 1e-3 at {sum(d < 1e-3 for d in defects)}/45 ({t_def:.1f} s to check)"),
        (f"45-point sweep, warm, default N = {DEFAULT_INTERVALS}",
         f"{statistics.median(dflt):.2f} s median of {args.repeats}, max local_defect {ddef:.1e}, "
         f"{sum(s.feasible and s.strike.valid for s in dsols)}/45 valid"),
        ("targets", f"warm < 5 s: {'yes' if warm_t < 5 else 'NO'}; >= 3x: "
                    f"{'yes' if cold_t / warm_t >= 3 else 'NO'}"),
        (f"default problem, warm sweep N = {args.intervals}",
         f"{dd_t:.2f} s (one run; {dd_bad:.1f} s of it on TLs without a gait), "
         f"{len(dd_ok)}/45 physically valid" + (
             f", TL {min(s.TL for s in dd_ok):.2f}..{max(s.TL for s in dd_ok):.2f} m, t_f "
             f"{min(dd_tf):.2f}..{max(dd_tf):.2f} s, local_defect max {max(dd_def):.1e} median "
             f"{statistics.median(dd_def):.1e}" if dd_ok else "")),
        (f"default problem, warm sweep, refined from N = {DEFAULT_INTERVALS}",
         f"{rr_t:.2f} s (one run, checks and NLP builds {gr.build_time_s:.1f} s of sizes {gr.sizes_built} "
         f"included), {len(rr_feas)}/45 feasible, {len(rr_ok)}/45 physically valid" + (
             f", local_defect max {max(rr_def):.1e} median {statistics.median(rr_def):.1e}, "
             f"< 1e-3 at {sum(d <= 1e-3 for d in rr_def)}/{len(rr_feas)}, final N {min(rr_n)}..{max(rr_n)} "
             f"(median {statistics.median(rr_n):.0f}), rounds {sum(s.refinement_rounds for s in rr_feas)}"
             if rr_feas else "")),
    ]
    w = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{w}}  value")
    print("-" * (w + 60))
    for k, v in rows:
        print(f"{k:<{w}}  {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
