"""``dijkstra``: coverage-weighted Dijkstra on the 4-lattice (paper section 6).

Each cell is a vertex joined to its 4 neighbours inside the area (Fig. 12). The directed edge from
``(x, y)`` in direction ``dir`` weighs ``E^dir = K - W^dir`` (eq. 24), where ``W^dir`` (eq. 23) sums
the weights of the ``fov`` cells that the move newly brings into view: the column ``x + m + 1``
(Right), ``x - m - 1`` (Left), or the row ``y + m + 1`` (Up), ``y - m - 1`` (Down), rows/columns
``-m .. +m`` around the UAV, ``m = (fov - 1) / 2``. Cells outside the area weigh 0, so
``0 <= W^dir <= fov``; ``K`` must exceed ``fov`` (the paper's ``K > l_w``) so that every edge weight
is positive. Dijkstra finds the cheapest S-G path; among equal ones the one networkx's
``dijkstra_path`` finds first on that graph (deterministic): :func:`cheapest_path` runs the same
search without building the graph, and stops at the deadline (status ``time_limit``, no path).

No-fly zones ([contract, section 8][contract-8]): the blocked nodes and edges are removed, i.e.
the search takes only the moves of :func:`cbpp_opt.zones.instance_steps` (a 4-move into or out of
a no-fly cell is closed). When G cannot be reached around them the status is ``not_found``,
without a path. (Without zones those moves are the grid's, checked inline: the same graph, no
mask to build.)

As in the paper, the weights are static (a cell seen twice is counted twice by the edge weights,
though the evaluator counts it once) and neither ``eps_l`` nor ``eps_s`` enters the graph: the path
is a simple lattice path, scored as it is.

Status rule (shared by every heuristic, see :mod:`cbpp_opt.engines.ga`): ``feasible`` when the
returned path meets the constraints; otherwise the (infeasible) path is still returned with status
``not_found`` and a message starting "no feasible path found" that gives its length and smoothness
against the budget. ``error`` is only a crash. ``rise`` is 1 (section 7.1).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import networkx as nx
import numpy as np

from ..errors import InputError
from ..evaluate import is_feasible, path_length, path_smoothness
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import NO_FEASIBLE
from ..geometry import shift
from ..status import FEASIBLE, NOT_FOUND, TIME_LIMIT
from ..zones import instance_steps

DIRS = (("R", (1, 0)), ("L", (-1, 0)), ("U", (0, 1)), ("D", (0, -1)))
#: the heading (:data:`cbpp_opt.geometry.DIRECTIONS`) of each direction
_HEADING = {"R": 0, "U": 2, "L": 4, "D": 6}
#: most entries of the index arrays of :func:`direction_weights`'s direct sums
GATHER_MAX = 1 << 20


@dataclass(frozen=True)
class Params(CheckedParams):
    """``K``, the constant of eq. 24; 0 means ``fov + 1`` (the paper only asks ``K > l_w``)."""

    #: at most 1e12: the costs of a walk stay finite (K = 1e308 overflowed them to inf, and the
    #: search said the zones left no path)
    K: float = param(0.0, Interval(0, 1e12, text="must be > fov (or 0 for fov + 1) and at most 1e12"))


def direction_weights(instance: Instance) -> dict[str, np.ndarray]:
    """``W^R, W^L, W^U, W^D`` of every cell (eq. 23), each ``(height, width)``.

    Each sum is taken over its ``fov`` cells in order; where the ``(height, width, fov)`` index
    arrays would exceed :data:`GATHER_MAX` entries, or the grid padded by the field of view a
    quarter of it (a large grid, or a field of view much larger than the grid), it is taken from
    cumulative sums instead, with memory linear in the grid (the same sums, up to floating-point
    rounding)."""
    m = instance.m
    h, w = instance.height, instance.width
    if h * w * (2 * m + 1) > GATHER_MAX or (h + 2 * m + 2) * (w + 2 * m + 2) > GATHER_MAX // 4:
        return _direction_weights_cumulative(instance)
    W = np.pad(np.asarray(instance.weights, dtype=np.float64), m + 1)  # zeros outside the area
    o = m + 1  # index of cell (0, 0) in the padded array
    ys, xs = np.mgrid[0:h, 0:w]
    band = np.arange(-m, m + 1)
    out = {}
    for name, (dx, dy) in DIRS:
        if dx:
            cx = xs[..., None] + dx * (m + 1) + o
            cy = ys[..., None] + band + o
        else:
            cx = xs[..., None] + band + o
            cy = ys[..., None] + dy * (m + 1) + o
        out[name] = W[cy, cx].sum(axis=-1)
    return out


def _direction_weights_cumulative(instance: Instance) -> dict[str, np.ndarray]:
    """:func:`direction_weights` from cumulative sums along the band (for large grids)."""
    m = instance.m
    W = np.asarray(instance.weights, dtype=np.float64)
    h, w = W.shape
    # band sums: V[y, x] = sum of W[y-m..y+m, x] (columns), Hs[y, x] = sum of W[y, x-m..x+m]
    cy = np.vstack([np.zeros((1, w)), np.cumsum(W, axis=0)])
    lo, hi = np.clip(np.arange(h) - m, 0, h), np.clip(np.arange(h) + m + 1, 0, h)
    V = cy[hi] - cy[lo]
    cx = np.hstack([np.zeros((h, 1)), np.cumsum(W, axis=1)])
    lo, hi = np.clip(np.arange(w) - m, 0, w), np.clip(np.arange(w) + m + 1, 0, w)
    Hs = cx[:, hi] - cx[:, lo]
    out = {}
    for name, (dx, dy) in DIRS:
        src, k = (V, dx * (m + 1)) if dx else (Hs, dy * (m + 1))
        n = src.shape[1] if dx else src.shape[0]
        if abs(k) >= n:  # the band lies outside the area everywhere
            out[name] = np.zeros_like(src)
        else:
            out[name] = shift(src, -dx * (m + 1), -dy * (m + 1), 0.0)
    return out


def coverage_graph(instance: Instance, K: float) -> nx.DiGraph:
    """The directed grid graph with edge weights ``K - W^dir`` (eq. 24), as a networkx graph (for
    inspection; :func:`run` searches the same graph without building it). Its edges are the
    moves of :func:`cbpp_opt.zones.instance_steps`; the no-fly cells are no nodes."""
    wd = direction_weights(instance)
    ok = instance_steps(instance)
    g = nx.DiGraph()
    h, w = instance.height, instance.width
    zone = instance.blocked if instance.no_fly else np.zeros((h, w), dtype=bool)
    g.add_nodes_from((x, y) for y in range(h) for x in range(w) if not zone[y, x])
    for name, (dx, dy) in DIRS:
        b = _HEADING[name]
        for y in range(h):
            for x in range(w):
                if ok[b, y, x]:
                    g.add_edge((x, y), (x + dx, y + dy), weight=K - float(wd[name][y, x]))
    return g


def cheapest_path(instance: Instance, K: float, deadline: Deadline | None = None):
    """The cheapest S-G path of :func:`coverage_graph` as ``[[x, y], ...]``, or None when the
    deadline stopped the search first; ``[]`` when the no-fly zones leave no path to G.

    The search is networkx's ``dijkstra_path`` on that graph step for step (the same heap of
    ``(distance, counter, node)``, the successors in the graph's order R, L, U, D, a node's
    predecessor the first one to reach its final distance), so it returns the same path, without
    the graph's memory (about 1 KB per cell) or its build time; the deadline is checked every 4096
    nodes."""
    deadline = Deadline.of(deadline)
    wd = direction_weights(instance)
    h, w = instance.height, instance.width
    # flat float64 arrays read through memoryviews: Python floats on indexing, without a Python
    # object per cell (a list would take 32 bytes a cell and a second to build on 2000 x 2000)
    arrays = [np.ascontiguousarray(K - wd[name], dtype=np.float64).ravel() for name, _ in DIRS]
    cR, cL, cU, cD = (memoryview(a) for a in arrays)
    del wd
    n = h * w
    s = instance.start[1] * w + instance.start[0]
    t = instance.goal[1] * w + instance.goal[0]
    seen_a, pred_a = np.full(n, math.inf), np.full(n, -1, dtype=np.int64)
    seen, pred = memoryview(seen_a), memoryview(pred_a)
    done = bytearray(n)
    seen[s] = 0.0
    heap = [(0, 0, s)]
    counter = 1
    pops = 0
    push, pop = heapq.heappush, heapq.heappop
    last_row = n - w
    # with zones, the open moves of each cell (R, L, U, D), flat: one lookup per move
    steps = (None if not instance.no_fly else
             [memoryview(instance_steps(instance)[_HEADING[name]].ravel()) for name, _ in DIRS])
    while heap:
        d, _, v = pop(heap)
        if done[v]:
            continue
        done[v] = 1
        if v == t:
            break
        pops += 1
        if not pops & 4095 and deadline.expired():
            return None
        x = v % w
        if steps is None:
            moves = ((v + 1, cR, x + 1 < w), (v - 1, cL, x > 0), (v + w, cU, v < last_row),
                     (v - w, cD, v >= w))
        else:
            moves = ((v + 1, cR, steps[0][v]), (v - 1, cL, steps[1][v]), (v + w, cU, steps[2][v]),
                     (v - w, cD, steps[3][v]))
        for u, c, ok in moves:
            if ok and not done[u]:
                vu = d + c[v]
                if vu < seen[u]:
                    seen[u] = vu
                    push(heap, (vu, counter, u))
                    counter += 1
                    pred[u] = v
    if not done[t]:  # only the zones can cut G off
        return []
    path, v = [], t
    while v != -1:
        path.append([v % w, v // w])
        v = pred[v]
    return path[::-1]


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    K = params.K or instance.fov + 1.0
    if K <= instance.fov:
        raise InputError("param.K", f"must exceed fov = {instance.fov} (paper eq. 24: K > l_w), got {K}")
    path = cheapest_path(instance, K, deadline)
    if path is None:
        return MethodOutput(TIME_LIMIT, None, message="time limit reached before Dijkstra reached G")
    if not path:
        return MethodOutput(NOT_FOUND, None, message=f"{NO_FEASIBLE}: the no-fly zones leave no "
                                                     "path from S to G")
    pts = np.array(path, dtype=np.float64)
    length, smooth = path_length(pts), path_smoothness(pts)
    if is_feasible(instance, pts, length, smooth):
        return MethodOutput(FEASIBLE, path, rise=1.0)
    return MethodOutput(NOT_FOUND, path, rise=1.0,
                        message=f"{NO_FEASIBLE}: the Dijkstra path given has length {length:.4g} "
                                f"(eps_l {instance.eps_length:.4g}), smoothness {smooth:.4g} "
                                f"(eps_s {instance.eps_smoothness:.4g})")
