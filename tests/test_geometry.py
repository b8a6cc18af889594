"""``cbpp_opt.geometry``: the lattice sweep rule (blocks, half cells, quarters) against shapely."""

import itertools

import numpy as np
import pytest
import shapely
from helpers import make_instance

from cbpp_opt import geometry as g
from cbpp_opt.evaluate import swept_fraction, swept_region

DIAGONALS = [1, 3, 5, 7]


def quarter_triangle(cx, cy, k):
    """Quarter ``k`` of cell ``(cx, cy)``: the triangle between its centre and one of its sides."""
    corners = {g.Q_TOP: [(-0.5, 0.5), (0.5, 0.5)], g.Q_RIGHT: [(0.5, 0.5), (0.5, -0.5)],
               g.Q_BOTTOM: [(0.5, -0.5), (-0.5, -0.5)], g.Q_LEFT: [(-0.5, -0.5), (-0.5, 0.5)]}[k]
    return shapely.Polygon([(cx, cy)] + [(cx + a, cy + b) for a, b in corners])


def lattice_H(points, width, height, m):
    """``H`` of a lattice path assembled from the geometry module's pieces alone."""
    full = np.zeros((height, width), dtype=bool)
    quarters = np.zeros((height, width), dtype=np.int64)
    yy, xx = np.mgrid[0:height, 0:width]
    for x, y in points:
        full |= g.in_block(xx, yy, x, y, m)
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:]):
        dx, dy = x1 - x0, y1 - y0
        if dx and dy:
            for cx, cy, ka, kb in g.half_cells(x0, y0, dx, dy, m):
                if 0 <= cx < width and 0 <= cy < height:
                    quarters[cy, cx] |= (1 << int(ka)) | (1 << int(kb))
    return np.where(full, 1.0, g.POPCOUNT4[quarters] / 4.0)


@pytest.mark.parametrize("fov", [1, 3, 5])
@pytest.mark.parametrize("d", DIAGONALS)
def test_one_diagonal_step_sweeps_two_blocks_and_two_half_cells(fov, d):
    m = (fov - 1) // 2
    n = fov + 6
    c = n // 2
    inst = make_instance(n, n, start=(c, c), goal=(c, c), fov=fov, moves=8)
    dx, dy = (int(v) for v in g.DIRECTIONS[d])
    path = [[c, c], [c + dx, c + dy]]
    geos = swept_fraction(inst, path, kernel="geos")
    assert np.allclose(lattice_H(path, n, n, m), geos, atol=1e-9)
    # and cell by cell: the half cells are the only fractional ones, half covered each
    halves = g.half_cells(c, c, dx, dy, m)
    frac = {(int(cy), int(cx)) for cx, cy, _, _ in halves}
    part = {tuple(int(i) for i in p) for p in np.argwhere((geos > 1e-9) & (geos < 1 - 1e-9))}
    assert part == frac and all(geos[p] == pytest.approx(0.5) for p in part)


@pytest.mark.parametrize("fov", [1, 3, 5])
@pytest.mark.parametrize("d", DIAGONALS)
def test_the_quarters_of_a_half_cell_are_the_ones_the_step_sweeps(fov, d):
    m = (fov - 1) // 2
    dx, dy = (int(v) for v in g.DIRECTIONS[d])
    region = swept_region(np.array([[0.0, 0.0], [dx, dy]]), fov)
    for cx, cy, ka, kb in g.half_cells(0, 0, dx, dy, m):
        for k in range(4):
            area = region.intersection(quarter_triangle(int(cx), int(cy), k)).area
            assert area == pytest.approx(0.25 if k in (int(ka), int(kb)) else 0.0, abs=1e-12)


@pytest.mark.parametrize("fov", [1, 3])
def test_unions_of_two_diagonal_steps_match_shapely(fov):
    """Two steps that sweep one cell from either side: the union needs the right quarters."""
    m = (fov - 1) // 2
    n = fov + 8
    c = n // 2
    inst = make_instance(n, n, start=(c, c), goal=(c, c), fov=fov, moves=8)
    for a, b in itertools.product(DIAGONALS + [0, 2, 4, 6], DIAGONALS):
        p1 = (c + int(g.DIRECTIONS[a][0]), c + int(g.DIRECTIONS[a][1]))
        p2 = (p1[0] + int(g.DIRECTIONS[b][0]), p1[1] + int(g.DIRECTIONS[b][1]))
        path = [[c, c], list(p1), list(p2)]
        assert np.allclose(lattice_H(path, n, n, m), swept_fraction(inst, path, kernel="geos"),
                           atol=1e-9), (a, b)


def test_quarter_masks_and_popcount():
    assert [g.Q_TOP, g.Q_RIGHT, g.Q_BOTTOM, g.Q_LEFT] == [0, 1, 2, 3]
    assert g.POPCOUNT4.tolist() == [0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4]


def test_half_cells_is_vectorised():
    dx, dy = g.DIRECTIONS[DIAGONALS].T
    x, y = np.array([0, 5, 2, 9]), np.array([1, 3, 8, 4])
    for m in (0, 1, 2):
        many = g.half_cells(x, y, dx, dy, m)
        for i in range(4):
            one = g.half_cells(int(x[i]), int(y[i]), int(dx[i]), int(dy[i]), m)
            assert [[int(v[i]) for v in h] for h in many] == [[int(v) for v in h] for h in one]


def test_shift_moves_values_by_dx_dy():
    a = np.arange(12.0).reshape(3, 4)  # a[y, x]
    assert np.array_equal(g.shift(a, 1, -1, -1.0), [[-1, 4, 5, 6], [-1, 8, 9, 10], [-1, -1, -1, -1]])
    assert np.array_equal(g.shift(a, -1, 1, 0.0), [[0, 0, 0, 0], [1, 2, 3, 0], [5, 6, 7, 0]])
    assert np.array_equal(g.shift(a, 0, 0, 0.0), a)
    stack = np.stack([a, -a])  # leading axes ride along
    assert np.array_equal(g.shift(stack, 1, -1, -1.0)[1], g.shift(-a, 1, -1, -1.0))
    # a value moved along d and back returns to its cell (inside the grid)
    assert np.array_equal(g.shift(g.shift(a, 1, 1, 9.0), -1, -1, 9.0)[:2, :3], a[:2, :3])


@pytest.mark.parametrize("m", [0, 1, 2, 3])
def test_blocks_and_entered_cells_against_brute_force(m):
    x, y = 7, 4
    brute = {(x + ox, y + oy) for ox in range(-10, 11) for oy in range(-10, 11)
             if max(abs(ox), abs(oy)) <= m}
    cx, cy = g.block_cells(np.array([x]), np.array([y]), m)
    assert cx.shape == (1, (2 * m + 1) ** 2)
    assert set(zip(cx[0].tolist(), cy[0].tolist())) == brute
    assert list(zip(cx[0].tolist(), cy[0].tolist())) == sorted(brute, key=lambda p: (p[1], p[0]))
    for c in itertools.product(range(x - m - 2, x + m + 3), range(y - m - 2, y + m + 3)):
        assert bool(g.in_block(c[0], c[1], x, y, m)) == (c in brute)
    for dx, dy in g.DIRECTIONS.tolist() + [[0, 0]]:
        before = {p for p in brute if max(abs(p[0] - x + dx), abs(p[1] - y + dy)) <= m}
        x0, x1, y0, y1 = g.block_rect(x, y, m, dx, dy)
        rect = {(a, b) for a in range(x0, x1 + 1) for b in range(y0, y1 + 1)}
        assert rect == before  # B(v) ∩ B(v - d)
        entered = len(brute - rect)
        assert entered == (0 if dx == dy == 0 else (2 * m + 1) * (2 if dx and dy else 1) - bool(dx and dy))


@pytest.mark.parametrize("fov", [1, 3, 5])
@pytest.mark.parametrize("moves", [4, 8])
def test_sweep_reach_is_the_farthest_swept_cell(fov, moves):
    m = (fov - 1) // 2
    n = fov + 6
    c = n // 2
    inst = make_instance(n, n, start=(c, c), goal=(c, c), fov=fov, moves=moves)
    far = 0
    for d in g.headings(moves):
        p = (c + int(g.DIRECTIONS[d][0]), c + int(g.DIRECTIONS[d][1]))
        H = swept_fraction(inst, [[c, c], list(p)], kernel="geos")
        ys, xs = np.nonzero(H > 1e-9)
        dist = np.minimum(np.maximum(abs(xs - c), abs(ys - c)), np.maximum(abs(xs - p[0]), abs(ys - p[1])))
        far = max(far, int(dist.max()))
    assert far == g.sweep_reach(m, moves)
