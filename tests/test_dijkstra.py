import math

import numpy as np
import pytest

from cbpp_opt import status
from cbpp_opt.engines.ga import NO_FEASIBLE
from cbpp_opt.errors import InputError
from cbpp_opt.methods import dijkstra
from cbpp_opt.registry import solve
from helpers import make_instance


def test_hand_computed_3x3():
    # fov 1 (m = 0): W^dir is the weight of the cell entered, K = 2, edge weight 2 - W(target).
    # weights[y][x]; cells of weight 1: (0,1), (1,1), (1,2).
    weights = [[0, 0, 0], [1, 1, 0], [0, 1, 0]]
    inst = make_instance(3, 3, weights=weights, start=(0, 0), goal=(2, 2), fov=1, eps_length=4,
                         eps_smoothness=math.pi / 2)
    # URUR costs 8 - 3 = 5; UURR, RUUR, URRU 6; RURU 7; RRUU 8; longer ones >= 12 - 3 = 9
    r = solve(inst, "dijkstra")
    assert r.path == [[0, 0], [0, 1], [1, 1], [1, 2], [2, 2]]
    assert r.status == "feasible" and r.rise == 1.0 and r.coverage == 3.0


def test_direction_weights_eq23_fov3():
    rng = np.random.default_rng(0)
    w = rng.random((4, 5))
    inst = make_instance(5, 4, weights=w.tolist(), fov=3, goal=(4, 3))
    wd = dijkstra.direction_weights(inst)

    def W(x, y):
        return w[y, x] if 0 <= x < 5 and 0 <= y < 4 else 0.0
    for y in range(4):
        for x in range(5):
            assert wd["R"][y, x] == pytest.approx(sum(W(x + 2, y + i) for i in (-1, 0, 1)))
            assert wd["L"][y, x] == pytest.approx(sum(W(x - 2, y + i) for i in (-1, 0, 1)))
            assert wd["U"][y, x] == pytest.approx(sum(W(x + i, y + 2) for i in (-1, 0, 1)))
            assert wd["D"][y, x] == pytest.approx(sum(W(x + i, y - 2) for i in (-1, 0, 1)))
    g = dijkstra.coverage_graph(inst, 4.0)
    assert g[(1, 1)][(2, 1)]["weight"] == pytest.approx(4.0 - wd["R"][1, 1])
    assert g.number_of_edges() == 2 * (4 * 4 + 5 * 3)


def test_infeasible_dijkstra_path_is_reported_honestly_and_K_checked():
    # eps_s = 0 on a 4-lattice forbids every turn, and S, G are not aligned: no feasible walk
    inst = make_instance(5, 5, pattern="squarel", start=(0, 0), goal=(4, 4), eps_length=8, eps_smoothness=0.0)
    r = solve(inst, "dijkstra")
    assert r.status == status.NOT_FOUND and r.path is not None and not r.feasible
    assert r.message.startswith(NO_FEASIBLE) and "path given" in r.message
    with pytest.raises(InputError):
        solve(inst, "dijkstra", params={"K": 2.0})
    assert solve(inst, "dijkstra").path == r.path


def test_dijkstra_crash_is_an_error(monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("graph exploded")

    monkeypatch.setattr(dijkstra, "direction_weights", boom)
    r = solve(make_instance(5, 5), "dijkstra")
    assert r.status == status.ERROR and "graph exploded" in r.message and r.path is None


def test_the_search_is_networkx_dijkstra_path_without_the_graph():
    import networkx as nx

    rng = np.random.default_rng(1)
    for _ in range(120):
        w, h = (int(v) for v in rng.integers(1, 12, size=2))
        fov = int(rng.choice([1, 3, 5]))
        s, g = (int(rng.integers(w)), int(rng.integers(h))), (int(rng.integers(w)), int(rng.integers(h)))
        if rng.random() < 0.5:  # many ties
            inst = make_instance(w, h, pattern=str(rng.choice(["squarel", "back_and_forth"])), fov=fov,
                                 start=s, goal=g)
        else:
            inst = make_instance(w, h, weights=(rng.integers(0, 3, size=(h, w)) / 2).tolist(), fov=fov,
                                 start=s, goal=g)
        K = fov + 1.0
        ref = nx.dijkstra_path(dijkstra.coverage_graph(inst, K), s, g, weight="weight")
        assert dijkstra.cheapest_path(inst, K) == [list(p) for p in ref]
        wd, wc = dijkstra.direction_weights(inst), dijkstra._direction_weights_cumulative(inst)
        assert all(np.allclose(wd[k], wc[k]) for k in wd)


def test_dijkstra_stops_at_the_deadline_without_a_path():
    from cbpp_opt.registry import Deadline

    inst = make_instance(300, 300, weights=np.full((300, 300), 0.5).tolist())
    assert dijkstra.cheapest_path(inst, 4.0, Deadline(0)) is None
    r = solve(inst, "dijkstra", time_limit=1e-3)
    assert r.status == status.TIME_LIMIT and r.path is None


def test_a_huge_K_is_refused_naming_it():
    """K = 1e308 overflowed a walk's cost to inf, and the search said the no-fly zones (there were
    none) left no path: K is at most 1e12."""
    from cbpp_opt.errors import InputError
    from cbpp_opt.instance import load_instance
    from cbpp_opt.registry import solve

    inst = load_instance("data/suite/suite-bf-5x5-m4-s90-nl0.5.json")
    with pytest.raises(InputError) as e:
        solve(inst, "dijkstra", params={"K": 1e308})
    assert e.value.field == "param.K" and "1e12" in e.value.message
    assert solve(inst, "dijkstra", params={"K": 1e12}).feasible
