"""abe, nbe and dijkstra honour the no-fly zones (the contract, section 8; issue 20 part 2).

Every returned path is checked twice: by the evaluator (its one feasibility rule with the budget
waived) and by shapely, written out here from the contract's sentence (no point of the path in a
closed no-fly cell). Where the exhaustive reference finds a feasible walk, the GAs find a feasible
path (their populations are seeded by a shortest smooth walk around the zones); where the zones
leave no walk at all, each says not_found without a path.
"""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st

from cbpp_opt import status
from cbpp_opt.engines import ga
from cbpp_opt.evaluate import is_feasible
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.methods import abe, nbe
from cbpp_opt.registry import four_move_restriction, solve
from cbpp_opt.zones import blocked_mask
from exact_cases import ZONE_CASES, make_zone_case, zone_case_id
from exhaustive import best_walk
from helpers import apply_operator_repeatedly

#: small GA runs: the seed walk is in the first population, so feasibility needs few generations
SMALL = {"pop": 12, "g_max": 8}


def touches_zone_shapely(instance, path) -> bool:
    """The contract's rule, by shapely: the path (a point when it does not move) meets a closed
    no-fly cell."""
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    geom = (shapely.Point(pts[0]) if np.all(pts == pts[0]) else shapely.LineString(pts))
    cells = np.array(instance.no_fly, dtype=np.float64).reshape(-1, 2)
    boxes = shapely.box(cells[:, 0] - 0.5, cells[:, 1] - 0.5, cells[:, 0] + 0.5, cells[:, 1] + 0.5)
    return bool(np.any(shapely.intersects(geom, boxes)))


def zone_free_by_evaluator(instance, path) -> bool:
    """The evaluator's feasibility with the length and smoothness budgets waived: S to G, in the
    area, touching no zone."""
    return is_feasible(instance, np.asarray(path, dtype=np.float64), 0.0, 0.0)


def check_result(instance, r):
    """What every result on a zone instance must satisfy."""
    assert r.status != status.ERROR, r.message
    if r.path is not None:
        assert zone_free_by_evaluator(instance, r.path), (r.status, r.path)
        assert not touches_zone_shapely(instance, r.path), (r.status, r.path)
    if r.status == status.FEASIBLE:
        assert r.feasible and r.path is not None


def lattice_problem(instance):
    """The 4-move problem abe and dijkstra solve: the instance, or an 8-move instance's 4-move
    restriction (None when its budget is below the 4-move distance)."""
    return instance if instance.moves == 4 else four_move_restriction(instance)[0]


@pytest.mark.parametrize("case", ZONE_CASES, ids=zone_case_id)
def test_zone_cases(case):
    inst = make_zone_case(case)
    lat = lattice_problem(inst)
    assert lat is not None  # every case's budget admits its 4-move restriction
    runs = [(lat, "abe", SMALL), (inst, "nbe", SMALL), (lat, "dijkstra", None)]
    for target, method, params in runs:
        r = solve(target, method, seed=0, params=params)
        check_result(target, r)
        exists = best_walk(target)[0] is not None
        if method != "dijkstra" and exists:  # the GAs: feasible wherever a feasible walk exists
            assert r.status == status.FEASIBLE, (method, r.message)
        if not math.isfinite(target.d_min):  # no walk around the zones at all
            assert r.status == status.NOT_FOUND and r.path is None, (method, r.status)
            assert r.message.startswith(ga.NO_FEASIBLE)


def test_enclosed_start_not_found_without_path():
    case = next(c for c in ZONE_CASES if c[3] == (2, 2) and c[5] == 8)  # S walled in on all sides
    inst = make_zone_case(case)
    assert not math.isfinite(inst.d_min)
    for target, method in ((lattice_problem(inst), "abe"), (inst, "nbe"),
                           (lattice_problem(inst), "dijkstra")):
        r = solve(target, method, seed=1)
        assert (r.status, r.path) == (status.NOT_FOUND, None), method
    assert abe.initial_population(abe.Context.of(lattice_problem(inst), abe.Params()),
                                  lattice_problem(inst), abe.Params(),
                                  np.random.default_rng(0)) == []


def test_same_seed_same_result_with_zones():
    inst = make_zone_case(ZONE_CASES[2])
    for target, method in ((inst, "abe"), (inst, "nbe")):
        r1, r2 = (solve(target, method, seed=7, params=SMALL) for _ in range(2))
        assert (r1.status, r1.path, r1.coverage) == (r2.status, r2.path, r2.coverage)


@pytest.mark.parametrize("case", [ZONE_CASES[0], ZONE_CASES[2], ZONE_CASES[7]], ids=zone_case_id)
def test_operators_keep_chromosomes_out_of_the_zones(case):
    """Every candidate of every operator, over rounds of offspring: abe's pass its one check (area
    and zones), nbe's are rejected by touches_zone exactly when shapely finds them in a zone."""
    inst = lattice_problem(make_zone_case(case))
    params = abe.Params(pop=8)
    ctx = abe.Context.of(inst, params)
    rng = np.random.default_rng(3)
    pop = abe.initial_population(ctx, inst, params, rng)
    assert len(pop) == 8
    for name, op in abe.OPERATORS.items():
        for child in apply_operator_repeatedly(op, ctx, list(pop), rng, rounds=10):
            assert abe.is_organised(ctx, child), name
            assert not touches_zone_shapely(inst, abe.positions(ctx, child)), (name, child)

    inst = make_zone_case(case)
    params = nbe.Params(pop=8)
    ctx = nbe.Context.of(inst, params)
    pop = nbe.initial_population(ctx, inst, params, rng)
    assert len(pop) == 8 and not nbe.touches_zone(inst, pop).any()
    assert all(not touches_zone_shapely(inst, c) for c in pop)
    for name, op in nbe.OPERATORS.items():
        kids = list(apply_operator_repeatedly(op, ctx, list(pop), rng, rounds=10))
        verdict = nbe.touches_zone(inst, kids)
        assert verdict.tolist() == [touches_zone_shapely(inst, c) for c in kids], name


def test_seed_walk_is_shortest_around_the_zones():
    """ga.zone_free_walk: as long as the shortest walk around the zones (zones.walk_distance via
    Instance.d_min) when the smoothness limit allows any turn; every step open."""
    for case in ZONE_CASES:
        inst = make_zone_case(case).with_(eps_smoothness=math.pi)
        walk = ga.zone_free_walk(inst, inst.moves)
        if not math.isfinite(inst.d_min):
            assert walk is None
            continue
        pts = np.asarray(walk, dtype=np.float64)
        assert math.isclose(np.hypot(*np.diff(pts, axis=0).T).sum(), inst.d_min)
        assert zone_free_by_evaluator(inst, walk) and not touches_zone_shapely(inst, walk)


@st.composite
def zone_instances(draw):
    w, h = draw(st.integers(3, 5)), draw(st.integers(3, 5))
    cell = st.tuples(st.integers(0, w - 1), st.integers(0, h - 1))
    s, g = draw(cell), draw(cell)
    zones = sorted(set(draw(st.lists(cell, max_size=w * h // 3))) - {s, g})
    moves = draw(st.sampled_from([4, 8]))
    eps_s = draw(st.sampled_from([math.pi / 4, math.pi / 2, math.pi]))
    n_l = draw(st.sampled_from([0.0, 0.2, 0.4]))
    eps_l = eps_length_for(s, g, moves, n_l, blocked_mask(zones, w, h))
    if not math.isfinite(eps_l):
        eps_l = eps_length_for(s, g, moves, n_l)
    return instance_from_dict({
        "name": "hz", "start": list(s), "goal": list(g), "fov": 3, "eps_length": eps_l,
        "eps_smoothness": eps_s, "moves": moves, "no_fly": [list(z) for z in zones],
        "weights": np.random.default_rng(draw(st.integers(0, 99))).random((h, w)).round(2).tolist(),
    })


@settings(max_examples=60, deadline=None)
@given(inst=zone_instances(), seed=st.integers(0, 10**6))
def test_random_zones(inst, seed):
    lat = lattice_problem(inst)
    for target, method, params in ((lat, "abe", SMALL), (inst, "nbe", SMALL),
                                   (lat, "dijkstra", None)):
        if target is None:
            continue
        r = solve(target, method, seed=seed, params=params)
        check_result(target, r)
        if method != "dijkstra" and best_walk(target)[0] is not None:
            assert r.status == status.FEASIBLE, (method, r.message)
        if not math.isfinite(target.d_min):
            assert r.path is None and r.status == status.NOT_FOUND
