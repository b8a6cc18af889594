"""Throughput of the batched evaluator on an 11x11 paper scenario, paths of 30 moves.

    python benchmarks/evaluator.py [--repeats 7]

Prints the median over repeats of paths/s for: the lattice kernel on 4-move and 8-move
populations (lattice_batch), and the geometric kernel on any-angle populations (evaluate_batch).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from cbpp_opt.datasets import paper_instances
from cbpp_opt.evaluate import evaluate_batch, lattice_batch
from cbpp_opt.lattice import DIRECTIONS


def random_lattice(rng, n_paths, n_moves, moves, size=11):
    """Random walks from the centre that stay inside the area (a step outward is reflected),
    as a GA population does: its chromosomes are repaired to stay inside."""
    dirs = DIRECTIONS[:: 8 // moves]
    pts = np.empty((n_paths, n_moves + 1, 2), dtype=np.int64)
    pts[:, 0] = size // 2
    for k in range(n_moves):
        step = dirs[rng.integers(len(dirs), size=n_paths)]
        nxt = pts[:, k] + step
        out = (nxt < 0) | (nxt > size - 1)
        pts[:, k + 1] = np.where(out, pts[:, k] - step, nxt)
    return pts


def random_any_angle(rng, n_paths, n_moves):
    """30 segments between random real points of the area."""
    return list(rng.uniform(0, 10, size=(n_paths, n_moves + 1, 2)))


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--population", type=int, default=2000)
    args = ap.parse_args()
    inst = next(i for i in paper_instances() if i.name == "paper-bf-11x11")
    rng = np.random.default_rng(0)
    rows = []
    for moves in (4, 8):
        pop = random_lattice(rng, args.population, 30, moves)
        inst_m = inst.with_(moves=moves)
        lattice_batch(inst_m, pop)  # warm-up
        t = timed(lambda: lattice_batch(inst_m, pop), args.repeats)
        rows.append((f"lattice_batch, {moves} moves", args.population, t))
    n_any = max(50, args.population // 10)
    pop = random_any_angle(rng, n_any, 30)
    t = timed(lambda: evaluate_batch(inst, pop), max(3, args.repeats // 2))
    rows.append(("evaluate_batch, any-angle", n_any, t))
    print(f"{'kernel':<28}{'paths':>8}{'median s':>12}{'paths/s':>12}")
    for name, n, t in rows:
        print(f"{name:<28}{n:>8}{t:>12.4f}{n / t:>12.0f}")


if __name__ == "__main__":
    main()
