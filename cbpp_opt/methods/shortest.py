"""``shortest``: a shortest feasible lattice walk from S to G, the baseline (SPEC section 6).

Dijkstra (networkx) on the state graph ``(x, y, heading)``: an arc follows one 4- or 8-neighbour
step whose turn from the incoming heading is within ``eps_s`` (paper eq. 7), costing the step's
length (eq. 5). The first step may take any heading. If even the shortest smooth walk is longer
than ``eps_l`` no feasible walk exists and the status is ``infeasible`` (a proof: it is shortest).
Among equally short walks the one networkx finds first is returned (deterministic).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx

from ..instance import TOL, Instance
from ..geometry import DIRECTIONS, STEP_LENGTH, allowed_turns, headings, in_area
from ..registry import Deadline, MethodOutput
from ..status import FEASIBLE, INFEASIBLE


@dataclass(frozen=True)
class Params:
    """No parameters: the baseline is fully determined by the instance."""


def state_graph(instance: Instance) -> nx.DiGraph:
    """Directed graph of ``(x, y, heading)`` states plus ``"S"`` and ``"G"``; arc weight = step length."""
    w, h = instance.width, instance.height
    turns = allowed_turns(instance.moves, instance.eps_smoothness)
    g = nx.DiGraph()
    sx, sy = instance.start
    for d in headings(instance.moves):
        nx_, ny_ = sx + DIRECTIONS[d][0], sy + DIRECTIONS[d][1]
        if in_area(nx_, ny_, w, h):
            g.add_edge("S", (int(nx_), int(ny_), d), weight=float(STEP_LENGTH[d]))
    for y in range(h):
        for x in range(w):
            for a in headings(instance.moves):
                if (x, y) == tuple(instance.goal):
                    g.add_edge((x, y, a), "G", weight=0.0)
                for b in turns[a]:
                    nx_, ny_ = x + DIRECTIONS[b][0], y + DIRECTIONS[b][1]
                    if in_area(nx_, ny_, w, h):
                        g.add_edge((x, y, a), (int(nx_), int(ny_), b), weight=float(STEP_LENGTH[b]))
    return g


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    if tuple(instance.start) == tuple(instance.goal):
        return MethodOutput(FEASIBLE, [list(instance.start)])
    g = state_graph(instance)
    try:
        length, states = nx.single_source_dijkstra(g, "S", "G", weight="weight")
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return MethodOutput(INFEASIBLE, None, message="no eps_s-smooth walk from S to G")
    path = [list(instance.start)] + [[s[0], s[1]] for s in states[1:-1]]
    if length > instance.eps_length + TOL:
        return MethodOutput(INFEASIBLE, None,
                            message=f"shortest eps_s-smooth walk has length {length:.6g} > eps_length")
    return MethodOutput(FEASIBLE, path)
