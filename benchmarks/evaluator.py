"""Throughput of the batched evaluator on an 11x11 paper scenario, paths of 30 moves.

    python benchmarks/evaluator.py [--repeats 7]

Prints the median over repeats of paths/s for: the lattice kernel on 4-move and 8-move
populations (lattice_batch), and, on any-angle populations (random real points, NBE-like
chromosomes of 3-8 random grid nodes, and the batches of anyangle's dense search: 16 neighbours
of a dense path of 50 points, each with one point moved or inserted), the column sweep
(evaluate_batch, the default) against the GEOS union (swept_region + cell_areas), with their
ratio measured in the same run; also one dense path scored alone (evaluate, as a plain annealing
does) against GEOS.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from cbpp_opt.datasets import paper_instances
from cbpp_opt.evaluate import cell_areas, evaluate, evaluate_batch, lattice_batch, swept_region
from cbpp_opt.geometry import DIRECTIONS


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


def dense_batches(rng, n_batches, n_points=50, size=11):
    """Batches of 16 neighbours of a dense path (a random walk of ``n_points`` points, steps of
    about 0.4 cells, crossing itself), each with one interior point moved by about 0.1 cells or a
    point inserted: what anyangle's dense search scores in one call."""
    out = []
    for _ in range(n_batches):
        base = np.clip(np.cumsum(rng.normal(0.0, 0.4, size=(n_points, 2)), axis=0) + size / 2, 0, size - 1)
        batch = []
        for _ in range(16):
            q = base.copy()
            i = int(rng.integers(1, n_points - 1))
            if rng.random() < 0.8:
                q[i] = np.clip(q[i] + rng.normal(0.0, 0.1, 2), 0, size - 1)
            else:
                q = np.insert(q, i, (q[i - 1] + q[i]) / 2 + rng.normal(0.0, 0.1, 2), axis=0)
            batch.append(q)
        out.append(batch)
    return out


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
    nodes = [rng.integers(0, 11, size=(int(rng.integers(3, 9)), 2)).astype(float)
             for _ in range(args.population)]
    ratios = []
    for label, pop in (("any-angle 30 segs", random_any_angle(rng, n_any, 30)),
                       ("NBE-like nodes", nodes)):
        reps = max(3, args.repeats // 2)
        t = timed(lambda: evaluate_batch(inst, pop), reps)
        t_geos = timed(lambda: cell_areas([swept_region(p, inst.fov) for p in pop], 11, 11), reps)
        rows.append((f"sweep, {label}", len(pop), t))
        rows.append((f"GEOS union, {label}", len(pop), t_geos))
        ratios.append((label, t_geos / t))
    batches = dense_batches(rng, 8)
    flat = [p for b in batches for p in b]
    reps = max(3, args.repeats // 2)
    t = timed(lambda: [evaluate_batch(inst, b) for b in batches], reps)
    t_geos = timed(lambda: cell_areas([swept_region(p, inst.fov) for p in flat], 11, 11), reps)
    rows += [("sweep, dense batches of 16", len(flat), t), ("GEOS union, dense paths", len(flat), t_geos)]
    ratios.append(("dense batches of 16", t_geos / t))
    alone = flat[::16]
    t = timed(lambda: [evaluate(inst, p) for p in alone], reps)
    t_geos = timed(lambda: [cell_areas([swept_region(p, inst.fov)], 11, 11) for p in alone], reps)
    rows += [("evaluate, a dense path alone", len(alone), t), ("GEOS union, the same alone", len(alone), t_geos)]
    ratios.append(("a dense path alone", t_geos / t))
    print(f"{'kernel':<32}{'paths':>8}{'median s':>12}{'paths/s':>12}")
    for name, n, t in rows:
        print(f"{name:<32}{n:>8}{t:>12.4f}{n / t:>12.0f}")
    for label, r in ratios:
        print(f"sweep speed-up over GEOS, {label}: {r:.2f}x")


if __name__ == "__main__":
    main()
