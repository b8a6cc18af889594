"""The shared model data: pruning keeps every feasible walk, Euler trails, coverage incidence."""

import math

import numpy as np
import pytest

from cbpp_opt.evaluate import evaluate
from cbpp_opt.engines.lattice_model import (TrailError, build_time_graph, coverage, euler_trail,
                                            trail_path)

from helpers import make_instance


def test_euler_trail_orders_arcs_and_rejects_subtours():
    # S=0 -> 2 -> 3 -> 2 -> E=1 uses 2->3 and 3->2 once each
    tail, head = np.array([0, 2, 3, 2]), np.array([2, 3, 2, 1])
    assert euler_trail(tail, head, [1, 1, 1, 1]) == [0, 1, 2, 3]
    # a disconnected cycle 4 -> 5 -> 4 beside the path 0 -> 1
    tail, head = np.array([0, 4, 5]), np.array([1, 5, 4])
    with pytest.raises(TrailError):
        euler_trail(tail, head, [1, 1, 1])
    with pytest.raises(TrailError):
        euler_trail(np.array([0]), np.array([2]), [1])


@pytest.mark.parametrize("moves,eps_s", [(4, math.pi / 2), (4, math.pi), (8, math.pi / 4), (8, math.pi)])
def test_every_time_graph_path_is_a_feasible_walk_and_entries_count_coverage(moves, eps_s):
    inst = make_instance(6, 5, start=(1, 0), goal=(4, 4), moves=moves, eps_smoothness=eps_s,
                         eps_length=1.3 * (7 if moves == 4 else 3 + 2 * math.sqrt(2)))
    tg = build_time_graph(inst)
    cov = coverage(inst, tg.frm, tg.to, tg.prev)
    rng = np.random.default_rng(0)
    out = {v: np.flatnonzero(tg.tail == v) for v in range(tg.n_nodes)}
    n_feasible = 0
    # random walks through the pruned graph never get stuck, are smooth and end on G (the length
    # budget is the model's constraint: every arc lies on some feasible walk, not every chain)
    for _ in range(40):
        v, chosen = 0, []
        while v != 1:
            assert len(out[v]), "pruned graph has a dead end"
            j = int(rng.choice(out[v]))
            chosen.append(j)
            v = int(tg.head[j])
        x = np.zeros(tg.n_arcs)
        x[chosen] = 1
        path = trail_path(inst, tg.frm, tg.to, euler_trail(tg.tail, tg.head, x))
        m = evaluate(inst, path)
        assert m.smoothness <= eps_s + 1e-9 and path[-1] == list(inst.goal)
        n_feasible += m.feasible
        assert m.feasible == (x @ tg.length <= inst.eps_length + 1e-9)
        full = np.minimum(1, cov.s0 + cov.entry @ x)
        if moves == 4:
            assert full @ cov.weight == pytest.approx(m.coverage)
    assert n_feasible > 0


@pytest.mark.parametrize("w,h,fov,moves", [(5, 4, 1, 4), (5, 4, 3, 8), (6, 3, 5, 8), (4, 4, 7, 4),
                                           (3, 5, 9, 8), (2, 2, 4001, 8)])
def test_entry_and_exit_matrices_follow_their_definition(w, h, fov, moves):
    """``E[c, j] = 1`` when move ``j`` ends in ``B(c)`` and neither its tail nor its previous cell
    lies in it; ``X[c, j] = 1`` when it starts in ``B(c)`` and ends outside: every cell checked
    (the matrices list only the ring at distance ``m`` of a step's end, the one place a unit step
    can enter or leave a block, so a field of view wider than the area lists nothing)."""
    from cbpp_opt.engines.lattice_model import entry_matrix, exit_matrix

    inst = make_instance(w, h, fov=fov, moves=moves, goal=(w - 1, h - 1))
    m = inst.m
    steps = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)
             if (dx or dy) and (moves == 8 or not (dx and dy))]
    cells = [(x, y) for y in range(h) for x in range(w)]
    frm, to, prev = [], [], []
    for x, y in cells:
        for dx, dy in steps:
            if 0 <= x + dx < w and 0 <= y + dy < h:
                for p in [None] + [(x - ex, y - ey) for ex, ey in steps]:
                    if p is None or (0 <= p[0] < w and 0 <= p[1] < h):
                        frm.append(y * w + x)
                        to.append((y + dy) * w + x + dx)
                        prev.append(-1 if p is None else p[1] * w + p[0])
    E = entry_matrix(inst, frm, to, prev).toarray()
    X, _ = exit_matrix(inst, frm, to)
    X = X.toarray()
    inb = lambda c, v: v >= 0 and max(abs(c[0] - v % w), abs(c[1] - v // w)) <= m  # noqa: E731
    for ci, c in enumerate(cells):
        want_e = [inb(c, t) and not inb(c, f) and not inb(c, p) for f, t, p in zip(frm, to, prev)]
        want_x = [inb(c, f) and not inb(c, t) for f, t in zip(frm, to)]
        assert np.array_equal(E[ci] > 0, want_e) and np.array_equal(X[ci] > 0, want_x), c
