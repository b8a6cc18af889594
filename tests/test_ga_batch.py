"""The GAs' whole-generation operators (issue 22) keep the one-at-a-time rules.

Each batched piece is checked against a plain reference written here: the batch "inside" check of
ABE against a step-by-step walk (area, and the zone steps of the contract, section 8), the retry
rule (the first passing of ``max_tries`` draws per task), NBE's batch clean and sharpest junction
against the one-chromosome functions, Adaptive Pursuit's batch draw against one draw at a time,
and every operator applied to a whole population (with and without zones) gives one application
per parent, each made of admissible chromosomes.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cbpp_opt.engines import ga
from cbpp_opt.methods import abe, nbe
from cbpp_opt.zones import instance_steps
from exact_cases import ZONE_CASES, make_zone_case, zone_case_id
from helpers import make_instance
from test_zones_ga import lattice_problem


def _walk_inside(inst, chrom) -> bool:
    """Step by step: every step from a free cell to a free cell of the area, by the zone steps."""
    ok = instance_steps(inst)
    x, y = inst.start
    for a in chrom:
        if not ok[2 * int(a), y, x]:  # headings 0, 2, 4, 6 are R, U, L, D
            return False
        dx, dy = abe.STEPS[a]
        x, y = x + int(dx), y + int(dy)
    return True


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), zones=st.booleans())
def test_inside_all_is_the_step_by_step_walk(seed, zones):
    rng = np.random.default_rng(seed)
    w, h = int(rng.integers(2, 8)), int(rng.integers(2, 8))
    d = {"name": "t", "weights": [[1.0] * w] * h, "start": [0, 0], "goal": [w - 1, h - 1],
         "fov": 1, "eps_length": 100.0, "moves": 4, "eps_smoothness": math.pi}
    if zones:
        free = [(x, y) for y in range(h) for x in range(w) if (x, y) not in ((0, 0), (w - 1, h - 1))]
        pick = rng.permutation(len(free))[: len(free) // 4]
        d["no_fly"] = [list(free[i]) for i in pick]
    from cbpp_opt.instance import instance_from_dict

    inst = instance_from_dict(d)
    ctx = abe.Context.of(inst, abe.Params())
    chroms = [rng.integers(0, 4, size=int(rng.integers(0, 12))).astype(np.int8) for _ in range(40)]
    codes, lens = abe.pack(chroms)
    assert lens.tolist() == [len(c) for c in chroms]
    assert abe.inside_all(ctx, codes).tolist() == [_walk_inside(inst, c) for c in chroms]
    assert [abe.inside(ctx, c) for c in chroms] == [_walk_inside(inst, c) for c in chroms]


def test_retry_takes_the_first_passing_draw_of_each_task():
    """Task k's draws fail until its try number ``first_ok[k]`` (1-based); beyond ``max_tries``
    it gets None. Each candidate says by its length which try made it."""
    inst = make_instance(5, 5, eps_length=20)
    ctx = abe.Context.of(inst, abe.Params(max_tries=5))
    first_ok = np.array([1, 2, 3, 5, 6, 9, 1])
    tries = np.zeros(len(first_ok), dtype=np.int64)

    def make(todo):
        made = np.zeros(len(todo), dtype=bool)
        lens = np.zeros(len(todo), dtype=np.int64)
        for n, k in enumerate(todo.tolist()):
            tries[k] += 1
            lens[n] = tries[k]
            made[n] = tries[k] == first_ok[k]
        return np.full((len(todo), 10), abe.PAD, dtype=np.int8), lens, made
    out = abe._retry(ctx, len(first_ok), 10, make)
    assert [None if c is None else len(c) for c in out] == [1, 2, 3, 5, None, None, 1]
    assert np.all(tries <= 5)


def test_batch_clean_and_sharpest_are_the_one_chromosome_ones():
    rng = np.random.default_rng(4)
    chroms = [rng.integers(0, 3, size=(int(rng.integers(2, 7)), 2)) for _ in range(60)]
    nodes, lens = nbe.pack(chroms)
    got = nbe.clean_all(nodes, lens)
    assert all(np.array_equal(g, nbe.clean(c)) for g, c in zip(got, chroms))
    long = [c for c in got if len(c) >= 3]
    nodes, lens = nbe.pack(long)
    want = [1 + int(np.argmax(nbe.turn_angles(c))) for c in long]
    assert nbe._sharpest(nodes, lens).tolist() == want


def test_adaptive_pursuit_batch_draw_is_one_draw_at_a_time():
    ap = ga.AdaptivePursuit(list("abcdefg"), 0.05, 0.9, 0.9)
    ap.update({2: 5.0, 4: 1.0})
    r = np.random.default_rng(7)
    seq = [ap.select(r) for _ in range(200)]
    assert ap.select(np.random.default_rng(7), 200).tolist() == seq
    assert seq.count(2) > 100  # the winner of eq. 14 is pursued (eq. 15): s_2 = 0.64 after one step


def _populations():
    inst = make_instance(9, 9, pattern="squarel", eps_length=26, eps_smoothness=math.pi / 2)
    yield "free", inst
    for case in (ZONE_CASES[0], ZONE_CASES[2]):
        yield zone_case_id(case), make_zone_case(case)


CASES = list(_populations())


@pytest.mark.parametrize("inst", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_every_operator_on_a_whole_population(inst):
    rng = np.random.default_rng(11)
    lat = lattice_problem(inst)
    params = abe.Params(pop=16)
    ctx = abe.Context.of(lat, params)
    pop = abe.initial_population(ctx, lat, params, rng)
    for name, op in abe.OPERATORS.items():
        cols = [pop, pop[::-1]][: op.arity]
        apps = op.apply(ctx, cols, rng)
        assert len(apps) == len(pop), name
        for app in apps:
            assert app and all(app)
            assert all(abe.is_organised(ctx, c) for grp in app for c in grp), name
    params = nbe.Params(pop=16)
    ctx = nbe.Context.of(inst, params)
    pop = nbe.initial_population(ctx, inst, params, rng)
    for name, op in nbe.OPERATORS.items():
        cols = [pop, pop[::-1]][: op.arity]
        apps = op.apply(ctx, cols, rng)
        assert len(apps) == len(pop), name
        assert all(nbe.is_valid(ctx, c) for app in apps for grp in app for c in grp), name


def test_group_best_is_the_first_fittest_of_each_group():
    f = np.array([1.0, 3.0, 3.0, 2.0, 5.0, 5.0, -1.0])
    assert ga._group_best(f, np.array([3, 1, 2, 1])).tolist() == [1, 3, 4, 6]


def _intersections(ctx, a, b) -> set:
    """Every (i, j) at which walk ``a``'s i-th cell is walk ``b``'s j-th, both at S or both at G
    left out: the crossover points of the paper's one-pair rule."""
    pa, pb = abe.positions(ctx, a).tolist(), abe.positions(ctx, b).tolist()
    return {(i, j) for i, p in enumerate(pa) for j, q in enumerate(pb)
            if p == q and (i, j) not in ((0, 0), (len(a), len(b)))}


def test_batch_crossover_picks_among_the_pairs_own_intersections():
    """A pair batched with longer ones (padded rows) crosses at one of its own common cells,
    each of them reached: the padding of two short walks is no common cell (it once was, so that
    short pairs were mostly returned unchanged)."""
    inst = make_instance(9, 9, pattern="squarel", eps_length=60, eps_smoothness=math.pi)
    ctx = abe.Context.of(inst, abe.Params())
    a, b = abe.from_letters("RURURURURRRRUUUU"), abe.from_letters("URURURURUUUURRRR")
    long_a = abe.from_letters("RRRRRRRRUUUUUUUUUURRLLDD")  # 24 actions: the batch is padded
    long_b = abe.from_letters("UUUUUUUURRRRRRRRUDUDRRLL")
    want = _intersections(ctx, a, b)
    assert len(want) >= 2
    seen = set()
    for seed in range(300):
        apps = abe.OPERATORS["crossover"].apply(ctx, [[long_a, a], [long_b, b]],
                                                np.random.default_rng(seed))
        (c1,), (c2,) = apps[1]
        found = {(i, j) for i, j in want if np.array_equal(c1, np.concatenate([a[:i], b[j:]]))
                 and np.array_equal(c2, np.concatenate([b[:j], a[i:]]))}
        assert found, (abe.to_letters(c1), abe.to_letters(c2))
        seen |= found
    assert seen == want
