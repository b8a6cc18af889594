import math

import pytest

from cbpp_opt.registry import solve
from helpers import make_instance


def test_shortest_is_shortest_and_feasible():
    inst = make_instance(6, 6, pattern="squarel", start=(0, 0), goal=(5, 3), eps_length=8,
                         eps_smoothness=math.pi / 2)
    r = solve(inst, "shortest")
    assert r.status == "feasible" and r.feasible and r.length == 8.0


def test_shortest_on_8_moves_uses_diagonals():
    inst = make_instance(6, 6, start=(0, 0), goal=(5, 3), moves=8, eps_length=3 * math.sqrt(2) + 2,
                         eps_smoothness=math.pi / 4)
    r = solve(inst, "shortest")
    assert r.feasible and r.length == pytest.approx(3 * math.sqrt(2) + 2)


def test_smoothness_forces_a_longer_walk():
    # 8 moves, no turns at all: S=(0,0) to G=(2,1) has no straight walk -> infeasible
    inst = make_instance(4, 4, start=(0, 0), goal=(2, 1), moves=8, eps_length=20, eps_smoothness=0.0)
    assert solve(inst, "shortest").status == "infeasible"
    # 4 moves, only 90-degree turns allowed, no reversal: still Manhattan length
    inst = make_instance(4, 4, start=(0, 0), goal=(2, 1), moves=4, eps_length=3, eps_smoothness=math.pi / 2)
    assert solve(inst, "shortest").length == 3


def test_budget_checked_against_the_smooth_walk():
    # 8 moves, eps_s = pi/4: (0,0)->(1,2) takes a diagonal then a straight step, 1 + sqrt2
    inst = make_instance(4, 4, start=(0, 0), goal=(1, 2), moves=8, eps_length=1 + math.sqrt(2),
                         eps_smoothness=math.pi / 4)
    r = solve(inst, "shortest")
    assert r.status == "feasible" and r.length == pytest.approx(1 + math.sqrt(2))
    # 4 moves, no turn allowed, S and G not on one line: no walk at all
    inst = make_instance(4, 4, start=(0, 0), goal=(3, 1), moves=4, eps_length=4, eps_smoothness=0.0)
    assert solve(inst, "shortest").status == "infeasible"
    # 4 moves, 90-degree turns allowed but no reversal: a detour is needed to end heading back
    # ...which never costs length here, since the Manhattan walk needs no reversal
    inst = make_instance(4, 4, start=(0, 0), goal=(3, 1), moves=4, eps_length=4, eps_smoothness=math.pi / 2)
    assert solve(inst, "shortest").length == 4


def test_start_equals_goal():
    inst = make_instance(3, 3, start=(1, 1), goal=(1, 1), eps_length=0)
    r = solve(inst, "shortest")
    assert r.feasible and r.length == 0 and r.coverage == 9.0


def test_the_search_is_networkx_dijkstra_and_the_written_walk_is_as_short():
    import networkx as nx
    import numpy as np

    from cbpp_opt.engines.shortest_walk import shortest_walk
    from cbpp_opt.evaluate import evaluate
    from cbpp_opt.methods import shortest

    rng = np.random.default_rng(0)
    for _ in range(150):
        w, h = (int(v) for v in rng.integers(1, 8, size=2))
        s, g = (int(rng.integers(w)), int(rng.integers(h))), (int(rng.integers(w)), int(rng.integers(h)))
        if s == g:
            continue
        inst = make_instance(w, h, start=s, goal=g, moves=int(rng.choice([4, 8])), eps_length=100,
                             eps_smoothness=float(rng.choice([0, math.pi / 4, math.pi / 2, math.pi])))
        try:
            L, states = nx.single_source_dijkstra(shortest.state_graph(inst), "S", "G", weight="weight")
            ref = [list(inst.start)] + [[st[0], st[1]] for st in states[1:-1]]
        except nx.NetworkXNoPath:
            L, ref = math.inf, None
        assert shortest_walk(inst) == (L, ref)
        walk = shortest.straight_walk(inst)
        assert (walk is None) == (ref is None)
        if walk is not None:
            m = evaluate(inst, walk)
            assert m.length == pytest.approx(L) and m.smoothness <= inst.eps_smoothness + 1e-9


def test_large_grids_get_the_written_walk_at_once():
    import time

    import numpy as np

    from cbpp_opt.instance import instance_from_dict

    inst = instance_from_dict({"weights": np.ones((1000, 1000)), "start": [0, 0], "goal": [999, 500],
                               "eps_length": 1499, "eps_smoothness": math.pi / 2})
    t0 = time.perf_counter()
    r = solve(inst, "shortest", time_limit=1)
    assert r.status == "feasible" and r.length == 1499 and time.perf_counter() - t0 < 1


def test_the_walk_around_zones_is_networkx_dijkstra_on_the_state_graph():
    # the one search (engines.shortest_walk) behind shortest and the GAs' seed, with random
    # zones, any moves and smoothness limit: the walk networkx's Dijkstra finds on state_graph
    import networkx as nx
    import numpy as np

    from cbpp_opt.engines import ga
    from cbpp_opt.engines.shortest_walk import shortest_walk
    from cbpp_opt.instance import instance_from_dict
    from cbpp_opt.methods import shortest

    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(120):
        w, h = (int(v) for v in rng.integers(2, 8, size=2))
        cells = [(x, y) for y in range(h) for x in range(w)]
        s, g = (cells[int(i)] for i in rng.choice(len(cells), 2, replace=False))
        zones = [c for c in cells if c not in (s, g) and rng.random() < 0.3]
        moves = int(rng.choice([4, 8]))
        eps_s = float(rng.choice([math.pi / 4, math.pi / 2, math.pi]))
        inst = instance_from_dict({"name": "z", "weights": [[1.0] * w] * h, "start": list(s),
                                   "goal": list(g), "fov": 1, "moves": moves, "eps_length": 100,
                                   "eps_smoothness": eps_s, "no_fly": [list(c) for c in zones]})
        try:
            L, states = nx.single_source_dijkstra(shortest.state_graph(inst), "S", "G", weight="weight")
            ref = [list(inst.start)] + [[st[0], st[1]] for st in states[1:-1]]
        except (nx.NetworkXNoPath, nx.NodeNotFound):  # no path; or the zones close every first step
            L, ref = math.inf, None
        assert shortest_walk(inst) == (L, ref)
        walk = ga.zone_free_walk(inst, moves)
        if ref is not None:  # the GAs' seed: this walk (the smooth one first)
            assert walk == [tuple(p) for p in ref]
            checked += 1
    assert checked >= 30
