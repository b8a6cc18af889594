"""The zone geometry of [contract, section 8][contract-8] (cbpp_opt.zones), checked against two
independent references: exact rational clipping (fractions.Fraction) on segments of a 1/8 grid, so
that many graze cell edges and corners exactly, and shapely (GEOS: touching is intersecting) on
random float segments."""

import itertools
import math
from fractions import Fraction

import networkx as nx
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from cbpp_opt import zones
from cbpp_opt.instance import lattice_distance
from cbpp_opt.zones import (blocked_mask, lattice_steps_blocked, paths_blocked, points_blocked,
                            segments_blocked, walk_distance)

DIRS = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]


# --- the references ----------------------------------------------------------------------------------

def touches_exact(p, q, cell, closed=True) -> bool:
    """Does the segment [p, q] meet the closed cell (the open one with ``closed=False``)?
    Liang-Barsky clipping in exact rationals."""
    inside = (lambda lo, a, hi: lo <= a <= hi) if closed else (lambda lo, a, hi: lo < a < hi)
    t0, t1 = Fraction(0), Fraction(1)
    for axis in (0, 1):
        lo, hi = Fraction(cell[axis]) - Fraction(1, 2), Fraction(cell[axis]) + Fraction(1, 2)
        a, d = Fraction(p[axis]), Fraction(q[axis]) - Fraction(p[axis])
        if d == 0:
            if not inside(lo, a, hi):
                return False
            continue
        u, v = sorted(((lo - a) / d, (hi - a) / d))
        t0, t1 = max(t0, u), min(t1, v)
    return t0 <= t1 if closed else t0 < t1


def blocked_exact(p, q, mask) -> bool:
    return any(touches_exact(p, q, (x, y)) for y, x in zip(*np.nonzero(mask)))


def blocked_shapely(P, Q, mask) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    if not len(xs):
        return np.zeros(len(P), dtype=bool)
    cells = shapely.union_all(shapely.box(xs - 0.5, ys - 0.5, xs + 0.5, ys + 0.5))
    pts = np.stack([P, Q], axis=1)
    geoms = np.array([shapely.Point(a) if np.array_equal(a, b) else shapely.LineString([a, b])
                      for a, b in pts])
    return shapely.intersects(geoms, cells)


def random_mask(rng, h, w, p=0.3):
    mask = rng.random((h, w)) < p
    mask.setflags(write=False)
    return mask


def grid_segments(rng, n, w, h, denom=8):
    """n segments with ends on the 1/denom grid, over the area and half a cell beyond it."""
    lo = -denom // 2
    ex = rng.integers(lo, (w - 1) * denom - lo + 1, size=(n, 2))
    ey = rng.integers(lo, (h - 1) * denom - lo + 1, size=(n, 2))
    P = np.stack([ex[:, 0], ey[:, 0]], 1) / denom
    Q = np.stack([ex[:, 1], ey[:, 1]], 1) / denom
    return P, Q


# --- the lattice rule is the exact predicate on unit steps -------------------------------------------

def test_lattice_rule_is_the_exact_predicate_on_every_step_around_every_3x3_configuration():
    """All 512 zone patterns of a 3 x 3 block, every step from its centre: the lattice rule, the
    any-angle scan, exact rationals and shapely agree, and the rule is the contract's (no corner cutting)."""
    U = np.array([[1, 1]] * 9)
    V = U + np.array([(0, 0)] + DIRS)
    for bits in range(512):
        mask = np.array([(bits >> k) & 1 for k in range(9)], dtype=bool).reshape(3, 3)
        fast = lattice_steps_blocked(U, V, mask)
        general = segments_blocked(U, V, mask, lattice=False)
        exact = [blocked_exact(u, v, mask) for u, v in zip(U, V)]
        spec = [mask[v[1], v[0]] or mask[1, 1] or mask[1, v[0]] or mask[v[1], 1] for v in V]
        assert fast.tolist() == general.tolist() == exact == spec, bits
        assert fast.tolist() == blocked_shapely(U.astype(float), V.astype(float), mask).tolist()


def test_corner_cutting_and_the_side_of_an_axis_step():
    mask = blocked_mask([(1, 0)], 2, 2)
    # the diagonal (0,0)->(1,1) passes (0.5, 0.5), a corner of the zone
    assert segments_blocked([[0, 0]], [[1, 1]], mask).tolist() == [True]
    # the axis step (0,1)->(1,1) runs half a cell above the zone: free
    assert segments_blocked([[0, 1]], [[1, 1]], mask).tolist() == [False]
    # the anti-diagonal (0,1)->(1,0) ends in it
    assert segments_blocked([[0, 1]], [[1, 0]], mask).tolist() == [True]


# --- the any-angle predicate -------------------------------------------------------------------------

@pytest.mark.parametrize("p,q,hit", [
    ((0, 0.5), (2, 0.5), True),           # along the shared edge of cells (1,0) and (1,1)
    ((0, 1.5), (2, 1.5), True),           # along the zone's top edge
    ((0, 1.5 + 1e-6), (2, 1.5 + 1e-6), False),  # just above it
    ((0.5, 0), (0.5, 2), True),           # along its left edge
    ((0, 2), (0.5, 1.5), True),           # ends on its corner
    ((0, 2.5), (1, 1.5 - 1e-12), True),   # ends a rounding inside
    ((0, 2), (1, 3), False),              # passes by
    ((0, 2), (2, 1), True),               # y = 2 - x/2 crosses it
    ((0.2, 2), (1.8, 2), False),
    ((1.5, 1.5), (1.5, 1.5), True),       # a point on the corner
    ((1.5, 1.6), (1.5, 1.6), False),
    ((-3, -2.5), (5, 5.5), True),         # y = x + 0.5 crosses it
    ((-3, -4), (5, 4), True),             # y = x - 1 touches only its corner (1.5, 0.5)
    ((-3, -4.125), (5, 3.875), False),    # y = x - 1.125 passes it
    ((-1, 0), (1, 2), True),              # y = x + 1 touches only its corner (0.5, 1.5)
    ((-1, 0.125), (1, 2.125), False),
    ((0, 2.25), (3, 0.75), True),         # y = 2.25 - x/2 touches only its corner (1.5, 1.5)
    ((0, 2.375), (3, 0.875), False),
])
def test_grazing_segments(p, q, hit):
    """One zone (1, 1) = [0.5, 1.5]^2 in a 3 x 3 area: edges and corners count."""
    mask = blocked_mask([(1, 1)], 3, 3)
    assert segments_blocked([p], [q], mask).tolist() == [hit]
    assert segments_blocked([q], [p], mask).tolist() == [hit]  # direction does not matter
    if all(Fraction(c).denominator <= 8 for c in p + q):
        assert blocked_exact(p, q, mask) == hit


@pytest.mark.parametrize("denom", [2, 4, 8])
def test_against_exact_rationals_on_grid_segments(denom):
    """Ends on a 1/2, 1/4 or 1/8 grid: a large share pass exactly through cell edges and corners.
    Such a segment that misses a cell keeps a clearance of at least 1/(64 |PQ|), far beyond the slack,
    so the answer must be the exact one."""
    rng = np.random.default_rng(denom)
    grazing = 0
    for h, w in [(1, 1), (2, 3), (5, 4), (7, 7)]:
        mask = random_mask(rng, h, w)
        P, Q = grid_segments(rng, 250, w, h, denom)
        Q[:25] = P[:25]  # some points
        got = segments_blocked(P, Q, mask)
        want = [blocked_exact(p, q, mask) for p, q in zip(P, Q)]
        assert got.tolist() == want
        assert got.tolist() == segments_blocked(P, Q, mask, lattice=False).tolist()
        # how many touch some cell at its boundary only (the cases a careless test misses)
        for p, q in zip(P[:60], Q[:60]):
            grazing += any(touches_exact(p, q, (x, y)) and not touches_exact(p, q, (x, y), closed=False)
                           for y, x in zip(*np.nonzero(mask)))
    assert grazing >= 10


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5), st.integers(0, 2 ** 25 - 1),
       st.lists(st.tuples(*[st.integers(-4, 36)] * 4), min_size=1, max_size=8))
def test_hypothesis_against_exact_rationals(w, h, bits, ends):
    mask = np.array([(bits >> k) & 1 for k in range(w * h)], dtype=bool).reshape(h, w)
    E = np.array(ends, dtype=float) / 8
    P, Q = E[:, :2], E[:, 2:]
    want = [blocked_exact(p, q, mask) for p, q in zip(P, Q)]
    assert segments_blocked(P, Q, mask).tolist() == want
    assert points_blocked(P, mask).tolist() == [blocked_exact(p, p, mask) for p in P]


def test_against_shapely_on_random_float_segments():
    rng = np.random.default_rng(7)
    for h, w, n in [(6, 9, 3000), (40, 30, 1500)]:
        mask = random_mask(rng, h, w, 0.15)
        P = rng.uniform([-1, -1], [w, h], size=(n, 2))
        Q = P + rng.normal(scale=rng.choice([0.3, 2.0, 10.0], size=(n, 1)), size=(n, 2))
        Q[:50, 0] = P[:50, 0]  # vertical
        Q[50:100, 1] = P[50:100, 1]  # horizontal
        got = segments_blocked(P, Q, mask)
        assert got.tolist() == blocked_shapely(P, Q, mask).tolist()
        assert 0.1 < got.mean() < 0.9  # both answers occur


def test_shapely_agrees_on_grid_segments_too():
    rng = np.random.default_rng(3)
    mask = random_mask(rng, 8, 8)
    P, Q = grid_segments(rng, 2000, 8, 8, 4)
    assert segments_blocked(P, Q, mask).tolist() == blocked_shapely(P, Q, mask).tolist()


def test_long_segments_over_chunks(monkeypatch):
    """Segments across a 300 x 200 area, scanned in many small chunks and in one: the same answer,
    shapely's."""
    rng = np.random.default_rng(11)
    mask = random_mask(rng, 200, 300, 0.002)
    P = rng.uniform([0, 0], [299, 199], size=(300, 2))
    Q = rng.uniform([0, 0], [299, 199], size=(300, 2))
    want = blocked_shapely(P, Q, mask)
    assert segments_blocked(P, Q, mask).tolist() == want.tolist()
    monkeypatch.setattr(zones, "_CHUNK_PAIRS", 97)  # smaller than one segment's columns
    assert segments_blocked(P, Q, mask).tolist() == want.tolist()
    assert 0.2 < want.mean() < 0.95


def test_cells_outside_the_area_are_no_zones_and_far_coordinates_are_safe():
    mask = blocked_mask([(0, 0)], 2, 2)
    assert segments_blocked([[-5, 3], [-1e300, -1e300], [2, -1]], [[-5, -3], [1e300, -1e300],
                            [3, 5]], mask).tolist() == [False, False, False]
    assert segments_blocked([[-1e300, 0]], [[1e300, 0]], mask).tolist() == [True]
    # integer-valued points far away take the lattice rule: still outside, still free
    assert points_blocked([[1e300, 0], [-1e19, -1e19], [0, 0]], mask).tolist() == [False, False, True]
    assert lattice_steps_blocked([[2, 0]], [[1, 1]], np.array([[0, 1], [0, 0]])).tolist() == [True]


def test_no_zones_no_work():
    mask = np.zeros((3, 3), dtype=bool)
    assert not segments_blocked([[0, 0]], [[2, 2]], mask).any()
    assert segments_blocked(np.zeros((0, 2)), np.zeros((0, 2)), blocked_mask([(0, 0)], 3, 3)).shape == (0,)


# --- paths -------------------------------------------------------------------------------------------

def test_paths_blocked_on_a_padded_batch():
    mask = blocked_mask([(1, 1)], 3, 3)
    paths = np.array([
        [[0, 0], [1, 0], [2, 0], [2, 0]],          # along the bottom: free
        [[0, 0], [1, 0], [2, 1], [2, 1]],          # the diagonal (1,0)->(2,1) cuts the zone's corner
        [[0, 0], [0, 0], [0, 0], [0, 0]],          # one point
        [[0, 0], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]],  # ends on the corner
        [[0, 0], [2, 0], [2, 2], [1, 1]],          # only the ignored padding point is in it
    ], dtype=float)
    assert paths_blocked(paths, mask, lengths=[3, 3, 1, 2, 3]).tolist() == [False, True, False, True,
                                                                             False]
    assert paths_blocked(paths, mask).tolist() == [False, True, False, True, True]
    assert paths_blocked(paths[:, :1], blocked_mask([(0, 0)], 3, 3)).tolist() == [True] * 5


def test_paths_blocked_equals_any_segment_on_random_batches():
    rng = np.random.default_rng(5)
    mask = random_mask(rng, 10, 10, 0.1)
    n, N = 400, 12
    lattice = np.cumsum(rng.integers(-1, 2, size=(n, N, 2)), axis=1) + 5
    anyangle = rng.uniform(0, 9, size=(n, N, 2))
    lengths = rng.integers(1, N + 1, size=n)
    for paths in (lattice, anyangle):
        want = [blocked_shapely(p[:k - 1], p[1:k], mask).any() if k > 1 else
                blocked_shapely(p[:1], p[:1], mask)[0] for p, k in zip(paths.astype(float), lengths)]
        assert paths_blocked(paths, mask, lengths).tolist() == want


# --- the shortest walk around the zones --------------------------------------------------------------

def _walk_reference(start, goal, moves, mask):
    """networkx on the graph of [contract, section 8][contract-8]'s moves, written from the
    contract's sentence."""
    h, w = mask.shape
    g = nx.Graph()
    free = lambda x, y: 0 <= x < w and 0 <= y < h and not mask[y, x]  # noqa: E731
    for x, y in itertools.product(range(w), range(h)):
        for dx, dy in DIRS[:: 8 // moves]:
            tx, ty = x + dx, y + dy
            if free(x, y) and free(tx, ty) and (dx == 0 or dy == 0 or
                                                (free(x + dx, y) and free(x, y + dy))):
                g.add_edge((x, y), (tx, ty), weight=math.hypot(dx, dy))
    try:
        return nx.dijkstra_path_length(g, tuple(start), tuple(goal))
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return 0.0 if tuple(start) == tuple(goal) else math.inf


@pytest.mark.parametrize("moves", [4, 8])
def test_walk_distance_against_networkx(moves):
    rng = np.random.default_rng(moves)
    cases = 0
    for _ in range(60):
        h, w = rng.integers(1, 9, size=2)
        mask = random_mask(rng, h, w, rng.uniform(0, 0.45))
        free = np.argwhere(~mask)
        if not len(free):
            continue
        (sy, sx), (gy, gx) = free[rng.integers(len(free), size=2)]
        got = walk_distance((sx, sy), (gx, gy), moves, mask)
        want = _walk_reference((sx, sy), (gx, gy), moves, mask)
        assert got == pytest.approx(want, abs=1e-9) if math.isfinite(want) else got == math.inf
        cases += math.isinf(want)
    assert cases >= 3  # some zones cut S from G


def test_walk_distance_without_zones_and_with_a_zone_on_an_end():
    open_ = np.zeros((6, 9), dtype=bool)
    for moves in (4, 8):
        assert walk_distance((0, 1), (8, 4), moves, open_) == pytest.approx(
            lattice_distance((0, 1), (8, 4), moves))
    assert walk_distance((0, 0), (1, 0), 4, blocked_mask([(1, 0)], 2, 1)) == math.inf
    # a corridor: the only way from the left half to the right one is through (2, 3)
    wall = blocked_mask([(2, y) for y in range(5) if y != 3], 5, 5)
    assert walk_distance((0, 0), (4, 0), 4, wall) == 10.0
    assert walk_distance((0, 0), (4, 0), 8, wall) == pytest.approx(6 + 2 * math.sqrt(2))

