"""Benchmark of `solve-gait`: the compass gait sweep warm vs cold, and the physical default's sweep.

    python benchmarks/bench_solve_gait.py [--repeats 3] [--cold-repeats 1] [--only compass|default|torso]

1. **Compass gait** (`--ps none`, the mass at the hip: mount offset 0), a 45-point TL sweep
   0.01:0.45:0.01 at N = 50 with t_f free in [0.2, 2] s on level ground and the paper's constant
   objective (feasibility), warm-started against cold starts side by side. For scale (context, not
   a measurement here): Drake 1.58's DirectCollocation solves that same 2-DOF sweep in 10.4 s with
   IPOPT and 3.3 s with SNOPT on a machine of this size.
2. **The physical default** on the bundled PS (bisecting pelvis, t_f = the PS's round trip, the
   ball's phase free, one forward swing, effort objective, mesh refinement to local_defect <= 1e-3):
   the 45-point sweep as `solve-gait --tl 0.01:0.45:0.01` runs it, NLP builds included. Target:
   under 60 s on 2 cores.
3. **The torso model**, the same sweep with `--pelvis torso`.

Times are wall-clock seconds of the whole call (NLP builds, checks and elastic answers included,
the build time stated apart), medians over the repeats; CPU seconds beside them, since on a
loaded machine the wall time says more about the load than about coretray.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from coretray_cli.commands.parsing import parse_tl  # noqa: E402
from coretray_cli.config.biped import load_biped  # noqa: E402
from coretray_cli.gait.collocation import HermiteSimpson  # noqa: E402
from coretray_cli.gait.problem import GaitProblem, Timing  # noqa: E402
from coretray_cli.gait.ps import DEFAULT_PS, load_ps  # noqa: E402
from coretray_cli.gait.refine import MeshRefinement  # noqa: E402
from coretray_cli.gait.solver import GaitSolver  # noqa: E402
from coretray_cli.gait.stage import run_solve_gait  # noqa: E402
from coretray_cli.gait.sweep import sweep  # noqa: E402

TLS = parse_tl("0.01:0.45:0.01")


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def compass(args) -> list[tuple[str, str]]:
    cfg = load_biped(REPO / "configs/biped/paper.yaml").model_copy(update={"mount_offset": 0.0,
                                                                          "step_time": (0.2, 2.0)})
    prob = GaitProblem(cfg, None, timing=Timing("free"), objective="feasibility")
    wall, cpu, gs = timed(lambda: GaitSolver(prob, 50, method=HermiteSimpson(50)))
    for mode in ("cold", "fast", "warm"):
        gs.cache.solver(50, mode)
    build = gs.build_time_s
    warm = [timed(lambda: sweep(gs, TLS, warm=True, checks=False, elastic=False, second_pass=False))
            for _ in range(args.repeats)]
    cold = [timed(lambda: sweep(gs, TLS, warm=False, checks=False, elastic=False))
            for _ in range(args.cold_repeats)]
    w_t, c_t = statistics.median(r[0] for r in warm), statistics.median(r[0] for r in cold)
    sols = warm[-1][2].solutions
    ok = [s for s in sols if s.physically_valid]
    defects = [gs.cache.on_mesh(s.nodes).local_defect(s.w) for s in ok]
    return [
        ("compass gait (--ps none, mass at the hip)", f"N = 50, t_f in [0.2, 2] s, objective feasibility, "
                                                      f"{gs.tr.nlp['x'].shape[0]} variables"),
        ("  NLP build (once)", f"{build:.2f} s"),
        ("  45-point sweep, warm", f"{w_t:.2f} s median of {args.repeats} (CPU {warm[-1][1]:.2f} s), "
                                   f"{len(ok)}/45 valid, iterations {sum(s.iterations for s in sols)}"),
        ("  45-point sweep, cold", f"{c_t:.2f} s median of {args.cold_repeats} (CPU {cold[-1][1]:.2f} s), "
                                   f"{sum(s.physically_valid for s in cold[-1][2].solutions)}/45 valid"),
        ("  cold / warm", f"{c_t / w_t:.1f}x"),
        ("  warm vs Drake 1.58 (IPOPT 10.4 s, SNOPT 3.3 s)", f"{10.4 / w_t:.1f}x, {3.3 / w_t:.1f}x"),
        ("  local_defect", f"max {max(defects):.1e}" if defects else "-"),
    ]


def physical(args, pelvis: str) -> list[tuple[str, str]]:
    cfg = load_biped(REPO / "configs/biped/paper.yaml")
    ps = load_ps(args.ps or (REPO / DEFAULT_PS))
    prob = GaitProblem(cfg, ps, pelvis=pelvis)
    runs = [timed(lambda: run_solve_gait(prob, TLS, refinement=MeshRefinement())) for _ in range(args.repeats)]
    wall = statistics.median(r[0] for r in runs)
    run = runs[-1][2]
    c = run.counts()
    valid = [s for s in run.solutions if run.valid(s)]
    u1 = [float(abs(s.u[:, :-1]).max()) for s in valid]
    el = [a for a in run.elastic.values() if a.found]
    return [
        (f"physical default, pelvis {pelvis}", f"bundled PS, t_f = T_c = {prob.cycle_duration:.3f} s, phase free, "
                                               f"effort, refined to local_defect <= 1e-3 from N = 64"),
        ("  45-point sweep", f"{wall:.1f} s median of {args.repeats} (CPU {runs[-1][1]:.1f} s; NLP builds "
                             f"{run.build_time_s:.1f} s of sizes {run.sizes_built}); target < 60 s: "
                             f"{'yes' if wall < 60 else 'NO'}"),
        ("  answers", f"{c['n_valid']}/45 checked gaits, {c['n_elastic']} elastic answers "
                      f"({c['n_elastic_verified']} verified), {c['n_no_answer']} without an answer"),
        ("  gaits", (f"hip torque {min(u1):.2f}..{max(u1):.2f} N m, local_defect max "
                     f"{max(s.local_defect for s in valid):.1e}, N {min(s.n_intervals for s in valid)}.."
                     f"{max(s.n_intervals for s in valid)}") if valid else "-"),
        ("  elastic", (f"ps_deviation_needed {1e3 * min(a.ps_deviation_needed for a in el):.1f}.."
                       f"{1e3 * max(a.ps_deviation_needed for a in el):.1f} mm") if el else "-"),
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cold-repeats", type=int, default=1)
    ap.add_argument("--ps", type=Path, default=None)
    ap.add_argument("--only", choices=("compass", "default", "torso"), default=None)
    args = ap.parse_args(argv)
    rows = []
    if args.only in (None, "compass"):
        rows += compass(args)
    if args.only in (None, "default"):
        rows += physical(argparse.Namespace(**{**vars(args), "repeats": 1}), "bisecting")
    if args.only in (None, "torso"):
        rows += physical(argparse.Namespace(**{**vars(args), "repeats": 1}), "torso")
    w = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{w}}  value")
    print("-" * (w + 60))
    for k, v in rows:
        print(f"{k:<{w}}  {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
