"""The upper bounds of ``cbpp_opt.engines.lattice_relaxations`` (formulations/bounds.md): value and time of each.

(a) Squarel and back-and-forth grids from 12x12 to 100x100, corner to corner, fov 3,
    ``eps_s = pi/2``, 4 and 8 moves, ``N_l`` in {0.5, 1.0, 2.0}: the walk bound, the distinct-cell
    bound, the Lagrangian walk bound, the weight sum, and the seconds of the whole ``upper_bound``.
(b) With ``--suite``: on ``data/suite`` (:func:`cbpp_opt.datasets.suite_instances`), each bound over the optimum ``milp`` proves (120 s limit).

    python benchmarks/bounds.py [--sizes 12 16 20 30 50 100] [--suite]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import suite_instances
from cbpp_opt.engines.lattice_relaxations import upper_bound
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.registry import solve


def grid(kind: str, n: int, moves: int, n_l: float):
    s, g = (0, 0), (n - 1, n - 1)
    return instance_from_dict({"name": f"{kind[:2]}-{n}x{n}-m{moves}-nl{n_l}",
                               "pattern": {"kind": kind, "width": n, "height": n}, "start": list(s),
                               "goal": list(g), "fov": 3, "moves": moves, "eps_smoothness": math.pi / 2,
                               "eps_length": eps_length_for(s, g, moves, n_l)})


def part_a(sizes):
    print("## (a) bounds on large grids\n")
    print("| instance | walk | distinct-cell | Lagrangian | weight sum | best | s |")
    print("|:--|--:|--:|--:|--:|--:|--:|")
    for n in sizes:
        for kind in ("squarel", "back_and_forth"):
            for moves in (4, 8):
                for n_l in (0.5, 1.0, 2.0):
                    inst = grid(kind, n, moves, n_l)
                    t = time.perf_counter()
                    b = upper_bound(inst)
                    dt = time.perf_counter() - t
                    print(f"| {inst.name} | {b.walk:.2f} | {b.cells:.2f} | {b.lagrangian:.2f} | "
                          f"{inst.weights.sum():.2f} | {b.value:.2f} | {dt:.2f} |", flush=True)
    print()


def part_b():
    print("## (b) bound / proven optimum on the suite\n")
    print("| instance | optimum | walk | distinct-cell | Lagrangian | best |")
    print("|:--|--:|--:|--:|--:|--:|")
    old, new = [], []
    for inst in sorted(suite_instances(), key=lambda i: i.name):
        with stdout_to_stderr():  # solver banners go to stderr: stdout is the table
            r = solve(inst, "milp", time_limit=120)
        if r.status != "optimal":
            continue
        b = upper_bound(inst)
        opt = r.coverage
        old.append(min(b.walk, b.cells) / opt)
        new.append(b.value / opt)
        print(f"| {inst.name} | {opt:.3f} | {b.walk / opt:.3f} | {b.cells / opt:.3f} | "
              f"{b.lagrangian / opt:.3f} | {b.value / opt:.3f} |", flush=True)
    print(f"\nbound / optimum without the Lagrangian bound: mean {statistics.mean(old):.3f}, "
          f"max {max(old):.3f}; with it: mean {statistics.mean(new):.3f}, max {max(new):.3f}\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[12, 16, 20, 30, 50, 100])
    ap.add_argument("--suite", action="store_true")
    args = ap.parse_args(argv)
    part_a(args.sizes)
    if args.suite:
        part_b()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
