"""The shortest smooth lattice walk from S to G: Dijkstra on ``(x, y, heading)`` states.

An arc follows one 4- or 8-neighbour step whose turn from the incoming heading is within ``eps_s``
(paper eq. 7), costing the step's length (eq. 5); the first step may take any heading; the moves
come from :func:`cbpp_opt.zones.instance_steps` (in the area, touching no no-fly zone). The search
is networkx's ``single_source_dijkstra`` on ``shortest.state_graph`` step for step (the heap of
``(distance, counter, state)``, the successors in the graph's order, a state's predecessor the first
one to reach its final distance), so the same walk, without building the graph.

The one search of this walk: ``shortest`` returns it, and the genetic algorithms seed their
populations with it on instances with zones (:func:`cbpp_opt.engines.ga.zone_free_walk`).
"""

from __future__ import annotations

import heapq
import math

from ..geometry import DIRECTIONS, STEP_LENGTH, allowed_turns, headings
from ..runtime import Deadline
from ..zones import instance_steps


def shortest_walk(instance, moves: int | None = None, eps_s: float | None = None,
                  deadline: Deadline | None = None, what: str = "the shortest walk"):
    """``(length, points)`` of the shortest ``eps_s``-smooth walk of ``moves`` from S to G around
    the zones, or ``(inf, None)`` when there is none.

    Parameters
    ----------
    instance : Instance
        Its area, S, G and zones.
    moves : {4, 8}, optional
        The lattice (default: the instance's).
    eps_s : float, optional
        The smoothness limit (default: the instance's ``eps_smoothness``).
    deadline : Deadline, optional
        Checked every 4096 states.
    what : str
        The phase named by the :class:`~cbpp_opt.runtime.DeadlineExpired` raised when the
        deadline passes.

    Returns
    -------
    (float, list of [int, int]) or (inf, None)
        The length and the cells from S to G (``(0.0, [S])`` when S is G).

    Examples
    --------
    >>> from cbpp_opt.instance import instance_from_dict
    >>> inst = instance_from_dict({"name": "gap", "weights": [[1.0] * 4] * 3, "start": [0, 0],
    ...                            "goal": [3, 0], "fov": 1, "eps_length": 10, "moves": 8,
    ...                            "eps_smoothness": 1.6, "no_fly": [[1, 0], [2, 0], [2, 1]]})
    >>> shortest_walk(inst)  # round the wall: no step cuts a corner of a zone
    (6.414213562373095, [[0, 0], [0, 1], [1, 2], [2, 2], [3, 2], [3, 1], [3, 0]])
    >>> shortest_walk(inst, eps_s=0.5)  # turns of at most 0.5 rad: no way round
    (inf, None)
    """
    deadline = Deadline.of(deadline)
    if tuple(instance.start) == tuple(instance.goal):  # the walk of no step
        return 0.0, [list(instance.start)]
    moves = instance.moves if moves is None else moves
    eps_s = instance.eps_smoothness if eps_s is None else eps_s
    w, h = instance.width, instance.height
    hs = headings(moves)
    turns = allowed_turns(moves, eps_s)
    sx, sy = instance.start
    gx, gy = instance.goal
    S, G = 8 * w * h, 8 * w * h + 1
    open_ = instance_steps(instance)  # in the area and, with zones, touching none

    def successors(v):
        if v == S:
            x, y, nxt, out = sx, sy, hs, []
        else:
            c, a = divmod(v, 8)
            y, x = divmod(c, w)
            nxt = turns[a]
            out = [(G, 0.0)] if (x, y) == (gx, gy) else []
        for b in nxt:
            if open_[b, y, x]:
                u, t = x + int(DIRECTIONS[b][0]), y + int(DIRECTIONS[b][1])
                out.append(((t * w + u) * 8 + b, float(STEP_LENGTH[b])))
        return out

    seen, pred, done = {S: 0}, {}, set()
    heap, counter, pops = [(0, 0, S)], 1, 0
    while heap:
        d, _, v = heapq.heappop(heap)
        if v in done:
            continue
        done.add(v)
        if v == G:
            break
        pops += 1
        if not pops & 4095:
            deadline.check(what)
        for u, cost in successors(v):
            if u in done:
                continue
            vu = d + cost
            if u not in seen or vu < seen[u]:
                seen[u] = vu
                heapq.heappush(heap, (vu, counter, u))
                counter += 1
                pred[u] = v
    if G not in done:
        return math.inf, None
    states, v = [], pred[G]
    while v != S:
        states.append(v)
        v = pred[v]
    path = [list(instance.start)] + [[(v // 8) % w, (v // 8) // w] for v in reversed(states)]
    return float(seen[G]), path
