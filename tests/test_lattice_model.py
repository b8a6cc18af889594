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
