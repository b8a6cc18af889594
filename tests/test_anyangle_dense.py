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


def _pairs(seed=0, trials=400, spread=1.2):
    """Pairs of neighbours (:func:`_propose`) of random winding polylines of 40 points on a 16 x 16
    grid (many come back near where they were, so index-apart changes often share cells), as
    ``(P, Q1, Q2, c1, c2, apart)``: ``apart`` when no vertex's turn depends on both changes."""
    from cbpp_opt.methods.anyangle import _change

    rng = np.random.default_rng(seed)
    hi = np.array([15.0, 15.0])
    out = []
    for _ in range(trials):
        walk = np.cumsum(rng.normal(0, spread, (40, 2)), axis=0) + 7.5
        P = np.clip(walk, 0, hi)
        P[0], P[-1] = 0, 15
        Q1, Q2 = (_propose(P, rng, 0.3, 60, np.zeros(2), hi) for _ in range(2))
        c1, c2 = _change(P, Q1, 1.5), _change(P, Q2, 1.5)
        if c1 is not None and c2 is not None:
            out.append((P, Q1, Q2, c1, c2, c2[0] >= c1[1] + 2 or c1[0] >= c2[1] + 2))
    return out


@pytest.mark.parametrize("spread", [1.2, 3.0])
def test_commuting_changes_add_exactly(spread):
    """The rule of the merge (:func:`anyangle._commute`): two changes apart on the path and with
    no cell swept by both give, made together, the path's coverage plus both gains and its length
    plus both differences (the evaluator's figures, to rounding); changes apart on the path whose
    legs share cells do not, so the cell rule is needed (a merge without it would mispredict).
    Legs of 1.2 and 3 cells (``spread``): a deleted point of a long leg lies far from its
    neighbours, whose box alone would miss the cells it swept."""
    from cbpp_opt.evaluate import evaluate_batch
    from cbpp_opt.methods.anyangle import _apply, _commute

    inst = make_instance(16, 16, pattern="squarel", eps_length=400)
    commuting = shared = missed = near = 0
    for P, Q1, Q2, c1, c2, apart in _pairs(spread=spread):
        if not apart:  # a turn depends on both (or they overlap): never merged
            near += 1
            assert not _commute(c1, c2) and not _commute(c2, c1)
            continue
        R = _apply(P, [c1, c2])
        assert len(R) == len(Q1) + len(Q2) - len(P)
        bm = evaluate_batch(inst, [P, Q1, Q2, R])
        cov, length = bm.coverage, bm.length
        adds = abs(cov[3] - (cov[1] + cov[2] - cov[0])) <= 1e-9
        if _commute(c1, c2):
            commuting += 1
            assert adds, (cov, c1, c2)
            assert length[3] == pytest.approx(length[1] + length[2] - length[0], abs=1e-9)
        else:
            shared += 1
            missed += not adds
    assert commuting >= 50 and shared >= 50 and missed >= 10 and near >= 5, (commuting, shared, missed, near)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_merge_changes_the_search_and_keeps_its_guarantees(seed):
    """With merging (the default) the search takes other paths than without; both return a
    feasible path no worse than the start, within the vertex cap, the same for the same seed."""
    from cbpp_opt.datasets import paper_instances

    inst = paper_instances()[0]
    start = solve(inst, "shortest").path
    on = dense(inst, start, Deadline(None), rng=np.random.default_rng(seed), iterations=80, max_vertices=30)
    again = dense(inst, start, Deadline(None), rng=np.random.default_rng(seed), iterations=80, max_vertices=30)
    off = dense(inst, start, Deadline(None), rng=np.random.default_rng(seed), iterations=80,
                max_vertices=30, merge=False)
    assert on == again and on[0] != off[0]
    for p, c, _ in (on, off):
        m = evaluate(inst, p)
        assert m.feasible and m.coverage == pytest.approx(c, abs=1e-9) and len(p) <= 30
        assert c >= evaluate(inst, start).coverage - 1e-12


def test_a_change_claims_the_cells_of_the_legs_it_removes():
    """Deleting the tip of a spike removes legs far from the chord that replaces them: the cells
    those legs swept belong to the change too. A move near the tip, far along the path, then does
    not commute with the deletion (their gains do not add)."""
    from cbpp_opt.evaluate import evaluate_batch
    from cbpp_opt.methods.anyangle import _apply, _change, _commute

    inst = make_instance(16, 16, pattern="squarel", eps_length=400, goal=(15, 15))
    P = np.array([[0, 0], [2, 2], [4, 2], [8, 14], [12, 2], [14, 2], [14, 10], [9, 12], [6, 12],
                  [6, 15], [15, 15]], dtype=float)
    Q1 = np.delete(P, 3, axis=0)
    Q2 = P.copy()
    Q2[7] = [9.0, 12.6]
    c1, c2 = _change(P, Q1, 1.5), _change(P, Q2, 1.5)
    assert c1[:2] == (3, 4) and c2[:2] == (7, 8)
    assert not _commute(c1, c2) and not _commute(c2, c1)
    cov = evaluate_batch(inst, [P, Q1, Q2, _apply(P, [c1, c2])]).coverage
    assert abs(cov[3] - (cov[1] + cov[2] - cov[0])) > 1e-3


def test_a_merge_the_evaluator_does_not_confirm_is_dropped(monkeypatch):
    """The safety net: with a commute rule that is wrong on purpose (points apart suffices, so
    changes whose legs share cells are merged and their predicted gains miss), the evaluator
    rejects such merges and the search goes on from the candidate taken alone; every path
    returned is still feasible and worth what it says. With the true rule none is rejected."""
    from cbpp_opt.datasets import paper_instances

    inst = paper_instances()[0]
    start = solve(inst, "shortest").path
    kw = dict(iterations=120, max_vertices=40)
    real = {}
    dense(inst, start, Deadline(None), rng=np.random.default_rng(0), stats=real, **kw)
    assert real["merges"] >= 20 and real["confirmed"] == real["merges"] and real["rejected"] == 0, real
    assert real["moves"] >= 2 * real["merges"]
    monkeypatch.setattr(anyangle, "_commute",
                        lambda u, v: u[0] >= v[1] + 2 or v[0] >= u[1] + 2)
    for seed in range(3):
        wrong = {}
        p, c, _ = dense(inst, start, Deadline(None), rng=np.random.default_rng(seed), stats=wrong, **kw)
        m = evaluate(inst, p)
        assert m.feasible and m.coverage == pytest.approx(c, abs=1e-9)
        assert wrong["rejected"] >= 1 and wrong["confirmed"] + wrong["rejected"] == wrong["merges"], wrong
