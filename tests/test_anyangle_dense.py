"""The dense search of ``anyangle`` (cbpp_opt/methods/anyangle.py, :func:`dense`): a simulated
annealing over polylines scored by the evaluator. Every path it returns is feasible (by the
evaluator, and zone-free by an independent shapely check), never worse than its start, within its
vertex cap, the same for the same seed; without the evaluator's feasibility filter it would return
infeasible paths, which these checks catch."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cbpp_opt.errors import InputError
from cbpp_opt.evaluate import evaluate
from cbpp_opt.methods import anyangle
from cbpp_opt.methods.anyangle import ChunkScorer, _propose, dense
from cbpp_opt.registry import Deadline, solve
from helpers import make_instance
from test_zones_anyangle import shapely_touches, zone_instances


@pytest.fixture(scope="module")
def inst():
    """A tight budget (1.2 times the shortest 4-move walk, 14) and a right-angle smoothness limit:
    many random moves break one of them."""
    return make_instance(8, 8, pattern="squarel", eps_length=17, eps_smoothness=math.pi / 2)


@pytest.fixture(scope="module")
def start(inst):
    return solve(inst, "shortest").path


def _run(inst, start, seed=0, iterations=60, **kw):
    return dense(inst, start, Deadline(None), rng=np.random.default_rng(seed), iterations=iterations, **kw)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dense_returns_a_feasible_path_no_worse_than_its_start(inst, start, seed):
    p, c, its = _run(inst, start, seed)
    m = evaluate(inst, p)
    assert m.feasible and m.coverage == pytest.approx(c) and its == 60
    assert c >= evaluate(inst, start).coverage - 1e-12
    assert p[0] == list(inst.start) and p[-1] == list(inst.goal)


def test_dense_improves_a_poor_start(inst, start):
    assert _run(inst, start, 0, 200)[1] > evaluate(inst, start).coverage + 0.5


def test_dense_is_deterministic_for_a_seed(inst, start):
    a, b, c = _run(inst, start, 5), _run(inst, start, 5), _run(inst, start, 6)
    assert a == b
    assert a[0] != c[0]  # the seed does matter


@pytest.mark.parametrize("cap", [2, 3, 6, 12])
def test_dense_respects_its_vertex_cap(inst, start, cap):
    s = [list(inst.start), list(inst.goal)]  # 2 points: within every cap
    p, c, _ = _run(inst.with_(eps_length=22), s, 1, 150, max_vertices=cap)
    assert len(p) <= cap and evaluate(inst.with_(eps_length=22), p).feasible
    rng = np.random.default_rng(0)
    hi = np.array([inst.width - 1.0, inst.height - 1.0])
    P = np.array(s, float)
    for _ in range(300):  # the proposals themselves stay within the cap and the area, ends fixed
        Q = _propose(P, rng, 0.3, cap, np.zeros(2), hi)
        assert len(Q) <= max(cap, 2) and np.all(Q >= 0) and np.all(Q <= hi)
        assert Q[0].tolist() == s[0] and Q[-1].tolist() == s[1]
        P = Q


def test_dense_refuses_an_infeasible_start(inst):
    with pytest.raises(ValueError):
        dense(inst, [list(inst.start), [7, 0], [0, 7], list(inst.goal)], Deadline(1))


def test_dense_keeps_its_time(inst, start):
    t = Deadline(None)
    dense(inst, start, Deadline(0.5), rng=np.random.default_rng(0))
    assert t.elapsed() < 0.5 + 0.2


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances(), seed=st.integers(0, 3))
def test_dense_paths_are_zone_free_on_random_zones(inst, seed):
    base = solve(inst, "shortest")
    if base.path is None or not base.feasible:
        return
    p, c, _ = _run(inst, base.path, seed, 40)
    m = evaluate(inst, p)
    assert m.feasible and c >= base.coverage - 1e-12
    assert not shapely_touches(p, inst.no_fly), p


def test_the_checks_catch_a_dense_search_without_the_feasibility_filter(inst, start, monkeypatch):
    """The mutation: a scorer that calls every candidate feasible. The dense search then returns
    a path the evaluator rejects, so the tests above would fail."""
    real = ChunkScorer.__call__

    def no_filter(self, cands):
        out = real(self, cands)
        return None if out is None else (np.ones_like(out[0]), out[1], out[2])

    monkeypatch.setattr(ChunkScorer, "__call__", no_filter)
    p, _, _ = _run(inst, start, 0, 100)
    assert not evaluate(inst, p).feasible


def test_the_planner_runs_the_dense_search_and_keeps_its_best(inst):
    r = solve(inst, "anyangle", seed=0, time_limit=6, params={"nbe_params": "pop=20,g_max=10"})
    assert r.feasible
    stages = [h for h in r.history if h["stage"].startswith("dense")]
    assert stages and all(h["vertices"] <= anyangle.Params().dense_vertices for h in stages)
    assert r.coverage >= max(h["coverage"] for h in stages) - 1e-9
    off = solve(inst, "anyangle", seed=0, time_limit=6,
                params={"nbe_params": "pop=20,g_max=10", "dense_share": 0})
    assert not any(h["stage"].startswith("dense") for h in off.history)


@pytest.mark.parametrize("bad, field", [({"dense_share": 1}, "param.dense_share"),
                                        ({"dense_vertices": 1}, "param.dense_vertices"),
                                        ({"dense_batch": 0}, "param.dense_batch"),
                                        ({"dense_temperature": 0}, "param.dense_temperature"),
                                        ({"dense_starts": 0}, "param.dense_starts"),
                                        ({"dense_starts": 3, "dense_probe": 0.5}, "param.dense_probe")])
def test_dense_parameters_are_checked(inst, bad, field):
    with pytest.raises(InputError) as exc:
        solve(inst, "anyangle", params=bad)
    assert exc.value.field == field


@pytest.mark.parametrize("min_leg", [0.5, 1.0])
def test_dense_paths_keep_the_shortest_leg(inst, start, min_leg):
    """With ``min_leg`` (the evaluator's rule), zig-zags and insertions that make a shorter leg
    are never kept: checked by the evaluator and by the legs' own lengths (straight-on points
    merged, as the contract measures a leg)."""
    from cbpp_opt.methods.refine import simplify

    strict = inst.with_(min_leg=min_leg)
    p, c, _ = _run(strict, start, 0, 120)
    assert evaluate(strict, p).feasible and c >= evaluate(strict, start).coverage - 1e-12
    legs = np.hypot(*np.diff(simplify(np.asarray(p)), axis=0).T)
    assert legs.min() >= min_leg - 1e-9, legs.min()
    free, _, _ = _run(inst, start, 0, 120)  # without it, the search does make shorter legs
    assert np.hypot(*np.diff(simplify(np.asarray(free)), axis=0).T).min() < 0.5
