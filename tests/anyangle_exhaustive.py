"""A tiny exact reference for the any-angle problem restricted to cell-centre vertices (NBE's class).

Depth-first enumeration of every polyline S = v_0, v_1, ..., v_k = G whose vertices are cell
centres (any cell centre to any other one, not only neighbours), within ``eps_l`` and ``eps_s``
([contract, sections 2-3][contract-2]). Pruning: the length so far plus the straight-line distance
to G must stay within ``eps_l`` (no shorter way to G exists). Vertices may repeat (a polyline with a
repeated non-consecutive vertex is a path of the contract); consecutive vertices differ, so every
segment is at least 1 long and the vertex count is bounded by the budget. Junctions that go straight
on are skipped: the path ``a, b, c`` with ``b`` inside the segment ``a c`` is the path ``a, c``
(same swept area, same length, same turns elsewhere), which the enumeration visits anyway. Every
candidate is scored by the one evaluator (:func:`cbpp_opt.evaluate.evaluate_batch`, in batches).

The optimum over this class is a lower bound on the any-angle optimum (its paths are any-angle
paths), so every valid any-angle upper bound must be at least :func:`best_centre_path`'s value.
Only the instance and the evaluator are used here, nothing of the bound's code.
"""

from __future__ import annotations

import math

import numpy as np

from cbpp_opt.evaluate import evaluate_batch
from cbpp_opt.instance import Instance

TOL = 1e-9


def _turn(a, b) -> float:
    """Turning angle (pi - interior angle) between consecutive steps ``a`` and ``b``."""
    cross = a[0] * b[1] - a[1] * b[0]
    return math.atan2(abs(cross), a[0] * b[0] + a[1] * b[1])


class EnumerationTooLarge(AssertionError):
    """More feasible centre paths than the caller's ``max_paths``: no reference for that instance."""


def centre_paths(instance: Instance, max_paths: int = 400_000):
    """Yield every feasible cell-centre polyline S -> G (as lists of (x, y) int points)."""
    w, h = instance.width, instance.height
    nodes = [(x, y) for y in range(h) for x in range(w)]
    goal, eps_l, eps_s = tuple(instance.goal), instance.eps_length, instance.eps_smoothness
    to_goal = {p: math.hypot(p[0] - goal[0], p[1] - goal[1]) for p in nodes}
    path = [tuple(instance.start)]
    count = 0

    def dfs(length: float, last):
        nonlocal count
        p = path[-1]
        if p == goal:
            count += 1
            if count > max_paths:
                raise EnumerationTooLarge("reference enumeration too large for a test")
            yield list(path)
        for q in nodes:
            if q == p:
                continue
            step = (q[0] - p[0], q[1] - p[1])
            nl = length + math.hypot(*step)
            if nl + to_goal[q] > eps_l + TOL:
                continue
            if last is not None:
                t = _turn(last, step)
                if t > eps_s + TOL or t < 1e-12:  # too sharp, or straight on (a shorter path)
                    continue
            path.append(q)
            yield from dfs(nl, step)
            path.pop()

    yield from dfs(0.0, None)  # S = G: the one-point path first, then the closed tours


def best_centre_path(instance: Instance, max_paths: int = 400_000, batch: int = 4000):
    """``(coverage, path)`` of a best feasible cell-centre polyline, ``(None, None)`` if none; also
    the number of paths scored (third item)."""
    best, best_path, n = -1.0, None, 0
    buf: list[np.ndarray] = []

    def flush():
        nonlocal best, best_path, buf
        if buf:
            bm = evaluate_batch(instance, buf)
            assert bm.feasible.all(), "the enumeration produced an infeasible path"
            i = int(np.argmax(bm.coverage))
            if bm.coverage[i] > best:
                best, best_path = float(bm.coverage[i]), buf[i].tolist()
            buf = []

    for p in centre_paths(instance, max_paths):
        buf.append(np.asarray(p if len(p) > 1 else p * 2, dtype=np.float64))
        n += 1
        if len(buf) >= batch:
            flush()
    flush()
    if best_path is None:
        return None, None, n
    return best, best_path, n
