import csv
import dataclasses
import io
import json
import math

import pytest

from cbpp_opt import status
from cbpp_opt.result import CSV_FIELDS, STATUSES, make_result
from helpers import make_instance


def test_figures_come_from_the_evaluator():
    inst = make_instance(5, 5, fov=1, start=(0, 0), goal=(2, 0), eps_length=2)
    r = make_result(inst, "x", "optimal", [[0, 0], [1, 0], [1, 0], [2, 0]], bound=4.0)
    assert r.coverage == 3.0 and r.length == 2.0 and r.smoothness == 0.0 and r.feasible
    assert r.path == [[0, 0], [1, 0], [2, 0]]  # repeats dropped
    assert r.gap == pytest.approx(0.25)


def test_no_path():
    inst = make_instance(5, 5)
    r = make_result(inst, "x", "infeasible", None)
    assert r.path is None and r.coverage is None and r.feasible is False and r.gap is None


@pytest.mark.parametrize("bad", ["great", "Optimal", "not found", "notfound", "timeout", "",
                                 None, 3, ["optimal"]])
def test_bad_status_rejected(bad):
    with pytest.raises(ValueError, match="status must be one of"):
        make_result(make_instance(3, 3), "x", bad, None)


def test_every_spec_status_accepted_and_a_direct_result_checked_too():
    inst = make_instance(5, 5, fov=1, start=(0, 0), goal=(1, 0))
    for st in status.ORDER:
        assert make_result(inst, "x", st, [[0, 0], [1, 0]]).status == st
    assert set(STATUSES) == status.ALL and len(STATUSES) == 6
    r = make_result(inst, "x", status.NOT_FOUND, [[0, 0], [1, 0]])
    with pytest.raises(ValueError):
        dataclasses.replace(r, status="unknown")
    assert json.loads(r.to_json())["status"] == "not_found"


def test_json_and_csv_carry_every_spec_field():
    inst = make_instance(5, 5, fov=1, start=(0, 0), goal=(1, 0))
    r = make_result(inst, "m", "feasible", [[0, 0], [1, 0]], seed=3, rise=1.0,
                    params={"time_limit": 2.0, "c": 0.5}, history=[{"gen": 1}])
    d = json.loads(r.to_json())
    spec = {"instance", "method", "status", "path", "coverage", "length", "smoothness", "feasible",
            "bound", "gap", "runtime_s", "seed", "rise", "params"}
    assert spec <= set(d) and d["history"] == [{"gen": 1}]
    rows = list(csv.DictReader(io.StringIO(r.to_csv())))
    assert len(rows) == 1 and tuple(rows[0]) == CSV_FIELDS
    assert json.loads(rows[0]["path"]) == [[0, 0], [1, 0]]
    assert json.loads(rows[0]["params"]) == {"time_limit": 2.0, "c": 0.5}
    assert rows[0]["bound"] == "" and float(rows[0]["coverage"]) == 2.0


def test_json_has_no_nan():
    inst = make_instance(5, 5)
    r = make_result(inst, "m", "feasible", [[0, 0]], params={"x": math.inf})
    assert json.loads(r.to_json())["params"]["x"] is None


# --- the one gap rule ---------------------------------------------------------------------------

@pytest.mark.parametrize("bound,coverage,expected", [
    (40.0, 30.0, 0.25), (40.0, 40.0, 0.0),
    (40.0, 50.0, -0.25),  # never clipped: an any-angle path above the lattice optimum
    (0.0, 0.0, 0.0),  # nothing to cover and nothing covered: the path is optimal
    (0.0, 1.0, None),  # above a zero bound: no relative gap
    (None, 3.0, None), (3.0, None, None), (None, None, None)])
def test_gap_rule(bound, coverage, expected):
    from cbpp_opt.result import gap

    got = gap(bound, coverage)
    assert got == (pytest.approx(expected) if expected is not None else None)


def test_result_and_study_share_the_gap_rule():
    """make_result's gap is gap(); a zero bound with a zero coverage is 0.0, not a blank."""
    from cbpp_opt.result import gap
    from cbpp_opt.study import runner

    inst = make_instance(5, 5, weights=[[0.0] * 5 for _ in range(5)], fov=1, start=(0, 0),
                         goal=(2, 0), eps_length=2)
    r = make_result(inst, "x", "optimal", [[0, 0], [1, 0], [2, 0]], bound=0.0)
    assert r.coverage == 0.0 and r.gap == 0.0
    r = make_result(make_instance(5, 5, fov=1, start=(0, 0), goal=(2, 0), eps_length=2), "x",
                    "feasible", [[0, 0], [1, 0], [2, 0]], bound=0.0)
    assert r.coverage == 3.0 and r.gap is None  # above the bound: no relative gap (was 0.0)
    assert runner.gap is gap
