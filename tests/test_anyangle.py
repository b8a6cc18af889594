"""The any-angle planner ``anyangle`` (cbpp_opt/methods/anyangle.py): lns on the 8-move copy, nbe,
refinement of the best paths, within one time limit."""

import math

import numpy as np
import pytest

from cbpp_opt.engines.anyangle_relaxations import upper_bound
from cbpp_opt.errors import InputError
from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import instance_from_dict
from cbpp_opt.methods import refine
from cbpp_opt.methods.anyangle import refine_path
from cbpp_opt.registry import Deadline, get, solve
from helpers import make_instance

SMALL = {"nbe_params": "pop=20,g_max=10"}


@pytest.fixture(scope="module")
def inst():
    return make_instance(8, 8, pattern="squarel", eps_length=21, eps_smoothness=math.pi / 2)


@pytest.fixture(scope="module")
def result(inst):
    return solve(inst, "anyangle", seed=0, time_limit=20, params=SMALL)


def test_planner_path_is_feasible_and_no_worse_than_its_stages(inst, result):
    assert result.status in ("feasible", "time_limit") and result.feasible
    assert result.coverage == pytest.approx(evaluate(inst, result.path).coverage)
    stages = [h for h in result.history if h.get("stage", "").split(" #")[0] in ("lns", "nbe")]
    assert {h["stage"] for h in stages} >= {"lns", "nbe"}
    for h in stages:  # lns's walk scored on the 8-move copy: the same weights, the same coverage
        assert result.coverage >= h["coverage"] - 1e-9
    assert result.coverage >= evaluate(inst, [list(inst.start), list(inst.goal)]).coverage
    assert result.runtime_s <= 20 + 5


def test_planner_beats_the_lattice_optimum_and_stays_below_the_any_angle_bound(inst, result):
    r8 = solve(inst.with_(moves=8), "lns", seed=0, time_limit=10)
    assert result.coverage >= evaluate(inst, r8.path).coverage - 1e-9
    assert result.coverage <= upper_bound(inst, sub=4, steps=2, iterations=5).value + 1e-9


def test_planner_on_an_8_move_instance():
    inst = make_instance(7, 6, pattern="back_and_forth", moves=8, eps_length=12,
                         eps_smoothness=math.pi / 2)
    r = solve(inst, "anyangle", seed=1, time_limit=10, params={**SMALL, "rounds": 1})
    assert r.feasible and "lns (8-move copy)" not in r.message and "lns" in r.message


def test_refine_path_returns_only_feasible_points(inst):
    walk = solve(inst, "shortest").path
    rng = np.random.default_rng(0)
    p, c, hist, _ = refine_path(inst, walk, refine.Params(), rng, Deadline(15), starts=2)
    assert hist
    if p is not None:
        m = evaluate(inst, p)
        assert m.feasible and m.coverage == pytest.approx(c)


def test_planner_parameters_are_checked(inst):
    with pytest.raises(InputError):
        solve(inst, "anyangle", params={"lns_share": 0.6, "nbe_share": 0.5})
    with pytest.raises(InputError):
        solve(inst, "anyangle", params={"nbe_params": "pop"})
    with pytest.raises(InputError):
        solve(inst, "anyangle", time_limit=5, params={"refine_params": "nonexistent=1"})
    for bad, field in (({"kick": -1}, "param.kick"), ({"lns_share": 1.0}, "param.lns_share"),
                       ({"candidates": 0}, "param.candidates"), ({"polish_share": 2}, "param.polish_share")):
        with pytest.raises(InputError) as exc:
            solve(inst, "anyangle", params=bad)
        assert exc.value.field == field


def test_planner_is_registered_as_any_angle():
    spec = get("anyangle")
    assert spec.problem == "any-angle" and spec.stochastic and not spec.exact and spec.in_default_study is False


def test_polish_is_exact_feasible_and_never_worse(inst):
    from cbpp_opt.methods.anyangle import polish

    walk = solve(inst, "shortest").path
    before = evaluate(inst, walk).coverage
    p, c, passes = polish(inst, walk, Deadline(10), rng=np.random.default_rng(0))
    m = evaluate(inst, p)
    assert m.feasible and m.coverage == pytest.approx(c) and c >= before - 1e-12 and passes >= 1
    with pytest.raises(ValueError):  # an infeasible start is refused
        polish(inst, [list(inst.start), [7, 0], [0, 7], [7, 7], [0, 0], list(inst.goal)], Deadline(1))


def test_with_no_turns_allowed_the_segment_is_optimal_and_the_planner_stops():
    """eps_s = 0: the segment S-G is the only path, so the straight bound is the optimum; the
    planner stops on it (status feasible, not time_limit) instead of searching to its limit."""
    rng = np.random.default_rng(4)
    inst = make_instance(7, 7, weights=rng.random((7, 7)).round(3).tolist(), start=(0, 3), goal=(6, 3),
                         eps_length=6.0, eps_smoothness=0.0)
    r = solve(inst, "anyangle", seed=1, time_limit=30)
    assert r.status == "feasible" and "optimal" in r.message
    assert r.coverage == pytest.approx(evaluate(inst, [[0, 3], [6, 3]]).coverage)


def test_the_refine_line_runs_refine_first_so_the_planner_is_never_below_it(inst):
    """The refine line is refine's own run (nbe, then its path refined for the time left) before
    everything else: with a limit that cuts no IPOPT stage short, the planner with nothing after
    the line but round 1 (lns off, no dense search, no kicks) ends at least where refine of the
    same seed and limit ends; without the line, nbe runs once, in round 1."""
    only = {**SMALL, "lns_share": 0, "rounds": 1, "kick": 0, "dense_share": 0}
    r = solve(inst, "refine", seed=3, time_limit=40, params={"base_params": SMALL["nbe_params"]})
    a = solve(inst, "anyangle", seed=3, time_limit=40, params=only)
    assert r.feasible and a.feasible and a.coverage >= r.coverage - 1e-9
    stages = [h["stage"] for h in a.history]
    assert stages[0] == "nbe" and stages[1] == "refine nbe" and stages.count("nbe") == 1
    off = solve(inst, "anyangle", seed=3, time_limit=40, params={**only, "refine_line": 0})
    assert off.feasible and [h["stage"] for h in off.history].count("nbe") == 1


def test_tiny_weights_do_not_make_a_path_optimal():
    """With weights of 1e-12 an absolute margin of 1e-9 put the stopping bound below every path,
    and the planner stopped at once, saying 'optimal'. Its margin is relative, and it solves the
    weights scaled to order 1 (as every method does): where no path covers every cell it
    searches until its limit; where its path covers them all (the sum of the weights: nothing
    covers more) it stops, optimal."""
    w = np.random.default_rng(3).random((8, 8)) * 1e-12
    inst = instance_from_dict({"name": "t", "weights": w.tolist(), "start": [0, 0], "goal": [7, 7],
                               "fov": 3, "eps_length": 15.0, "eps_smoothness": math.pi / 2})
    r = solve(inst, "anyangle", seed=0, time_limit=2.0)
    assert r.feasible and "optimal" not in r.message and r.coverage < 0.9 * w.sum()
    assert r.runtime_s > 1.5  # it searched until its limit
    small = instance_from_dict({"name": "t", "weights": (w[:6, :6]).tolist(), "start": [0, 0],
                                "goal": [5, 5], "fov": 3, "eps_length": 14.0,
                                "eps_smoothness": math.pi / 2})
    r = solve(small, "anyangle", seed=0, time_limit=2.0)
    assert "optimal" in r.message and "times 2^" in r.message
    assert r.coverage == pytest.approx(small.weights.sum(), rel=1e-12)
