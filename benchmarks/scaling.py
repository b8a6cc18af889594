"""Scaling of every method with the grid and the budget: wall time and peak memory, 10x10 to 100x100.

    python benchmarks/scaling.py [--sizes 10 20 30 50 70 100] [--nl 0.5 1.0] [--methods ...]
                                 [--time-limit 60] [--exact-max 12] [--out reports/scaling] [--merge]
    python benchmarks/scaling.py --ga [--sizes 30 100] [--nl 0.5] [--runs 3]

Instances: squarel, S = (0, 0), G = (n-1, n-1), fov 3, eps_s = pi/2, 4 moves, eps_l = (1 + N_l) d_min,
so the budget grows with the grid. Every solve runs in a fresh process, which reports its wall time
and its peak resident memory (the whole process: Python, numpy, the solver libraries). The exact
``milp`` runs only up to ``--exact-max``. Prints a table and the fitted growth exponent ``k`` of
``time ~ n^k`` per method (least squares on log-log, over the sizes where the method finished
within the limit), and writes a log-log plot ``scaling.png`` and ``scaling.csv``.

``--ga`` (issue 22) prints instead, on the same instances (default sizes 30 and 100), the table of
``benchmarks/heuristics.py --ga``: the median seconds a run of ABE and NBE (default parameters, no
time limit) of today's code and of the package before issue 22 (read from git, ``_baseline.py``),
their ratio, the evaluator's seconds for the new code's candidates and the ratio new / evaluator;
in this process, nothing written.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from cbpp_opt import status

CHILD = r"""
import json, math, resource, sys, time
from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.instance import instance_from_dict
from cbpp_opt.registry import solve
n, n_l, method, limit = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3], float(sys.argv[4])
inst = instance_from_dict({"name": f"sq-{n}", "pattern": {"kind": "squarel", "width": n, "height": n},
                           "start": [0, 0], "goal": [n - 1, n - 1], "fov": 3, "moves": 4,
                           "eps_length": (1 + n_l) * 2 * (n - 1), "eps_smoothness": math.pi / 2})
t = time.perf_counter()
with stdout_to_stderr():  # stdout carries the JSON line only
    r = solve(inst, method, seed=0, time_limit=limit)
dt = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB -> MiB on Linux
print(json.dumps({"status": r.status, "coverage": r.coverage, "feasible": r.feasible,
                  "time_s": dt, "peak_mib": rss, "bound": r.bound}))
"""

DEFAULT_METHODS = ["shortest", "dijkstra", "apf", "abe", "nbe", "lns", "refine", "bound", "milp"]


def measure(n: int, n_l: float, method: str, limit: float) -> dict:
    done = subprocess.run([sys.executable, "-c", CHILD, str(n), str(n_l), method, str(limit)],
                          capture_output=True, text=True, timeout=limit * 3 + 120)
    if done.returncode != 0:
        return {"status": "crash", "time_s": math.nan, "peak_mib": math.nan,
                "message": done.stderr.strip().splitlines()[-1] if done.stderr else ""}
    return json.loads(done.stdout.strip().splitlines()[-1])


def exponent(ns, ts) -> float:
    ok = [(n, t) for n, t in zip(ns, ts) if t and t > 0 and math.isfinite(t)]
    if len(ok) < 2:
        return math.nan
    x, y = np.log([o[0] for o in ok]), np.log([o[1] for o in ok])
    return float(np.polyfit(x, y, 1)[0])


def instance(n: int, n_l: float):
    """The instance of a size and budget (the one ``CHILD`` builds)."""
    from cbpp_opt.instance import instance_from_dict

    return instance_from_dict({"name": f"sq-{n}", "pattern": {"kind": "squarel", "width": n,
                                                              "height": n},
                               "start": [0, 0], "goal": [n - 1, n - 1], "fov": 3, "moves": 4,
                               "eps_length": (1 + n_l) * 2 * (n - 1),
                               "eps_smoothness": math.pi / 2})


def ga_against_today(sizes, nls, runs: int) -> None:
    import _ga_timing

    print(f"ABE and NBE against their code before issue 22 (median of {runs} seeds)\n")
    print(_ga_timing.HEADER)
    for method in ("abe", "nbe"):
        for n_l in nls:
            for n in sizes:
                r = _ga_timing.compare(method, instance(n, n_l), range(runs))
                print(_ga_timing.row(method, f"sq-{n}, N_l={n_l:g}", r), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 30, 50, 70, 100])
    ap.add_argument("--nl", type=float, nargs="+", default=[0.5])
    ap.add_argument("--methods", nargs="+", default=DEFAULT_METHODS)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--exact-max", type=int, default=12)
    ap.add_argument("--out", default="reports/scaling")
    ap.add_argument("--merge", action="store_true",
                    help="keep the rows of other methods already in OUT/scaling.csv")
    ap.add_argument("--ga", action="store_true", help="ABE and NBE against the code before issue 22")
    ap.add_argument("--runs", type=int, default=3, help="seeds per instance of --ga")
    args = ap.parse_args()
    if args.ga:
        sizes = args.sizes if args.sizes != ap.get_default("sizes") else [30, 100]
        ga_against_today(sizes, args.nl, args.runs)
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    print(f"{'method':<10}{'n':>5}{'N_l':>5}{'status':>12}{'coverage':>10}{'time s':>9}{'peak MiB':>10}")
    for method in args.methods:
        for n_l in args.nl:
            for n in args.sizes:
                if method == "milp" and n > args.exact_max:
                    continue
                r = measure(n, n_l, method, args.time_limit)
                rows.append({"method": method, "n": n, "n_l": n_l, **r})
                cov = r.get("coverage")
                print(f"{method:<10}{n:>5}{n_l:>5.2g}{r['status']:>12}"
                      f"{(cov if cov is not None else float('nan')):>10.1f}{r['time_s']:>9.2f}"
                      f"{r['peak_mib']:>10.0f}", flush=True)
    import pandas as pd

    df = pd.DataFrame(rows)
    if args.merge and (out / "scaling.csv").exists():
        old = pd.read_csv(out / "scaling.csv")
        df = pd.concat([old[~old["method"].isin(args.methods)], df], ignore_index=True)
    df.to_csv(out / "scaling.csv", index=False)
    print("\nfitted growth exponent k of time ~ n^k (runs that finished within the limit)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for (method, n_l), g in df.groupby(["method", "n_l"]):
        fin = g[g["status"].isin(sorted(status.SOLUTION))]
        k = exponent(fin["n"], fin["time_s"])
        largest = g.sort_values("n").iloc[-1]
        print(f"  {method:<10} N_l={n_l:<4g} k = {k:5.2f}   at n={int(largest['n'])}: "
              f"{largest['time_s']:.2f} s, {largest['peak_mib']:.0f} MiB, {largest['status']}")
        ax[0].loglog(g["n"], g["time_s"], "-o", ms=3, label=f"{method} (k={k:.2f})")
        ax[1].semilogx(g["n"], g["peak_mib"], "-o", ms=3, label=method)
    ax[0].set_xlabel("grid side n")
    ax[0].set_ylabel("wall time (s)")
    ax[1].set_xlabel("grid side n")
    ax[1].set_ylabel("peak memory of the process (MiB)")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=110)
    print(f"\nwrote {out / 'scaling.csv'} and {out / 'scaling.png'}")


if __name__ == "__main__":
    main()
