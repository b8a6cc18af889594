"""The dense search of ``anyangle`` alone, with and without merging the batch's commuting moves
(issue 21, the primal side; :func:`cbpp_opt.methods.anyangle.dense`, ``merge``).

For every paper scenario: ``refine``'s path (from ``nbe``, seed 0, ``--refine-limit`` seconds) is
the start; then for every seed ``0 .. --seeds - 1`` the dense search runs ``--seconds`` from it with
``merge`` on and off, the order alternating by seed, the same random seed for both. Printed: each
pair's coverages (the evaluator's: every path is re-scored and asserted feasible), the merged
share of the iterations, the moves a merge made and the merges the evaluator rejected (the
search's own counts, ``dense(stats=...)``), then per instance and over all pairs the mean and
median difference, how many pairs the merge is ahead in, and the Wilcoxon signed-rank test
(``scipy.stats.wilcoxon``).

    python benchmarks/anyangle_dense.py [--seconds 8] [--seeds 8] [--refine-limit 10]
                                        [--instances A,B]

The figures of docs/figures.md ("Merging the batch's moves") come from this script.
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np
from scipy.stats import wilcoxon

from cbpp_opt.datasets import paper_instances
from cbpp_opt.evaluate import evaluate
from cbpp_opt.methods import anyangle
from cbpp_opt.runtime import Deadline

from anyangle import solve  # benchmarks/anyangle.py, beside this file


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--refine-limit", type=float, default=10.0)
    ap.add_argument("--instances", default="", help="comma-separated instance names (default all)")
    a = ap.parse_args(argv)
    insts = sorted(paper_instances(), key=lambda i: i.name)
    insts = [i for i in insts if not a.instances or i.name in a.instances.split(",")]
    rejected = 0
    print(f"dense search {a.seconds:g} s from refine's path ({a.refine_limit:g} s, seed 0); "
          f"seeds 0-{a.seeds - 1}\n")
    print("| instance | seed | merge | without | difference | iterations (merge / without) | "
          "merged iterations | moves a merge | rejected |")
    print("|:--|--:|--:|--:|--:|--:|--:|--:|--:|")
    every = []
    for inst in insts:
        start = solve(inst, "refine", seed=0, time_limit=a.refine_limit)
        assert start.feasible, inst.name
        diffs = []
        for seed in range(a.seeds):
            out = {}
            for merge in ((True, False) if seed % 2 == 0 else (False, True)):
                st = {}
                p, c, its = anyangle.dense(inst, start.path, Deadline(None), seconds=a.seconds,
                                           rng=np.random.default_rng(seed), merge=merge, stats=st)
                m = evaluate(inst, p)
                assert m.feasible and abs(m.coverage - c) <= 1e-9, (inst.name, seed, merge)
                out[merge] = (c, its, st)
            (cm, im, st), (cn, iN, _) = out[True], out[False]
            diffs.append(cm - cn)
            rejected += st["rejected"]
            print(f"| {inst.name} | {seed} | {cm:.3f} | {cn:.3f} | {cm - cn:+.3f} | {im} / {iN} | "
                  f"{st['merges'] / max(im, 1):.0%} | {st['moves'] / max(st['merges'], 1):.2f} | "
                  f"{st['rejected']} of {st['merges']} |", flush=True)
        every += diffs
        print(f"| {inst.name} | all | | | mean {statistics.mean(diffs):+.3f}, median "
              f"{statistics.median(diffs):+.3f} | ahead in {sum(d > 0 for d in diffs)} of {len(diffs)} | | | |",
              flush=True)
    if len(every) > 1:
        print(f"\nall {len(every)} pairs: mean {statistics.mean(every):+.3f}, median "
              f"{statistics.median(every):+.3f}, ahead in {sum(d > 0 for d in every)}; Wilcoxon "
              f"p = {wilcoxon(every).pvalue:.3g}; merges rejected by the evaluator: {rejected}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
