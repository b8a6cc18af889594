"""The any-angle upper bound (cbpp_opt.engines.anyangle_relaxations, formulations/anyangle_bound.md):
its lemmas one by one, then the bound against the exhaustive cell-centre reference, random feasible
polylines and the any-angle methods' paths."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, reject, settings, strategies as st

from anyangle_exhaustive import EnumerationTooLarge, best_centre_path
from cbpp_opt.engines import anyangle_relaxations as ab
from cbpp_opt.evaluate import cell_areas, evaluate, evaluate_batch, swept_region
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.registry import solve
from helpers import make_instance

FAST = dict(sub=4, steps=2, iterations=8)  # a few relaxations: every one is a valid bound


def random_instance(rng, w, h, fov, moves, eps_s, n_l):
    s = (int(rng.integers(w)), int(rng.integers(h)))
    g = (int(rng.integers(w)), int(rng.integers(h)))
    return instance_from_dict({"weights": rng.random((h, w)).round(3).tolist(), "start": list(s),
                               "goal": list(g), "fov": fov, "moves": moves, "eps_smoothness": eps_s,
                               "eps_length": max(eps_length_for(s, g, moves, n_l), 1.0)})


def reference_or_reject(inst):
    """The exhaustive cell-centre optimum of a hypothesis example, or the example rejected when
    its enumeration is too large for a test (a budget of N_l 0.6 on 5x5 can be)."""
    try:
        return best_centre_path(inst, max_paths=60_000)[0]
    except EnumerationTooLarge:
        reject()


def random_polylines(inst, rng, n=300, max_inner=5):
    """Random polylines S -> G with real interior vertices in the area, shrunk towards the segment
    S-G until they fit eps_l; those the evaluator finds feasible."""
    s, g = np.asarray(inst.start, float), np.asarray(inst.goal, float)
    out = []
    for _ in range(n):
        k = int(rng.integers(0, max_inner + 1))
        mid = rng.random((k, 2)) * [inst.width - 1, inst.height - 1]
        t = np.sort(rng.random(k))
        base = s + t[:, None] * (g - s)
        for shrink in (1.0, 0.6, 0.35, 0.2, 0.1):
            pts = np.vstack([s, base + shrink * (mid - base), g])
            if np.sum(np.hypot(*np.diff(pts, axis=0).T)) <= inst.eps_length:
                out.append(pts)
                break
    bm = evaluate_batch(inst, out)
    return [(p, c) for p, c, f in zip(out, bm.coverage, bm.feasible) if f]


# --- lemmas ---------------------------------------------------------------------------------------

def test_l1_length_of_a_curve_is_at_most_l_psi():
    """formulations 2.3: a polyline of length l whose ends are m l apart (Chebyshev) has L1 length
    at most l psi(m); the bound is attained (two segments)."""
    rng = np.random.default_rng(0)
    for _ in range(3000):
        v = rng.normal(size=(int(rng.integers(1, 6)), 2)) * rng.random((1, 1)) ** 2
        ell = float(np.hypot(*v.T).sum())
        if ell < 1e-9:
            continue
        m = float(np.abs(v.sum(axis=0)).max()) / ell
        l1 = float(np.abs(v).sum())
        assert l1 <= ell * ab.psi(m) + 1e-9
    for m in (0.75, 0.9, 0.99):  # (m, +s) then (m, -s) halves: L1 = m + s
        s = math.sqrt(1 - m * m)
        v = np.array([[m, s], [m, -s]]) / 2
        assert np.abs(v).sum() == pytest.approx(ab.psi(m))
    # the tangent of the concave l1_cap lies above it
    for g in (0.5, 1.0):
        for t in (1.001 * g, 1.01 * g, 1.2 * g, 1.5 * g):
            c, sl = ab.l1_tangent(g, t)
            for ell in np.linspace(g, 3 * g, 50):
                assert ab.l1_cap(g, ell) <= c + sl * ell + 1e-9


def _piece(rng, q, g):
    """A random polyline from q that stays in Sq(q, g) and ends on its boundary: the piece of a path
    between two checkpoints."""
    pts = [q]
    for _ in range(int(rng.integers(0, 4))):
        pts.append(q + rng.uniform(-g, g, 2) * rng.random())
    end = rng.uniform(-g, g, 2)
    end[int(rng.integers(2))] = g * rng.choice([-1, 1])
    pts.append(q + end)
    return np.array(pts)


@pytest.mark.parametrize("fov,sub,steps", [(3, 4, 2), (1, 4, 2), (3, 2, 2), (5, 4, 4)])
def test_step_regions_and_caps_hold_every_piece(fov, sub, steps):
    """formulations 2.2-2.5: for a piece from q to its next checkpoint q', the rounded move is a
    move of the program with dmin <= chord <= length, and what the piece sweeps beyond the square at
    q lies, cell by cell, in the region of its level, with area at most the level's mass cap."""
    stc = ab.stencils(fov, sub, steps, (1 / 32, 1 / 8, 1 / 4))
    h, g, J = stc.h, stc.g, len(stc.betas)
    moves = {tuple(o): i for i, o in enumerate(stc.moves)}
    rng = np.random.default_rng(1)
    half = fov / 2
    for _ in range(400):
        q = rng.uniform(3, 6, 2)
        piece = _piece(rng, q, g)
        ell = float(np.hypot(*np.diff(piece, axis=0).T).sum())
        a, a2 = (np.floor(p / h + 0.5) for p in (piece[0], piece[-1]))  # rounded, in units of h
        i = moves[tuple((a2 - a).astype(int))]
        assert stc.dmin[i] - 1e-12 <= np.hypot(*(piece[-1] - piece[0])) <= ell + 1e-12
        lv = int(np.searchsorted(stc.ell[i], ell, side="right")) - 1
        assert 0 <= lv <= J
        n = np.floor(a * h + 1e-12)
        p = np.rint((a * h - n) / h).astype(int)
        N = shapely.difference(swept_region(piece, fov), shapely.box(*(q - half), *(q + half)))
        local = shapely.affinity.translate(N, -(n[0] + stc.lo), -(n[1] + stc.lo))
        got = cell_areas([local], stc.k, stc.k)[0].reshape(-1)
        assert got.sum() == pytest.approx(N.area, abs=1e-7)  # the window holds N
        region = stc.frame[p[1], p[0]] if lv == J else stc.areas[p[1], p[0]][:, i * J + lv]
        assert np.all(got <= region + 1e-7)
        cap = (math.sqrt(2) * ell if lv == J else stc.capc[i, lv] + stc.caps[i, lv] * ell) * fov
        assert N.area <= cap + 1e-7


def test_mass_bound_area_lemma():
    """formulations 1: area(P (+) Q) <= f^2 + f * sum(|dx| + |dy|)."""
    rng = np.random.default_rng(2)
    for _ in range(300):
        pts = rng.uniform(0, 8, (int(rng.integers(1, 7)), 2))
        for fov in (1, 3):
            l1 = float(np.abs(np.diff(pts, axis=0)).sum()) if len(pts) > 1 else 0.0
            assert swept_region(pts, fov).area <= fov * fov + fov * l1 + 1e-9


# --- the bound against paths ------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(w=st.integers(3, 5), h=st.integers(3, 5), fov=st.sampled_from([1, 3]), moves=st.sampled_from([4, 8]),
       eps_s=st.sampled_from([0.0, math.pi / 4, math.pi / 2, math.pi]), n_l=st.sampled_from([0.0, 0.3, 0.6]),
       seed=st.integers(0, 10**6))
def test_bound_is_at_least_the_exhaustive_reference_and_random_polylines(w, h, fov, moves, eps_s, n_l, seed):
    rng = np.random.default_rng(seed)
    inst = random_instance(rng, w, h, fov, moves, eps_s, n_l)
    ref = reference_or_reject(inst)
    b = ab.upper_bound(inst, **FAST)
    assert b.value == min(b.mass, b.checkpoint, b.straight, b.slice)
    best = max([c for _, c in random_polylines(inst, rng, n=150)] + [ref if ref is not None else 0.0])
    for v in (b.value, b.mass, b.checkpoint, b.slice):
        assert v >= best - 1e-9


@settings(max_examples=25, deadline=None)
@given(w=st.integers(3, 5), h=st.integers(3, 5), fov=st.sampled_from([1, 3]),
       eps_s=st.sampled_from([math.pi / 4, math.pi / 2, math.pi]), n_l=st.sampled_from([0.2, 0.6]),
       seed=st.integers(0, 10**6))
def test_every_multiplier_gives_a_valid_bound(w, h, fov, eps_s, n_l, seed):
    """U(mu, lam) >= the reference for any 0 <= mu <= W and lam >= 0 (formulations 2.6), and the
    walk's cutting plane lies below U everywhere (a subgradient)."""
    rng = np.random.default_rng(seed)
    inst = random_instance(rng, w, h, fov, 8, eps_s, n_l)
    ref = reference_or_reject(inst)
    prog = ab.CheckpointProgram(inst, 4, 2)
    W = prog.W
    pts = [(W * rng.random(W.shape), float(rng.random() * 4)) for _ in range(4)] + [(0 * W, 0.0), (W, 0.0)]
    vals = []
    for mu, lam in pts:
        u, walk = prog.solve(mu, lam)
        assert ref is None or u >= ref - 1e-9
        A, used = prog.claims(walk)
        ident = mu.sum() + lam * inst.eps_length + ((W - mu) * A).sum() - lam * used
        assert ident == pytest.approx(u, abs=1e-7)
        vals.append((u, A, used, mu, lam))
    for u, A, used, mu, lam in vals:
        for u2, _, _, mu2, lam2 in vals:
            cut = u + ((1 - A) * (mu2 - mu)).sum() + (inst.eps_length - used) * (lam2 - lam)
            assert cut <= u2 + 1e-7


def lanes(inst, rng, n=60):
    """Feasible lawnmower and comb paths (the shapes that cover most, and that cross a band's edges
    many times): random lane directions, spacings and offsets, cut where the budget runs out."""
    s, g = np.asarray(inst.start, float), np.asarray(inst.goal, float)
    hi = np.array([inst.width - 1.0, inst.height - 1.0])
    out = []
    for _ in range(n):
        axis = int(rng.integers(2))
        gap = float(rng.uniform(0.2, 3.0))
        lo_, hi_ = sorted(rng.uniform(0, hi[1 - axis], 2))
        pts, t, flip = [s], lo_, False
        while t <= hi_ + 1e-9:
            a, b = (0.0, hi[axis]) if not flip else (hi[axis], 0.0)
            for u in (a, b):
                p = np.empty(2)
                p[axis], p[1 - axis] = u * rng.uniform(0.6, 1.0) if u else u + rng.uniform(0, 0.4) * hi[axis], t
                pts.append(np.clip(p, 0, hi))
            t, flip = t + gap, not flip
        pts.append(g)
        P = np.array(pts)
        while len(P) > 2 and np.sum(np.hypot(*np.diff(P, axis=0).T)) > inst.eps_length:
            P = np.vstack([P[:-2], g])  # drop the last lane point until the budget holds
        out.append(P)
    bm = evaluate_batch(inst, out)
    return [(p, c) for p, c, f in zip(out, bm.coverage, bm.feasible) if f]


@settings(max_examples=40, deadline=None)
@given(w=st.integers(2, 7), h=st.integers(2, 7), fov=st.sampled_from([1, 3, 5]),
       sub=st.sampled_from([1, 2, 4]), n_l=st.sampled_from([0.0, 0.3, 1.0, 2.5]),
       seed=st.integers(0, 10**6))
def test_slice_bound_is_at_least_every_path_it_is_tested_on(w, h, fov, sub, n_l, seed):
    """formulations 3: the slice bound, at every pixel size, is at least the coverage of random
    polylines, of lawnmower and comb paths, and of the exhaustive cell-centre optimum."""
    rng = np.random.default_rng(seed)
    inst = random_instance(rng, w, h, fov, 8, math.pi, n_l)
    bound = ab.slice_bound(inst, sub=sub)
    assert math.isfinite(bound)
    paths = random_polylines(inst, rng, n=60, max_inner=8) + lanes(inst, rng)
    best = max(c for _, c in paths)
    if w * h <= 16 and n_l <= 0.3:  # the exhaustive reference, where its enumeration is small
        ref, _, _ = best_centre_path(inst, max_paths=30_000)
        best = max(best, ref if ref is not None else 0.0)
    assert bound >= best - 1e-7


def test_slice_bound_cuts_below_the_mass_bound_on_the_paper_fig4_scenarios():
    """On the paper's Fig. 4 scenarios (11x15, S and G inside) the slice bound is the tightest, and
    still above the best paths the planner finds (benchmarks/anyangle.py)."""
    from cbpp_opt.datasets import paper_instances

    best_known = {"paper-bf-fig4": 91.82, "paper-sq-fig4": 89.11}
    for inst in paper_instances():
        if inst.name in best_known:
            sl = ab.slice_bound(inst)
            assert best_known[inst.name] <= sl < ab.mass_bound(inst) - 1.0


@settings(max_examples=30, deadline=None)
@given(w=st.integers(3, 7), h=st.integers(3, 7), fov=st.sampled_from([1, 3, 5]),
       grid=st.sampled_from([(4, 2), (2, 2), (8, 4), (4, 1)]), n_l=st.sampled_from([0.2, 0.6, 1.5]),
       pixels=st.sampled_from([1, 2, 4]), seed=st.integers(0, 10**6))
def test_path_relaxation_is_at_least_the_paths_coverage(w, h, fov, grid, n_l, pixels, seed):
    """Every path's own relaxation (its rounded walk, each piece's region and mass cap, each cell
    or pixel counted once) is at least its coverage: the step model of 2.1-2.5 checked whole, path
    by path, and the moves of Lemma 1 found for every piece."""
    rng = np.random.default_rng(seed)
    inst = random_instance(rng, w, h, fov, 4, math.pi, n_l)
    prog = ab.CheckpointProgram(inst, *grid)
    for pts, cov in random_polylines(inst, rng, n=25, max_inner=8):
        pieces = prog.pieces(pts)
        assert pieces[0][:2] == (inst.start[1] * grid[0], inst.start[0] * grid[0])
        assert sum(p[4] for p in pieces) == pytest.approx(evaluate(inst, pts).length, abs=1e-9)
        assert prog.path_relaxation(pts, pixels) >= cov - 1e-7


def test_finer_pixels_never_raise_the_path_relaxation():
    """Counting each pixel once is a restriction of counting each cell once (a cell's pixels sum
    to it), so the LP's optimum can only fall; on a turning path it does."""
    inst = instance_from_dict({"weights": np.linspace(0.1, 1.0, 49).reshape(7, 7), "start": [0, 0],
                               "goal": [6, 6], "fov": 3, "eps_length": 20.0, "eps_smoothness": math.pi})
    prog = ab.CheckpointProgram(inst, 4, 2)
    P = [[0, 0], [4.3, 0.7], [1.2, 3.1], [5.6, 4.4], [6, 6]]
    v1, v2, v4 = (prog.path_relaxation(P, k) for k in (1, 2, 4))
    assert v4 <= v2 + 1e-7 and v2 <= v1 + 1e-7 and v4 < v1 - 1e-3
    assert v4 >= evaluate(inst, P).coverage - 1e-7


@pytest.mark.parametrize("seed", range(3))
def test_bound_is_at_least_what_the_any_angle_methods_reach(seed):
    rng = np.random.default_rng(100 + seed)
    inst = random_instance(rng, 6, 5, 3, 4, math.pi / 2, 0.5)
    b = ab.upper_bound(inst, **FAST)
    for method, params in (("nbe", {"pop": 20, "g_max": 15}), ("apf", {}), ("refine", {"base_params": "pop=20,g_max=10"}),
                           ("anyangle", {"nbe_params": "pop=20,g_max=10"})):
        r = solve(inst, method, seed=seed, time_limit=8, params=params)
        if r.feasible:
            assert b.value >= r.coverage - 1e-9, method


def test_straight_bound_is_tight_with_no_turns():
    inst = make_instance(6, 3, fov=1, start=(0, 1), goal=(5, 1), eps_length=7, eps_smoothness=0.0,
                         weights=[[0.5] * 6, [1.0] * 6, [0.25] * 6])
    b = ab.upper_bound(inst)
    assert b.value == pytest.approx(evaluate(inst, [[0, 1], [5, 1]]).coverage) == pytest.approx(6.0)


def test_mass_bound_counts_only_touchable_cells():
    # a long thin budget: the far corners cannot be reached
    inst = make_instance(9, 9, fov=1, start=(0, 4), goal=(8, 4), eps_length=8.2)
    t = ab.touchable_cells(inst)
    assert t[4].all() and not t[0, 0] and not t[8, 8]
    assert ab.mass_bound(inst) <= t.sum() + 1e-9


def test_end_squares():
    """Both end squares are swept; with S and G at corners of an 11x11 grid and fov 3, 5 of each
    square's 9 lies outside the cells."""
    inst = make_instance(11, 11, fov=3, start=(0, 0), goal=(10, 10), eps_length=28)
    inside, outside = ab.end_squares(inst)
    assert inside.sum() == 8 and outside == pytest.approx(10.0)
    assert inside[0, 0] and inside[1, 1] and inside[10, 10] and not inside[2, 2]
    same = make_instance(5, 5, fov=3, start=(0, 2), goal=(0, 2), eps_length=3)
    inside, outside = ab.end_squares(same)
    assert inside.sum() == 6 and outside == pytest.approx(3.0)
    near = make_instance(5, 5, fov=5, start=(0, 0), goal=(1, 0), eps_length=3)
    inside, outside = ab.end_squares(near)  # union 5 x 6 = 30, of it 4 x 3 in the cells
    assert inside.sum() == 12 and outside == pytest.approx(18.0)


def _old_mass_bound(inst):
    """The mass bound without the end squares (formulations/anyangle_bound.md, 1, first form)."""
    mass = inst.fov ** 2 + math.sqrt(2) * inst.fov * inst.eps_length
    w = np.sort(inst.weights[ab.touchable_cells(inst)])[::-1]
    n = int(math.floor(mass))
    return float(w.sum()) if n >= len(w) else float(w[:n].sum() + (mass - n) * w[n])


def test_mass_bound_with_the_end_squares_is_valid_where_it_binds():
    """S and G on the border (squares partly outside) and light weights around them, budgets where
    the mass binds: the tighter mass bound stays above the exhaustive reference and random
    polylines, and is below its first form on most of these instances."""
    rng = np.random.default_rng(7)
    tighter = 0
    for _ in range(30):
        w, h = int(rng.integers(4, 6)), int(rng.integers(4, 6))
        fov = int(rng.choice([1, 3, 5]))
        s = (int(rng.choice([0, w - 1])), int(rng.integers(h)))
        g = (int(rng.integers(w)), int(rng.choice([0, h - 1])))
        W = rng.random((h, w)).round(3)
        ends, _ = ab.end_squares(make_instance(w, h, fov=fov, start=s, goal=g, eps_length=30))
        W[ends] *= 0.1
        inst = instance_from_dict({"weights": W.tolist(), "start": list(s), "goal": list(g), "fov": fov,
                                   "moves": 8, "eps_smoothness": math.pi,
                                   "eps_length": max(eps_length_for(s, g, 8, float(rng.choice([0.0, 0.2]))), 1.0)})
        ref, _, _ = best_centre_path(inst, max_paths=60_000)
        best = max([c for _, c in random_polylines(inst, rng, n=100)] + [ref if ref is not None else 0.0])
        mass = ab.mass_bound(inst)
        assert mass >= best - 1e-9
        assert mass <= _old_mass_bound(inst) + 1e-9
        tighter += mass < _old_mass_bound(inst) - 1e-6
    assert tighter >= 15


def test_bound_method_result():
    inst = make_instance(8, 8, pattern="back_and_forth", eps_length=18, eps_smoothness=math.pi / 2)
    r = solve(inst, "anyangle-bound", time_limit=20, params={"iterations": 10})
    assert r.status == "feasible" and r.feasible and r.bound >= r.coverage and 0 <= r.gap < 1
    assert "mass" in r.message and "checkpoint" in r.message
    from cbpp_opt.registry import get

    spec = get("anyangle-bound")
    assert spec.problem == "any-angle" and not spec.exact and not spec.in_default_study


def test_bound_dominates_the_lattice_optima():
    """A lattice walk is an any-angle path: the bound is at least the 4- and 8-move optima."""
    from exhaustive import best_walk

    rng = np.random.default_rng(7)
    for moves in (4, 8):
        inst = random_instance(rng, 5, 5, 3, moves, math.pi / 2, 0.4)
        opt, _ = best_walk(inst)
        assert ab.upper_bound(inst, **FAST).value >= opt - 1e-9


# --- time and memory ------------------------------------------------------------------------------

class _Countdown:
    """A deadline that passes after ``n`` of its checks (``check`` and ``expired`` alike): it
    stops the search in a chosen phase, deterministically."""

    seconds = 1.0

    def __init__(self, n):
        self.n = n

    def expired(self):
        self.n -= 1
        return self.n < 0

    def remaining(self):
        return 1.0 if self.n >= 0 else 0.0

    def elapsed(self):
        return 0.0

    def check(self, what=""):
        from cbpp_opt.registry import DeadlineExpired

        if self.expired():
            raise DeadlineExpired(what)


def test_a_deadline_in_any_phase_leaves_a_valid_bound():
    """Stopped after n deadline checks (in the pricing, the DP, between relaxations), the search
    returns the smallest bound of the relaxations it finished (inf if none): never below a path."""
    rng = np.random.default_rng(3)
    inst = random_instance(rng, 5, 4, 3, 8, math.pi / 2, 0.5)
    ref, _, _ = best_centre_path(inst, max_paths=60_000)
    full, _, calls_full = ab.checkpoint_bound(inst, iterations=8)
    seen = set()
    for n in (0, 1, 5, 20, 60, 150, 400, 1000):
        u, _, calls = ab.checkpoint_bound(inst, iterations=8, deadline=_Countdown(n))
        assert u >= ref - 1e-9 and calls <= calls_full
        assert u >= full - 1e-9 or calls == calls_full
        seen.add(calls)
    assert 0 in seen and len(seen) > 2  # some stops before the first relaxation, some later


def test_a_programme_too_large_is_refused_before_anything_is_built(monkeypatch):
    inst = make_instance(5, 5, eps_length=1e6)
    work, size = ab.program_size(inst)
    assert work > ab.MAX_WORK

    def boom(*args, **kwargs):
        raise AssertionError("built")

    monkeypatch.setattr(ab.CheckpointProgram, "__init__", boom)
    assert ab.checkpoint_bound(inst)[0] == math.inf
    wide = make_instance(800, 800, start=(0, 0), goal=(1, 0), eps_length=1.0)  # few steps, many points
    work, size = ab.program_size(wide)
    assert work <= ab.MAX_WORK and size > ab.MAX_BYTES and ab.checkpoint_bound(wide)[0] == math.inf


def test_program_size_matches_the_programme():
    inst = random_instance(np.random.default_rng(0), 5, 4, 3, 4, math.pi / 2, 0.5)
    prog = ab.CheckpointProgram(inst)
    assert ab.program_size(inst)[0] == prog.work()


def test_the_search_ends_when_it_stalls():
    calls = []

    def flat(x):
        calls.append(1)
        return 5.0, np.zeros_like(x)

    u, _, n = ab.minimise_convex(flat, [np.ones(3)], np.zeros(3), np.full(3, 2.0), iterations=50, stall=3)
    assert u == 5.0 and n == len(calls) <= 4


def test_the_method_at_its_time_limit_gives_time_limit_and_a_valid_bound():
    inst = make_instance(12, 12, pattern="squarel", eps_length=30, eps_smoothness=math.pi / 2)
    r = solve(inst, "anyangle-bound", time_limit=0.4)
    assert r.status == "time_limit" and r.feasible and r.bound >= r.coverage - 1e-9
    assert r.bound <= ab.mass_bound(inst) + 1e-9 and r.runtime_s < 0.4 + 1.0
    p = solve(inst, "nbe", seed=0, time_limit=5, params={"pop": 20, "g_max": 20})
    assert r.bound >= p.coverage - 1e-9
