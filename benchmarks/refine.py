"""Benchmark of ``refine`` (issue 6, part 3): coverage gained over the base path, and the cost.

On the paper scenarios (``data/paper``, :func:`cbpp_opt.datasets.paper_instances`: the 11x11 Back and Forth and Squarel ones and the two
11x15 Fig. 4 ones; fov 3, eps_l = 28, eps_s = pi/2, 4 moves), for every base in ``--bases``
(default nbe, apf, abe, dijkstra) and seed in ``0 .. --seeds - 1`` (one seed for the deterministic
bases apf and dijkstra), the base runs alone through ``registry.solve`` and then ``refine`` runs with
``base=<that method>`` and the same seed; ``refine`` runs the base itself with that seed, so it
starts from the same path (unless a time limit cuts the base short). Every figure is the
evaluator's; the script asserts that no refined path is infeasible or worse than its base.

Per base and instance the table gives the medians over seeds of the base coverage, the refined
coverage, the gain ``refined / base - 1`` and the runtimes (``runtime_s`` of ``registry.solve``;
``refine`` includes its own run of the base), and how many runs kept the base path. The last lines
give, per base, the mean over instances of the median gain (goal: at least 2% on average).

    python benchmarks/refine.py [--seeds 3] [--bases nbe,apf,abe,dijkstra] [--param KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys

from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import paper_instances
from cbpp_opt.registry import get
from cbpp_opt.registry import solve as _solve


def solve(*args, **kwargs):
    """``registry.solve`` with whatever the solvers print sent to stderr: stdout is the table."""
    with stdout_to_stderr():
        return _solve(*args, **kwargs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--bases", default="nbe,apf,abe,dijkstra")
    ap.add_argument("--param", action="append", default=[], help="refine parameter KEY=VALUE")
    ap.add_argument("--time-limit", type=float, default=60.0)
    a = ap.parse_args(argv)
    extra = dict(kv.split("=", 1) for kv in a.param)
    instances = sorted(paper_instances(), key=lambda i: i.name)
    rows, summary = [], []
    print(f"refine params: {extra or 'defaults'}; time limit {a.time_limit:g} s", flush=True)
    for base in a.bases.split(","):
        seeds = range(a.seeds) if get(base).stochastic else range(1)
        gains_by_instance = []
        for inst in instances:
            rec = []
            for seed in seeds:
                b = solve(inst, base, seed=seed, time_limit=a.time_limit)
                r = solve(inst, "refine", seed=seed, time_limit=a.time_limit,
                          params={"base": base, **extra})
                assert r.feasible or not b.feasible, (inst.name, base, seed, r.message)
                assert r.coverage >= b.coverage - 1e-9 or not b.feasible, (inst.name, base, seed)
                rec.append((b.coverage, r.coverage, r.coverage / b.coverage - 1.0, b.runtime_s,
                            r.runtime_s, r.path == b.path))
            med = [statistics.median(x[i] for x in rec) for i in range(5)]
            kept = sum(x[5] for x in rec)
            rows.append((base, inst.name, len(rec), *med, kept))
            gains_by_instance.append(med[2])
            print(f"  {base:9s} {inst.name:16s} gain {100 * med[2]:6.2f}%  "
                  f"refine {med[4]:.2f} s", file=sys.stderr, flush=True)
        summary.append((base, statistics.mean(gains_by_instance)))
    print("| base | instance | runs | base cov | refined cov | gain % | base s | refine s | kept base |")
    print("|:--|:--|--:|--:|--:|--:|--:|--:|--:|")
    for base, name, n, bc, rc, g, bt, rt, kept in rows:
        print(f"| {base} | {name} | {n} | {bc:.2f} | {rc:.2f} | {100 * g:.2f} | {bt:.2f} | {rt:.2f} | {kept} |")
    print()
    for base, g in summary:
        print(f"mean over instances of the median gain, base {base}: {100 * g:.2f}% (goal >= 2%)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
