"""The any-angle methods (apf, refine, anyangle) honour the no-fly zones (contract section 8): every
path they return is zone-free, by the evaluator and by an independent shapely check per zone cell;
apf goes around a block on its straight way; refine's corridors keep IPOPT out of the zones; an
enclosed start gives ``not_found`` and no path."""

import dataclasses
import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, box

from cbpp_opt import registry, status
from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import instance_from_dict
from cbpp_opt.methods import apf, refine
from cbpp_opt.registry import solve
from cbpp_opt.zones import segments_blocked
from exact_cases import ZONE_CASES, make_zone_case, zone_case_id
from helpers import make_instance

SMALL_NBE = "pop=20,g_max=10"
ENCLOSED = [c for c in ZONE_CASES if c[0:2] == (5, 5) and c[3] == (2, 2)]  # S walled in


def with_zones(inst, zones):
    d = inst.to_dict()
    d["no_fly"] = [list(z) for z in zones]
    return instance_from_dict(d)


def shapely_touches(path, zones) -> bool:
    """The independent check: does the path meet a closed zone cell (GEOS: touching intersects)?"""
    geom = LineString(path) if len(path) > 1 else Point(path[0])
    return any(shapely.intersects(geom, box(x - .5, y - .5, x + .5, y + .5)) for x, y in zones)


def assert_zone_free(inst, r):
    """``r``'s path (if any) touches no zone, by the evaluator (on a copy without budget and
    smoothness limits, so that only the area and the zones decide) and by shapely; a path of
    status feasible is feasible."""
    if r.path is None:
        assert r.status != status.FEASIBLE
        return
    loose = inst.with_(eps_length=1e6, eps_smoothness=math.pi)
    assert evaluate(loose, r.path).feasible, r.path
    assert not shapely_touches(r.path, inst.no_fly), r.path
    if r.status == status.FEASIBLE:
        assert r.feasible


@st.composite
def zone_instances(draw):
    """Small random instances with random zones (S and G free; some leave no path at all)."""
    w, h = draw(st.integers(4, 8)), draw(st.integers(4, 8))
    cells = [(x, y) for y in range(h) for x in range(w)]
    s, g = draw(st.sampled_from(cells)), draw(st.sampled_from(cells))
    free = [c for c in cells if c not in (s, g)]
    zones = draw(st.lists(st.sampled_from(free), unique=True, max_size=len(free) // 4))
    inst = make_instance(w, h, pattern=draw(st.sampled_from(["squarel", "back_and_forth"])),
                         start=s, goal=g, moves=draw(st.sampled_from([4, 8])),
                         eps_length=2.0 * (w + h),
                         eps_smoothness=draw(st.sampled_from([math.pi / 2, math.pi])))
    return with_zones(inst, zones)


# --- apf ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", ZONE_CASES, ids=zone_case_id)
def test_apf_paths_are_zone_free_on_the_zone_cases(case):
    inst = make_zone_case(case)
    for C in (0.0, 0.5, 0.9):
        assert_zone_free(inst, solve(inst, "apf", params={"C": C}))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances(), C=st.sampled_from([0.0, 0.5, 0.9]), step=st.sampled_from([0.25, 0.5, 1.0]))
def test_apf_paths_are_zone_free_on_random_zones(inst, C, step):
    r = solve(inst, "apf", params={"C": C, "step": step})
    assert_zone_free(inst, r)
    if r.path is not None:
        assert r.path[0] == list(inst.start) and r.path[-1] == list(inst.goal)
    else:
        assert r.status == status.NOT_FOUND and "no-fly" in r.message


@pytest.mark.parametrize("zones", [[(7, 7)], [(x, y) for x in (6, 7, 8) for y in (6, 7, 8)],
                                   [(7, y) for y in range(4, 11)]], ids=["cell", "3x3", "wall"])
@pytest.mark.parametrize("C", [0.0, 0.5, 0.9])
def test_apf_goes_around_a_block_on_the_straight_line(zones, C):
    open_sky = make_instance(15, 15, pattern="squarel", start=(0, 7), goal=(14, 7))
    inst = with_zones(open_sky, zones)
    # without the zones the flight crosses the block: the test asks for a detour
    assert shapely_touches(solve(open_sky, "apf", params={"C": C}).path, zones)
    r = solve(inst, "apf", params={"C": C})
    assert r.status == status.FEASIBLE and r.path[-1] == [14, 7]
    assert_zone_free(inst, r)


def test_apf_never_steps_into_a_zone():
    """Each step of the flight is checked (not only the path at the end): the flight's points
    come one step apart, and none of its segments touches the zone."""
    inst = with_zones(make_instance(15, 15, pattern="squarel", start=(0, 7), goal=(14, 7)),
                      [(7, y) for y in range(4, 11)])
    pts, stopped = apf.fly(inst, apf.Params())
    assert not stopped and pts is not None
    assert not segments_blocked(pts[:-1], pts[1:], inst.blocked).any()
    assert np.all(np.hypot(*np.diff(pts, axis=0).T) <= apf.Params().step + 1e-9)


# --- refine --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", ZONE_CASES[:4], ids=zone_case_id)
def test_refine_paths_are_zone_free_on_the_zone_cases(case):
    inst = make_zone_case(case)
    assert_zone_free(inst, solve(inst, "refine", seed=0, time_limit=5,
                                 params={"base_params": SMALL_NBE}))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances())
def test_refine_paths_are_zone_free_on_random_zones(inst):
    assert_zone_free(inst, solve(inst, "refine", seed=0, time_limit=5, params={"base": "apf"}))


@pytest.fixture(scope="module")
def beside_a_wall():
    """A straight base walk along y = 4 right beside a zone row (y = 5, x = 2..6), the weight
    behind the wall: the NLP wants to go up, the zones are in its way."""
    w, h = 9, 9
    weights = [[(1.0 if y >= 5 else 0.05) for x in range(w)] for y in range(h)]
    inst = make_instance(w, h, weights=weights, start=(0, 4), goal=(8, 4), eps_length=14,
                         eps_smoothness=math.pi)
    return with_zones(inst, [(x, 5) for x in range(2, 7)])


def test_refine_beside_a_zone_keeps_out_and_keeps_its_base_coverage(beside_a_wall):
    inst = beside_a_wall
    base = solve(inst, "shortest")
    assert base.feasible and not shapely_touches(base.path, inst.no_fly)
    r = solve(inst, "refine", seed=0, time_limit=10, params={"base": "shortest"})
    assert_zone_free(inst, r)
    assert r.feasible and r.coverage >= base.coverage - 1e-9
    assert r.history and r.coverage > base.coverage  # it did refine, around the wall
    # the corridors kept IPOPT itself out of the zones: no stage had to be pulled back
    assert all(h["feasible"] and not h["pulled_back"] for h in r.history)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances(), seed=st.integers(0, 2**31 - 1))
def test_corridors_keep_every_point_of_their_boxes_out_of_the_zones(inst, seed):
    """For a zone-free path (apf's), any vertices within the corridor bounds give a zone-free path,
    and the cut path has the geometry of the path."""
    pts, _ = apf.fly(inst, apf.Params())
    if pts is None or len(pts) < 2:
        return
    x, lo, hi = refine.corridors(inst, pts, trust=3.0)
    assert np.all(lo <= x) and np.all(x <= hi)
    assert not segments_blocked(x[:-1], x[1:], inst.blocked).any()
    assert LineString(x).hausdorff_distance(LineString(pts)) < 1e-9
    rng = np.random.default_rng(seed)
    for _ in range(20):
        y = rng.uniform(np.where(np.isfinite(lo), lo, x), np.where(np.isfinite(hi), hi, x))
        y[0], y[-1] = x[0], x[-1]
        assert not segments_blocked(y[:-1], y[1:], inst.blocked).any()
        assert not shapely_touches(y.tolist(), inst.no_fly)


def test_refine_does_not_return_a_base_path_that_touches_a_zone(monkeypatch):
    """A base method that (wrongly) crosses a zone: refine neither refines nor returns its path."""
    inst = make_zone_case(ZONE_CASES[0])
    crossing = [list(inst.start), list(inst.goal)]  # the diagonal through the zones
    assert shapely_touches(crossing, inst.no_fly)
    real = registry.solve

    def fake(instance, method, **kw):
        if method == "shortest":
            r = real(instance, "shortest", **kw)
            return dataclasses.replace(r, path=crossing)
        return real(instance, method, **kw)

    monkeypatch.setattr(registry, "solve", fake)
    r = solve(inst, "refine", seed=0, time_limit=5, params={"base": "shortest"})
    assert r.path is None and r.status == status.NOT_FOUND and "no-fly" in r.message


# --- anyangle ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", [ZONE_CASES[0], ZONE_CASES[2]], ids=zone_case_id)
def test_anyangle_paths_are_zone_free_and_every_stage_gets_the_zones(case, monkeypatch):
    inst = make_zone_case(case)
    seen = []
    real = registry.solve

    def spy(instance, method, **kw):
        seen.append((method, instance.moves, instance.no_fly))
        return real(instance, method, **kw)

    monkeypatch.setattr(registry, "solve", spy)
    r = solve(inst, "anyangle", seed=0, time_limit=5, params={"nbe_params": SMALL_NBE})
    assert_zone_free(inst, r)
    assert r.feasible
    stages = [s for s in seen if s[0] in ("lns", "nbe")]
    assert {s[0] for s in stages} == {"lns", "nbe"}
    assert all(zones == inst.no_fly for _, _, zones in stages)  # the 8-move copy keeps them
    if inst.moves == 4:
        assert any(m == "lns" and moves == 8 for m, moves, _ in stages)


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances())
def test_anyangle_paths_are_zone_free_on_random_zones(inst):
    assert_zone_free(inst, solve(inst, "anyangle", seed=0, time_limit=5,
                                 params={"nbe_params": SMALL_NBE, "rounds": 1}))


# --- an enclosed start -----------------------------------------------------------------------------

@pytest.mark.parametrize("case", ENCLOSED, ids=zone_case_id)
@pytest.mark.parametrize("method, params", [("apf", {}), ("refine", {"base_params": SMALL_NBE}),
                                            ("anyangle", {"nbe_params": SMALL_NBE})])
def test_an_enclosed_start_gives_not_found_and_no_path(case, method, params):
    inst = make_zone_case(case)
    r = solve(inst, method, seed=0, time_limit=5, params=params)
    assert r.path is None and r.status == status.NOT_FOUND, (r.status, r.message)


def test_anyangle_keeps_its_limit_with_many_zones():
    """Found by a fuzz sweep: on 21 x 39 with 130 scattered zone cells, the ceiling's distances
    around the zones ran without the deadline (14 s for a 1 s limit), and with it still tested
    20,000 corner pairs between two checks (a second each); now the planner keeps its limit and
    finds a path."""
    rng = np.random.default_rng(4)
    w, h = 21, 39
    cells = {(int(rng.integers(w)), int(rng.integers(h))) for _ in range(130)} - {(5, 9), (20, 38)}
    d = {"name": "zones", "weights": (rng.random((h, w)) < 0.3).astype(float).tolist(),
         "start": [5, 9], "goal": [20, 38], "fov": 1, "moves": 4, "eps_length": 1e6,
         "eps_smoothness": math.pi / 2, "no_fly": sorted(map(list, cells))}
    inst = instance_from_dict({**d, "eps_length": instance_from_dict(d).d_min + 1e-7})
    registry.get("anyangle").load()
    r = solve(inst, "anyangle", seed=0, time_limit=1.0)
    assert r.runtime_s <= 1.0 + 2.0, r.message  # the OVERHEAD of test_deadlines
    assert r.path is not None and r.feasible, r.message


def test_the_refine_line_refines_an_infeasible_nbe_path_as_refine_does():
    """Found by the robustness sweep: nbe's best path breaks the turn limit and S-G crosses the
    zone, so the planner, which refined only feasible paths, had none and said not_found in
    0.6 s of 3, where refine (nbe, then IPOPT) gave 2.91. The line refines nbe's path whatever
    its feasibility, as refine does."""
    inst = instance_from_dict({
        "name": "fz11-98", "start": [2, 2], "goal": [3, 0], "fov": 3, "moves": 8,
        "weights": [[0.0, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]],
        "no_fly": [[3, 1]], "eps_smoothness": math.pi / 4, "eps_length": 7.0})
    ref = solve(inst, "refine", seed=484, time_limit=3.0)
    r = solve(inst, "anyangle", seed=484, time_limit=3.0)
    assert ref.feasible and r.feasible, r.message
    assert "nbe" in r.message and "refined nbe: infeasible ->" in r.message
    assert r.coverage >= ref.coverage - 1e-9
