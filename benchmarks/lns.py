"""Benchmark of ``lns`` (issue 6, part 1): quality against the proven optimum and the heuristics.

(a) On the suite (``data/suite``, :func:`cbpp_opt.datasets.suite_instances`): coverage of ``lns`` as a share of the proven ``milp``
    optimum (``milp`` through ``cbpp_opt.registry.solve``, time limit 120 s) and the runtime ratio
    lns / milp, per instance (median, mean) and of the totals (sum of lns times / sum of milp
    times). Goal: share >= 0.99 on average in under a tenth of the MILP's time.
(b) On 30x30 and 50x50 instances (back_and_forth and squarel, 4 moves, S = (0, 0),
    G = (n-1, n-1), fov 3, eps_s = pi/2, N_l = 0.5 and 1.0): ``lns`` (time limit 30 s) against the
    best of ``abe``, ``nbe``, ``apf``, ``dijkstra`` on the same instance. Goal: >= 5% more coverage.
    The table also shows :func:`cbpp_opt.engines.lattice_relaxations.upper_bound` on the 4-move *lattice*
    optimum: ``nbe`` and ``apf`` solve the any-angle problem, whose optimum may lie above it, and
    where the best heuristic is above the bound no lattice method can gain anything.
(c) The instances of (b) on the 8-move lattice (``moves: 8``, the same absolute ``eps_length`` as
    (b)'s 4-move instance: the same budget): ``abe`` and ``dijkstra`` (4 moves only) run on the
    4-move instance, ``nbe`` and ``apf`` (any-angle) on the 8-move one, against ``lns`` on 8 moves
    (time limit 30 s). The table shows :func:`cbpp_opt.engines.lattice_relaxations.upper_bound` of the 8-move lattice
    optimum, which is far above the 4-move one (diagonal steps sweep more area per unit length).

Prints Markdown tables; coverage is the evaluator's, times are medians over the seeds.

    python benchmarks/lns.py                      # all parts, 3 seeds
    python benchmarks/lns.py --only c --seeds 1
    python benchmarks/lns.py --only a --seeds 1
    python benchmarks/lns.py --only b --sizes 30 --seeds 1 --baseline-limit 60
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys

from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import suite_instances
from cbpp_opt.engines.lattice_relaxations import upper_bound
from cbpp_opt.instance import instance_from_dict
from cbpp_opt.registry import get
from cbpp_opt.registry import solve as _solve

BASELINES = ("abe", "nbe", "apf", "dijkstra")


def solve(*args, **kwargs):
    """``registry.solve`` with whatever the solvers print sent to stderr: stdout is the tables."""
    with stdout_to_stderr():
        return _solve(*args, **kwargs)


def grid_instance(kind: str, n: int, n_l: float):
    return instance_from_dict({
        "name": f"{kind[:2]}-{n}x{n}-m4-s90-nl{n_l}", "pattern": {"kind": kind, "width": n, "height": n},
        "start": [0, 0], "goal": [n - 1, n - 1], "fov": 3, "eps_length": (1 + n_l) * 2 * (n - 1),
        "eps_smoothness": math.pi / 2, "moves": 4})


def runs(instance, method, seeds, time_limit, params=None):
    """Results of ``method`` on ``instance``, one per seed (one in all for a deterministic method)."""
    use = seeds if get(method).stochastic else [None]
    return [solve(instance, method, seed=s, time_limit=time_limit, params=params) for s in use]


def part_a(seeds, lns_limit, params):
    print("## (a) suite: lns against the proven milp optimum\n")
    print("| instance | milp status | optimum | milp s | lns share (min / median) | lns s (median) | ratio |")
    print("|:--|:--|--:|--:|--:|--:|--:|")
    shares, ratios, t_lns, t_milp = [], [], 0.0, 0.0
    for inst in sorted(suite_instances(), key=lambda i: i.name):
        ref = solve(inst, "milp", time_limit=120)
        out = runs(inst, "lns", seeds, lns_limit, params)
        share = [r.coverage / ref.coverage for r in out]
        t = statistics.median(r.runtime_s for r in out)
        shares += share
        ratios.append(t / ref.runtime_s)
        t_lns, t_milp = t_lns + t, t_milp + ref.runtime_s
        print(f"| {inst.name} | {ref.status} | {ref.coverage:.4f} | {ref.runtime_s:.2f} | "
              f"{min(share):.4f} / {statistics.median(share):.4f} | {t:.2f} | {t / ref.runtime_s:.2f} |",
              flush=True)
    print(f"\nmean share {statistics.mean(shares):.4f} (min {min(shares):.4f}); runtime ratio "
          f"lns/milp: median {statistics.median(ratios):.3f}, mean {statistics.mean(ratios):.3f}; "
          f"ratio of the totals {t_lns:.2f} s / {t_milp:.2f} s = {t_lns / t_milp:.3f}\n")


def part_large(moves, seeds, sizes, lns_limit, baseline_limit, params):
    """(b) on 4 moves, (c) on 8 moves: the same grids and absolute ``eps_l``; on 8 moves the
    4-move-only ``abe`` and ``dijkstra`` run on the 4-move instance."""
    tag = "b" if moves == 4 else "c"
    print(f"## ({tag}) large grids on {moves} moves: lns against the best heuristic\n")
    print("| instance | " + " | ".join(f"{m} cov (s, status)" for m in BASELINES)
          + f" | best | {moves}-move lattice bound (gain at most) | lns cov (min / median) | lns s | gain |")
    print("|:--|" + "--:|" * (len(BASELINES) + 5))
    gains = []
    for n in sizes:
        for kind in ("back_and_forth", "squarel"):
            for n_l in (0.5, 1.0):
                inst4 = grid_instance(kind, n, n_l)
                inst = inst4 if moves == 4 else inst4.with_(moves=8, name=inst4.name.replace("-m4-", "-m8-"))
                cells, best = [], -math.inf
                for m in BASELINES:
                    on = inst if get(m).problem == "any-angle" or moves in get(m).moves else inst4
                    out = runs(on, m, seeds, baseline_limit)
                    cov = statistics.median(r.coverage if r.feasible else 0.0 for r in out)
                    t = statistics.median(r.runtime_s for r in out)
                    cells.append(f"{cov:.2f} ({t:.1f}, {'/'.join(sorted({r.status for r in out}))})")
                    best = max(best, cov)
                # a proven upper bound on the lattice optimum: no lattice walk (lns's) can beat it,
                # while the any-angle nbe and apf may
                lat = upper_bound(inst).value
                out = runs(inst, "lns", seeds, lns_limit, params)
                cov = [r.coverage if r.feasible else 0.0 for r in out]
                gain = statistics.median(cov) / best - 1.0
                gains.append(gain)
                print(f"| {inst.name} | " + " | ".join(cells) + f" | {best:.2f} | {lat:.2f} "
                      f"({100 * (lat / best - 1):+.1f}%) | {min(cov):.2f} / "
                      f"{statistics.median(cov):.2f} | {statistics.median(r.runtime_s for r in out):.1f} "
                      f"| {100 * gain:+.1f}% |", flush=True)
    print(f"\nmedian gain {100 * statistics.median(gains):+.1f}%, min {100 * min(gains):+.1f}%\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("a", "b", "c"))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 50])
    ap.add_argument("--lns-limit-a", type=float, default=30.0, help="lns time limit on the suite")
    ap.add_argument("--lns-limit", type=float, default=30.0, help="lns time limit on the large grids")
    ap.add_argument("--baseline-limit", type=float, default=None,
                    help="time limit of the heuristics in (b) (default: each method's own)")
    ap.add_argument("--param", action="append", default=[], help="lns KEY=VALUE")
    args = ap.parse_args(argv)
    params = dict(p.split("=", 1) for p in args.param)
    seeds = list(range(args.seeds))
    if args.only in (None, "a"):
        part_a(seeds, args.lns_limit_a, params)
    for part, moves in (("b", 4), ("c", 8)):
        if args.only in (None, part):
            part_large(moves, seeds, args.sizes, args.lns_limit, args.baseline_limit, params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
