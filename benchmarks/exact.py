"""Benchmark of the exact lattice solvers: solve time and model size (issue 3, item 6).

Runs ``milp`` (and optionally ``milp-casadi``) on the suite (``data/suite``, as
:func:`cbpp_opt.datasets.suite_instances` builds it) and
on squarel instances of 8x8, 10x10 and 12x12 with S = (0, 0), G = (n-1, n-1), eps_s = pi/2 at
N_l = 0.2, 0.5, 1.0, plus the reference instance of the issue (squarel 8x8, eps_l = 18). Prints a
Markdown table; times are medians over ``--repeat`` runs.

    python benchmarks/exact.py                       # everything, 4 moves, 120 s limit
    python benchmarks/exact.py --only grid --moves 4 8 --repeat 3
    python benchmarks/exact.py --methods milp milp-casadi --only suite
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import suite_instances
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.engines.lattice_model import build_time_graph, project_states
from cbpp_opt.registry import solve


def grid_instances(moves_list, sizes, n_ls):
    out = []
    for moves in moves_list:
        if moves == 4:
            out.append(instance_from_dict({
                "name": "issue-sq-8x8-m4-s90-el18", "pattern": {"kind": "squarel", "width": 8, "height": 8},
                "start": [0, 0], "goal": [7, 7], "fov": 3, "eps_length": 18.0,
                "eps_smoothness": math.pi / 2, "moves": 4}))
        for n in sizes:
            for n_l in n_ls:
                g = (n - 1, n - 1)
                out.append(instance_from_dict({
                    "name": f"sq-{n}x{n}-m{moves}-s90-nl{n_l}",
                    "pattern": {"kind": "squarel", "width": n, "height": n},
                    "start": [0, 0], "goal": list(g), "fov": 3,
                    "eps_length": eps_length_for((0, 0), g, moves, n_l),
                    "eps_smoothness": math.pi / 2, "moves": moves}))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["milp"])
    ap.add_argument("--only", choices=["suite", "grid", "all"], default="all")
    ap.add_argument("--moves", nargs="+", type=int, default=[4])
    ap.add_argument("--sizes", nargs="+", type=int, default=[8, 10, 12])
    ap.add_argument("--nl", nargs="+", type=float, default=[0.2, 0.5, 1.0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    params = dict(p.split("=", 1) for p in args.param)

    insts = []
    if args.only in ("suite", "all"):
        insts += sorted(suite_instances(), key=lambda i: i.name)
    if args.only in ("grid", "all"):
        insts += grid_instances(args.moves, args.sizes, args.nl)

    print("| instance | moves | eps_l | T | time nodes | time arcs | state arcs | method | status "
          "| coverage | bound | gap | time s (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for inst in insts:
        tg = build_time_graph(inst)
        sg = project_states(tg)
        for method in args.methods:
            times, r = [], None
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                with stdout_to_stderr():  # solver banners go to stderr: stdout is the table
                    r = solve(inst, method, time_limit=args.time_limit,
                              params=params if method == "milp" else None)
                times.append(time.perf_counter() - t0)
            cov = "" if r.coverage is None else f"{r.coverage:.4f}"
            bnd = "" if r.bound is None else f"{r.bound:.4f}"
            gap = "" if r.gap is None else f"{r.gap:.2e}"
            print(f"| {inst.name} | {inst.moves} | {inst.eps_length:.2f} | {tg.T} | {tg.n_nodes} "
                  f"| {tg.n_arcs} | {sg.n_arcs} | {method} | {r.status} | {cov} | {bnd} | {gap} "
                  f"| {statistics.median(times):.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
