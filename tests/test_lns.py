"""``lns``: feasible, never worse than its start, exact on small cases, deterministic, bounded."""

import math

import numpy as np
import pytest

from cbpp_opt.evaluate import evaluate
from cbpp_opt.methods import lns
from cbpp_opt.methods.lattice_model import build_time_graph
from cbpp_opt.registry import Deadline, solve

from exact_cases import CASES, make_case
from exhaustive import best_walk
from helpers import make_instance

QUICK = {"start_methods": "dijkstra,shortest"}  # no GA: the tests stay fast and exact-by-LNS


@pytest.mark.parametrize("case", [CASES[0], CASES[1], CASES[3], CASES[8], CASES[9], CASES[11]],
                         ids=lambda c: f"{c[0]}x{c[1]}-m{c[5]}-{c[2]}")
def test_reaches_the_proven_optimum_on_small_cases(case):
    inst = make_case(case)
    opt, _ = best_walk(inst)
    r = solve(inst, "lns", seed=1, time_limit=20, params=QUICK)
    assert r.feasible and r.status == "feasible" and r.bound is None
    assert r.coverage == pytest.approx(opt, abs=1e-9)


@pytest.mark.parametrize("moves", [4, 8])
def test_never_worse_than_its_start_and_feasible(moves):
    inst = make_instance(8, 7, pattern="squarel", moves=moves, eps_smoothness=math.pi / 2,
                         eps_length=1.3 * (13 if moves == 4 else 6 + 7 * (math.sqrt(2) - 1)))
    start, start_cov, _, _ = lns.start_walk(inst, lns.Params(**QUICK), np.random.default_rng(0),
                                            Deadline(None))
    r = solve(inst, "lns", seed=0, time_limit=20, params={**QUICK, "max_iters": 6})
    assert r.feasible and r.coverage >= start_cov - 1e-9
    assert r.coverage == pytest.approx(evaluate(inst, r.path).coverage)
    assert np.all(np.abs(np.diff(np.asarray(r.path), axis=0)).max(axis=1) == 1)  # unit lattice steps


def test_deterministic_for_a_seed():
    inst = make_instance(7, 7, pattern="back_and_forth", eps_smoothness=math.pi / 2, eps_length=16)
    p = {"start_methods": "abe,dijkstra,shortest", "max_iters": 6}
    a = solve(inst, "lns", seed=7, time_limit=60, params=p)
    b = solve(inst, "lns", seed=7, time_limit=60, params=p)
    assert a.path == b.path and a.coverage == b.coverage and a.feasible


def test_tiny_time_limit_returns_a_status():
    inst = make_instance(10, 10, pattern="squarel", eps_smoothness=math.pi / 2, eps_length=27)
    r = solve(inst, "lns", seed=0, time_limit=0.05)
    assert r.status in ("time_limit", "feasible", "error")
    assert r.runtime_s < 5.0
    if r.path is not None:
        assert r.feasible


def test_window_junctions_keep_the_smoothness_limit():
    # a window whose best free sub-walk would reverse at a junction: the restricted graph forbids it
    inst = make_instance(7, 3, start=(0, 1), goal=(6, 1), eps_smoothness=math.pi / 2, eps_length=10)
    walk = np.array([[x, 1] for x in range(7)])
    win = lns.make_window(inst, walk, 2, 4, lns.Params(margin=1), 6.0)
    tg = build_time_graph(win.sub, start_heading=win.start_heading, end_headings=win.end_headings,
                          mask=win.mask)
    assert win.start_heading == 0 and set(win.end_headings) == {0, 2, 6}
    first = tg.dirn[(tg.tail == 0) & ~tg.is_end]
    assert set(first.tolist()) <= {0, 2, 6}  # no reversal after the heading +x into p_i
    piece = lns.solve_window(win, 5.0, 10 ** 6, beat=-1.0)
    new = np.concatenate([walk[:2], piece, walk[5:]])
    assert evaluate(inst, new).feasible


def test_restricted_time_graph_defaults_match_the_whole_problem():
    inst = make_instance(6, 5, start=(1, 0), goal=(4, 4), eps_smoothness=math.pi / 2, eps_length=11)
    a = build_time_graph(inst)
    b = build_time_graph(inst, start_heading=None, end_headings=None, mask=np.ones((5, 6), bool))
    assert a.n_arcs == b.n_arcs and np.array_equal(a.tail, b.tail) and np.array_equal(a.to, b.to)
    # a mask keeps every walk on the allowed cells; an end set restricts the last heading
    mask = np.ones((5, 6), bool)
    mask[2, 2:4] = False
    c = build_time_graph(inst, mask=mask, end_headings=[2])
    cells = c.to[c.to >= 0]
    assert not np.isin(cells, [2 * 6 + 2, 2 * 6 + 3]).any()
    assert set(c.node_heading[c.tail[c.is_end]].tolist()) == {2}
