"""Issue 22: are the batched ABE and NBE as good as their code before it? Coverage over seeds.

On the four paper scenarios (``data/paper``) with the paper's parameters, ``--seeds`` runs (default
30) of each method with today's code and with the code before issue 22 (the package at commit
``_ga_timing.BEFORE``, read from git by ``_baseline.py``); the coverage of a run is the evaluator's figure for the path it
returns (0 when it returns none, which does not happen here). Prints, per method and scenario,
both mean coverages, their relative difference with its 95% confidence interval, Welch's t-test
(``scipy.stats.ttest_ind`` with ``equal_var=False``) and whether the goal holds: the new mean not
more than ``--tolerance`` (default 0.5%) below today's. ``--csv FILE`` writes every run's coverage.
``--instances FILE ...`` runs on instance files instead (e.g. ``data/maps/lost-person-nofly.json``).

    python benchmarks/ga_quality.py [--seeds 30] [--methods abe nbe] [--scenarios NAME ...]
                                    [--instances FILE ...] [--jobs 1] [--csv FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from scipy import stats

import _ga_timing
from cbpp_opt.datasets import paper_instances
from cbpp_opt.instance import load_instance


def _coverage(task) -> float:
    method, code, name, seed = task
    inst = (load_instance(name) if name.endswith(".json")
            else next(i for i in paper_instances() if i.name == name))
    return _ga_timing.run(method, code, inst, seed)[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--methods", nargs="+", default=["abe", "nbe"], choices=["abe", "nbe"])
    ap.add_argument("--tolerance", type=float, default=0.5, help="percent")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--scenarios", nargs="+", help="paper scenario names (default: all four)")
    ap.add_argument("--instances", nargs="+", help="instance files instead of the paper scenarios")
    ap.add_argument("--csv", help="write method, code, scenario, seed, coverage of every run")
    args = ap.parse_args(argv)
    try:
        _ga_timing.code(args.methods[0], "today")
    except _ga_timing._baseline.BaselineUnavailable as exc:
        print(f"ga_quality: the code before issue 22 is not available: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    names = args.instances or args.scenarios or [i.name for i in paper_instances()]
    tasks = [(m, code, n, s) for m in args.methods for n in names for code in ("today", "new")
             for s in range(args.seeds)]
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            covs = list(pool.map(_coverage, tasks, chunksize=4))
    else:
        covs = [_coverage(t) for t in tasks]
    got = {}
    for (m, code, n, _), c in zip(tasks, covs):
        got.setdefault((m, n, code), []).append(c)
    if args.csv:
        with open(args.csv, "w") as f:
            f.write("method,code,scenario,seed,coverage\n")
            f.writelines(f"{m},{code},{n},{s},{c!r}\n" for (m, code, n, s), c in zip(tasks, covs))
    print(f"## Mean coverage over {args.seeds} seeds, today's code (before issue 22) and the new one\n")
    print("| method | scenario | today mean | new mean | new - today | 95% interval | Welch t | p | "
          f"not {args.tolerance:g}% below |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m in args.methods:
        for n in names:
            old, new = got[m, n, "today"], got[m, n, "new"]
            mo, mn = statistics.fmean(old), statistics.fmean(new)
            res = stats.ttest_ind(new, old, equal_var=False)
            lo, hi = (100.0 * x / mo for x in res.confidence_interval(0.95))
            rel = 100.0 * (mn - mo) / mo
            ok = "yes" if rel >= -args.tolerance else "no"
            print(f"| {m} | {n} | {mo:.3f} | {mn:.3f} | {rel:+.2f}% | [{lo:+.2f}%, {hi:+.2f}%] | "
                  f"{res.statistic:+.2f} | {res.pvalue:.3f} | {ok} |", flush=True)
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
