"""The shortest leg ``min_leg`` (issue 21, "Legs a UAV can fly"): the instance field, the one
statement of the legs of a path (:func:`cbpp_opt.evaluate.legs`), the evaluator's feasibility,
which methods honour it and which refuse it, and the formats."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cbpp_opt import solve
from cbpp_opt.errors import InputError
from cbpp_opt.evaluate import (evaluate, evaluate_batch, feasible_batch, is_feasible, lattice_batch,
                               legs, merge_short_legs, pad_paths, path_length, path_smoothness,
                               shortest_leg)
from cbpp_opt.instance import TOL, eps_length_for, instance_from_dict, load_instance, save_instance
from cbpp_opt.registry import get, methods, min_leg_refusal
from cbpp_opt.status import FEASIBLE, INFEASIBLE, OPTIMAL
from cbpp_opt.study.store import content_hash

from helpers import ROOT, make_instance, run_cli

PAPER = ROOT / "data" / "paper" / "paper-bf-11x11.json"
#: content_hash of the paper scenario before min_leg existed (computed on the main branch): the
#: study store's run keys of every instance without the field must not change
PAPER_HASH = "b786340fc4d5cb96dec9c554b14462a3b6d5a895e526e4a47dbb7571a1c2226e"


def with_min_leg(inst, v):
    return inst.with_(min_leg=v)


# --- the field --------------------------------------------------------------------------------------

@pytest.mark.parametrize("value", [-1, -1e-12, "2", True, None, [1], math.inf])
def test_min_leg_must_be_a_finite_number_at_least_zero(value):
    data = make_instance(5, 5).to_dict()
    data["min_leg"] = value
    with pytest.raises(InputError) as exc:
        instance_from_dict(data)
    assert exc.value.field == "min_leg" and "\n" not in str(exc.value)


def test_min_leg_nan_in_a_file_is_refused(tmp_path):
    p = tmp_path / "i.json"
    text = json.dumps(make_instance(5, 5).to_dict())
    p.write_text(text[:-1] + ', "min_leg": NaN}')
    with pytest.raises(InputError) as exc:
        load_instance(p)
    assert exc.value.field == "min_leg"


def test_min_leg_defaults_to_zero_and_is_written_only_when_set(tmp_path):
    inst = make_instance(5, 5)
    assert inst.min_leg == 0.0 and "min_leg" not in inst.to_dict()
    assert "min_leg" not in inst.with_(min_leg=0).to_dict()
    assert inst.with_(min_leg=-0.0).min_leg == 0.0
    two = inst.with_(min_leg=2.5)
    assert two.to_dict()["min_leg"] == 2.5
    save_instance(two, tmp_path / "two.json")
    back = load_instance(tmp_path / "two.json")
    assert back.min_leg == 2.5 and back.to_dict() == two.to_dict()


def test_a_file_without_min_leg_is_written_back_byte_identical(tmp_path):
    text = PAPER.read_text()
    save_instance(load_instance(PAPER), tmp_path / "p.json")
    data = json.loads((tmp_path / "p.json").read_text())
    assert "min_leg" not in data and data == {**json.loads(text), "name": data["name"]}


def test_content_hash_without_min_leg_is_the_hash_of_before():
    inst = load_instance(PAPER)
    assert content_hash(inst) == PAPER_HASH
    assert content_hash(inst.with_(min_leg=0)) == PAPER_HASH
    h2 = content_hash(inst.with_(min_leg=2))
    assert h2 != PAPER_HASH and h2 != content_hash(inst.with_(min_leg=2.5))


# --- the legs of a path -----------------------------------------------------------------------------

def test_legs_merge_collinear_runs_and_drop_repeats():
    assert legs([[0, 0], [1, 0], [1, 0], [2, 0], [3, 0]]).tolist() == [[0, 0], [3, 0]]
    # a diagonal run of an 8-move walk is one leg; the turn onto the axis starts another
    assert legs([[0, 0], [1, 1], [2, 2], [3, 2], [4, 2]]).tolist() == [[0, 0], [2, 2], [4, 2]]
    # any-angle collinear points too
    assert legs([[0, 0], [0.5, 0.25], [2, 1]]).tolist() == [[0, 0], [2, 1]]


def test_a_u_turn_is_two_legs_and_one_point_is_none():
    assert legs([[0, 0], [1, 0], [3, 0], [1, 0]]).tolist() == [[0, 0], [3, 0], [1, 0]]
    assert legs([[2, 2], [2, 2]]).tolist() == [[2, 2]]
    assert shortest_leg(pad_paths([np.array([[2.0, 2.0]])]))[0] == math.inf


def test_shortest_leg_of_a_padded_batch():
    paths = [np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 0]], float),  # legs 2, 1, 1
             np.array([[0, 0], [3, 4]], float),  # one leg of 5
             np.array([[0, 0], [0, 1], [0, 2], [0, 3], [1, 3]], float)]  # legs 3, 1
    assert shortest_leg(pad_paths(paths)).tolist() == [1.0, 5.0, 1.0]
    assert shortest_leg(pad_paths([paths[2][:4]])).tolist() == [3.0]


def test_a_nearly_straight_turn_is_a_leg_end():
    # a real turn, however small relative to the segments, ends a leg; the evaluator sees it
    pts = [[0, 0], [2, 0], [4, 1e-6]]
    assert len(legs(pts)) == 3
    assert len(legs([[0, 0], [2, 0], [4, 1e-15]])) == 2  # straight on (sine 5e-16 < 1e-12)


# --- feasibility ------------------------------------------------------------------------------------

def feasible(inst, path) -> bool:
    return evaluate(inst, path).feasible


def test_feasibility_honours_min_leg_on_hand_made_paths():
    inst = make_instance(7, 7, start=(0, 0), goal=(3, 3))
    walk = [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1], [3, 2], [3, 3]]  # unit steps: legs 3 and 3
    stairs = [[0, 0], [1, 0], [1, 1], [2, 1], [2, 2], [3, 2], [3, 3]]  # six legs of 1
    for path in (walk, stairs):
        assert feasible(inst, path)
    three = with_min_leg(inst, 3.0)
    assert feasible(three, walk) and not feasible(three, stairs)
    assert not feasible(with_min_leg(inst, 3.1), walk)
    assert feasible(with_min_leg(inst, 1.0), stairs)
    # the tolerance is the evaluator's (TOL): a leg 1e-10 short passes, 1e-8 short does not
    assert feasible(with_min_leg(inst, 3.0 + 0.1 * TOL), walk)
    assert not feasible(with_min_leg(inst, 3.0 + 10 * TOL), walk)


def test_a_u_turn_has_two_legs_for_feasibility():
    inst = make_instance(7, 3, start=(0, 1), goal=(2, 1), eps_smoothness=math.pi)
    path = [[0, 1], [5, 1], [2, 1]]  # legs 5 and 3: a merge across the reversal would see 8
    assert feasible(with_min_leg(inst, 3.0), path)
    assert not feasible(with_min_leg(inst, 3.5), path)


def test_s_equal_g_has_no_leg():
    inst = make_instance(5, 5, start=(2, 2), goal=(2, 2), eps_length=4.0)
    assert feasible(with_min_leg(inst, 4.0), [[2, 2]])
    assert not feasible(with_min_leg(inst, 2.5), [[2, 2], [4, 2], [2, 2]])
    assert feasible(with_min_leg(inst, 2.0), [[2, 2], [4, 2], [2, 2]])


def test_every_entry_point_gets_the_rule_from_feasible_batch():
    inst = with_min_leg(make_instance(7, 7, start=(0, 0), goal=(3, 3)), 2.0)
    good = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [2, 3], [3, 3]])  # legs 2, 3, 1: short
    best = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [3, 1], [3, 2], [3, 3]])  # legs 3, 3
    batch = pad_paths([good, best])
    lb = lattice_batch(inst, batch)
    eb = evaluate_batch(inst, [good.tolist(), best.tolist(), [[0, 0], [3, 3]]])
    fb = feasible_batch(inst, batch, lb.length, lb.smoothness)
    assert lb.feasible.tolist() == fb.tolist() == [False, True]
    assert eb.feasible.tolist() == [False, True, True]
    for p, want in ((good, False), (best, True)):
        pts = p.astype(float)
        assert is_feasible(inst, pts, path_length(pts), path_smoothness(pts)) == want
        assert evaluate(inst, p).feasible == want


# --- merging short legs (apf's post-process, refine's start) ------------------------------------------

@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 12), min_leg=st.floats(0.1, 4.0), seed=st.integers(0, 10 ** 6))
def test_merge_short_legs_keeps_the_ends_and_makes_every_segment_long(n, min_leg, seed):
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2)) * 8
    out = merge_short_legs(pts, min_leg)
    assert np.array_equal(out[0], pts[0]) and np.array_equal(out[-1], pts[-1])
    assert path_length(out) <= path_length(pts) + 1e-9  # chords: never longer
    seg = np.hypot(*np.diff(out, axis=0).T)
    if len(out) > 2 or math.hypot(*(pts[-1] - pts[0])) >= min_leg:
        assert (seg >= min_leg - 1e-12).all()
    # a path whose legs are long enough keeps its polyline
    again = merge_short_legs(out, min_leg) if (seg >= min_leg).all() else out
    assert np.allclose(again, legs(out))


# --- who honours it, who refuses it ---------------------------------------------------------------

LATTICE = [m.name for m in methods() if m.problem == "lattice" and not m.is_bound]


@pytest.mark.parametrize("method", LATTICE)
def test_lattice_methods_refuse_min_leg_above_one(method):
    inst = with_min_leg(make_instance(5, 5, eps_length=12), 1.5)
    with pytest.raises(InputError) as exc:
        solve(inst, method, time_limit=2)
    assert exc.value.field == "min_leg" and "\n" not in str(exc.value)
    assert min_leg_refusal(get(method), inst.with_(min_leg=1.0)) == ""


@pytest.mark.parametrize("method", ["shortest", "dijkstra", "exact"])
def test_min_leg_up_to_one_changes_nothing_on_the_lattice(method):
    inst = make_instance(6, 6, pattern="back_and_forth", eps_length=14, eps_smoothness=math.pi / 2)
    a = solve(inst, method, seed=0, time_limit=10)
    b = solve(with_min_leg(inst, 1.0), method, seed=0, time_limit=10)
    assert (a.status, a.path, a.coverage, a.feasible) == (b.status, b.path, b.coverage, b.feasible)


def test_the_cli_refuses_a_lattice_method_in_one_line(tmp_path, capsys):
    inst = with_min_leg(make_instance(5, 5, eps_length=12), 2.0)
    save_instance(inst, tmp_path / "i.json")
    code, out, err = run_cli(capsys, "solve", tmp_path / "i.json", "--method", "shortest")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "min_leg" in err


def test_bound_keeps_its_bound_and_drops_a_walk_that_breaks_min_leg():
    inst = make_instance(6, 6, pattern="squarel", eps_length=10, eps_smoothness=math.pi)
    plain = solve(inst, "bound")
    r = solve(with_min_leg(inst, 3.5), "bound")
    assert r.bound == plain.bound  # the bound ignores min_leg: still valid on fewer walks
    if evaluate(with_min_leg(inst, 3.5), plain.path).feasible:
        assert r.path == plain.path and r.status == FEASIBLE
    else:
        assert r.path is None and r.status == "not_found"


def test_a_study_turns_a_refusal_into_an_error_row(tmp_path):
    from cbpp_opt.study import make_study, read_results, run_study

    inst = with_min_leg(make_instance(5, 5, pattern="squarel", name="ml", eps_length=12,
                                      eps_smoothness=math.pi / 2), 2.0)
    save_instance(inst, tmp_path / "i" / "ml.json")
    s = make_study({"instances": [str(tmp_path / "i")], "methods": ["shortest", "apf"],
                    "exact": "exact", "out": str(tmp_path / "o")})
    df = read_results(run_study(s, jobs=1, progress=False))
    rows = {m: df[df["method"] == m].iloc[0] for m in ("shortest", "exact", "apf")}
    for m in ("shortest", "exact"):
        assert rows[m]["status"] == "error" and "min_leg" in rows[m]["message"]
    assert rows["apf"]["status"] != "error"


# --- every method on random instances -------------------------------------------------------------

@st.composite
def min_leg_instances(draw):
    w, h = draw(st.integers(3, 6)), draw(st.integers(3, 6))
    moves = draw(st.sampled_from([4, 8]))
    cells = [(x, y) for y in range(h) for x in range(w)]
    s, g = draw(st.sampled_from(cells)), draw(st.sampled_from(cells))
    eps_s = draw(st.sampled_from([math.pi / 2, 3 * math.pi / 4, math.pi]))
    n_l = draw(st.sampled_from([0.5, 1.0]))
    eps_l = max(eps_length_for(s, g, moves, n_l), 4.0)  # S = G: a round trip
    seed = draw(st.integers(0, 2 ** 16))
    min_leg = draw(st.floats(0.01, 3.0))
    return instance_from_dict({
        "name": "ml", "start": list(s), "goal": list(g), "fov": draw(st.sampled_from([1, 3])),
        "moves": moves, "eps_length": eps_l, "eps_smoothness": eps_s, "min_leg": min_leg,
        "weights": np.random.default_rng(seed).random((h, w)).round(3).tolist()})


LIMIT = {"refine": 2.0, "anyangle": 2.0, "anyangle-bound": 1.5, "exact": 3.0, "milp": 3.0,
         "milp-casadi": 3.0}


@pytest.mark.slow
@pytest.mark.parametrize("method", [m.name for m in methods()])
@settings(max_examples=5, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(inst=min_leg_instances())
def test_every_method_returns_no_path_or_one_the_evaluator_accepts(method, inst):
    spec = get(method)
    if spec.problem == "lattice" and inst.moves not in spec.moves:
        inst = inst.with_(moves=4)
    try:
        r = solve(inst, method, seed=0, time_limit=LIMIT.get(method, 1.0))
    except InputError as exc:  # only the refusal of min_leg > 1 by a lattice planner
        assert exc.field == "min_leg" and min_leg_refusal(spec, inst), exc
        return
    assert r.status != "error", r.message
    if r.path is not None:
        pts = np.asarray(r.path, dtype=float)
        ok = shortest_leg(pts[None])[0] >= inst.min_leg - TOL  # the rule, independently stated
        assert r.feasible == evaluate(inst, r.path).feasible
        assert ok or not r.feasible
    if r.status in (FEASIBLE, OPTIMAL):
        assert r.feasible, (method, r.status, r.path, r.message)
    if r.status == INFEASIBLE:
        assert r.path is None


def test_any_angle_methods_find_paths_with_long_legs():
    inst = with_min_leg(load_instance(PAPER), 2.5)
    for method in ("nbe", "apf", "refine"):
        r = solve(inst, method, seed=0, time_limit=4)
        assert r.status in (FEASIBLE, "time_limit") and r.feasible, (method, r.message)
        assert shortest_leg(np.asarray(r.path, float)[None])[0] >= 2.5 - TOL


# --- the formats ----------------------------------------------------------------------------------

def test_cbpp_instance_writes_min_leg(tmp_path, capsys):
    csv = tmp_path / "r.csv"
    csv.write_text("\n".join(",".join(["1"] * 5) for _ in range(4)) + "\n")
    code, out, _ = run_cli(capsys, "instance", csv, "--start", "0,0", "--goal", "4,3",
                           "--min-leg", "1.5")
    assert code == 0 and json.loads(out)["min_leg"] == 1.5
    code, out, _ = run_cli(capsys, "instance", csv, "--start", "0,0", "--goal", "4,3")
    assert code == 0 and "min_leg" not in json.loads(out)
    code, out, err = run_cli(capsys, "instance", csv, "--start", "0,0", "--goal", "4,3",
                             "--min-leg", "-1")
    assert code == 2 and "min_leg" in err and len(err.strip().splitlines()) == 1


def test_export_refuses_a_path_with_a_short_leg_and_says_why():
    from cbpp_opt.export import to_waypoints_csv
    from cbpp_opt.result import make_result

    inst = make_instance(5, 5, start=(0, 0), goal=(2, 2))
    stairs = [[0, 0], [1, 0], [1, 1], [2, 1], [2, 2]]
    res = make_result(inst, "x", FEASIBLE, stairs)
    assert to_waypoints_csv(res, inst)  # fine without min_leg
    two = with_min_leg(inst, 2.0)
    with pytest.raises(InputError) as exc:
        to_waypoints_csv(res, two)
    assert exc.value.field == "result.path" and "min_leg" in exc.value.message


def test_mission_waypoints_are_the_legs():
    from cbpp_opt.export import mission_points
    from cbpp_opt.result import make_result

    geo = {"crs": "EPSG:32633", "transform": [10.0, 0.0, 500000.0, 0.0, -10.0, 5000000.0]}
    inst = instance_from_dict({**make_instance(6, 6, start=(0, 0), goal=(4, 3)).to_dict(),
                               "geo": geo, "min_leg": 3.0})
    walk = [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [4, 1], [4, 2], [4, 3]]
    res = make_result(inst, "x", FEASIBLE, walk)
    assert res.feasible and len(mission_points(res, inst)) == len(legs(walk)) == 3
