"""``dijkstra``: coverage-weighted Dijkstra on the 4-lattice (paper section 6).

Each cell is a vertex joined to its 4 neighbours inside the area (Fig. 12). The directed edge from
``(x, y)`` in direction ``dir`` weighs ``E^dir = K - W^dir`` (eq. 24), where ``W^dir`` (eq. 23) sums
the weights of the ``fov`` cells that the move newly brings into view: the column ``x + m + 1``
(Right), ``x - m - 1`` (Left), or the row ``y + m + 1`` (Up), ``y - m - 1`` (Down), rows/columns
``-m .. +m`` around the UAV, ``m = (fov - 1) / 2``. Cells outside the area weigh 0, so
``0 <= W^dir <= fov``; ``K`` must exceed ``fov`` (the paper's ``K > l_w``) so that every edge weight
is positive. networkx's Dijkstra (``single_source_dijkstra``, weight given as an edge attribute)
finds the cheapest S-G path; among equal ones the one networkx finds first (deterministic).

As in the paper, the weights are static (a cell seen twice is counted twice by the edge weights,
though the evaluator counts it once) and neither ``eps_l`` nor ``eps_s`` enters the graph: the path
is a simple lattice path, scored as it is.

Status rule (shared by every heuristic, see :mod:`cbpp_opt.engines.ga`): ``feasible`` when the
returned path meets the constraints; otherwise the (infeasible) path is still returned with status
``not_found`` and a message starting "no feasible path found" that gives its length and smoothness
against the budget. ``error`` is only a crash. ``rise`` is 1 (section 7.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from ..errors import InputError
from ..evaluate import is_feasible, path_length, path_smoothness
from ..instance import Instance
from ..registry import Deadline, MethodOutput
from ..engines.ga import NO_FEASIBLE
from ..status import FEASIBLE, NOT_FOUND


@dataclass(frozen=True)
class Params:
    """``K``, the constant of eq. 24; 0 means ``fov + 1`` (the paper only asks ``K > l_w``)."""

    K: float = 0.0

    def __post_init__(self):
        if self.K < 0:
            raise ValueError(f"K must be > fov (or 0 for fov + 1), got {self.K}")


def direction_weights(instance: Instance) -> dict[str, np.ndarray]:
    """``W^R, W^L, W^U, W^D`` of every cell (eq. 23), each ``(height, width)``."""
    m = instance.m
    W = np.pad(np.asarray(instance.weights, dtype=np.float64), m + 1)  # zeros outside the area
    h, w = instance.height, instance.width
    o = m + 1  # index of cell (0, 0) in the padded array
    ys, xs = np.mgrid[0:h, 0:w]
    band = np.arange(-m, m + 1)
    out = {}
    for name, (dx, dy) in (("R", (1, 0)), ("L", (-1, 0)), ("U", (0, 1)), ("D", (0, -1))):
        if dx:
            cx = xs[..., None] + dx * (m + 1) + o
            cy = ys[..., None] + band + o
        else:
            cx = xs[..., None] + band + o
            cy = ys[..., None] + dy * (m + 1) + o
        out[name] = W[cy, cx].sum(axis=-1)
    return out


def coverage_graph(instance: Instance, K: float) -> nx.DiGraph:
    """The directed grid graph with edge weights ``K - W^dir`` (eq. 24)."""
    wd = direction_weights(instance)
    g = nx.DiGraph()
    h, w = instance.height, instance.width
    g.add_nodes_from((x, y) for y in range(h) for x in range(w))
    for name, (dx, dy) in (("R", (1, 0)), ("L", (-1, 0)), ("U", (0, 1)), ("D", (0, -1))):
        for y in range(h):
            for x in range(w):
                if 0 <= x + dx < w and 0 <= y + dy < h:
                    g.add_edge((x, y), (x + dx, y + dy), weight=K - float(wd[name][y, x]))
    return g


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    K = params.K or instance.fov + 1.0
    if K <= instance.fov:
        raise InputError("param.K", f"must exceed fov = {instance.fov} (paper eq. 24: K > l_w), got {K}")
    g = coverage_graph(instance, K)
    nodes = nx.dijkstra_path(g, tuple(instance.start), tuple(instance.goal), weight="weight")
    pts = np.array(nodes, dtype=np.float64)
    length, smooth = path_length(pts), path_smoothness(pts)
    path = [list(p) for p in nodes]
    if is_feasible(instance, pts, length, smooth):
        return MethodOutput(FEASIBLE, path, rise=1.0)
    return MethodOutput(NOT_FOUND, path, rise=1.0,
                        message=f"{NO_FEASIBLE}: the Dijkstra path given has length {length:.4g} "
                                f"(eps_l {instance.eps_length:.4g}), smoothness {smooth:.4g} "
                                f"(eps_s {instance.eps_smoothness:.4g})")
