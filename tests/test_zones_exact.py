"""The lattice methods honour the no-fly zones exactly ([contract, section 8][contract-8], issue 20
part 2).

``exact``, ``milp`` and ``milp-casadi`` equal the exhaustive optimum of ``tests/exhaustive.py``
(written apart from ``zones.py``) on every ZONE_CASES row and on random zones, and prove
``infeasible`` where it finds no walk; ``shortest`` has the length of ``zones.walk_distance`` at
eps_s = pi; ``lns`` and ``bound`` keep out of the zones and ``bound`` stays above the optimum. Every
path returned is checked by the evaluator and, independently, by shapely.
"""

import functools
import math

import casadi
import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, box

from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.methods import shortest
from cbpp_opt.registry import solve
from cbpp_opt.zones import blocked_mask, walk_distance

from exact_cases import ZONE_CASES, make_zone_case, zone_case_id
from exhaustive import best_walk

HAS_CASADI = casadi.has_conic("highs")


@functools.lru_cache(maxsize=None)
def _optimum(i: int):
    return best_walk(make_zone_case(ZONE_CASES[i]))[0]


def _touches_zone(path, no_fly) -> bool:
    """Shapely's verdict (apart from zones.py): a point of the path in a closed no-fly cell."""
    pts = [tuple(map(float, p)) for p in path]
    geom = Point(pts[0]) if len(pts) == 1 else LineString(pts)
    return any(shapely.intersects(geom, box(x - .5, y - .5, x + .5, y + .5)) for x, y in no_fly)


def _check_path(inst, r):
    """A returned path is feasible for the evaluator and touches no zone for shapely."""
    if r.path is not None:
        assert r.feasible, (r.status, r.message)
        assert not _touches_zone(r.path, inst.no_fly), r.path


def _agrees(inst, r, opt):
    _check_path(inst, r)
    if opt is None:
        assert r.status == "infeasible" and r.path is None, r.message
    else:
        assert r.status == "optimal", r.message
        assert r.coverage == pytest.approx(opt, abs=1e-6)


ROWS = list(range(len(ZONE_CASES)))
IDS = [zone_case_id(c) for c in ZONE_CASES]


@pytest.mark.parametrize("method", ["exact", "milp",
                                    pytest.param("milp-casadi", marks=pytest.mark.skipif(
                                        not HAS_CASADI, reason="casadi highs plugin missing"))])
@pytest.mark.parametrize("i", ROWS, ids=IDS)
def test_exact_methods_equal_the_exhaustive_optimum(i, method):
    """A generous limit: the solvers end when they prove (seconds idle), and a loaded machine
    (37 s for milp-casadi on z37 at a load of 5) must not turn a proof into time_limit."""
    inst = make_zone_case(ZONE_CASES[i])
    _agrees(inst, solve(inst, method, time_limit=300), _optimum(i))


@pytest.mark.parametrize("i", ROWS, ids=IDS)
def test_exact_without_the_time_graph(i):
    """The fallback when the graph is too large (lns and the grid bounds) keeps out of the zones,
    its bound is above the optimum, and it proves infeasible where no walk exists."""
    inst = make_zone_case(ZONE_CASES[i])
    r = solve(inst, "exact", time_limit=6, params={"max_arcs": 1})
    opt = _optimum(i)
    _check_path(inst, r)
    if opt is None:
        assert r.status == "infeasible" and r.path is None, r.message
    else:
        assert r.path is not None and r.coverage <= opt + 1e-6
        assert r.bound is None or r.bound >= opt - 1e-6


@pytest.mark.parametrize("i", [i for i in ROWS if _optimum(i) is None] + [0])
def test_exact_proves_infeasible_without_the_graph(i):
    """The path taken when no time graph is built (the grid too large for it): with no walk
    around the zones the status is infeasible, a proof by d_min or the shortest smooth walk."""
    from cbpp_opt.methods import exact
    from cbpp_opt.runtime import Deadline

    inst = make_zone_case(ZONE_CASES[i])
    out = exact._without_graph(inst, exact.Params(), np.random.default_rng(0), Deadline(5), "test")
    assert (out.status == "infeasible") == (_optimum(i) is None), out.message
    assert out.status == "infeasible" or out.path is not None


@pytest.mark.parametrize("i", ROWS, ids=IDS)
def test_lns_and_bound_keep_out_of_the_zones(i):
    inst = make_zone_case(ZONE_CASES[i])
    opt = _optimum(i)
    for method in ("lns", "bound"):
        r = solve(inst, method, seed=1, time_limit=5)
        _check_path(inst, r)
        if opt is None:
            assert r.path is None and r.status in ("infeasible", "not_found"), (method, r.message)
            continue
        assert r.path is not None and r.coverage <= opt + 1e-6, (method, r.message)
        if method == "bound":
            assert r.bound >= opt - 1e-6


def test_lns_windows_walk_around_a_wall():
    """A grid large enough for lns's windows to matter: a wall with one gap between S and G and
    heavy weights behind it; every window's re-optimisation keeps to the gap."""
    w, h = 14, 10
    wall = [(6, y) for y in range(h) if y != 7] + [(10, y) for y in range(2, 6)]
    weights = np.random.default_rng(5).random((h, w)).round(3)
    inst = instance_from_dict({"name": "wall", "start": [0, 0], "goal": [13, 0], "fov": 3,
                               "weights": weights.tolist(), "eps_smoothness": math.pi / 2,
                               "moves": 4, "no_fly": [list(c) for c in wall],
                               "eps_length": 1.4 * walk_distance((0, 0), (13, 0), 4,
                                                                 blocked_mask(wall, w, h))})
    r = solve(inst, "lns", seed=3, time_limit=30)
    _check_path(inst, r)
    assert r.path is not None and r.status == "feasible"
    base = solve(inst, "shortest")
    assert r.coverage > base.coverage  # the windows did improve on the start walk


# --- shortest ------------------------------------------------------------------------------------

def _random_zone_instance(w, h, moves, seed, density, eps_s=math.pi, n_l=None):
    rng = np.random.default_rng(seed)
    s, g = (0, 0), (w - 1, h - 1)
    cells = [(x, y) for y in range(h) for x in range(w)
             if (x, y) not in (s, g) and rng.random() < density]
    eps_l = eps_length_for(s, g, moves, 0.0) + 2 * (w + h) if n_l is None else None
    if n_l is not None:
        d = walk_distance(s, g, moves, blocked_mask(cells, w, h))
        eps_l = (d if math.isfinite(d) else eps_length_for(s, g, moves, 0.0)) * (1 + n_l)
    return instance_from_dict({"name": "rz", "start": list(s), "goal": list(g), "fov": 3,
                               "weights": rng.random((h, w)).round(3).tolist(), "moves": moves,
                               "eps_length": eps_l, "eps_smoothness": eps_s,
                               "no_fly": [list(c) for c in cells]})


@pytest.mark.parametrize("moves", [4, 8])
@pytest.mark.parametrize("seed", range(12))
def test_shortest_is_the_walk_distance(moves, seed):
    inst = _random_zone_instance(9, 7, moves, seed, density=0.2 + 0.03 * seed)
    d = walk_distance(inst.start, inst.goal, moves, inst.blocked)
    r = solve(inst, "shortest")
    _check_path(inst, r)
    if math.isinf(d):
        assert r.status == "infeasible" and r.path is None
    else:
        assert r.status == "feasible" and r.length == pytest.approx(d, abs=1e-9)


def test_shortest_proves_a_budget_too_short_around_the_zones():
    wall = [(2, y) for y in range(4)]  # S and G on either side, the gap at the top
    d = walk_distance((0, 0), (4, 0), 4, blocked_mask(wall, 5, 5))
    inst = instance_from_dict({"name": "short", "start": [0, 0], "goal": [4, 0], "fov": 3,
                               "weights": [[1.0] * 5] * 5, "moves": 4, "eps_length": d - 0.5,
                               "eps_smoothness": math.pi,
                               "no_fly": [list(c) for c in wall]})
    for method in ("shortest", "exact", "milp", "bound"):
        r = solve(inst, method, time_limit=20)
        assert r.status == "infeasible" and r.path is None, (method, r.message)


def test_shortest_searches_large_grids_with_zones(monkeypatch):
    """The written-down walk would cross the zone: with zones the search runs on any size."""
    monkeypatch.setattr(shortest, "SEARCH_MAX_CELLS", 4)
    inst = instance_from_dict({"name": "big", "start": [0, 0], "goal": [5, 0], "fov": 3,
                               "weights": [[1.0] * 6] * 3, "moves": 4, "eps_length": 20.0,
                               "eps_smoothness": math.pi,
                               "no_fly": [[2, 0], [3, 0]]})
    r = solve(inst, "shortest")
    assert r.status == "feasible" and r.length == pytest.approx(7.0)
    _check_path(inst, r)
    free = solve(inst.with_(no_fly=None), "shortest")  # without zones: the written-down walk
    assert free.path == [[x, 0] for x in range(6)]


def test_shortest_stopped_with_zones_gives_no_walk():
    inst = _random_zone_instance(60, 60, 8, 0, density=0.05)
    r = solve(inst, "shortest", time_limit=1e-6)
    assert r.status == "time_limit" and r.path is None


# --- random zones ----------------------------------------------------------------------------------

@st.composite
def zone_instances(draw):
    w, h = draw(st.integers(4, 6)), draw(st.integers(4, 6))
    moves = draw(st.sampled_from([4, 8]))
    s = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
    g = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
    cells = [(x, y) for y in range(h) for x in range(w) if (x, y) not in (s, g)]
    zones = draw(st.lists(st.sampled_from(cells), max_size=min(6, len(cells)), unique=True))
    eps_s = draw(st.sampled_from([math.pi / 4, math.pi / 2, math.pi]))
    n_l = draw(st.sampled_from([0.0, 0.2, 0.4]))
    d = walk_distance(s, g, moves, blocked_mask(zones, w, h))
    base = d if math.isfinite(d) else eps_length_for(s, g, moves, 0.0)
    seed = draw(st.integers(0, 1000))
    return instance_from_dict({
        "name": "hz", "start": list(s), "goal": list(g), "fov": 3, "moves": moves,
        "eps_length": max(base * (1 + n_l), eps_length_for(s, g, moves, 0.0), 1.0),
        "eps_smoothness": eps_s, "no_fly": [list(c) for c in sorted(zones)],
        "weights": np.random.default_rng(seed).random((h, w)).round(3).tolist()})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances())
def test_exact_equals_the_exhaustive_optimum_on_random_zones(inst):
    opt = best_walk(inst, max_walks=200_000)[0]
    r = solve(inst, "exact", time_limit=30)
    _agrees(inst, r, opt)
    r = solve(inst, "shortest")
    _check_path(inst, r)
    assert (r.path is None) == (opt is None)


@pytest.mark.parametrize("method", ["exact", "milp", "milp-casadi", "shortest", "bound"])
def test_a_wall_of_zones_is_named_as_the_reason(method):
    """Zones that separate S from G: every prover of infeasibility says so in the same words
    (``status.no_walk``; exact, milp and milp-casadi said "no eps_s-smooth walk from S to G within
    eps_length", as if the budget were short); exact without its time graph too."""
    from cbpp_opt.methods import exact
    from cbpp_opt.runtime import Deadline
    from cbpp_opt.status import no_walk

    if method == "milp-casadi" and not HAS_CASADI:
        pytest.skip("casadi without HiGHS")
    inst = instance_from_dict({"name": "wall", "weights": [[1.0] * 5] * 3, "start": [0, 1],
                               "goal": [4, 1], "fov": 1, "eps_length": 20, "moves": 4,
                               "eps_smoothness": math.pi, "no_fly": [[2, 0], [2, 1], [2, 2]]})
    r = solve(inst, method, time_limit=20)
    assert r.status == "infeasible" and r.message.endswith(no_walk(inst))
    assert no_walk(inst) == "no walk from S to G: the no-fly zones separate them"
    out = exact._without_graph(inst, exact.Params(), np.random.default_rng(0), Deadline(5), "test")
    assert out.status == "infeasible" and out.message.endswith(no_walk(inst))
