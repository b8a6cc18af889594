import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cbpp_opt import status
from cbpp_opt.engines.ga import NO_FEASIBLE
from cbpp_opt.methods import apf
from cbpp_opt.registry import solve
from helpers import make_instance

problems = st.tuples(st.integers(2, 12), st.integers(2, 12)).flatmap(
    lambda wh: st.tuples(st.just(wh[0]), st.just(wh[1]),
                         st.tuples(st.integers(0, wh[0] - 1), st.integers(0, wh[1] - 1)),
                         st.tuples(st.integers(0, wh[0] - 1), st.integers(0, wh[1] - 1))))


@settings(max_examples=60, deadline=None)
@given(problem=problems, C=st.floats(0.0, 0.999), pattern=st.sampled_from([None, "squarel", "back_and_forth"]),
       step=st.sampled_from([0.25, 0.5, 1.0]), radius=st.integers(1, 4))
def test_apf_reaches_the_goal_on_open_grids(problem, C, pattern, step, radius):
    w, h, s, g = problem
    inst = make_instance(w, h, pattern=pattern, start=s, goal=g)
    params = apf.Params(C=C, step=step, radius=radius)
    pts, stopped = apf.fly(inst, params)
    assert not stopped
    assert tuple(pts[0]) == tuple(s) and tuple(pts[-1]) == tuple(g)
    assert np.all((pts >= 0) & (pts <= [w - 1, h - 1]))
    # it got there by the forces, not by the forced last segment after max_steps
    max_steps = int(math.ceil(4 * (w + h) / step))
    assert len(pts) <= max_steps + 1
    if len(pts) >= 2:
        assert np.hypot(*(pts[-2] - pts[-1])) <= step + 1e-9


def test_priority_force_is_normalised_and_keeps_the_stronger_of_opposites():
    weights = np.zeros((5, 5))
    weights[2, 4] = 1.0  # cell (4, 2), right of the UAV at (2, 2)
    weights[2, 0] = 0.5  # cell (0, 2), its mirror: dropped by k_p
    f = apf.priority_force(weights, np.array([2.0, 2.0]), radius=2)
    assert f[0] > 0 and f[1] == pytest.approx(0.0)
    full = apf.priority_force(np.ones((5, 5)), np.array([2.0, 2.0]), radius=2)
    assert np.allclose(full, 0.0)  # every pair ties: forces cancel
    corner = apf.priority_force(np.ones((5, 5)), np.array([0.0, 0.0]), radius=2)
    assert 0 < np.hypot(*corner) < 1  # |F_pw| < 1 (eq. 19)


def test_higher_C_covers_at_least_as_much_on_the_paper_scenario():
    inst = make_instance(11, 11, pattern="back_and_forth", start=(0, 0), goal=(10, 10), eps_length=28,
                         eps_smoothness=math.pi / 2)
    low = solve(inst, "apf", params={"C": 0.0})
    high = solve(inst, "apf", params={"C": 0.9})
    assert low.rise == 1.0 and low.status == "feasible"
    assert high.coverage >= low.coverage
    assert solve(inst, "apf", params={"C": 0.9}).path == high.path


def test_apf_infeasible_path_is_reported_honestly():
    """A budget (the diagonal plus 1e-6) and a smoothness (0.01 rad) the curved APF flight cannot
    meet: not_found with the flown path, never error (which is a crash)."""
    inst = make_instance(6, 6, pattern="squarel", start=(0, 0), goal=(5, 5), moves=8,
                         eps_length=5 * math.sqrt(2) + 1e-6, eps_smoothness=0.01)
    r = solve(inst, "apf", params={"C": 0.9})
    assert r.path is not None and not r.feasible
    assert r.status == status.NOT_FOUND and r.message.startswith(NO_FEASIBLE)
    assert "path given" in r.message and f"{r.length:.4g}" in r.message


def test_apf_crash_is_an_error(monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(apf, "fly", boom)
    r = solve(make_instance(5, 5), "apf")
    assert r.status == status.ERROR and "RuntimeError: boom" in r.message and r.path is None


def test_apf_without_a_path_has_no_rise():
    """No-fly zones that wall S in: not_found without a path, and then no rise (null, as for every
    method without a path: docs/decisions.md, "Results"), not 1."""
    from cbpp_opt.instance import instance_from_dict

    inst = instance_from_dict({"weights": [[1.0] * 3] * 3, "start": [0, 0], "goal": [2, 2],
                               "eps_length": 8, "eps_smoothness": math.pi,
                               "no_fly": [[0, 1], [1, 1], [1, 0]]})
    r = solve(inst, "apf")
    assert r.status == status.NOT_FOUND and r.path is None and r.rise is None


def test_a_radius_past_the_area_is_the_area_and_keeps_the_limit():
    """A neighbourhood wider than the area holds no more cells: a radius of 3000 on 5x5 flies
    the path of a radius of 4, and keeps a 1 s limit (it listed 18 million offsets a step and took
    12.6 s)."""
    from cbpp_opt.instance import load_instance
    from cbpp_opt.registry import solve

    inst = load_instance("data/suite/suite-bf-5x5-m4-s90-nl0.5.json")
    wide = solve(inst, "apf", params={"radius": 3000}, time_limit=1)
    assert wide.runtime_s < 1.5 and wide.path == solve(inst, "apf", params={"radius": 4}).path
