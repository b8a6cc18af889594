"""`anyangle` under two or more settings of one parameter, paired seed by seed (issue 21): which
setting finds more, on this machine now.

    python benchmarks/anyangle_params.py --param dense_share=0.7,0.85 [--seeds 3]
                                         [--time-limit 20] [--instances A,B] [--grids]
                                         [--alternate]

For every instance and seed, ``anyangle`` runs with each value in turn (the first value first;
with ``--alternate`` the last first on odd seeds, so that neither setting always runs first),
with the time limit given; the table gives each run's coverage (the evaluator's; every path is
asserted feasible) and, per later value, the median of its paired differences to the first and how
many of the pairs it is ahead in. Instances: the four paper scenarios, or with ``--grids`` the
30x30 Back and Forth and Squarel instances of ``benchmarks/anyangle.py`` (``N_l = 0.5``). The
figures of docs/figures.md ("Against the annealing, six seeds") on ``dense_share`` and
``dense_vertices``, and those of "Merging the batch's moves" on ``dense_merge``, come from this
script.
"""

from __future__ import annotations

import argparse
import statistics
import sys

from cbpp_opt.datasets import paper_instances

from anyangle import grid_instance, solve  # benchmarks/anyangle.py, beside this file


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--param", required=True, help="KEY=V1,V2,...: the values to pair")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--instances", default="", help="comma-separated instance names (default all)")
    ap.add_argument("--grids", action="store_true", help="the two 30x30 instances instead")
    ap.add_argument("--alternate", action="store_true", help="reverse the order on odd seeds")
    a = ap.parse_args(argv)
    key, _, values = a.param.partition("=")
    vals = [v for v in values.split(",") if v]
    if not key or len(vals) < 2:
        print("anyangle_params: --param needs KEY=V1,V2[,...]", file=sys.stderr)
        return 2
    insts = ([grid_instance("back_and_forth", 30, 0.5), grid_instance("squarel", 30, 0.5)] if a.grids
             else sorted(paper_instances(), key=lambda i: i.name))
    insts = [i for i in insts if not a.instances or i.name in a.instances.split(",")]
    print(f"{key} = {', '.join(vals)}; T = {a.time_limit:g} s; seeds 0-{a.seeds - 1}\n")
    print(f"| instance | {' | '.join(f'{key}={v}' for v in vals)} | "
          + " | ".join(f"{v} - {vals[0]}, median (ahead)" for v in vals[1:]) + " |")
    print("|:--|" + "--:|" * (2 * len(vals) - 1))
    for inst in insts:
        cov = {v: [] for v in vals}
        for seed in range(a.seeds):
            for v in (vals[::-1] if a.alternate and seed % 2 else vals):
                r = solve(inst, "anyangle", seed=seed, time_limit=a.time_limit, params={key: v})
                assert r.feasible, (inst.name, seed, v)
                cov[v].append(r.coverage)
        diffs = [[b - c for b, c in zip(cov[v], cov[vals[0]])] for v in vals[1:]]
        print(f"| {inst.name} | " + " | ".join(", ".join(f"{c:.2f}" for c in cov[v]) for v in vals)
              + " | " + " | ".join(f"{statistics.median(d):+.3f} ({sum(x > 0 for x in d)} of {len(d)})"
                                   for d in diffs) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
