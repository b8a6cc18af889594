"""The one walk-model builder (``engines.walk_model``): its matrices, solved by ``solve_highs``,
give the optimum of ``milp`` and of the exhaustive enumeration; the marginal-weight variant of the
``lns`` windows scores a sub-walk exactly; limits, cutoffs and starts give statuses, not crashes."""

import math

import numpy as np
import pytest
from exact_cases import CASES, case_id, make_case
from exhaustive import best_walk
from helpers import make_instance

from cbpp_opt.engines import lns_window
from cbpp_opt.engines.lattice_model import build_time_graph
from cbpp_opt.engines.walk_model import (COL_BLOCKS, ROW_BLOCKS, arcs_of, build_walk_model,
                                         solve_highs, walk_of)
from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.methods import lns, milp
from cbpp_opt.registry import Deadline, solve

# 4 and 8 moves, every eps_s level, patterns and random weights
SMALL = [CASES[i] for i in (0, 1, 3, 4, 8, 9, 11, 13)]


def _feasible_point(model, v, tol=1e-7):
    r = model.A @ v
    return (np.all(r >= model.row_lo - tol) and np.all(r <= model.row_hi + tol)
            and np.all(v >= model.col_lo - tol) and np.all(v <= model.col_hi + tol))


@pytest.mark.parametrize("case", SMALL, ids=case_id)
def test_highs_on_the_matrices_equals_milp_and_the_exhaustive_search(case):
    inst = make_case(case)
    ref, _ = best_walk(inst)
    model = build_walk_model(inst)
    out = solve_highs(model, time_limit=60)
    assert out.status == "optimal" and out.finished
    assert out.objective == pytest.approx(ref, abs=1e-6)
    assert out.dual_bound == pytest.approx(ref, abs=1e-6)
    path = walk_of(model, out.x)
    m = evaluate(inst, path)
    assert m.feasible and m.coverage == pytest.approx(ref, abs=1e-6)
    r = solve(inst, "milp", time_limit=60)
    assert r.status == "optimal" and r.coverage == pytest.approx(ref, abs=1e-6)


@pytest.mark.parametrize("case", [CASES[0], CASES[12]], ids=case_id)
def test_blocks_partition_the_matrix_and_milp_is_written_from_them(case):
    inst = make_case(case)
    model = build_walk_model(inst)
    tg = model.graph
    assert [model.cols[k] for k in COL_BLOCKS] == [slice(0, model.n_x),
                                                 slice(model.n_x, model.n_x + model.n_y),
                                                 slice(model.n_x + model.n_y, model.n_cols)]
    assert model.n_x == tg.n_arcs and model.integrality.sum() == model.n_x
    at = 0
    for name in ROW_BLOCKS:
        assert model.rows[name].start == at
        at = model.rows[name].stop
    assert at == model.n_rows == len(model.row_lo) == len(model.row_hi)
    assert model.rows["exit"].stop > model.rows["exit"].start if inst.moves == 4 else True
    assert (model.n_r > 0) == (inst.moves == 8)
    assert np.array_equal(model.block("flow", "x").toarray(), tg.incidence().toarray())
    # y and r appear with coefficient 1 in their link rows, x with -1
    assert np.array_equal(model.block("entry", "y").toarray(), np.eye(model.n_y))
    assert (model.block("entry", "x").data == -1).all()
    np.testing.assert_array_equal(model.c[model.cols["y"]],
                                  np.asarray(inst.weights).ravel()[model.cells])
    # milp's cvxpy model is written from the same matrices
    cm = milp.build_model(inst)
    assert (cm.walk.A != model.A).nnz == 0 and cm.size == model.size
    assert set(cm.constraints) == set(ROW_BLOCKS)
    cm.problem.solve(solver="HIGHS")
    assert cm.problem.value == pytest.approx(solve_highs(model, time_limit=60).objective, abs=1e-6)


@pytest.mark.parametrize("moves,eps_s", [(4, math.pi / 2), (8, math.pi / 2), (8, math.pi)])
def test_marginal_weights_score_a_sub_walk_exactly(moves, eps_s):
    rng = np.random.default_rng(7 + moves)
    done = 0
    while done < 4:
        w, h = (int(v) for v in rng.integers(5, 8, size=2))
        inst = make_instance(w, h, weights=rng.random((h, w)).round(2).tolist(), moves=moves,
                             eps_smoothness=eps_s, eps_length=1.3 * (w + h))
        p = lns.Params(start_methods="shortest", slack_max=3.0, slack_max_8=2.0, margin=1)
        walk, _, _, _ = lns.start_walk(inst, p, rng, Deadline(None))
        n = len(walk) - 1
        if n < 3:
            continue
        i = int(rng.integers(0, n - 2))
        j = min(n, i + 4)
        win = lns.make_window(inst, walk, i, j, p, evaluate(inst, walk).length)
        tg = build_time_graph(win.sub, start_heading=win.start_heading,
                              end_headings=win.end_headings, mask=win.mask)
        model = build_walk_model(win.sub, tg, weights=win.wy, quarter_weights=win.wq,
                                 length_penalty=lns.LAMBDA)
        out = solve_highs(model, time_limit=30, mip_abs_gap=1e-9)
        assert out.finished and out.x is not None
        piece = np.asarray(walk_of(model, out.x)) + np.asarray(win.offset)
        # direct computation: the gain of the whole walk over its kept parts, minus the tie-break
        kept = float(np.sum(inst.weights)) - float(win.wy_full.sum())
        new = evaluate(inst, np.concatenate([walk[:i], piece, walk[j + 1:]]))
        piece_len = float(np.hypot(*np.diff(piece, axis=0).T).sum())
        assert new.feasible
        assert out.objective == pytest.approx(new.coverage - kept - lns.LAMBDA * piece_len, abs=1e-9)
        # and the optimum is the enumeration's (an independent exact solver of the window)
        value: list = []
        enum = lns_window.enumerate_window(win, 10 ** 6, -1.0, lns.LAMBDA, value)
        assert enum is not lns_window.TOO_BIG
        assert out.objective == pytest.approx(value[0], abs=1e-7)
        # the current sub-walk is a feasible point of the window's model: its arcs, completed
        cur = walk[i: j + 1] - np.asarray(win.offset)
        x0 = arcs_of(model, cur)
        assert x0 is not None and _feasible_point(model, model.complete(x0))
        done += 1


def _large():
    return instance_from_dict({"pattern": {"kind": "squarel", "width": 10, "height": 10},
                               "start": [0, 0], "goal": [9, 9], "fov": 3, "moves": 4,
                               "eps_length": eps_length_for((0, 0), (9, 9), 4, 0.5),
                               "eps_smoothness": math.pi / 2})


@pytest.mark.parametrize("limit", [1e-4, 0.3])
def test_tiny_time_limit_returns_a_status(limit):
    model = build_walk_model(_large())
    out = solve_highs(model, time_limit=limit)
    assert isinstance(out.status, str)
    assert out.finished == (out.status == "optimal")
    if out.x is None:
        assert out.objective is None
    else:
        assert evaluate(model.graph.instance, walk_of(model, out.x)).feasible
        assert out.dual_bound >= out.objective - 1e-6


def test_cutoff_start_and_fixed_columns():
    inst = make_case(CASES[3])
    model = build_walk_model(inst)
    opt = solve_highs(model, time_limit=60)
    # a cutoff above the optimum: proven that nothing beats it, no incumbent
    above = solve_highs(model, time_limit=60, objective_bound=opt.objective + 1e-3)
    assert above.finished and above.x is None and above.dual_bound >= opt.objective - 1e-6
    # a cutoff below it: the optimum
    below = solve_highs(model, time_limit=60, objective_bound=opt.objective - 0.5)
    assert below.finished and below.objective == pytest.approx(opt.objective, abs=1e-6)
    # a start from a heuristic walk (arc values only: completed), and a start of all columns
    short = solve(inst, "shortest").path
    x0 = arcs_of(model, short)
    assert x0 is not None
    v0 = model.complete(x0)
    assert _feasible_point(model, v0)
    assert model.objective(v0) == pytest.approx(evaluate(inst, short).coverage, abs=1e-9)
    for start in (x0, v0):
        out = solve_highs(model, time_limit=60, start=start)
        assert out.status == "optimal" and out.objective == pytest.approx(opt.objective, abs=1e-6)
    # fixing the arcs of the start walk: its value is the optimum of the fixed model
    lo, hi = model.col_lo.copy(), model.col_hi.copy()
    lo[: model.n_x] = hi[: model.n_x] = x0
    fixed = solve_highs(model.with_bounds(lo, hi), time_limit=60)
    assert fixed.objective == pytest.approx(model.objective(v0), abs=1e-6)
    assert walk_of(model, fixed.x) == [list(p) for p in short]
    # a walk that is not one of the graph's
    assert arcs_of(model, [[1, 1], [1, 2]]) is None


def test_solver_output_never_reaches_stdout(capfd):
    model = build_walk_model(make_case(CASES[0]))
    solve_highs(model, time_limit=10, verbose=True)
    out, err = capfd.readouterr()
    assert out == "" and "HiGHS" in err


def test_zero_weights_and_the_empty_walk():
    inst = make_instance(5, 5, start=(2, 2), goal=(2, 2), eps_smoothness=math.pi / 2, moves=4,
                         eps_length=0.0)
    out = solve_highs(build_walk_model(inst), time_limit=10)
    assert out.status == "optimal" and out.objective == pytest.approx(9.0)
    flat = make_instance(5, 4, weights=np.zeros((4, 5)).tolist(), moves=8,
                         eps_smoothness=math.pi / 2, eps_length=6.0)
    model = build_walk_model(flat)
    assert model.n_y == 0 and model.n_r == 0
    out = solve_highs(model, time_limit=10)
    assert out.status == "optimal" and out.objective == pytest.approx(0.0)
    assert evaluate(flat, walk_of(model, out.x)).feasible


@pytest.mark.parametrize("case", [CASES[0], CASES[4], CASES[12]], ids=case_id)
def test_solve_lp_is_the_lp_relaxation_with_usable_duals(case):
    """``solve_lp`` (the one LP set-up beside ``solve_highs``'s): its value is the LP relaxation's
    (the same by interior point and by simplex, and scipy's HiGHS on the same matrices agrees),
    at least the optimum; its point is feasible; its duals of the ``<=`` rows are ``>= 0`` and give
    the LP value back by weak duality (``lam hi + max(red lo, red hi)`` summed over the columns)."""
    from scipy.optimize import linprog

    from cbpp_opt.engines.walk_model import solve_lp

    inst = make_case(case)
    ref, _ = best_walk(inst)
    model = build_walk_model(inst)
    out = solve_lp(model, time_limit=60)
    assert out.usable and out.status == "optimal"
    assert out.value >= ref - 1e-6
    assert _feasible_point(model, out.x, tol=1e-6)
    assert out.value == pytest.approx(model.objective(out.x), abs=1e-6)
    simplex = solve_lp(model, time_limit=60, ipm=False)
    assert simplex.value == pytest.approx(out.value, abs=1e-6)
    eq = model.row_lo == model.row_hi
    A = model.A.tocsr()
    sp_ = linprog(-model.c, A_ub=A[~eq], b_ub=model.row_hi[~eq], A_eq=A[eq], b_eq=model.row_hi[eq],
                  bounds=list(zip(model.col_lo, model.col_hi)), method="highs")
    assert -sp_.fun == pytest.approx(out.value, abs=1e-6)
    dual = simplex.row_dual
    assert (dual[~eq] >= -1e-7).all()
    red = model.c - model.A.T @ dual
    weak = (float(dual @ model.row_hi)
            + float(np.maximum(red * model.col_lo, red * model.col_hi).sum()))
    assert weak == pytest.approx(simplex.value, abs=1e-6)


def test_solve_lp_tiny_limit_gives_a_status():
    from cbpp_opt.engines.walk_model import solve_lp

    out = solve_lp(build_walk_model(make_case(CASES[6])), time_limit=1e-4)
    assert isinstance(out.status, str)
    assert out.usable == (out.x is not None) == (out.row_dual is not None)
