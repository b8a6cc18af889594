import math

import numpy as np
from hypothesis import given, settings, strategies as st

from cbpp_opt import status
from cbpp_opt.engines.ga import NO_FEASIBLE
from cbpp_opt.methods import abe
from cbpp_opt.registry import solve
from helpers import apply_operator_repeatedly, grid_problems, make_instance


def _ctx(w, h, s, g, eps_l=40.0):
    inst = make_instance(w, h, pattern="squarel", start=s, goal=g, eps_length=eps_l,
                         eps_smoothness=math.pi / 2)
    params = abe.Params(pop=8, g_max=2)
    return inst, params, abe.Context.of(inst, params)


problems = grid_problems(8)


@settings(max_examples=40, deadline=None)
@given(problem=problems, name=st.sampled_from(sorted(abe.OPERATORS)), seed=st.integers(0, 10**6))
def test_every_operator_keeps_organised_paths_inside(problem, name, seed):
    w, h, s, g = problem
    inst, params, ctx = _ctx(w, h, s, g, eps_l=abs(g[0] - s[0]) + abs(g[1] - s[1]) + 8)
    rng = np.random.default_rng(seed)
    pop = abe.initial_population(ctx, inst, params, rng)
    assert all(abe.is_organised(ctx, c) for c in pop)
    op = abe.OPERATORS[name]
    for child in apply_operator_repeatedly(op, ctx, pop, rng, rounds=5):
        assert abe.is_organised(ctx, child), (name, abe.to_letters(child))
        p = abe.positions(ctx, child)
        assert tuple(p[0]) == tuple(s) and tuple(p[-1]) == tuple(g)


def test_crossover_exchanges_after_an_intersection():
    inst, params, ctx = _ctx(5, 5, (0, 0), (2, 2))
    a, b = abe.from_letters("RRUU"), abe.from_letters("UURR")
    rng = np.random.default_rng(0)
    crossover = abe.OPERATORS["crossover"].fn  # one application
    # the only interior common cells are none: RRUU visits (1,0),(2,0),(2,1); UURR (0,1),(0,2),(1,2)
    assert [[abe.to_letters(c) for c in g] for g in crossover(ctx, [a, b], rng)] == [["RRUU"], ["UURR"]]
    a, b = abe.from_letters("RURU"), abe.from_letters("URUR")  # both pass (1,1)
    kids = {abe.to_letters(g[0]) for g in crossover(ctx, [a, b], rng)}
    assert kids == {"RUUR", "URRU"}


def test_abe_returns_feasible_deterministic_paths():
    inst = make_instance(7, 7, pattern="back_and_forth", eps_length=16, eps_smoothness=math.pi / 2)
    p = {"pop": 20, "g_max": 15}
    r1, r2 = solve(inst, "abe", seed=3, params=p), solve(inst, "abe", seed=3, params=p)
    assert r1.path == r2.path and r1.status == "feasible" and r1.feasible
    assert r1.coverage >= solve(inst, "shortest").coverage - 1e-9
    assert 0 < r1.rise <= 1 + 1e-12
    assert len(r1.history) == 16 and r1.history[-1]["gen"] == 15
    assert set(r1.history[0]["probabilities"]) == set(abe.OPERATORS)


def test_abe_says_so_when_nothing_is_feasible():
    # eps_s = 0 on a 4-lattice forbids every turn; S and G are not aligned
    inst = make_instance(5, 5, start=(0, 0), goal=(2, 2), eps_length=8, eps_smoothness=0.0)
    r = solve(inst, "abe", seed=0, params={"pop": 6, "g_max": 3})
    assert r.status == status.NOT_FOUND and r.message.startswith(NO_FEASIBLE)
    assert "infeasible" in r.message  # the message says that the path given is infeasible
    assert r.path is not None and not r.feasible


def test_abe_stopped_without_a_feasible_path_is_time_limit():
    inst = make_instance(9, 9, start=(0, 0), goal=(4, 4), eps_length=8, eps_smoothness=0.0)
    r = solve(inst, "abe", seed=0, time_limit=0.05, params={"g_max": 100000})
    assert r.status == status.TIME_LIMIT and not r.feasible and r.path is not None
    assert r.message.startswith(NO_FEASIBLE) and "time limit" in r.message


def test_abe_time_limit_is_honoured():
    inst = make_instance(9, 9, pattern="squarel", eps_length=24, eps_smoothness=math.pi / 2)
    r = solve(inst, "abe", seed=0, time_limit=0.05, params={"g_max": 100000})
    assert r.status == "time_limit" and r.runtime_s < 2.0 and r.feasible


def test_best_feasible_is_returned_even_when_an_infeasible_path_scores_higher():
    # a detour pair costs 2 steps, the budget allows 1.9999 extra: a detour breaks eps_l by 1e-4,
    # its penalty (C_l * 1e-4 = 0.1) is smaller than the coverage it gains
    inst = make_instance(7, 7, start=(0, 0), goal=(3, 3), eps_length=6 + 1.9999, eps_smoothness=math.pi / 2)
    r = solve(inst, "abe", seed=1, params={"pop": 10, "g_max": 8})
    assert r.status == "feasible" and r.feasible and r.length == 6.0
    assert r.history[-1]["best_fitness"] > r.coverage  # the population's best was infeasible


def _reference_random_organised(ctx, n_pairs, rng):
    """The paper's draw as first written: ``rng.choice`` per action (the same walks expected)."""
    counts = np.bincount(np.array(abe.net_moves(ctx), dtype=np.int64), minlength=4)
    for _ in range(n_pairs):
        a = abe.R if rng.random() < 0.5 else abe.U
        counts[a] += 1
        counts[a + 2] += 1
    out, last = [], -1
    for _ in range(int(counts.sum())):
        allowed = counts.copy()
        if last >= 0 and allowed.sum() > allowed[(last + 2) % 4]:
            allowed[(last + 2) % 4] = 0
        a = int(rng.choice(4, p=allowed / allowed.sum()))
        counts[a] -= 1
        out.append(a)
        last = a
    return np.array(out, dtype=np.int8)


def test_random_organised_draws_the_walks_of_rng_choice():
    for (w, h, s, g) in [(7, 7, (0, 0), (6, 6)), (11, 11, (3, 2), (1, 9)), (5, 9, (4, 0), (0, 8))]:
        ctx = _ctx(w, h, s, g)[2]
        for seed in range(20):
            r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
            for k in (0, 3, 11):
                assert np.array_equal(abe.random_organised(ctx, k, r1),
                                      _reference_random_organised(ctx, k, r2))


def test_initial_population_is_capped_by_the_cells_and_stops_at_the_deadline():
    from cbpp_opt.registry import Deadline

    inst = make_instance(5, 5, eps_length=1e6)
    ctx = abe.Context.of(inst, abe.Params())
    pop = abe.initial_population(ctx, inst, abe.Params(), np.random.default_rng(0))
    assert len(pop) == 50 and max(len(c) for c in pop) <= 8 + 2 * 25
    assert all(abe.is_organised(ctx, c) for c in pop)
    pop = abe.initial_population(ctx, inst, abe.Params(), np.random.default_rng(0), Deadline(0))
    assert len(pop) == 1
