"""Benchmark of the paper's four heuristics (issue 4): wall time and share of the proven optimum.

1. Wall time: the median ``runtime_s`` (as measured by ``registry.solve``, re-scoring excluded) of
   ``abe``, ``nbe``, ``apf`` and ``dijkstra`` with their default parameters (paper Table I) over
   ``--runs`` seeds on the two 11x11 paper scenarios (Back and Forth, Squarel; S = (0, 0),
   G = (10, 10), fov 3, eps_l = 28, eps_s = pi/2, 4 moves), with their median coverage and rise.
2. Share of the optimum: on the 4-move instances of the small suite (``data/suite``), the median
   over ``--share-runs`` seeds of ``coverage / proven lattice optimum`` for ``abe`` and ``nbe``; the
   optimum comes from an exact method (``--exact``, default ``milp``) via ``registry.solve`` when
   it is registered and proves optimality within ``--exact-time-limit``, else the column says
   ``n/a``. NBE solves the any-angle problem, whose optimum is at least the lattice one, so its share
   may exceed 1.

3. The genetic algorithms against their code before issue 22 (``--ga``, alone with
   ``--skip-timing --skip-share``): on the four paper scenarios (``data/paper``) with the paper's
   parameters, the median seconds a run of ABE and NBE of today's code and of the whole package
   before issue 22 (commit ``_ga_timing.BEFORE``, its evaluator included, read from git by
   ``_baseline.py``; interleaved seed by seed, in one process), their ratio, the
   seconds the evaluator alone needs for the candidates the new code scored, and the ratio
   new / evaluator (:mod:`_ga_timing`).

    python benchmarks/heuristics.py [--runs 5] [--share-runs 3] [--skip-share]
    python benchmarks/heuristics.py --ga --skip-timing --skip-share [--runs 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import paper_instances, suite_instances
from cbpp_opt.registry import get
from cbpp_opt.registry import solve as _solve
HEURISTICS = ("abe", "nbe", "apf", "dijkstra")
GOALS = {"abe": 1.0, "nbe": 2.0, "apf": 0.1, "dijkstra": 0.1}


def paper_scenarios():
    """The two 11x11 paper scenarios of ``data/paper`` (built by :mod:`cbpp_opt.datasets`)."""
    return [i for i in paper_instances() if i.name.endswith("-11x11")]


def solve(*args, **kwargs):
    """``registry.solve`` with whatever the solvers print sent to stderr: stdout is the tables."""
    with stdout_to_stderr():
        return _solve(*args, **kwargs)


def _median(xs):
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return statistics.median(xs) if xs else float("nan")


def timing(runs: int) -> None:
    print(f"## Wall time on the 11x11 paper scenarios (median of {runs} seeds)\n")
    print("| method | scenario | median s | goal s | median coverage | median rise | feasible |")
    print("|---|---|---|---|---|---|---|")
    for inst in paper_scenarios():
        for m in HEURISTICS:
            seeds = range(runs) if m in ("abe", "nbe") else range(min(runs, 3))
            rs = [solve(inst, m, seed=s) for s in seeds]
            print(f"| {m} | {inst.name} | {_median([r.runtime_s for r in rs]):.3f} | {GOALS[m]} | "
                  f"{_median([r.coverage for r in rs]):.2f} | {_median([r.rise for r in rs]):.3f} | "
                  f"{sum(r.feasible for r in rs)}/{len(rs)} |", flush=True)
    print()


def share(runs: int, exact: str, exact_limit: float) -> None:
    print(f"## Share of the proven lattice optimum, 4-move suite instances (median of {runs} seeds)\n")
    try:
        get(exact)
        have_exact = True
    except Exception:
        have_exact = False
    print(f"| instance | optimum ({exact}) | abe share | nbe share | abe s | nbe s |")
    print("|---|---|---|---|---|---|")
    totals = {"abe": [], "nbe": []}
    for inst in sorted(suite_instances(), key=lambda i: i.name):
        if inst.moves != 4:
            continue
        opt = None
        if have_exact:
            r = solve(inst, exact, time_limit=exact_limit)
            opt = r.coverage if r.status == "optimal" else None
        cells, times = {}, {}
        for m in ("abe", "nbe"):
            rs = [solve(inst, m, seed=s) for s in range(runs)]
            times[m] = _median([r.runtime_s for r in rs])
            if opt:
                sh = _median([(r.coverage if r.feasible else 0.0) / opt for r in rs])
                totals[m].append(sh)
                cells[m] = f"{sh:.3f}"
            else:
                cells[m] = "n/a"
        print(f"| {inst.name} | {'n/a' if opt is None else f'{opt:.3f}'} | {cells['abe']} | "
              f"{cells['nbe']} | {times['abe']:.2f} | {times['nbe']:.2f} |", flush=True)
    for m, xs in totals.items():
        print(f"\n{m}: mean share {statistics.fmean(xs):.3f} over {len(xs)} instances" if xs
              else f"\n{m}: share unavailable (no proven optimum)")
    print()


def ga_against_today(runs: int) -> None:
    import _ga_timing

    print(f"## ABE and NBE against their code before issue 22, paper scenarios, paper parameters "
          f"(median of {runs} seeds)\n")
    print(_ga_timing.HEADER)
    for method in ("abe", "nbe"):
        for inst in paper_instances():
            r = _ga_timing.compare(method, inst, range(runs))
            print(_ga_timing.row(method, inst.name, r), flush=True)
    print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--share-runs", type=int, default=3)
    ap.add_argument("--exact", default="milp")
    ap.add_argument("--exact-time-limit", type=float, default=120.0)
    ap.add_argument("--skip-share", action="store_true")
    ap.add_argument("--skip-timing", action="store_true")
    ap.add_argument("--ga", action="store_true",
                    help="ABE and NBE against the code before issue 22 (section 3)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if not args.skip_timing:
        timing(args.runs)
    if not args.skip_share:
        share(args.share_runs, args.exact, args.exact_time_limit)
    if args.ga:
        ga_against_today(args.runs)
    print(f"(total {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
