"""``anyangle-bound`` with no-fly zones ([contract, section 8][contract-8];
formulations/anyangle_bound.md, 5): every bound stays at least every feasible path known (the
exhaustive 8-move lattice optimum, random zone-free polylines and walks, the planners' paths), the
distances around the zones are lower bounds along
every such path, the zones only lower the mass and slice bounds, and ``infeasible`` is returned only
where no feasible path exists."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from exact_cases import ZONE_CASES, make_zone_case, zone_case_id
from exhaustive import best_walk
from cbpp_opt.engines import anyangle_relaxations as ab
from cbpp_opt.evaluate import evaluate, evaluate_batch
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.registry import solve
from cbpp_opt.status import FEASIBLE, INFEASIBLE, NOT_FOUND, TIME_LIMIT
from cbpp_opt.geometry import DIRECTIONS
from cbpp_opt.zones import blocked_mask, open_steps

FAST = dict(sub=4, steps=2, iterations=6)


def zone_free_polylines(inst, rng, n=300, max_inner=4):
    """Random polylines S -> G with real vertices, shrunk towards the segment S-G until they fit
    eps_l, and random walks of axis and diagonal steps between cell centres (which can pass
    zones the segment cannot); those the evaluator finds feasible, zones included."""
    s, g = np.asarray(inst.start, float), np.asarray(inst.goal, float)
    out = []
    for _ in range(n):
        k = int(rng.integers(0, max_inner + 1))
        mid = rng.random((k, 2)) * [inst.width - 1, inst.height - 1]
        base = s + np.sort(rng.random(k))[:, None] * (g - s)
        for shrink in (1.0, 0.6, 0.35, 0.2):
            pts = np.vstack([s, base + shrink * (mid - base), g])
            if np.sum(np.hypot(*np.diff(pts, axis=0).T)) <= inst.eps_length:
                out.append(pts)
                break
    ok = open_steps(inst.width, inst.height, inst.blocked)
    for _ in range(n // 3):  # random open 8-move steps drifting towards G
        p, pts = np.asarray(inst.start), [np.asarray(inst.start)]
        for _ in range(3 * (inst.width + inst.height)):
            if tuple(p) == tuple(inst.goal):
                out.append(np.asarray(pts, float))
                break
            b = np.nonzero(ok[:, p[1], p[0]])[0]
            if not b.size:
                break
            q = p + DIRECTIONS[b]
            w = np.exp(-1.5 * np.hypot(*(q - g).T))
            p = q[rng.choice(len(b), p=w / w.sum())]
            pts.append(p)
    bm = evaluate_batch(inst, out)
    return [(p, c) for p, c, f in zip(out, bm.coverage, bm.feasible) if f]


def known_paths(inst, rng, walks=True):
    """(path, coverage) of feasible paths: random polylines and walks, and the exhaustive 8-move
    optimum (``walks``: where its enumeration is small)."""
    paths = zone_free_polylines(inst, rng)
    if walks:
        cov, walk = best_walk(inst.with_(moves=8), max_walks=400_000)
        if walk is not None:
            m = evaluate(inst, walk)
            assert m.feasible and abs(m.coverage - cov) < 1e-9
            paths.append((np.asarray(walk, float), m.coverage))
    return paths


def random_zone_instance(rng, w, h, fov, moves, eps_s, n_l, density):
    s = (int(rng.integers(w)), int(rng.integers(h)))
    g = (int(rng.integers(w)), int(rng.integers(h)))
    cells = [(x, y) for y in range(h) for x in range(w)
             if (x, y) not in (s, g) and rng.random() < density]
    eps_l = eps_length_for(s, g, moves, n_l, blocked_mask(cells, w, h))
    if not math.isfinite(eps_l):  # no walk around the zones: the free-area budget (valid)
        eps_l = eps_length_for(s, g, moves, n_l)
    return instance_from_dict({"weights": rng.random((h, w)).round(3).tolist(), "start": list(s),
                               "goal": list(g), "fov": fov, "moves": moves, "eps_smoothness": eps_s,
                               "eps_length": max(eps_l, 1.0), "no_fly": [list(c) for c in cells]})


def check_against(inst, b, paths):
    """``b`` (an AnyAngleBound) is at least every path, or proves none exists."""
    if b.value == -math.inf:
        assert not paths, f"proven infeasible ({b.proof}) but a feasible path exists"
        assert b.proof
        return
    for p, c in paths:
        for name, v in (("value", b.value), ("mass", b.mass), ("slice", b.slice),
                        ("checkpoint", b.checkpoint), ("straight", b.straight)):
            assert v >= c - 1e-7, f"{name} bound {v} below a feasible path's coverage {c}"


def walk_lengths(path):
    """Arc length from the start to each vertex, and from each vertex to the end."""
    d = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]
    return d, d[-1] - d


# --- the distances around the zones ---------------------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(w=st.integers(3, 8), h=st.integers(3, 8), n_l=st.sampled_from([0.2, 0.6, 1.5]),
       density=st.sampled_from([0.15, 0.3, 0.45]), seed=st.integers(0, 10_000))
def test_distances_around_the_zones_are_lower_bounds_along_every_feasible_path(w, h, n_l, density, seed):
    """At every point of a feasible path (its vertices and points between them), the reach's
    distances from S and to G are at most the path's own arc lengths."""
    rng = np.random.default_rng(seed)
    inst = random_zone_instance(rng, w, h, 1, 8, math.pi, n_l, density)
    reach = ab.zone_reach(inst)
    assert (reach is None) == (not inst.no_fly)  # no zones drawn: nothing to do, the Euclidean reach
    if reach is None:
        return
    paths = [p for p, _ in known_paths(inst, rng, walks=w * h <= 25 and n_l < 1)]
    if reach.geodesic > inst.eps_length + 1e-9:
        assert not paths
        return
    for p in paths:
        assert np.hypot(*np.diff(p, axis=0).T).sum() >= reach.geodesic - 1e-9
        t = np.linspace(0, 1, 9)[:-1]
        dense = np.vstack([a + t[:, None] * (b - a) for a, b in zip(p[:-1], p[1:])] + [p[-1:]])
        from_s, to_g = walk_lengths(dense)
        zs, zg = reach.lower(dense[:, 0], dense[:, 0], dense[:, 1], dense[:, 1])
        assert np.all(zs <= from_s + 1e-9) and np.all(zg <= to_g + 1e-9)
        assert np.all(zs + zg <= inst.eps_length + 1e-9)


def test_a_wall_makes_the_way_around_it_the_geodesic():
    """S and G on either side of a wall with a gap at the top: the distance is that around its
    end (two legs to the gap's corner), well above the straight line."""
    wall = [[4, y] for y in range(8)]
    inst = instance_from_dict({"weights": np.ones((9, 9)).tolist(), "start": [0, 4], "goal": [8, 4],
                               "fov": 1, "eps_length": 14.0, "eps_smoothness": math.pi,
                               "no_fly": wall})
    reach = ab.zone_reach(inst)
    around = 2 * math.hypot(3.5, 3.5) + 1.0  # (0, 4) -> (3.5, 7.5) -> (4.5, 7.5) -> (8, 4)
    assert reach.geodesic == pytest.approx(around, abs=1e-9)
    assert ab.zone_reach(inst.with_(no_fly=None)) is None


def test_no_path_crosses_a_pinch():
    """A staircase of zone cells meeting at corners only is a wall (its corners are zone points):
    the way from (0, 0) to (4, 4) goes around its end, not through a pinch (5.83 through one)."""
    inst = instance_from_dict({"weights": np.ones((5, 5)).tolist(), "start": [0, 0], "goal": [4, 4],
                               "fov": 1, "eps_length": 12.0, "eps_smoothness": math.pi,
                               "no_fly": [[1, 3], [2, 2], [3, 1]]})
    assert ab.zone_reach(inst).geodesic == pytest.approx(2 * math.hypot(0.5, 3.5), abs=1e-9)


# --- the bound against the feasible paths known ---------------------------------------------------

@pytest.mark.parametrize("case", ZONE_CASES, ids=[zone_case_id(c) for c in ZONE_CASES])
def test_zone_cases_bound_every_known_path_and_only_gain_from_the_zones(case):
    inst = make_zone_case(case)
    rng = np.random.default_rng(case[2])
    paths = known_paths(inst, rng)
    b = ab.upper_bound(inst, **FAST)
    check_against(inst, b, paths)
    free = ab.upper_bound(inst.with_(no_fly=None), **FAST)
    assert b.mass <= free.mass + 1e-9
    if b.value > -math.inf:
        assert b.slice <= free.slice + 1e-6


def test_enclosed_starts_are_proven_infeasible():
    """ZONE_CASES' enclosed starts (4 zones around S on 4 moves, 8 on 8): no feasible walk, and
    none for the any-angle problem either (S's free cell is closed off, corners included)."""
    enclosed = [c for c in ZONE_CASES if best_walk(make_zone_case(c).with_(moves=8))[1] is None]
    assert len(enclosed) == 2
    for c in enclosed:
        inst = make_zone_case(c)
        r = solve(inst, "anyangle-bound", time_limit=10)
        assert r.status == INFEASIBLE and r.path is None and r.bound is None
        assert "pieces of the free area" in r.message


@settings(max_examples=25, deadline=None)
@given(w=st.integers(3, 6), h=st.integers(3, 6), fov=st.sampled_from([1, 3]), moves=st.sampled_from([4, 8]),
       eps_s=st.sampled_from([0.0, math.pi / 4, math.pi / 2, math.pi]), n_l=st.sampled_from([0.0, 0.3, 0.8]),
       density=st.sampled_from([0.1, 0.25, 0.4]), seed=st.integers(0, 10_000))
def test_random_zones_bound_every_known_path(w, h, fov, moves, eps_s, n_l, density, seed):
    rng = np.random.default_rng(seed)
    inst = random_zone_instance(rng, w, h, fov, moves, eps_s, n_l, density)
    paths = known_paths(inst, rng, walks=w * h <= 25 and n_l < 0.5)
    b = ab.upper_bound(inst, **FAST)
    check_against(inst, b, paths)
    assert b.mass <= ab.mass_bound(inst.with_(no_fly=None)) + 1e-9


@pytest.mark.parametrize("case", [ZONE_CASES[0], ZONE_CASES[8]],
                         ids=[zone_case_id(ZONE_CASES[i]) for i in (0, 8)])
def test_bound_is_at_least_what_refine_and_nbe_reach(case):
    inst = make_zone_case(case)
    r = solve(inst, "anyangle-bound", time_limit=20)
    # an incumbent only where the segment S-G or the shortest walk is feasible, zones included
    has = evaluate(inst, [inst.start, inst.goal]).feasible or solve(inst, "shortest").feasible
    assert (r.status, r.feasible) == ((FEASIBLE, True) if has else (NOT_FOUND, False))
    for method in ("refine", "nbe"):
        p = solve(inst, method, seed=0, time_limit=5)
        if p.feasible:
            assert r.bound >= p.coverage - 1e-7, method


# --- where the zones make it tighter --------------------------------------------------------------

def wall_instance(no_fly=True):
    """S and G on either side of a wall with a gap at the top; the heavy cells lie low, near the
    straight line, where only a path through the wall could sweep them."""
    W = np.full((9, 9), 0.1)
    W[:2, :] = 1.0
    d = {"weights": W.tolist(), "start": [0, 4], "goal": [8, 4], "fov": 1, "eps_length": 11.5,
         "eps_smoothness": math.pi}
    if no_fly:
        d["no_fly"] = [[4, y] for y in range(8)]
    return instance_from_dict(d)


def test_a_wall_makes_the_mass_and_slice_bounds_strictly_tighter():
    inst, free = wall_instance(), wall_instance(no_fly=False)
    b, b0 = ab.upper_bound(inst, slices=False, **FAST), ab.upper_bound(free, slices=False, **FAST)
    assert b.mass < b0.mass - 1.0 and b.value < b0.value - 1.0
    reach = ab.zone_reach(inst)
    assert ab.touchable_cells(inst, reach).sum() < ab.touchable_cells(free).sum()
    # the slice LP at 1/2 cell (its finest grid takes seconds here)
    sl = ab.slice_bound(inst, sub=2, reach=reach)
    assert sl < ab.slice_bound(free, sub=2) - 1.0
    b = dataclasses.replace(b, slice=sl)
    # the way around the wall's end at a clearance of 0.05 (11.0 long), and random paths
    around = np.array([[0, 4], [3.45, 7.55], [4.55, 7.55], [8, 4]])
    m = evaluate(inst, around)
    assert m.feasible
    paths = zone_free_polylines(inst, np.random.default_rng(0)) + [(around, m.coverage)]
    check_against(inst, b, paths)


def test_checkpoints_stay_out_of_the_zones():
    """The checkpoint programme drops lattice points whose rounding box lies in a zone."""
    inst = wall_instance()
    prog = ab.CheckpointProgram(inst, 4, 2, reach=ab.zone_reach(inst))
    x, y = np.arange(prog.nx) / 4, np.arange(prog.ny) / 4
    inside = (np.abs(x - 4) < 0.5 - 0.125)[None, :] & (y < 7.5 - 0.125)[:, None]
    for k in range(1, 6):
        assert not prog.mask(k)[inside].any()


# --- the straight case, statuses and deadlines ----------------------------------------------------

def test_no_turns_and_a_blocked_segment_is_infeasible_and_a_free_one_is_tight():
    base = {"weights": np.ones((3, 7)).tolist(), "start": [0, 1], "goal": [6, 1], "fov": 1,
            "eps_length": 9.0, "eps_smoothness": 0.0}
    blocked = instance_from_dict({**base, "no_fly": [[3, 1]]})
    r = solve(blocked, "anyangle-bound", time_limit=5)
    assert r.status == INFEASIBLE and r.path is None and "segment S-G" in r.message
    corner = instance_from_dict({**base, "weights": np.ones((3, 3)).tolist(), "start": [0, 0],
                                 "goal": [2, 2], "no_fly": [[1, 0]]})  # touched at its corner
    assert solve(corner, "anyangle-bound", time_limit=5).status == INFEASIBLE
    side = instance_from_dict({**base, "no_fly": [[3, 2]]})  # half a cell away: the optimum
    r = solve(side, "anyangle-bound", time_limit=5)
    assert r.status == FEASIBLE and r.bound == pytest.approx(r.coverage)
    far = instance_from_dict({**base, "weights": np.ones((4, 7)).tolist(), "no_fly": [[3, 3]]})
    r = solve(far, "anyangle-bound", time_limit=5)
    assert r.status == FEASIBLE and r.bound == pytest.approx(r.coverage) and r.gap == pytest.approx(0.0)


def test_no_feasible_incumbent_gives_not_found_with_a_bound():
    """The segment S-G crosses the wall and the shortest walk is not asked for: no incumbent, so
    no path, and the bound all the same (status not_found, no proof of anything)."""
    inst = wall_instance()
    r = solve(inst, "anyangle-bound", time_limit=20, params={"shortest_share": 0.0, "slices": False})
    assert r.path is None and r.status in (NOT_FOUND, TIME_LIMIT) and r.bound is not None
    around = [[0, 4], [3.45, 7.55], [4.55, 7.55], [8, 4]]
    assert r.bound >= evaluate(inst, around).coverage - 1e-7


def test_a_tiny_time_limit_gives_a_valid_result():
    inst = make_zone_case(ZONE_CASES[3])
    paths = known_paths(inst, np.random.default_rng(0))
    best = max(c for _, c in paths)
    for limit in (0.001, 0.02, 0.2):
        r = solve(inst, "anyangle-bound", time_limit=limit)
        assert r.status in (TIME_LIMIT, FEASIBLE, NOT_FOUND)
        assert r.runtime_s < limit + 2.0
        assert r.bound is None or r.bound >= best - 1e-7
        assert r.path is None or r.feasible


class _Countdown:
    """A deadline that passes after ``n`` of its checks."""

    seconds = 1.0

    def __init__(self, n):
        self.n = n

    def expired(self):
        self.n -= 1
        return self.n < 0

    def check(self, what=""):
        from cbpp_opt.runtime import DeadlineExpired

        if self.expired():
            raise DeadlineExpired(what)

    def remaining(self):
        return 1.0


def test_the_zone_distances_stop_at_the_deadline():
    """Cut short in the visibility graph or in the query rounds, the reach is None (the Euclidean
    one stands); given time, the full one."""
    inst = wall_instance()
    assert all(ab.zone_reach(inst, deadline=_Countdown(n)) is None for n in (0, 1))
    assert ab.zone_reach(inst, deadline=_Countdown(10 ** 6)) is not None
