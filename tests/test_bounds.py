"""The upper bounds of cbpp_opt.engines.lattice_relaxations: valid against optima proven by exhaustive enumeration,
consistent with eq. 23, and carried into cbpp compare's gaps where no optimum is proven."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cbpp_opt.engines.lattice_relaxations import _walk_dp, cell_bound, entries, step_rewards, upper_bound, walk_bound
from cbpp_opt.evaluate import path_smoothness, swept_fraction
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.methods.dijkstra import direction_weights
from cbpp_opt.registry import solve
from exact_cases import CASES, case_id, make_case
from exhaustive import best_walk
from helpers import make_instance


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bound_is_valid_on_the_exact_cases(case):
    inst = make_case(case)
    opt, _ = best_walk(inst)
    b = upper_bound(inst)
    assert b.value >= opt - 1e-9 and b.lagrangian >= opt - 1e-9
    assert b.value == min(b.walk, b.cells, b.lagrangian)
    assert b.lagrangian <= b.walk + 1e-9  # its search starts at mu = 0: the walk bound


@settings(max_examples=80, deadline=None)
@given(w=st.integers(3, 5), h=st.integers(3, 5), moves=st.sampled_from([4, 8]),
       eps_s=st.sampled_from([math.pi / 4, math.pi / 2, math.pi]), n_l=st.sampled_from([0.0, 0.3, 0.6]),
       fov=st.sampled_from([1, 3]), seed=st.integers(0, 10**6))
def test_bound_is_valid_on_random_instances(w, h, moves, eps_s, n_l, fov, seed):
    rng = np.random.default_rng(seed)
    s, g = (0, int(rng.integers(h))), (w - 1, int(rng.integers(h)))
    inst = instance_from_dict({"weights": rng.random((h, w)).round(3).tolist(), "start": list(s),
                               "goal": list(g), "fov": fov, "moves": moves, "eps_smoothness": eps_s,
                               "eps_length": eps_length_for(s, g, moves, n_l)})
    opt, _ = best_walk(inst)
    b = upper_bound(inst)
    if opt is None:  # no smooth walk: the walk relaxation finds none either
        assert b.walk == -math.inf
    else:
        assert b.value >= opt - 1e-9


def test_rewards_are_eq_23_on_4_moves():
    inst = make_instance(7, 6, pattern="squarel", fov=3)
    r, wd = step_rewards(inst), direction_weights(inst)
    # r[heading][v] is indexed by the cell stepped into, W^dir by the cell stepped from
    assert np.allclose(r[0][:, 1:], wd["R"][:, :-1]) and np.allclose(r[4][:, :-1], wd["L"][:, 1:])
    assert np.allclose(r[2][1:, :], wd["U"][:-1, :]) and np.allclose(r[6][:-1, :], wd["D"][1:, :])


def test_straight_corridor_bound_is_tight():
    # no turn allowed and no spare budget: the only walk is the straight one, bound = its coverage
    inst = make_instance(6, 3, fov=1, start=(0, 1), goal=(5, 1), eps_length=5, eps_smoothness=0.0,
                         weights=[[0.5] * 6, [1.0] * 6, [0.25] * 6])
    assert walk_bound(inst) == pytest.approx(6.0)
    assert cell_bound(inst) == pytest.approx(6.0)


def test_bound_method_result():
    inst = make_instance(12, 12, pattern="back_and_forth", eps_length=30, eps_smoothness=math.pi / 2)
    r = solve(inst, "bound")
    assert r.status == "feasible" and r.feasible and r.bound >= r.coverage and 0 <= r.gap < 1


def test_compare_gives_bound_gaps_beyond_the_exact_limit(tmp_path):
    from cbpp_opt.study import make_study, read_results, run_study
    from cbpp_opt.instance import save_instance

    inst = make_instance(8, 8, pattern="squarel", name="big", eps_length=20, eps_smoothness=math.pi / 2)
    save_instance(inst, tmp_path / "i" / "big.json")
    s = make_study({"instances": [str(tmp_path / "i")], "methods": ["shortest", "dijkstra"],
                    "exact": "milp", "exact_max_cells": 10, "out": str(tmp_path / "o")})
    df = read_results(run_study(s, jobs=1, progress=False))
    assert set(df["method"]) == {"bound", "shortest", "dijkstra"}
    b = df[df["method"] == "bound"].iloc[0]["bound"]
    h = df[df["method"] != "bound"]
    assert (h["gap_kind"] == "bound").all() and h["optimum"].isna().all()
    assert np.allclose(h["gap"], (b - h["coverage"]) / b)


@settings(max_examples=30, deadline=None)
@given(w=st.integers(3, 7), h=st.integers(3, 7), moves=st.sampled_from([4, 8]), fov=st.sampled_from([1, 3]),
       seed=st.integers(0, 10**6))
def test_the_dp_walk_attains_the_walk_bound_and_entries_cover_H(w, h, moves, fov, seed):
    # the walk the DP backtracks is smooth, fits the step budget, and its counted entries add up to
    # the DP's value; those counts are at least the evaluator's H (the claim behind every bound)
    rng = np.random.default_rng(seed)
    inst = instance_from_dict({"weights": rng.random((h, w)).round(3).tolist(), "start": [0, 0],
                               "goal": [w - 1, h - 1], "fov": fov, "moves": moves,
                               "eps_smoothness": math.pi / 2,
                               "eps_length": eps_length_for((0, 0), (w - 1, h - 1), moves, 0.6)})
    value, walk = _walk_dp(inst, inst.weights, 0.0, track=True)
    assert tuple(walk[0]) == (0, 0) and tuple(walk[-1]) == (w - 1, h - 1)
    assert len(walk) - 1 <= math.floor(inst.eps_length + 1e-9)
    assert path_smoothness(walk.astype(float)) <= inst.eps_smoothness + 1e-9
    a = entries(inst, walk)
    assert float(np.sum(inst.weights * a)) == pytest.approx(value, abs=1e-9)
    assert np.all(a >= swept_fraction(inst, walk) - 1e-12)


def test_lagrangian_bound_tightens_a_generous_budget():
    # 12x12 squarel with N_l = 1: the walk bound re-enters cells (113.7), the distinct-cell bound is
    # the weight sum (102.0); the optimum proven by the MILP is 99.68 (formulations/bounds.md)
    inst = instance_from_dict({"pattern": {"kind": "squarel", "width": 12, "height": 12}, "start": [0, 0],
                               "goal": [11, 11], "fov": 3, "moves": 4, "eps_smoothness": math.pi / 2,
                               "eps_length": 44.0})
    b = upper_bound(inst)
    assert b.walk > 113 and b.cells == pytest.approx(102.0)
    assert 99.68 - 1e-6 <= b.lagrangian < 101.0 and b.value == b.lagrangian
