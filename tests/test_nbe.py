import math

import numpy as np
from hypothesis import given, settings, strategies as st

from cbpp_opt.methods import nbe
from cbpp_opt.registry import solve
from helpers import apply_operator_repeatedly, grid_problems, make_instance

problems = grid_problems(9)


@settings(max_examples=40, deadline=None)
@given(problem=problems, name=st.sampled_from(sorted(nbe.OPERATORS)), seed=st.integers(0, 10**6))
def test_every_operator_keeps_chromosomes_valid(problem, name, seed):
    w, h, s, g = problem
    inst = make_instance(w, h, pattern="back_and_forth", start=s, goal=g, eps_length=2.0 * (w + h),
                         eps_smoothness=math.pi / 2)
    params = nbe.Params(pop=6, radius=2)
    ctx = nbe.Context.of(inst, params)
    rng = np.random.default_rng(seed)
    pop = nbe.initial_population(ctx, inst, params, rng)
    assert all(nbe.is_valid(ctx, c) for c in pop)
    op = nbe.OPERATORS[name]
    for child in apply_operator_repeatedly(op, ctx, pop, rng, rounds=6):
        assert nbe.is_valid(ctx, child), (name, child.tolist())


def test_operators_do_what_their_docstring_says():
    inst = make_instance(7, 7, eps_length=30)
    ctx = nbe.Context.of(inst, nbe.Params())
    rng = np.random.default_rng(1)
    a = np.array([[0, 0], [4, 0], [4, 4], [6, 6]])
    op = {name: o.fn for name, o in nbe.OPERATORS.items()}  # one application each
    (c,), = op["repair_line"](ctx, [a], rng)  # sharpest junction: (4, 0) -> midpoint of (0,0),(4,4)
    assert c.tolist() == [[0, 0], [2, 2], [4, 4], [6, 6]]
    (c,), = op["smooth"](ctx, [a], rng)
    assert c.tolist() == [[0, 0], [2, 0], [4, 2], [4, 4], [6, 6]]
    (c,), = op["deletion"](ctx, [a], rng)
    assert len(c) == 3 and c[0].tolist() == [0, 0] and c[-1].tolist() == [6, 6]
    (c,), = op["swap"](ctx, [a], rng)
    assert c.tolist() == [[0, 0], [4, 4], [4, 0], [6, 6]]
    grp, = op["improvement"](ctx, [a], rng)
    assert grp[-1] is a and all(len(x) in (4, 5) for x in grp[:-1])


def test_nbe_feasible_and_deterministic():
    inst = make_instance(6, 6, pattern="squarel", eps_length=10, eps_smoothness=math.pi / 2)
    p = {"pop": 8, "g_max": 4}
    r1, r2 = solve(inst, "nbe", seed=5, params=p), solve(inst, "nbe", seed=5, params=p)
    assert r1.path == r2.path and r1.coverage == r2.coverage
    assert r1.status == "feasible" and r1.feasible and len(r1.history) == 5
    assert r1.rise is not None and 0 < r1.rise <= 1 + 1e-12


def test_nbe_without_a_feasible_path_is_not_found_not_error():
    """eps_s = 0 with S and G not aligned: only the straight segment S-G is feasible, and a small
    NBE run may miss it. Whenever it does, the status is not_found with its best (infeasible) path
    and a message saying so; never error, which is a crash."""
    from cbpp_opt import status
    from cbpp_opt.engines.ga import NO_FEASIBLE

    inst = make_instance(5, 5, start=(0, 0), goal=(2, 3), eps_length=8, eps_smoothness=0.0)
    results = [solve(inst, "nbe", seed=s, params={"pop": 4, "g_max": 2}) for s in range(10)]
    missed = [r for r in results if not r.feasible]
    assert missed, "the case should be hard enough for a 4 x 2 NBE run to miss the segment"
    for r in results:
        if r.feasible:
            assert r.status == status.FEASIBLE and r.path == [[0, 0], [2, 3]]
        else:
            assert r.status == status.NOT_FOUND and r.path is not None
            assert r.message.startswith(NO_FEASIBLE) and "infeasible" in r.message


def test_nbe_that_never_sees_a_feasible_path_returns_not_found(monkeypatch):
    """The same rule, independent of the seed: every candidate scored infeasible."""
    from cbpp_opt import status

    score = nbe.NBEProblem.score

    def nothing_feasible(self, chroms):
        f, cov, feas = score(self, chroms)
        return f, cov, np.zeros_like(np.asarray(feas, dtype=bool))

    monkeypatch.setattr(nbe.NBEProblem, "score", nothing_feasible)
    inst = make_instance(6, 6, pattern="squarel", eps_length=10, eps_smoothness=math.pi / 2)
    r = solve(inst, "nbe", seed=0, params={"pop": 6, "g_max": 3})
    assert r.status == status.NOT_FOUND and r.path is not None and r.rise is not None
