"""``shortest``: a shortest feasible lattice walk from S to G, the baseline
([contract, section 6][contract-6]).

Dijkstra on the state graph ``(x, y, heading)``: an arc follows one 4- or 8-neighbour step whose
turn from the incoming heading is within ``eps_s`` (paper eq. 7), costing the step's length
(eq. 5). The first step may take any heading. If even the shortest smooth walk is longer than
``eps_l`` no feasible walk exists and the status is ``infeasible`` (a proof: it is shortest).
Among equally short walks the one networkx's Dijkstra finds first on :func:`state_graph` is
returned (deterministic): :func:`cbpp_opt.engines.shortest_walk.shortest_walk` runs that search
without building the graph.

On grids of more than :data:`SEARCH_MAX_CELLS` cells the walk is written down instead
(:func:`straight_walk`): the area has no obstacles, so a shortest walk is a lattice-distance walk
with at most one turn, when one exists. Proof: every walk is at least the lattice distance long
(Manhattan for 4 moves, octile for 8); on 4 moves the walk along x, then along y, has that length
and one 90-degree turn, on 8 moves the diagonal steps, then the axis steps, have it and one
45-degree turn; both stay in the S-G bounding box, inside the area. If that turn exceeds ``eps_s``,
no turn at all is allowed (every turn is at least that large), so only a straight walk exists,
and only when S and G lie on one line of the lattice. The same length either way, so the status
is the same; only the choice among equally short walks differs. Either way the solve is bounded:
the search checks the deadline every 4096 states, and if the deadline stops it the written-down
walk is returned with status ``time_limit``.

With no-fly zones ([contract, section 8][contract-8]) the moves come from
:func:`cbpp_opt.zones.instance_steps` and the written-down walk is no longer valid: the search runs
on every grid size (still under the deadline), and if it is stopped the status is ``time_limit``
with no path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import networkx as nx

from ..instance import TOL, Instance, lattice_distance
from ..geometry import DIRECTIONS, STEP_LENGTH, allowed_turns, headings, in_area
from ..zones import instance_steps
from ..engines.shortest_walk import shortest_walk
from ..runtime import CheckedParams, Deadline, DeadlineExpired, MethodOutput
from ..status import FEASIBLE, INFEASIBLE, TIME_LIMIT, no_walk

#: grids up to this many cells are searched (:func:`shortest_walk`, under a second); larger ones
#: get :func:`straight_walk`, which is as short
SEARCH_MAX_CELLS = 40_000


@dataclass(frozen=True)
class Params(CheckedParams):
    """No parameters: the baseline is fully determined by the instance."""


def state_graph(instance: Instance) -> nx.DiGraph:
    """Directed graph of ``(x, y, heading)`` states plus ``"S"`` and ``"G"``; arc weight = step length."""
    w, h = instance.width, instance.height
    turns = allowed_turns(instance.moves, instance.eps_smoothness)
    g = nx.DiGraph()
    sx, sy = instance.start
    open_ = instance_steps(instance) if instance.no_fly else None  # moves around the zones
    for d in headings(instance.moves):
        nx_, ny_ = sx + DIRECTIONS[d][0], sy + DIRECTIONS[d][1]
        if in_area(nx_, ny_, w, h) and (open_ is None or open_[d, sy, sx]):
            g.add_edge("S", (int(nx_), int(ny_), d), weight=float(STEP_LENGTH[d]))
    for y in range(h):
        for x in range(w):
            for a in headings(instance.moves):
                if (x, y) == tuple(instance.goal):
                    g.add_edge((x, y, a), "G", weight=0.0)
                for b in turns[a]:
                    nx_, ny_ = x + DIRECTIONS[b][0], y + DIRECTIONS[b][1]
                    if in_area(nx_, ny_, w, h) and (open_ is None or open_[b, y, x]):
                        g.add_edge((x, y, a), (int(nx_), int(ny_), b), weight=float(STEP_LENGTH[b]))
    return g


def straight_walk(instance: Instance):
    """A shortest smooth walk S -> G with at most one turn (module docstring), or None if none
    exists; S != G. Valid only without no-fly zones."""
    (sx, sy), (gx, gy) = instance.start, instance.goal
    dx, dy = gx - sx, gy - sy
    ux, uy = (dx > 0) - (dx < 0), (dy > 0) - (dy < 0)
    turn = math.pi / 2 if instance.moves == 4 else math.pi / 4
    aligned = dx == 0 or dy == 0 or (instance.moves == 8 and abs(dx) == abs(dy))
    if not aligned and turn > instance.eps_smoothness + TOL:
        return None
    pts = [[sx, sy]]
    if instance.moves == 8:
        for _ in range(min(abs(dx), abs(dy))):
            pts.append([pts[-1][0] + ux, pts[-1][1] + uy])
    while pts[-1][0] != gx:
        pts.append([pts[-1][0] + ux, pts[-1][1]])
    while pts[-1][1] != gy:
        pts.append([pts[-1][0], pts[-1][1] + uy])
    return pts


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    if tuple(instance.start) == tuple(instance.goal):
        return MethodOutput(FEASIBLE, [list(instance.start)])
    stopped = False
    # with zones no walk can be written down: search on any grid size
    search = bool(instance.no_fly) or instance.width * instance.height <= SEARCH_MAX_CELLS
    if search:
        try:
            length, path = shortest_walk(instance, deadline=deadline)
        except DeadlineExpired:
            stopped = True
    if stopped and instance.no_fly:
        return MethodOutput(TIME_LIMIT, None, message="time limit reached in the search around "
                                                      "the no-fly zones; no walk found")
    if stopped or not search:
        path = straight_walk(instance)
        length = math.inf if path is None else lattice_distance(instance.start, instance.goal,
                                                                instance.moves)
    if path is None:
        return MethodOutput(INFEASIBLE, None, message=no_walk(instance, budget=False))
    if length > instance.eps_length + TOL:
        return MethodOutput(INFEASIBLE, None,
                            message=f"shortest eps_s-smooth walk has length {length:.6g} > eps_length")
    if stopped:
        return MethodOutput(TIME_LIMIT, path, message="time limit reached in the search; the walk "
                                                      "given is a shortest one written down")
    return MethodOutput(FEASIBLE, path)

