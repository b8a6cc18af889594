"""An exhaustive reference for the exact lattice solvers, written apart from their model code.

Plain depth-first enumeration of every eps_s-smooth lattice walk from S that can still reach G
within eps_l (bound: length so far + straight-line lattice distance to G), and that touches no
no-fly cell (the contract's section 8, written out here from its sentence: a 4-move only into a free
cell, a diagonal only when its target and both cells sharing the corner it passes are free). Every
time a walk stands
on G it is a candidate; candidates are scored in batches by the one evaluator
(:func:`cbpp_opt.evaluate.lattice_batch`). Only the evaluator and the instance are used here, not
``cbpp_opt.engines.lattice_model``, so a modelling error there cannot hide in both.
"""

from __future__ import annotations

import math

import numpy as np

from cbpp_opt.evaluate import lattice_batch, pad_paths
from cbpp_opt.instance import Instance, lattice_distance

TOL = 1e-9
STEPS8 = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]


def _angle(a, b) -> float:
    cross = a[0] * b[1] - a[1] * b[0]
    return math.atan2(abs(cross), a[0] * b[0] + a[1] * b[1])


def best_walk(instance: Instance, max_walks: int = 3_000_000):
    """``(coverage, points)`` of a best feasible walk, or ``(None, None)`` if there is none."""
    steps = STEPS8 if instance.moves == 8 else STEPS8[::2]
    w, h = instance.width, instance.height
    goal, eps_l, eps_s = tuple(instance.goal), instance.eps_length, instance.eps_smoothness
    best = (-1.0, None)
    batch: list[np.ndarray] = []
    count = 0

    def flush():
        nonlocal best, batch
        if batch:
            bm = lattice_batch(instance, pad_paths(batch))
            assert bm.feasible.all()
            i = int(np.argmax(bm.coverage))
            if bm.coverage[i] > best[0]:
                best = (float(bm.coverage[i]), batch[i].tolist())
            batch = []

    zones = {tuple(c) for c in instance.no_fly}

    def open_step(p, s) -> bool:
        q = (p[0] + s[0], p[1] + s[1])
        if q in zones:
            return False
        return not (s[0] and s[1]) or ((p[0] + s[0], p[1]) not in zones
                                       and (p[0], p[1] + s[1]) not in zones)

    path = [tuple(instance.start)]

    def dfs(length: float, last):
        nonlocal count
        p = path[-1]
        if p == goal:
            batch.append(np.array(path))
            count += 1
            assert count <= max_walks, "reference enumeration too large for a test"
            if len(batch) >= 20000:
                flush()
        for s in steps:
            if last is not None and _angle(last, s) > eps_s + TOL:
                continue
            q = (p[0] + s[0], p[1] + s[1])
            if not (0 <= q[0] < w and 0 <= q[1] < h) or not open_step(p, s):
                continue
            nl = length + math.hypot(*s)
            if nl + lattice_distance(q, goal, instance.moves) > eps_l + TOL:
                continue
            path.append(q)
            dfs(nl, s)
            path.pop()

    dfs(0.0, None)
    flush()
    if best[1] is None:
        return None, None
    return best
