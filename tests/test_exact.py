"""The exact method ``exact`` (issue 11) and its closure (``engines/closure.py``).

- every optimum equals the exhaustive enumeration (``tests/exhaustive.py``, 4 and 8 moves, every
  eps_s level), by each proof route (beam, branch and bound, fixing, HiGHS), and ``milp``'s on
  suite instances;
- every fixing rule and bound on random hypothesis instances: a Lagrangian bound (any multipliers
  >= 0) is never below a walk's value, the fixing never removes an arc of an optimal walk while
  the target is below the optimum, the optimum with and without fixing is the same, cleaning keeps
  exactly the start-end paths, the branch and bound (with any multipliers, a beam, a row limit)
  never misses a better walk and its bound stays valid;
- the bound ``exact`` returns is never below a path some method finds; a tiny time limit still
  gives a status and a path.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cbpp_opt import status
from cbpp_opt.datasets import paper_instances, suite_instances
from cbpp_opt.engines import closure as C
from cbpp_opt.engines.lattice_relaxations import walk_bound
from cbpp_opt.engines.lattice_model import build_time_graph
from cbpp_opt.engines.walk_model import arcs_of, build_walk_model
from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.methods import exact
from cbpp_opt.registry import MethodSpec, methods, register, solve

from exact_cases import CASES, case_id, make_case
from exhaustive import best_walk
from helpers import make_instance

if "exact" not in {m.name for m in methods()}:  # until registry.py registers it itself
    register(MethodSpec("exact", "cbpp_opt.methods.exact", "lattice", (4, 8), True,
                        "fast exact solver: lns/beam incumbent, Lagrangian arc fixing, layered "
                        "branch and bound, HiGHS on the reduced graph"))

#: parameter sets that force each proof route on small instances (the beam alone proves them)
ROUTES = {
    "default": {},
    "bnb": {"beam": 0},                       # lns incumbent, fixing, branch and bound
    "highs": {"beam": 0, "bnb": False},       # lns incumbent, fixing, HiGHS on the reduced graph
    "walk-fixing": {"beam": 0, "bnb": False, "lp": False},  # no LP: walk-bound multipliers only
    # the harder incumbent search on every graph: wide beam, the reversed instance's fixing and beam
    "harder": {"beam": 0, "hard_arcs": 1, "bnb_probe_rows": 1, "wide_beam": 50},
    "reversed-fixing": {"beam": 0, "bnb": False, "hard_arcs": 1},  # fixing on the reversed graph
}


def _opt(inst, graph=None):
    """The optimum by the exhaustive enumeration, and the arc values of an optimal walk on the
    time graph (tiny instances only)."""
    value, walk = best_walk(inst)
    x = arcs_of(graph if graph is not None else build_time_graph(inst), walk)
    assert x is not None
    return value, x


def _modelled(inst):
    """(time graph, walk model, optimum, an optimal walk's arc values), or None when no walk
    exists (the shared set-up of the hypothesis tests below)."""
    tg = build_time_graph(inst)
    if not tg.feasible:
        return None
    return (tg, build_walk_model(inst, tg)) + _opt(inst, tg)


# --- optima --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_optimum_equals_exhaustive_enumeration(case):
    inst = make_case(case)
    ref, _ = best_walk(inst)
    for name, params in ROUTES.items():
        if name != "default" and case not in CASES[::3]:
            continue
        r = solve(inst, "exact", seed=0, time_limit=60, params=params)
        assert r.status == status.OPTIMAL, (name, r.message)
        assert r.feasible
        assert r.coverage == pytest.approx(ref, abs=1e-6), (name, r.message)
        assert r.bound == pytest.approx(r.coverage, abs=1e-9) and r.gap == pytest.approx(0.0, abs=1e-9)


SUITE_FAST = ["suite-bf-6x6-m8-s90-nl0.2", "suite-sq-6x6-m4-s90-nl1", "suite-bf-9x9-m4-s90-nl0.2",
              "suite-sq-8x8-m8-s45-nl0.2"]


@pytest.mark.parametrize("name", SUITE_FAST)
def test_optimum_equals_milp_on_the_suite(name):
    inst = next(i for i in suite_instances() if i.name == name)
    a = solve(inst, "milp", time_limit=60)
    b = solve(inst, "exact", seed=0, time_limit=60)
    assert a.status == b.status == status.OPTIMAL
    assert b.coverage == pytest.approx(a.coverage, abs=1e-6)


def test_a_paper_scenario_is_proven_and_equals_the_known_optimum():
    inst = next(i for i in paper_instances() if i.name == "paper-sq-11x11")
    r = solve(inst, "exact", seed=0, time_limit=60)
    assert r.status == status.OPTIMAL and r.gap == 0.0
    assert r.coverage == pytest.approx(60.95238095238095, abs=1e-6)  # milp's optimum


def test_infeasible_and_trivial_instances():
    inst = make_instance(5, 5, start=(0, 0), goal=(4, 4), eps_smoothness=math.pi / 4, moves=4,
                         eps_length=16.0)
    r = solve(inst, "exact", time_limit=10)
    assert r.status == status.INFEASIBLE and r.path is None
    inst = make_instance(5, 5, start=(2, 2), goal=(2, 2), eps_smoothness=math.pi / 2, moves=4,
                         eps_length=0.0)
    r = solve(inst, "exact", time_limit=10)
    assert r.status == status.OPTIMAL and r.coverage == pytest.approx(9.0)


def test_the_incumbent_reaching_a_bound_is_optimal_at_once():
    # a budget so generous that every cell is covered: the distinct-cell bound is the weight sum
    inst = make_instance(5, 5, weights=np.random.default_rng(0).random((5, 5)).round(3).tolist(),
                         eps_length=60.0, eps_smoothness=math.pi / 2)
    r = solve(inst, "exact", seed=0, time_limit=20)
    assert r.status == status.OPTIMAL
    assert r.coverage == pytest.approx(float(inst.weights.sum()), abs=1e-9)


# --- random instances for the rules ---------------------------------------------------------------------

@st.composite
def small_instances(draw):
    w, h = draw(st.integers(3, 5)), draw(st.integers(3, 5))
    moves = draw(st.sampled_from([4, 8]))
    eps_s = draw(st.sampled_from([math.pi / 4, math.pi / 2, math.pi]))
    if moves == 4 and eps_s < math.pi / 2:
        eps_s = math.pi / 2
    s = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
    g = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
    n_l = draw(st.sampled_from([0.0, 0.3, 0.6, 1.0]))
    fov = draw(st.sampled_from([1, 3]))
    seed = draw(st.integers(0, 10 ** 6))
    W = np.random.default_rng(seed).random((h, w))
    W[W < 0.15] = 0.0  # some cells of weight 0
    d = max(abs(s[0] - g[0]), abs(s[1] - g[1])) if moves == 8 else abs(s[0] - g[0]) + abs(s[1] - g[1])
    eps_l = max(eps_length_for(s, g, moves, n_l), d + 2.0 * draw(st.integers(0, 2)))
    return instance_from_dict({"name": "h", "weights": W.round(3).tolist(), "start": list(s),
                               "goal": list(g), "fov": fov, "eps_length": eps_l,
                               "eps_smoothness": eps_s, "moves": moves})


def _random_multipliers(model, rng):
    n = model.graph.instance.width * model.graph.instance.height
    scale = float(rng.choice([0.1, 0.5, 1.0, 3.0]))
    return C.Multipliers(float(rng.random() * scale), rng.random(n) * scale, rng.random(n) * scale,
                         rng.random(4 * n) * scale / 4, rng.random(4 * n) * scale / 4)


SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@SETTINGS
@given(inst=small_instances())
def test_the_reversed_instance_has_the_same_optimum_and_reversed_walks(inst):
    """The reversal rule (``formulations/exact.md`` section 1, step 6): S and G swapped, the same
    optimum (exhaustive enumeration of each), and a walk reversed keeps its measures."""
    rev = exact.reversed_instance(inst)
    assert rev.start == inst.goal and rev.goal == inst.start
    a, walk = best_walk(inst)
    b, _ = best_walk(rev)
    if a is None:
        assert b is None
        return
    assert b == pytest.approx(a, abs=1e-9)
    m, mr = evaluate(inst, walk), evaluate(rev, walk[::-1])
    assert mr.feasible and mr.coverage == pytest.approx(m.coverage, abs=1e-9)
    assert mr.length == pytest.approx(m.length, abs=1e-9)
    assert mr.smoothness == pytest.approx(m.smoothness, abs=1e-9)


@SETTINGS
@given(inst=small_instances())
def test_the_optimum_with_and_without_the_reversed_search_is_the_same(inst):
    """``exact`` with the harder incumbent search forced on every graph (the reversed instance's
    fixing may end the proof, its beam may give the incumbent) and without it: the same optimum,
    the exhaustive one."""
    ref, _ = best_walk(inst)
    plain = solve(inst, "exact", seed=0, time_limit=60, params={"beam": 0, "reverse": False,
                                                                 "wide_beam": 0})
    forced = solve(inst, "exact", seed=0, time_limit=60,
                   params={"beam": 0, "hard_arcs": 1, "bnb_probe_rows": 1, "wide_beam": 20})
    if ref is None:
        assert plain.status == forced.status == status.INFEASIBLE
        return
    for r in (plain, forced):
        assert r.status == status.OPTIMAL, r.message
        assert r.coverage == pytest.approx(ref, abs=1e-6), r.message


@SETTINGS
@given(inst=small_instances(), below=st.floats(1e-4, 2.0))
def test_the_reversed_search_proves_nothing_false_and_keeps_its_bound(inst, below):
    """The reversed instance's fixing and beam (``_Closure._reversed``) at a target below the
    optimum: no proof unless it found an optimal walk, a bound not below the optimum, any walk it hands back feasible and between
    the target and the optimum; at the optimum (the incumbent optimal): no better walk, the bound
    still at least the optimum."""
    from cbpp_opt.registry import Deadline

    tg = build_time_graph(inst)
    if not tg.feasible:
        return
    opt, walk = best_walk(inst)
    params = exact.Params(wide_beam=50)
    for L, path in ((opt - below, None), (opt, [list(map(int, p)) for p in walk])):
        st_ = exact._State(path, L, notes=[])
        cl = exact._Closure(inst, tg, params, Deadline(30.0), st_)
        found = []
        proof = cl._reversed(found)
        assert st_.U >= opt - 1e-7, found
        if L < opt - 1e-6:
            if proof:  # only with the optimum in hand (the beam found it, the bound met it)
                assert st_.path is not None and st_.L == pytest.approx(opt, abs=1e-6), found
            if st_.path is not None:
                m = evaluate(inst, st_.path)
                assert m.feasible and L < m.coverage <= opt + 1e-9
        else:
            assert st_.L == opt and st_.path == path


@SETTINGS
@given(inst=small_instances(), seed=st.integers(0, 1000))
def test_lagrangian_bounds_are_never_below_a_walk(inst, seed):
    case = _modelled(inst)
    if case is None:
        return
    tg, model, opt, x = case
    walk = np.flatnonzero(x > 0)
    rng = np.random.default_rng(seed)
    sets = [C.Multipliers.walk_bound(model), C.Multipliers.walk_bound(model, rng.random() * 4),
            _random_multipliers(model, rng), exact.walk_bound_multipliers(model)]
    m, _ = exact.lp_multipliers(model, 10.0)
    if m is not None:
        sets.append(m)
    for mult in sets:
        reward, const = C.lagrangian(model, mult)
        assert const + reward[walk].sum() >= opt - 1e-7  # the optimal walk's own bound
        th = C.through_bounds(tg, reward, const)
        assert th.value >= opt - 1e-7
        assert (th.arc[walk] >= opt - 1e-7).all()  # every arc of the optimal walk
    if inst.moves == 4:  # the walk-bound multipliers on the time graph: at most lattice_relaxations.walk_bound
        th = C.through_bounds(tg, *C.lagrangian(model, C.Multipliers.walk_bound(model)))
        assert th.value <= walk_bound(inst) + 1e-7


@SETTINGS
@given(inst=small_instances(), seed=st.integers(0, 1000), below=st.floats(1e-4, 2.0))
def test_fixing_keeps_every_optimal_walk_and_the_optimum(inst, seed, below):
    case = _modelled(inst)
    if case is None:
        return
    tg, model, opt, x = case
    rng = np.random.default_rng(seed)
    sets = [C.Multipliers.walk_bound(model), _random_multipliers(model, rng)]
    m, _ = exact.lp_multipliers(model, 10.0)
    if m is not None:
        sets.append(m)
    rel = [C.lagrangian(model, s) for s in sets]
    optimal_walks = [np.flatnonzero(x > 0)]
    res = C.branch_and_bound(model, [], -math.inf)  # another optimal walk (ties: maybe another)
    assert res.value == pytest.approx(opt, abs=1e-6)
    optimal_walks.append(np.flatnonzero(arcs_of(tg, res.path) > 0))
    # a target below the optimum: no arc of an optimal walk goes, and the optimum stays
    L = opt - below
    keep, u = C.fixing_keep(tg, rel, L)
    assert u >= opt - 1e-7
    for walk in optimal_walks:
        assert keep[walk].all()
    sub, idx = C.restrict(tg, keep)
    assert sub.feasible
    for walk in optimal_walks:
        assert np.isin(walk, idx).all()
    res = C.branch_and_bound(build_walk_model(inst, sub), [], -math.inf)  # the reduced optimum
    assert res.complete and res.value == pytest.approx(opt, abs=1e-6)
    # the target at the optimum: what is left holds no better walk
    keep, _ = C.fixing_keep(tg, rel, opt)
    if keep.any():
        sub, _ = C.restrict(tg, keep)
        if sub.feasible:
            res = C.branch_and_bound(build_walk_model(inst, sub), [], -math.inf)
            assert res.complete and (res.value is None or res.value <= opt + 1e-6)


@SETTINGS
@given(inst=small_instances(), seed=st.integers(0, 1000))
def test_restrict_keeps_exactly_the_start_end_paths(inst, seed):
    tg = build_time_graph(inst)
    if not tg.feasible:
        return
    rng = np.random.default_rng(seed)
    keep = rng.random(tg.n_arcs) < 0.7
    sub, idx = C.restrict(tg, keep)
    assert keep[idx].all()
    if sub.n_arcs:
        th = C.through_bounds(sub, np.zeros(sub.n_arcs), 0.0)
        assert np.isfinite(th.arc).all()  # every arc left lies on a start-end path
    # an arc kept and on a start-end path of kept arcs is never dropped
    th = C.through_bounds(tg, np.where(keep, 0.0, -np.inf), 0.0)
    assert set(np.flatnonzero(np.isfinite(th.arc) & keep)) == set(idx.tolist())


@SETTINGS
@given(inst=small_instances(), seed=st.integers(0, 1000))
def test_branch_and_bound_finds_the_optimum_with_any_multipliers(inst, seed):
    case = _modelled(inst)
    if case is None:
        return
    tg, model, opt, _ = case
    rng = np.random.default_rng(seed)
    mults = [[C.Multipliers.walk_bound(model)], [_random_multipliers(model, rng)],
             [C.Multipliers.zeros(inst.width * inst.height)]]
    m, _ = exact.lp_multipliers(model, 10.0)
    if m is not None:
        mults.append([m, C.Multipliers.walk_bound(model)])
    for ms in mults:
        res = C.branch_and_bound(model, ms, -math.inf, leaders=int(rng.integers(0, 20)))
        assert res.complete
        assert res.value == pytest.approx(opt, abs=1e-6)
        assert evaluate(inst, res.path).feasible
        assert evaluate(inst, res.path).coverage == pytest.approx(res.value, abs=1e-9)
        # a target at the optimum: nothing better, proven
        res = C.branch_and_bound(model, ms, opt)
        assert res.complete and res.value is None
        # a row limit or a beam: no proof, but a valid bound and a real walk
        res = C.branch_and_bound(model, ms, -math.inf, max_rows=3)
        assert res.bound >= opt - 1e-7
        res = C.branch_and_bound(model, ms, -math.inf, beam=2)
        assert res.bound >= opt - 1e-7 and (res.value is None or res.value <= opt + 1e-9)


def test_multipliers_carry_over_by_row_meaning():
    inst = make_case(CASES[12])
    model = build_walk_model(inst)
    rng = np.random.default_rng(1)
    lam = np.abs(rng.normal(size=model.n_rows))
    lam[model.rows["flow"]] = 0.0
    m = C.Multipliers.from_rows(model, lam)
    assert np.allclose(m.rows(model), lam)
    # on a subgraph the same multipliers give the sub-model's rows
    opt = C.branch_and_bound(model, [], -math.inf).value
    keep, _ = C.fixing_keep(model.graph, [C.lagrangian(model, C.Multipliers.walk_bound(model))],
                            opt - 1.0)
    sub = build_walk_model(inst, C.restrict(model.graph, keep)[0])
    assert sub.n_rows < model.n_rows
    assert np.allclose(C.Multipliers.from_rows(sub, m.rows(sub)).rows(sub), m.rows(sub))


def test_lp_duals_give_the_lp_bound():
    inst = next(i for i in paper_instances() if i.name == "paper-sq-11x11")
    model = build_walk_model(inst)
    m, v = exact.lp_multipliers(model, 60.0)
    u = C.through_bounds(model.graph, *C.lagrangian(model, m)).value
    assert u == pytest.approx(v, rel=1e-6)  # the Lagrangian of the LP duals is the LP value
    assert u >= 60.95238095238095


# --- bounds and time limits -------------------------------------------------------------------------------

def test_the_bound_is_never_below_a_path_some_method_finds():
    inst = next(i for i in paper_instances() if i.name == "paper-sq-fig4")
    opt = 80.53571428571428  # milp's proven optimum
    found = [opt] + [solve(inst, mth, seed=0, time_limit=5).coverage
                     for mth in ("shortest", "dijkstra", "lns")]
    # stopped by the limit in HiGHS (no LP; LP; the branch and bound given up at once)
    for params, limit in (({"beam": 0, "bnb": False, "lp": False}, 2.0),
                          ({"beam": 0, "bnb": False}, 2.0), ({"bnb_max_rows": 10}, 3.0)):
        r = solve(inst, "exact", seed=0, time_limit=limit, params=params)
        assert r.status in (status.OPTIMAL, status.TIME_LIMIT), r.message
        assert r.feasible and r.bound is not None
        assert r.bound >= max(found) - 1e-9, (params, r.message)
        assert r.coverage <= r.bound + 1e-9


@pytest.mark.parametrize("limit", [1e-3, 0.05, 0.3])
@pytest.mark.parametrize("which", ["paper-sq-fig4", "suite-sq-10x10-m8-s180-nl0.2"])
def test_a_tiny_time_limit_still_gives_a_status_and_a_path(limit, which):
    inst = next(i for i in paper_instances() + suite_instances() if i.name == which)
    r = solve(inst, "exact", seed=0, time_limit=limit)
    assert r.status in (status.OPTIMAL, status.TIME_LIMIT), r.message
    assert r.path is not None and r.feasible
    if r.bound is not None:
        assert r.bound >= r.coverage - 1e-9


@pytest.mark.parametrize("limit", [0.5, 1.5, 4.0])
def test_the_harder_incumbent_search_keeps_the_deadline(limit):
    """The harder incumbent search forced (``hard_arcs = 1``) on a scenario that reaches it: the
    solve ends within its limit (plus the 2 s of ``tests/test_deadlines.py``), with a status, a
    feasible path and a bound not below it."""
    import time

    inst = next(i for i in paper_instances() if i.name == "paper-sq-fig4")
    t0 = time.perf_counter()
    r = solve(inst, "exact", seed=0, time_limit=limit,
              params={"hard_arcs": 1, "bnb_probe_rows": 1})
    assert time.perf_counter() - t0 <= limit + 2.0, r.message
    assert r.status in (status.OPTIMAL, status.TIME_LIMIT), r.message
    assert r.path is not None and r.feasible
    assert r.bound is not None and r.bound >= r.coverage - 1e-9
    if r.status == status.OPTIMAL:
        assert r.coverage == pytest.approx(80.53571428571428, abs=1e-6)  # milp's optimum


def test_a_graph_too_large_falls_back_to_lns_and_the_bounds():
    inst = make_instance(5, 5, weights=np.random.default_rng(0).random((5, 5)).round(3).tolist(),
                         eps_length=1e6, eps_smoothness=math.pi / 2)
    r = solve(inst, "exact", seed=0, time_limit=2)
    assert r.status in (status.OPTIMAL, status.TIME_LIMIT) and r.path is not None
    assert "too large" in r.message
    assert r.bound >= r.coverage - 1e-9


def test_params_are_checked():
    with pytest.raises(ValueError):
        exact.Params(incumbent_share=1.5)
    with pytest.raises(ValueError):
        exact.Params(bnb_max_rows=0)
    with pytest.raises(ValueError):
        exact.Params(hard_arcs=0)
    with pytest.raises(ValueError):
        exact.Params(wide_beam=-1)
    with pytest.raises(ValueError):
        exact.Params(bnb_probe_rows=0)


def test_where_the_limit_stops_it_its_bound_is_as_tight_as_the_bound_method():
    """On the bundled 40x30 map the time graph's walk bound is no better than the distinct-cell
    bound (163.6), while lattice_relaxations.upper_bound (the ``bound`` method's) gives about 151: a run that
    the limit stops reports a bound within 1% of the latter (its Lagrangian search depends on the
    incumbent it is given), and never below its walk."""
    from cbpp_opt.engines.lattice_relaxations import cell_bound, upper_bound
    from cbpp_opt.instance import load_instance

    inst = load_instance(Path(__file__).parents[1] / "data" / "maps" / "lost-person.json")
    ref = upper_bound(inst).value
    assert ref < cell_bound(inst) - 10
    # 25 s: under a load of 5 on 2 cores the bound phase of a 10 s run ended before its first
    # Lagrangian round (CI, Dec 18)
    r = solve(inst, "exact", seed=0, time_limit=25, params={"bounds_share": 1.0})
    assert r.status in (status.OPTIMAL, status.TIME_LIMIT) and r.feasible, r.message
    assert r.coverage - 1e-9 <= r.bound <= 1.01 * ref, r.message


def _tiny_pair(scale):
    w = np.random.default_rng(3).random((6, 6))
    base = {"name": "t", "start": [0, 0], "goal": [5, 5], "fov": 3, "eps_length": 14.0,
            "eps_smoothness": math.pi / 2, "moves": 4}
    return (instance_from_dict({**base, "weights": w.tolist()}),
            instance_from_dict({**base, "weights": (w * scale).tolist()}))


def test_unit_scaled_is_exact_in_floating_point():
    """The weights times a power of two: every coverage exactly 2**k times the instance's."""
    _, tiny = _tiny_pair(1e-8)
    scaled, k = tiny.unit_scaled()
    assert 0.5 < scaled.weights.max() <= 1.0 and k == 27 - 1
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = np.vstack([[0, 0], rng.uniform(0, 5, size=(4, 2)), [5, 5]])
        assert evaluate(scaled, pts).coverage == math.ldexp(evaluate(tiny, pts).coverage, k)
    assert tiny.with_(weights=[[1.0] * 6] * 6).unit_scaled()[1] == 0  # order 1: itself


@pytest.mark.parametrize("method", ["exact", "milp", "milp-casadi"])
@pytest.mark.parametrize("scale", [1e-8, 1e-14])
def test_tiny_weights_get_the_same_proof(method, scale):
    """Weights of 1e-8 and 1e-14 (valid, in [0, 1]): the proven optimum is the one of the weights
    times 1e8, checked against the exhaustive search; the bound, scaled back, bounds it. (With the
    solvers' absolute tolerances of about 1e-6 the tiny copy was 'proven' at 10.30-13.96 where
    the optimum is 16.09.)"""
    plain, tiny = _tiny_pair(scale)
    ref = best_walk(plain)[0]
    r = solve(tiny, method, time_limit=60)
    assert r.status == status.OPTIMAL, r.message
    assert evaluate(plain, r.path).coverage == pytest.approx(ref, rel=1e-9)
    assert r.coverage <= r.bound * (1 + 1e-9) and r.bound == pytest.approx(ref * scale, rel=1e-6)
    assert "times 2^" in r.message
