"""``lns``: feasible, never worse than its start, exact on small cases, deterministic, bounded."""

import math

import numpy as np
import pytest
from exact_cases import CASES, make_case
from exhaustive import best_walk
from helpers import ROOT, make_instance

from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import load_instance
from cbpp_opt.engines import lns_window
from cbpp_opt.methods import lns
from cbpp_opt.engines.lattice_model import build_time_graph
from cbpp_opt.registry import Deadline, solve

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
def test_a_round_trip_from_s_back_to_s_grows_from_the_empty_walk(moves):
    """S = G: the start methods' walk never leaves S (0 steps, no window of one step); the one
    window p_0 .. p_0 is the problem within its budget, and lns reaches the exhaustive optimum."""
    rng = np.random.default_rng(3)
    inst = make_instance(5, 4, weights=rng.random((4, 5)).round(3).tolist(), start=(2, 2), goal=(2, 2),
                         moves=moves, eps_smoothness=math.pi, eps_length=8)
    opt, _ = best_walk(inst)
    r = solve(inst, "lns", seed=1, time_limit=20, params=QUICK)
    assert r.feasible and len(r.path) > 1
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


@pytest.mark.parametrize("extra", [{"max_iters": 6}, {"kick_patience": 3}])
def test_deterministic_for_a_seed(extra):
    inst = make_instance(7, 7, pattern="back_and_forth", eps_smoothness=math.pi / 2, eps_length=16)
    p = {"start_methods": "abe,dijkstra,shortest", "abe_min_cells": 1, **extra}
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


def _random_window(rng, moves, eps_s, max_steps=8, max_slack=5):
    """A random instance, its shortest walk and a random window of it (None if too short)."""
    w, h = (int(v) for v in rng.integers(5, 9 if max_steps > 4 else 7, size=2))
    inst = make_instance(w, h, weights=rng.random((h, w)).round(2).tolist(), moves=moves,
                         eps_smoothness=eps_s, eps_length=1.3 * (w + h))
    slack = float(rng.integers(1, max_slack + 1))
    p = lns.Params(start_methods="shortest", slack_max=slack, slack_max_8=slack,
                   margin=int(rng.integers(0, 3)))
    walk, _, _, _ = lns.start_walk(inst, p, rng, Deadline(None))
    n = len(walk) - 1
    if n < 2:
        return None
    L = int(rng.integers(2, min(max_steps, n) + 1))
    i = int(rng.integers(0, n - L + 1))
    return inst, walk, i, i + L, lns.make_window(inst, walk, i, i + L, p, evaluate(inst, walk).length)


@pytest.mark.parametrize("moves,eps_s,max_steps,max_slack", [
    (4, math.pi / 2, 8, 5), (4, math.pi, 8, 5), (8, math.pi / 4, 8, 5), (8, math.pi / 2, 6, 3),
    (8, math.pi, 4, 2)])  # the sub-MILP gets slow on long 8-move windows with reversals
@pytest.mark.parametrize("always", [False, True], ids=["defaults", "bound-and-dedup-always"])
def test_enumeration_equals_the_sub_milp_on_random_windows(moves, eps_s, max_steps, max_slack, always,
                                                           monkeypatch):
    if always:  # the bound and the dominance test on every layer, not only on large ones
        monkeypatch.setattr(lns_window, "BOUND_MIN", 0)
        monkeypatch.setattr(lns_window, "DEDUP_MIN", 0)
    rng = np.random.default_rng(int(100 * eps_s) + moves)
    done = 0
    while done < 8:
        case = _random_window(rng, moves, eps_s, max_steps, max_slack)
        if case is None:
            continue
        inst, walk, i, j, win = case
        milp = lns.solve_window(win, 30.0, 10 ** 7, beat=-1.0)
        value: list = []
        enum = lns_window.enumerate_window(win, 10 ** 6, -1.0, lns.LAMBDA, value)
        assert enum is not lns_window.TOO_BIG
        if milp is None:  # no sub-walk at all (cannot happen: the current one is one)
            assert enum is None
            continue
        a = evaluate(inst, np.concatenate([walk[:i], milp, walk[j + 1:]]))
        b = evaluate(inst, np.concatenate([walk[:i], enum, walk[j + 1:]]))
        assert b.feasible and a.feasible
        assert b.coverage == pytest.approx(a.coverage, abs=1e-6)
        # the enumeration's own score is the walk's exact gain over the kept parts
        kept = float(np.sum(inst.weights)) - float(win.wy_full.sum())
        piece_len = float(np.hypot(*np.diff(enum, axis=0).T).sum())
        assert value[0] + lns.LAMBDA * piece_len == pytest.approx(b.coverage - kept, abs=1e-9)
        assert np.array_equal(enum[0], walk[i]) and np.array_equal(enum[-1], walk[j])
        assert np.all(np.abs(np.diff(enum, axis=0)).max(axis=1) == 1)
        # with the current sub-walk's value to beat, both find an improvement or both prove none
        cur = evaluate(inst, walk).coverage
        beat = cur - (float(np.sum(inst.weights)) - float(win.wy_full.sum())) - lns.LAMBDA * win.length_now
        e2 = lns_window.enumerate_window(win, 10 ** 6, beat, lns.LAMBDA)
        m2 = lns.solve_window(win, 30.0, 10 ** 7, beat)
        assert (e2 is None) == (m2 is None) == (a.coverage <= cur + 1e-9)
        done += 1


def test_enumeration_gives_up_beyond_its_state_cap_and_lns_falls_back_to_the_milp():
    rng = np.random.default_rng(3)
    case = None
    while case is None:
        case = _random_window(rng, 4, math.pi)
    win = case[4]
    assert lns_window.enumerate_window(win, 1, -1.0, lns.LAMBDA) is lns_window.TOO_BIG
    inst = make_instance(8, 7, pattern="squarel", moves=4, eps_smoothness=math.pi / 2, eps_length=18)
    r = solve(inst, "lns", seed=0, time_limit=30, params={**QUICK, "enum_states": 1, "window_min": 4})
    assert r.feasible and "sub-MILPs" in r.message
    assert int(r.message.split(" enumerated, ")[1].split(" ")[0]) > 0  # the MILP took over


@pytest.mark.parametrize("moves", [4, 8])
def test_a_proven_local_optimum_has_no_improving_window(moves):
    inst = make_instance(8, 8, pattern="back_and_forth", moves=moves, eps_smoothness=math.pi / 2,
                         eps_length=20 if moves == 4 else 14)
    r = solve(inst, "lns", seed=2, time_limit=60, params=QUICK)
    assert r.feasible and "local optimum proven" in r.message
    walk = np.asarray(r.path)
    length = evaluate(inst, walk).length
    p = lns.Params(**QUICK)
    n = len(walk) - 1
    for L in (3, 6):
        for i in range(0, n - L + 1, 2):
            win = lns.make_window(inst, walk, i, i + L, p, length)
            beat = (r.coverage - (float(np.sum(inst.weights)) - float(win.wy_full.sum()))
                    - lns.LAMBDA * win.length_now)
            assert lns.solve_window(win, 30.0, 10 ** 7, beat) is None


def test_kicks_keep_the_walk_feasible_and_the_best_never_worse():
    inst = make_instance(9, 8, pattern="squarel", moves=4, eps_smoothness=math.pi / 2, eps_length=24)
    base = solve(inst, "lns", seed=4, time_limit=60, params=QUICK)
    kicked = solve(inst, "lns", seed=4, time_limit=60, params={**QUICK, "kick_patience": 4})
    assert kicked.feasible and kicked.coverage >= base.coverage - 1e-9
    assert "kick rounds" in kicked.message and not kicked.message.count("; 0 kick rounds")


def test_on_8_moves_the_4_move_start_methods_run_on_the_4_move_copy():
    # dijkstra solves only 4 moves: on an 8-move instance lns runs it on the 4-move copy, and the
    # walk it starts from (a 4-move walk) is checked feasible on the 8-move instance
    inst = make_instance(12, 12, pattern="squarel", moves=8, eps_smoothness=math.pi / 2,
                         eps_length=1.5 * 22)
    p = {"start_methods": "dijkstra", "max_iters": 40}
    start, start_cov, _, notes = lns.start_walk(inst, lns.Params(**p), np.random.default_rng(0),
                                                Deadline(None))
    assert start is not None and notes and notes[-1].startswith("dijkstra (4 moves)")
    assert np.all(np.abs(np.diff(start, axis=0)).sum(axis=1) == 1)  # a 4-move walk
    assert evaluate(inst, start).feasible
    assert start_cov == pytest.approx(evaluate(inst, start).coverage)
    r = solve(inst, "lns", seed=0, time_limit=30, params=p)
    assert r.feasible and r.coverage >= start_cov - 1e-9
    assert r.coverage == pytest.approx(evaluate(inst, r.path).coverage)
    assert "start dijkstra (4 moves)" in r.message
    assert np.all(np.abs(np.diff(np.asarray(r.path), axis=0)).max(axis=1) == 1)
    # the 4-move start is beaten by diagonal steps
    assert r.coverage > start_cov + 1e-6


def test_8_move_run_from_the_4_move_ga_start_is_deterministic_and_never_worse():
    inst = make_instance(10, 10, pattern="back_and_forth", moves=8, eps_smoothness=math.pi / 2,
                         eps_length=1.5 * 18)
    p = {"start_methods": "abe,dijkstra", "abe_min_cells": 1, "max_iters": 60}
    a = solve(inst, "lns", seed=3, time_limit=60, params=p)
    b = solve(inst, "lns", seed=3, time_limit=60, params=p)
    assert a.path == b.path and a.coverage == b.coverage and a.message == b.message
    assert a.feasible and "(4 moves)" in a.message
    start = float(a.message.split("; ")[0].rsplit(" ", 1)[1])
    assert a.coverage >= start - 1e-9


def test_window_lengths_depend_on_the_moves_and_grow_after_a_proven_optimum():
    p = lns.Params()
    assert p.windows(4) == (p.window_min, p.window_max, p.window_top, p.slack_max)
    assert p.windows(8) == (p.window_min_8, p.window_max_8, p.window_top_8, p.slack_max_8)
    with pytest.raises(ValueError):
        lns.Params(window_max_8=10, window_top_8=9)
    inst = make_instance(9, 9, pattern="squarel", moves=8, eps_smoothness=math.pi / 2, eps_length=24)
    q = {**QUICK, "window_min_8": 3, "window_max_8": 4, "window_top_8": 6}
    r = solve(inst, "lns", seed=0, time_limit=60, params=q)
    assert r.feasible and "local optimum proven (windows of up to 6 steps)" in r.message
    walk = np.asarray(r.path)
    length = evaluate(inst, walk).length
    for i in range(len(walk) - 6):  # no window of the top length improves the result
        win = lns.make_window(inst, walk, i, i + 6, lns.Params(**q), length)
        beat = (r.coverage - (float(np.sum(inst.weights)) - float(win.wy_full.sum()))
                - lns.LAMBDA * win.length_now)
        assert lns_window.enumerate_window(win, 10 ** 7, beat, lns.LAMBDA) is None


def test_small_instance_falls_back_to_the_abe_start_when_unproven():
    # paper Squarel 11x11 (121 cells, below abe_min_cells): from the dijkstra walk (42.0) every
    # window is too large to solve, so the descent is unproven and lns must start again from abe
    # (a version without this fallback returned 42.0); the proven lattice optimum is 60.952
    inst = load_instance(ROOT / "data" / "paper" / "paper-sq-11x11.json")
    r = solve(inst, "lns", seed=0, time_limit=30)
    assert r.feasible and "after an unproven descent" in r.message
    assert r.coverage >= 0.98 * 60.952


def test_start_methods_are_checked_naming_the_parameter():
    """An unknown start method raised InputError('method'), and an any-angle one ran to "no
    feasible start walk found": both are the parameter's fault, named."""
    from cbpp_opt.errors import InputError
    from cbpp_opt.methods import lns
    from cbpp_opt.registry import resolve_params

    for text, words in (("abe,foo", "'foo': unknown method"), ("nbe", "any-angle"),
                        ("lns", "cannot start itself"), (" , ", "at least one")):
        with pytest.raises(InputError) as e:
            resolve_params(lns.Params, {"start_methods": text})
        assert e.value.field == "param.start_methods" and words in e.value.message
    assert resolve_params(lns.Params, {"start_methods": "dijkstra, shortest"}).start_methods
