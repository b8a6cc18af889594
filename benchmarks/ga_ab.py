"""ABE or NBE at two commits, run by run in one process: which code is faster, on this machine now.

    python benchmarks/ga_ab.py REV_A REV_B [--method abe|nbe] [--runs N] [--scenarios NAME ...]

Both packages are read from git (:mod:`_baseline`), so any two commits compare, today's working
tree excluded (commit it first). Each seed runs ``module.run`` of A, then of B, on the same
instance (rebuilt by each package from the same dictionary), paper parameters, no time limit;
times are per run, around ``run``. It prints per scenario the median seconds of each and the
median of the per-seed ratios A / B, and over all scenarios the median ratio: above 1, B is
faster. This machine's speed moves by tens of percent from minute to minute, so only ratios of
interleaved runs mean anything; quote several seeds.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

import _baseline
from cbpp_opt.datasets import paper_instances


def _code(rev: str, method: str):
    return (_baseline.module(rev, f"methods.{method}"), _baseline.module(rev, "runtime").Deadline,
            _baseline.module(rev, "instance").instance_from_dict)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev_a")
    ap.add_argument("rev_b")
    ap.add_argument("--method", choices=["abe", "nbe"], default="abe")
    ap.add_argument("--runs", type=int, default=8, help="seeds per scenario")
    ap.add_argument("--scenarios", nargs="+", help="paper scenario names (default: all four)")
    args = ap.parse_args(argv)
    try:
        codes = [_code(rev, args.method) for rev in (args.rev_a, args.rev_b)]
    except _baseline.BaselineUnavailable as exc:
        print(f"ga_ab: {exc}", file=sys.stderr)
        return 2
    ratios = []
    print(f"| scenario | {args.rev_a} s | {args.rev_b} s | A / B (median of ratios) |\n|---|---|---|---|")
    for inst in paper_instances():
        if args.scenarios and inst.name not in args.scenarios:
            continue
        given = [make(inst.to_dict()) for _, _, make in codes]
        times: list[list[float]] = [[], []]
        for seed in range(args.runs):
            for (module, deadline, _), one, ts in zip(codes, given, times):
                t = time.perf_counter()
                module.run(one, module.Params(), np.random.default_rng(seed), deadline(None))
                ts.append(time.perf_counter() - t)
        per = [a / b for a, b in zip(*times)]
        ratios += per
        med = statistics.median
        print(f"| {inst.name} | {med(times[0]):.3f} | {med(times[1]):.3f} | {med(per):.2f} |",
              flush=True)
    print(f"\nall scenarios: median ratio A / B {statistics.median(ratios):.3f} over {len(ratios)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
