"""Benchmark of the exact lattice solvers: old ``milp`` and the new ``exact`` side by side, same run.

Parts (``--part``, any of them; default ``paper suite``):

- ``paper``: the four ``data/paper/`` scenarios, ``milp`` and ``exact`` (issue 11 goal: proven, at
  most 10 s each);
- ``suite``: the 18 instances of :func:`cbpp_opt.datasets.suite_instances`, both methods, with the
  total time of each and the ratio (goal: ``exact`` at most 1/5 of ``milp``);
- ``large``: 15x15 and 20x20, squarel and back_and_forth, 4 moves, ``N_l`` 0.3, 0.5, 1.0, S =
  (0, 0), G = (n-1, n-1), eps_s = pi/2 (``exact`` only; goal: proven within 120 s each);
- ``m8``: 12x12 and 16x16, both patterns, 8 moves, ``N_l`` 0.5 (``exact`` only; goal: proven
  within 120 s each);
- ``big``: 30x30, both patterns, 4 moves, ``N_l`` 0.5 (``exact`` only; goal: gap at most 0.5 %
  at 120 s);
- ``grid``: the model sizes and solve times of squarel 8x8, 10x10, 12x12 at ``N_l`` 0.2, 0.5, 1.0
  and the reference instance of issue 3 (squarel 8x8, eps_l = 18), both methods (``--moves``).

Every row gives the status, coverage, bound, gap, time, and for ``exact`` the arcs of the time
graph before and after the fixing and the proof (from the result's message). Times are medians
over ``--repeat`` runs; solver banners go to stderr.

    python benchmarks/exact.py                                  # paper + suite
    python benchmarks/exact.py --part large m8 big              # exact alone, 120 s limit
    python benchmarks/exact.py --part grid --moves 4 8 --methods milp exact
"""

from __future__ import annotations

import argparse
import math
import re
import statistics
import sys
import time

from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import paper_instances, suite_instances
from cbpp_opt.engines.lattice_model import build_time_graph, project_states
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.registry import MethodSpec, methods, register, solve

if "exact" not in {m.name for m in methods()}:  # until cbpp_opt/registry.py registers it
    register(MethodSpec("exact", "cbpp_opt.methods.exact", "lattice", (4, 8), True,
                        "fast exact solver: beam/lns incumbent, Lagrangian arc fixing, layered "
                        "branch and bound, HiGHS on the reduced graph"))


def square(kind: str, n: int, moves: int, n_l: float, name: str | None = None):
    """Squarel or back-and-forth ``n x n``, corner to corner, fov 3, eps_s = pi/2."""
    g = (n - 1, n - 1)
    tag = "sq" if kind == "squarel" else "bf"
    return instance_from_dict({
        "name": name or f"{tag}-{n}x{n}-m{moves}-s90-nl{n_l:g}",
        "pattern": {"kind": kind, "width": n, "height": n}, "start": [0, 0], "goal": list(g),
        "fov": 3, "eps_length": eps_length_for((0, 0), g, moves, n_l),
        "eps_smoothness": math.pi / 2, "moves": moves})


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
                out.append(square("squarel", n, moves, n_l))
    return out


def part_instances(part: str, args):
    if part == "paper":
        return paper_instances()
    if part == "suite":
        return sorted(suite_instances(), key=lambda i: i.name)
    if part == "large":
        return [square(k, n, 4, nl) for n in (15, 20) for k in ("squarel", "back_and_forth")
                for nl in (0.3, 0.5, 1.0)]
    if part == "m8":
        return [square(k, n, 8, 0.5) for n in (12, 16) for k in ("squarel", "back_and_forth")]
    if part == "big":
        return [square(k, 30, 4, 0.5) for k in ("squarel", "back_and_forth")]
    if part == "grid":
        return grid_instances(args.moves, args.sizes, args.nl)
    raise ValueError(part)


#: the parts that run ``milp`` beside ``exact`` (the others are beyond it: ``exact`` only)
BOTH = {"paper", "suite", "grid"}


def _arcs(message: str | None) -> str:
    m = re.search(r"arcs ([0-9 >-]+)", message or "")
    if not m:
        return ""
    sizes = [s.strip() for s in m.group(1).split("->") if s.strip()]
    return f"{sizes[0]} -> {sizes[-1]}" if len(sizes) > 1 else sizes[0]


def _proof(message: str | None) -> str:
    m = re.search(r"proof: (.*)$", message or "")
    return m.group(1) if m else ""


def run_part(part: str, args) -> dict:
    insts = part_instances(part, args)
    meths = [m for m in args.methods if part in BOTH or m == "exact"]
    print(f"\n### {part}\n")
    print("| instance | moves | eps_l | time arcs | method | status | coverage | bound | gap | time s "
          "| arcs before -> after fixing | proof |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    totals = {m: 0.0 for m in meths}
    proven = {m: 0 for m in meths}
    for inst in insts:
        tg = build_time_graph(inst, max_states=None)
        for method in meths:
            times, r = [], None
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                with stdout_to_stderr():  # solver banners go to stderr: stdout is the table
                    r = solve(inst, method, seed=0, time_limit=args.time_limit)
                times.append(time.perf_counter() - t0)
            t = statistics.median(times)
            totals[method] += t
            proven[method] += r.status == "optimal"
            cov = "" if r.coverage is None else f"{r.coverage:.4f}"
            bnd = "" if r.bound is None else f"{r.bound:.4f}"
            gap = "" if r.gap is None else f"{100 * r.gap:.3f} %"
            extra = (f"{_arcs(r.message)} | {_proof(r.message)}" if method == "exact" else " | ")
            print(f"| {inst.name} | {inst.moves} | {inst.eps_length:.2f} | {tg.n_arcs} | {method} "
                  f"| {r.status} | {cov} | {bnd} | {gap} | {t:.2f} | {extra} |", flush=True)
            if args.verbose:
                print(f"    {r.message}", file=sys.stderr)
    print()
    for m in meths:
        print(f"- {m}: total {totals[m]:.2f} s, {proven[m]} of {len(insts)} proven")
    if len(meths) == 2 and totals[meths[1]] > 0:
        a, b = meths
        print(f"- ratio {a} / {b}: {totals[a] / totals[b]:.1f}")
    return totals


def sizes_table(args) -> None:
    """The model sizes of the grid part (as before: time-expanded and state-graph arcs)."""
    print("\n### model sizes\n")
    print("| instance | moves | eps_l | T | time nodes | time arcs | state arcs |")
    print("|---|---|---|---|---|---|---|")
    for inst in grid_instances(args.moves, args.sizes, args.nl):
        tg = build_time_graph(inst)
        sg = project_states(tg)
        print(f"| {inst.name} | {inst.moves} | {inst.eps_length:.2f} | {tg.T} | {tg.n_nodes} "
              f"| {tg.n_arcs} | {sg.n_arcs} |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", nargs="+", default=["paper", "suite"],
                    choices=["paper", "suite", "large", "m8", "big", "grid", "sizes"])
    ap.add_argument("--methods", nargs="+", default=["milp", "exact"])
    ap.add_argument("--moves", nargs="+", type=int, default=[4])
    ap.add_argument("--sizes", nargs="+", type=int, default=[8, 10, 12])
    ap.add_argument("--nl", nargs="+", type=float, default=[0.2, 0.5, 1.0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--verbose", action="store_true", help="each result's message on stderr")
    args = ap.parse_args(argv)
    for part in args.part:
        if part == "sizes":
            sizes_table(args)
        else:
            run_part(part, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
