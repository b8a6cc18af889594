"""The exact MILP (``milp``, cvxpy + HiGHS) against an independent exhaustive enumeration."""

import math

import cvxpy as cp
import pytest

from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.methods import milp
from cbpp_opt.registry import Deadline, solve

from exact_cases import CASES, case_id, make_case
from exhaustive import best_walk
from helpers import make_instance

MILP_SOLVERS = [s for s in ("HIGHS", "SCIP", "GUROBI", "CBC") if s in cp.installed_solvers()]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_milp_optimum_equals_exhaustive_enumeration(case):
    inst = make_case(case)
    ref, _ = best_walk(inst)
    r = solve(inst, "milp", time_limit=60)
    assert r.status == "optimal", r.message
    assert r.feasible
    assert r.coverage == pytest.approx(ref, abs=1e-6)
    assert r.bound == pytest.approx(r.coverage, abs=1e-6)
    assert r.gap == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("case", CASES[::3], ids=case_id)
def test_model_objective_equals_evaluator_on_the_extracted_walk(case):
    inst = make_case(case)
    model = milp.build_model(inst)
    model.problem.solve(solver="HIGHS", mip_rel_gap=0.0)
    path = milp.walk_from_solution(model.graph, model.x.value)
    m = evaluate(inst, path)
    assert m.feasible
    assert m.coverage == pytest.approx(model.problem.value, abs=1e-6)


@pytest.mark.parametrize("solver", MILP_SOLVERS)
def test_every_installed_milp_solver_agrees(solver):
    inst = make_case(CASES[5])
    r = solve(inst, "milp", time_limit=60, params={"solver": solver})
    assert r.status in ("optimal", "feasible")
    assert r.coverage == pytest.approx(solve(inst, "milp").coverage, abs=1e-6)


def test_exit_links_do_not_change_the_optimum():
    inst = make_case(CASES[13])
    a = solve(inst, "milp", params={"exit_links": True})
    b = solve(inst, "milp", params={"exit_links": False})
    assert a.coverage == pytest.approx(b.coverage, abs=1e-6)


def test_infeasible_4_moves_without_turns():
    inst = make_instance(5, 5, start=(0, 0), goal=(4, 4), eps_smoothness=math.pi / 4, moves=4,
                         eps_length=16.0)
    r = solve(inst, "milp")
    assert r.status == "infeasible"
    assert r.path is None


def test_infeasible_8_moves_straight_only():
    inst = make_instance(5, 5, start=(0, 0), goal=(2, 1), eps_smoothness=0.0, moves=8,
                         eps_length=10.0)
    assert solve(inst, "milp").status == "infeasible"
    assert solve(inst.with_(eps_smoothness=math.pi / 4, eps_length=inst.d_min), "milp").status \
        == "optimal"


def test_start_equals_goal_the_empty_walk_is_a_candidate():
    inst = make_instance(5, 5, start=(2, 2), goal=(2, 2), eps_smoothness=math.pi / 2, moves=4,
                         eps_length=0.0)
    r = solve(inst, "milp")
    assert r.status == "optimal"
    assert r.coverage == pytest.approx(9.0)


def _large():
    return instance_from_dict({"pattern": {"kind": "squarel", "width": 10, "height": 10},
                               "start": [0, 0], "goal": [9, 9], "fov": 3, "moves": 4,
                               "eps_length": eps_length_for((0, 0), (9, 9), 4, 0.5),
                               "eps_smoothness": math.pi / 2})


@pytest.mark.parametrize("limit", [1e-4, 0.6])
def test_tiny_time_limit_returns_a_status(limit):
    r = solve(_large(), "milp", time_limit=limit)
    assert r.status in ("time_limit", "optimal")
    if r.path is not None:
        assert r.feasible
        assert r.bound is None or r.bound >= r.coverage - 1e-6


def test_run_with_expired_deadline():
    out = milp.run(_large(), milp.Params(), None, Deadline(0.0))
    assert out.status == "time_limit"


@pytest.mark.parametrize("solver", ["HIHGS", "OSQP"])
def test_a_solver_that_is_no_installed_milp_solver_is_bad_input(solver):
    """A misspelt name, or a solver that cannot do integers, is an InputError naming
    param.solver before any model is built (and so exit 2 from the CLI)."""
    from cbpp_opt.errors import InputError

    with pytest.raises(InputError) as exc:
        solve(make_instance(5, 5, pattern="squarel", eps_length=10), "milp",
              params={"solver": solver})
    assert exc.value.field == "param.solver" and "HIGHS" in exc.value.message
