"""The casadi model (``milp-casadi``, a different formulation) confirms the cvxpy optimum."""

import math

import casadi
import pytest

from cbpp_opt.registry import solve

from exact_cases import CASES, case_id, make_case
from helpers import make_instance

pytestmark = pytest.mark.skipif(not casadi.has_conic("highs"), reason="casadi highs plugin missing")


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_casadi_agrees_with_cvxpy(case):
    inst = make_case(case)
    a = solve(inst, "milp", time_limit=60)
    b = solve(inst, "milp-casadi", time_limit=60)
    assert a.status == b.status == "optimal", b.message
    assert b.feasible
    assert b.coverage == pytest.approx(a.coverage, abs=1e-6)
    assert b.bound == pytest.approx(b.coverage, abs=1e-6)


@pytest.mark.skipif(not casadi.has_conic("cbc"), reason="casadi cbc plugin missing")
def test_cbc_plugin_agrees():
    inst = make_case(CASES[3])
    a = solve(inst, "milp-casadi", params={"plugin": "highs"})
    b = solve(inst, "milp-casadi", params={"plugin": "cbc"})
    assert a.coverage == pytest.approx(b.coverage, abs=1e-6)


def test_casadi_infeasible():
    inst = make_instance(5, 5, start=(0, 0), goal=(4, 4), eps_smoothness=math.pi / 4, moves=4,
                         eps_length=16.0)
    assert solve(inst, "milp-casadi").status == "infeasible"


def test_casadi_tiny_time_limit():
    inst = make_case(CASES[5])
    r = solve(inst, "milp-casadi", time_limit=1e-4)
    assert r.status in ("time_limit", "optimal")


@pytest.mark.parametrize("kw", [
    dict(width=1, height=1, weights=[[0.5]], goal=(0, 0), eps_length=0.0),  # no arc of length > 0
    dict(width=2, height=1, weights=[[0.5, 0.5]], goal=(0, 0), eps_length=2.0),  # S = G
    dict(width=3, height=1, weights=[[0.0, 0.0, 0.0]], goal=(2, 0), moves=8),  # no cell weighs
], ids=["1x1", "s-is-g", "zero-weights"])
def test_casadi_constant_rows(kw):
    """Rows casadi would see as constant or empty (found by a fuzz sweep: ``subject_to`` raised)
    are left out; the optimum is milp's."""
    inst = make_instance(**kw)
    a, b = solve(inst, "milp", time_limit=30), solve(inst, "milp-casadi", time_limit=30)
    assert a.status == b.status == "optimal", b.message
    assert b.coverage == pytest.approx(a.coverage, abs=1e-9) and b.bound == pytest.approx(a.coverage)


def test_ctrl_c_reaches_python_after_a_cbc_solve():
    """CBC installs its own SIGINT handler and leaves it: after one `plugin = "cbc"` solve no
    Ctrl-C reached Python again in the process (a study or a notebook went deaf to it). The
    solve's keep_interrupts installs Python's handlers again."""
    import os
    import signal
    import time

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    r = solve(make_case(CASES[3]), "milp-casadi", params={"plugin": "cbc"})
    assert r.status == "optimal"
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(2.0)  # Python's handler raises at once; CBC's would let this sleep run out


def test_cbc_keeps_the_time_limit():
    """CBC was given no time limit: lost-person.json with a 30 s limit still ran at 70 s. Its
    `seconds` is the time left now (the model's build and the evaluator come on top)."""
    import time

    from helpers import ROOT
    from cbpp_opt.instance import load_instance

    inst = load_instance(ROOT / "data" / "maps" / "lost-person.json")
    t0 = time.perf_counter()
    r = solve(inst, "milp-casadi", params={"plugin": "cbc"}, time_limit=4.0)
    assert time.perf_counter() - t0 < 20 and r.status in ("time_limit", "optimal", "feasible")
