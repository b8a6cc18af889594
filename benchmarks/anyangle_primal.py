"""The any-angle planner against ``refine`` and against a plain annealing over polylines (issue 21,
the primal side).

For every instance and seed ``0 .. --seeds - 1``: ``refine`` (from ``nbe``, its default base) with
the time limit ``T`` (``--time-limit``), ``anyangle`` with ``T``, and a plain simulated annealing
(:func:`plain_annealing`) started from that refine run's path and given ``4 T``. Goals: ``anyangle``
never below ``refine``, and at least as good as the plain annealing. Every figure is the
evaluator's; the script asserts that every path is feasible.

Instances: the four paper scenarios (``data/paper``) and, with ``--grids``, the 30x30 Back and
Forth and Squarel instances of ``benchmarks/anyangle.py`` (``N_l = 0.5``).

    python benchmarks/anyangle_primal.py [--time-limit 20] [--seeds 2] [--grids]
                                         [--param KEY=VALUE ...] [--instances A,B]
                                         [--given NAME=R0,R1/A0,A1 ...]

``--given`` takes refine's and the annealing's figures of an instance from an earlier run (they do
not depend on the planner), so that a change of the planner is measured in ``T`` a seed.

The figures of docs/figures.md ("Dense any-angle search") come from this script.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np

from cbpp_opt.evaluate import as_path, drop_repeats, evaluate

from anyangle import grid_instance, solve  # benchmarks/anyangle.py, beside this file

#: the plain annealing's temperature (coverage units) and move size (cells), first and last
PLAIN_TEMPERATURE = (0.1, 0.001)
PLAIN_STEP = (0.3, 0.03)


def plain_annealing(instance, path, seconds: float, seed: int, max_vertices: int = 60):
    """A plain simulated annealing over polylines, as a new user would write it: one random move
    per step (an interior vertex moved by Gaussian noise, a vertex inserted near a random point of
    a random leg, or an interior vertex deleted; at most ``max_vertices`` points), scored alone by
    :func:`cbpp_opt.evaluate.evaluate`, infeasible moves rejected, the Metropolis rule with a
    temperature and a move size that fall geometrically over ``seconds``.

    Parameters
    ----------
    instance : Instance
        The problem.
    path : sequence of [x, y]
        A feasible start path.
    seconds : float
        The time it runs.
    seed : int
        Its random seed.
    max_vertices : int
        Most points of a path.

    Returns
    -------
    path : list of [x, y]
        The best path met.
    coverage : float
        Its coverage.
    steps : int
        The moves scored.
    """
    rng = np.random.default_rng(seed)
    cur = drop_repeats(as_path(path)).astype(np.float64)
    cur_cov = evaluate(instance, cur).coverage
    best, best_cov = cur, cur_cov
    hi = np.array([instance.width - 1.0, instance.height - 1.0])
    t0, steps = time.perf_counter(), 0
    while (frac := (time.perf_counter() - t0) / seconds) < 1:
        temp = PLAIN_TEMPERATURE[0] * (PLAIN_TEMPERATURE[1] / PLAIN_TEMPERATURE[0]) ** frac
        sigma = PLAIN_STEP[0] * (PLAIN_STEP[1] / PLAIN_STEP[0]) ** frac
        n, u = len(cur), rng.random()
        if n > 2 and u < 0.6:
            Q = cur.copy()
            i = rng.integers(1, n - 1)
            Q[i] = np.clip(Q[i] + rng.normal(0, sigma, 2), 0, hi)
        elif n < max_vertices and u < 0.85:
            j = rng.integers(0, n - 1)
            p = cur[j] + rng.random() * (cur[j + 1] - cur[j]) + rng.normal(0, sigma, 2)
            Q = np.insert(cur, j + 1, np.clip(p, 0, hi), axis=0)
        elif n > 2:
            Q = np.delete(cur, rng.integers(1, n - 1), axis=0)
        else:
            continue
        m = evaluate(instance, Q)
        steps += 1
        if not m.feasible:
            continue
        delta = m.coverage - cur_cov
        if delta >= 0 or rng.random() < math.exp(delta / temp):
            cur, cur_cov = Q, m.coverage
            if cur_cov > best_cov:
                best, best_cov = cur, cur_cov
    return best.tolist(), best_cov, steps


def main(argv=None) -> int:
    from cbpp_opt.datasets import paper_instances

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--grids", action="store_true", help="the two 30x30 instances too")
    ap.add_argument("--param", action="append", default=[], help="anyangle parameter KEY=VALUE")
    ap.add_argument("--instances", default="", help="comma-separated instance names (default all)")
    ap.add_argument("--given", action="append", default=[],
                    help="refine's and the annealing's coverages of an instance, measured already, one "
                         "per seed: NAME=R0,R1/A0,A1 (then only anyangle runs there)")
    a = ap.parse_args(argv)
    given = {k: [[float(x) for x in part.split(",")] for part in v.split("/")]
             for k, v in (kv.split("=", 1) for kv in a.given)}
    extra = dict(kv.split("=", 1) for kv in a.param)
    insts = sorted(paper_instances(), key=lambda i: i.name)
    if a.grids:
        insts += [grid_instance("back_and_forth", 30, 0.5), grid_instance("squarel", 30, 0.5)]
    insts = [i for i in insts if not a.instances or i.name in a.instances.split(",")]
    T = a.time_limit
    print(f"anyangle params: {extra or 'defaults'}; T = {T:g} s; seeds 0-{a.seeds - 1}", flush=True)
    print(f"| instance | refine (nbe), {T:g} s | anyangle, {T:g} s | plain annealing, {4 * T:g} s "
          "| medians | anyangle / refine | anyangle / annealing |")
    print("|:--|:--|:--|:--|:--|--:|--:|")
    for inst in insts:
        rc, ac, sc = [], [], []
        for seed in range(a.seeds):
            p = solve(inst, "anyangle", seed=seed, time_limit=T, params=extra)
            assert p.feasible, (inst.name, seed)
            ac.append(p.coverage)
            if inst.name in given:
                rc.append(given[inst.name][0][seed]), sc.append(given[inst.name][1][seed])
                how = "given"
            else:
                r = solve(inst, "refine", seed=seed, time_limit=T)
                sp, _, steps = plain_annealing(inst, r.path, 4 * T, seed)
                m = evaluate(inst, sp)
                assert r.feasible and m.feasible, (inst.name, seed)
                rc.append(r.coverage), sc.append(m.coverage)
                how = f"{steps} moves, {len(sp)} points"
            print(f"  {inst.name} seed {seed}: refine {rc[-1]:.3f}, anyangle {p.coverage:.3f} "
                  f"({p.message[:120]}), annealing {sc[-1]:.3f} ({how})", file=sys.stderr, flush=True)
        med = [statistics.median(v) for v in (rc, ac, sc)]
        cells = [", ".join(f"{c:.2f}" for c in v) for v in (rc, ac, sc)]
        print(f"| {inst.name} | {cells[0]} | {cells[1]} | {cells[2]} | "
              f"{' / '.join(f'{x:.2f}' for x in med)} | {med[1] / med[0]:.3f} | {med[1] / med[2]:.3f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
