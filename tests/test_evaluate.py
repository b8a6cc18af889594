"""The evaluator against hand-computed cases, an independent exact computation and properties."""

import importlib
import math
from fractions import Fraction

import numpy as np
import pytest
import shapely
from helpers import make_instance
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_geometry import reference_H

from cbpp_opt.errors import InputError
from cbpp_opt.instance import instance_from_dict
from cbpp_opt.evaluate import (
    drop_repeats,
    evaluate,
    evaluate_batch,
    feasible_batch,
    geos_swept,
    is_feasible,
    lattice_batch,
    lattice_mask,
    lattice_points,
    pad_paths,
    path_smoothness,
    sweep_swept,
    swept_fraction,
)

KING = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]


# --- hand-computed cases -----------------------------------------------------------------------

def test_single_diagonal_move_covers_two_extra_half_cells():
    inst = make_instance(5, 5, start=(2, 2), goal=(3, 3), fov=1, moves=8)
    H = swept_fraction(inst, [[2, 2], [3, 3]])
    assert H[2, 2] == 1 and H[3, 3] == 1
    assert H[2, 3] == 0.5 and H[3, 2] == 0.5  # cells (3, 2) and (2, 3): H[y][x]
    assert H.sum() == 3.0
    assert evaluate(inst, [[2, 2], [3, 3]]).coverage == 3.0


def test_diagonal_move_fov3_two_blocks_plus_two_halves():
    inst = make_instance(7, 7, start=(2, 2), goal=(3, 3), fov=3, moves=8)
    H = swept_fraction(inst, [[2, 2], [3, 3]])
    assert H.sum() == pytest.approx(14 + 1.0)  # 9 + 9 - 4 overlapping cells, plus two halves
    assert H[1, 4] == 0.5 and H[4, 1] == 0.5  # cells (4, 1) and (1, 4)


def test_half_cells_unite_by_quarters():
    # fov 1, cell (1, 0): (0,0)->(1,1) sweeps its upper-left half, (1,1)->(2,0) its upper-right
    # half (together three quarters), (1,-1)->(0,0) its lower-left half (now all of it)
    inst = make_instance(3, 3, start=(0, 0), goal=(2, 0), fov=1, moves=8)
    assert swept_fraction(inst, [[0, 0], [1, 1]])[0, 1] == 0.5
    assert swept_fraction(inst, [[0, 0], [1, 1], [2, 0]])[0, 1] == 0.75
    assert swept_fraction(inst, [[1, -1], [0, 0], [1, 1], [2, 0]])[0, 1] == 1.0
    for path in ([[0, 0], [1, 1], [2, 0]], [[1, -1], [0, 0], [1, 1], [2, 0]]):
        ref = np.array(reference_H(path, 3, 3, 1), dtype=float)
        assert np.array_equal(swept_fraction(inst, path), ref)
        assert np.abs(swept_fraction(inst, path, kernel="sweep") - ref).max() <= 1e-12


def test_axis_path_fov1_and_fov3():
    inst = make_instance(5, 5, fov=1, start=(0, 0), goal=(4, 0))
    assert evaluate(inst, [[0, 0], [4, 0]]).coverage == 5.0
    inst3 = make_instance(5, 5, fov=3, start=(0, 0), goal=(4, 0))
    assert evaluate(inst3, [[0, 0], [4, 0]]).coverage == 10.0  # rows 0 and 1 (row -1 is outside)


def test_length_and_smoothness():
    inst = make_instance(5, 5, start=(0, 0), goal=(2, 2), eps_length=4, eps_smoothness=math.pi / 2)
    m = evaluate(inst, [[0, 0], [1, 0], [2, 0], [2, 1], [2, 2]])
    assert m.length == 4.0 and m.smoothness == pytest.approx(math.pi / 2) and m.feasible
    assert path_smoothness(np.array([[0, 0], [1, 0], [2, 0]], float)) == 0.0
    assert path_smoothness(np.array([[0, 0], [1, 0], [0, 0]], float)) == pytest.approx(math.pi)
    assert path_smoothness(np.array([[0, 0], [1, 0], [1, 0], [2, 1]], float)) == pytest.approx(math.pi / 4)


def test_feasibility_each_condition():
    inst = make_instance(5, 5, start=(0, 0), goal=(2, 0), eps_length=3, eps_smoothness=math.pi / 2)
    assert evaluate(inst, [[0, 0], [2, 0]]).feasible
    assert not evaluate(inst, [[0, 0], [1, 0]]).feasible  # does not reach G
    assert not evaluate(inst, [[1, 0], [2, 0]]).feasible  # does not start at S
    assert not evaluate(inst, [[0, 0], [0, -1], [2, -1], [2, 0]]).feasible  # leaves the area
    assert not evaluate(inst, [[0, 0], [0, 2], [2, 2], [2, 0]]).feasible  # too long
    assert not evaluate(inst, [[0, 0], [1, 0], [1, 1], [2, 0]]).feasible  # turn of 3pi/4
    assert evaluate(inst, [[0, 0], [1, 0], [1, 1], [1, 0], [2, 0]]).feasible is False  # reversal
    assert evaluate(inst, [[0, 0]]).coverage == 4.0  # S alone: its 3x3 square, clipped


def test_out_of_area_cells_do_not_count():
    inst = make_instance(3, 3, fov=3, start=(0, 0), goal=(0, 0))
    assert evaluate(inst, [[0, 0]]).coverage == 4.0
    assert evaluate(inst, [[1, 1]]).coverage == 9.0


# --- against the independent exact computation ------------------------------------------------------

rational = st.fractions(min_value=0, max_value=6, max_denominator=8)
points = st.tuples(rational, rational)


@pytest.mark.parametrize("kernel", ["sweep", "geos"])  # the sweep, and GEOS, its fallback
@settings(max_examples=40, deadline=None)
@given(path=st.lists(points, min_size=1, max_size=5), fov=st.sampled_from([1, 3]))
def test_any_angle_matches_exact_reference(kernel, path, fov):
    inst = make_instance(7, 7, fov=fov, start=(0, 0), goal=(6, 6), moves=8)
    ours = swept_fraction(inst, [[float(x), float(y)] for x, y in path], kernel=kernel)
    ref = np.array(reference_H(path, 7, 7, fov), dtype=float)
    assert np.abs(ours - ref).max() <= 1e-9


@settings(max_examples=60, deadline=None)
@given(w=st.integers(1, 12), h=st.integers(1, 12), fov=st.sampled_from([1, 3, 5, 7]),
       k=st.integers(1, 9), integer=st.booleans(), seed=st.integers(0, 10**6))
def test_sweep_equals_geos(w, h, fov, k, integer, seed):
    # whole populations of node paths (NBE's chromosomes) and real paths, points also off the area
    rng = np.random.default_rng(seed)
    draw = ((lambda n: rng.integers(-1, [w + 1, h + 1], size=(n, 2)).astype(float)) if integer
            else (lambda n: rng.uniform(-1.0, [w, h], size=(n, 2))))
    paths = [drop_repeats(draw(k)) for _ in range(4)]
    ours = sweep_swept(paths, w, h, fov)
    for p, H in zip(paths, ours):
        assert np.abs(H - geos_swept(p, w, h, fov)).max() <= 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_sweep_equals_geos_on_a_large_grid(seed):
    # few short paths on a large grid: the sweep keeps the full cells' keys sorted instead of a
    # mark per cell of every path (its other branch, which the small grids above take)
    rng = np.random.default_rng(seed)
    w, h = 300, 240
    paths = [drop_repeats(rng.uniform(0, 12, size=(4, 2)) + rng.uniform(0, [w - 12, h - 12]))
             for _ in range(2)]
    ours = sweep_swept(paths, w, h, 5)
    for p, H in zip(paths, ours):
        assert H.sum() > 0
        assert np.abs(H - geos_swept(p, w, h, 5)).max() <= 1e-9


@pytest.mark.parametrize("eps", [1e-3, 1e-9, 1e-15, 1e-300])
def test_sweep_is_exact_on_nearly_axis_segments(eps):
    # a steep segment's slope is huge: the chains are written from the square corners so that no
    # large terms cancel (a first version lost 0.15 of a cell at eps = 1e-15)
    for path in ([[2.0, 1.0], [2.0 + eps, 6.3]], [[1.0, 2.0], [6.3, 2.0 + eps]],
                 [[2.0, 6.3], [2.0 - eps, 1.0]], [[0.3, 7.1], [0.3 + eps, 0.2], [6.2, 0.2 + eps]]):
        p = np.array(path)
        assert np.abs(sweep_swept([p], 9, 9, 3)[0] - geos_swept(p, 9, 9, 3)).max() <= 1e-9


def test_sweep_hands_crowded_cells_to_geos(monkeypatch):
    # a fine zig-zag puts many pieces in each cell; pruned (_prune), they fit the sweep. Past
    # SWEEP_MAX_PIECES a path takes the GEOS kernel, the others in its batch not
    ev = importlib.import_module("cbpp_opt.evaluate")
    t = np.linspace(0.0, 6.0, 120)
    zig = np.stack([t, 3.0 + 0.4 * np.sin(9.0 * t)], axis=1)
    plain = np.array([[0.0, 0.0], [6.0, 2.5]])
    exact = np.array(reference_H([[0, 0], [6, Fraction(5, 2)]], 7, 7, 3), float)
    assert len(ev._sweep_cells([zig, plain], 7, 7, 3)[2]) == 0
    for cap in (ev.SWEEP_MAX_PIECES, 2):
        monkeypatch.setattr(ev, "SWEEP_MAX_PIECES", cap)
        assert list(ev._sweep_cells([zig, plain], 7, 7, 3)[2]) == ([] if cap > 2 else [0])
        H = sweep_swept([zig, plain], 7, 7, 3)
        assert np.abs(H[0] - geos_swept(zig, 7, 7, 3)).max() <= 1e-9
        assert np.abs(H[1] - geos_swept(plain, 7, 7, 3)).max() <= 1e-9
        assert np.abs(H[1] - exact).max() <= 1e-9


def _walks(rng, n_paths, w, h, integer):
    """Dense, self-overlapping random walks (steps of about 0.3 cells, or of one or half a grid
    step, in turn)."""
    out = []
    for _ in range(n_paths):
        n = int(rng.integers(8, 60))
        if integer:  # grid steps or half steps: the pieces of grid points span their columns at an
            # odd fov, those of half-grid points at an even one (and the rules then skip them)
            unit = (1.0, 0.5)[len(out) % 2]
            p = np.cumsum(rng.integers(-1, 2, size=(n, 2)), axis=0) * unit + [w // 2, h // 2]
        else:
            p = np.cumsum(rng.normal(0.0, 0.3, size=(n, 2)), axis=0) + [w / 2, h / 2]
        out.append(drop_repeats(np.clip(p, -0.5, [w - 0.5, h - 0.5]).astype(float)))
    return out


@settings(max_examples=40, deadline=None)
@given(w=st.integers(2, 9), h=st.integers(2, 9), fov=st.sampled_from([1, 2, 3, 5]),
       integer=st.booleans(), prune_min=st.sampled_from([2, 6, 10**9]), seed=st.integers(0, 10**6))
def test_pruned_crowded_cells_equal_geos(w, h, fov, integer, prune_min, seed):
    # long paths that cross themselves many times: each cell's pieces pruned (bands merged, pieces
    # inside others dropped) from 2 pieces on, from the default, or never; the union's events
    # filtered; no path handed to GEOS
    ev = importlib.import_module("cbpp_opt.evaluate")
    rng = np.random.default_rng(seed)
    paths = _walks(rng, 3, w, h, integer)
    names = ("PRUNE_MIN", "PRUNE_MAX", "SWEEP_MAX_PIECES", "SPANNING_MAX_PIECES")
    old = [getattr(ev, n) for n in names]
    try:
        for n, v in zip(names, (prune_min, 10**9, 10**9, 10**9)):
            setattr(ev, n, v)
        assert len(ev._sweep_cells(paths, w, h, fov)[2]) == 0
        ours = ev.sweep_swept(paths, w, h, fov)
    finally:
        for n, v in zip(names, old):
            setattr(ev, n, v)
    for p, H in zip(paths, ours):
        assert np.abs(H - geos_swept(p, w, h, fov)).max() <= 1e-9


def _neighbours(rng, path, n, w, h):
    """``n`` copies of ``path``, each with one interior point moved a little, or with a point
    inserted: a batch like that of anyangle's dense search."""
    out = []
    for _ in range(n):
        q = path.copy()
        i = int(rng.integers(1, len(q) - 1))
        if rng.random() < 0.7:
            q[i] = np.clip(q[i] + rng.normal(0.0, 0.2, 2), -0.5, [w - 0.5, h - 0.5])
        else:
            q = np.insert(q, i, (q[i - 1] + q[i]) / 2 + rng.normal(0.0, 0.1, 2), axis=0)
        out.append(drop_repeats(q))
    return out


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("cap", [None, 3])
def test_cells_shared_by_neighbours_are_done_once_and_right(seed, cap, monkeypatch):
    # the neighbours of one path share most of their cells' segments; each such cell is done once
    # and copied. Against GEOS and against each path alone; with a low SWEEP_MAX_PIECES some
    # paths, copies among them, go to GEOS; and with every fingerprint equal (a collision
    # everywhere), the segment-by-segment check keeps the figures right
    ev = importlib.import_module("cbpp_opt.evaluate")
    rng = np.random.default_rng(seed)
    w, h, fov = 9, 8, (1, 3)[seed % 2]
    base = _walks(rng, 1, w, h, integer=False)[0]
    batch = [base] + _neighbours(rng, base, 15, w, h)
    if cap is not None:
        monkeypatch.setattr(ev, "SWEEP_MAX_PIECES", cap)
    shared = ev._shared_cells
    seen = []

    def spy(*args):
        out = shared(*args)
        seen.append(len(out[1]))
        return out

    monkeypatch.setattr(ev, "_shared_cells", spy)
    for fingerprint in (ev._fingerprint, lambda sid, first: np.zeros(len(first), dtype=np.uint64)):
        monkeypatch.setattr(ev, "_fingerprint", fingerprint)
        ours = ev.sweep_swept(batch, w, h, fov)
        for p, H in zip(batch, ours):
            assert np.abs(H - geos_swept(p, w, h, fov)).max() <= 1e-9
            assert np.abs(H - ev.sweep_swept([p], w, h, fov)[0]).max() <= 1e-12
    assert seen[0] > len(batch)  # cells were copied


def _cell_pieces(rng, cells, k):
    """``k`` random pieces in each of ``cells`` cells, (cells * k,) arrays ``(ta, tb, La, Lb, Ua,
    Ub)``: values often on the cell's lines and beyond, lines that cross the row, copies and
    shrunk copies of other pieces (contained ones), bands of full height."""
    grid = np.array([-0.5, 0.0, 0.25, 0.5, 0.75, 1.0, 1.5])
    n = cells * k
    pick = lambda: np.where(rng.random(n) < 0.5, rng.choice(grid, n), rng.uniform(-0.6, 1.6, n))
    ta, tb = np.sort(np.clip(np.stack([pick(), pick()]), 0.0, 1.0), axis=0)
    tb = np.where(tb - ta < 1e-3, np.minimum(ta + 0.25, 1.0), tb)
    ta = np.where(tb - ta < 1e-3, tb - 0.25, ta)
    La, Lb, Ua, Ub = pick(), pick(), pick(), pick()
    La, Ua = np.minimum(La, Ua), np.maximum(La, Ua)
    Lb, Ub = np.minimum(Lb, Ub), np.maximum(Lb, Ub)
    v = [ta, tb, La, Lb, Ua, Ub]
    src = rng.integers(0, k, n) + np.repeat(np.arange(cells) * k, k)  # another piece of the cell
    copy = rng.random(n) < 0.3
    for a in v:
        a[copy] = a[src[copy]]
    shrink = copy & (rng.random(n) < 0.5)  # inside its source: a sub-range, lines moved inwards
    s0, s1 = rng.uniform(0, 0.3, n), rng.uniform(0.7, 1.0, n)
    span = tb - ta
    lo_a = La + (Lb - La) * s0
    lo_b = La + (Lb - La) * s1
    up_a = Ua + (Ub - Ua) * s0
    up_b = Ua + (Ub - Ua) * s1
    ta, tb = np.where(shrink, ta + span * s0, ta), np.where(shrink, ta + span * s1, tb)
    La, Lb = np.where(shrink, lo_a + 0.1 * (up_a - lo_a), La), np.where(shrink, lo_b + 0.1 * (up_b - lo_b), Lb)
    Ua, Ub = np.where(shrink, up_a - 0.1 * (up_a - lo_a), Ua), np.where(shrink, up_b - 0.1 * (up_b - lo_b), Ub)
    band = rng.random(n) < 0.15
    La, Lb = np.where(band, -0.2, La), np.where(band, 0.0, Lb)
    Ua, Ub = np.where(band, 1.0, Ua), np.where(band, 1.3, Ub)
    return ta, tb, La, Lb, Ua, Ub


@pytest.mark.parametrize("k", [2, 5, 9, 17])
def test_pruning_keeps_the_union_of_every_cell(k):
    # _prune alone, on random pieces: each cell's union (by _union_area, unfiltered) is the same
    # with the pieces kept and the merged bands as with all its pieces
    ev = importlib.import_module("cbpp_opt.evaluate")
    rng = np.random.default_rng(k)
    cells = 400
    ta, tb, La, Lb, Ua, Ub = _cell_pieces(rng, cells, k)
    cell = np.repeat(np.arange(cells), k)
    order = rng.permutation(len(cell))  # the indices need not follow the cells' order
    idx = order[np.argsort(cell[order], kind="stable")]
    keep, (bc, ba, bb), full = ev._prune(cell[idx], idx, ta, tb, La, Lb, Ua, Ub)

    def unions(c_of, v):
        n = np.bincount(c_of, minlength=cells)
        m = max(int(n.max()), 1)
        o = np.argsort(c_of, kind="stable")
        pos = np.arange(len(o)) - np.repeat(np.cumsum(n) - n, n)
        pad = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        mats = []
        for a, e in zip(v, pad):
            M = np.full((cells, m), e)
            M[c_of[o], pos] = a[o]
            mats.append(M)
        return ev._union_area(*mats)

    old = ev.FILTER_EVENTS
    try:
        ev.FILTER_EVENTS = 10**9
        before = unions(cell, (ta, tb, La, Lb, Ua, Ub))
        z, u = np.zeros(len(bc)), np.ones(len(bc))
        after = unions(np.concatenate([cell[keep], bc]), tuple(np.concatenate(x) for x in (
            (ta[keep], ba), (tb[keep], bb), (La[keep], z), (Lb[keep], z), (Ua[keep], u), (Ub[keep], u))))
    finally:
        ev.FILTER_EVENTS = old
    after[full] = 1.0
    assert not np.isin(cell[keep], full).any() and len(keep) + len(bc) <= len(cell)
    assert np.abs(after - before).max() <= 1e-12
    if k >= 5:
        assert len(keep) + len(bc) < 0.9 * len(cell)  # it prunes


def test_crowded_cells_past_the_pruning_bound_go_to_geos(monkeypatch):
    # a cell of more than PRUNE_MAX pieces is not pruned (its pairs would take the memory): its
    # path goes to GEOS, the others of the batch stay in the sweep
    ev = importlib.import_module("cbpp_opt.evaluate")
    rng = np.random.default_rng(5)
    crowded = drop_repeats(np.clip(3.3 + np.cumsum(rng.normal(0.0, 0.05, size=(300, 2)), axis=0), 0, 6))
    plain = np.array([[0.0, 0.0], [6.0, 2.5]])
    monkeypatch.setattr(ev, "PRUNE_MAX", 12)
    monkeypatch.setattr(ev, "SWEEP_MAX_PIECES", 10**9)  # the bound alone sends it
    monkeypatch.setattr(ev, "SPANNING_MAX_PIECES", 10**9)
    prune, most = ev._prune, []

    def spy(cell, *rest):
        most.append(int(np.unique(cell, return_counts=True)[1].max()))
        return prune(cell, *rest)

    monkeypatch.setattr(ev, "_prune", spy)
    assert list(ev._sweep_cells([plain, crowded], 7, 7, 3)[2]) == [1]
    assert max(most, default=0) <= 12  # the crowded cells were not pruned
    H = ev.sweep_swept([plain, crowded], 7, 7, 3)
    for p, Hp in zip((plain, crowded), H):
        assert np.abs(Hp - geos_swept(p, 7, 7, 3)).max() <= 1e-9


@pytest.mark.parametrize("fov", [1, 3, 5])
def test_batches_of_grid_nodes_skip_the_rules_of_crowded_cells(fov, monkeypatch):
    # NBE's chromosomes at an odd fov: every piece spans its column, and such cells keep the
    # groups and the cap of the sweep before the pruning, the shared cells and the filtered
    # events, so their figures are those of the sweep without these rules, bit for bit
    ev = importlib.import_module("cbpp_opt.evaluate")
    rng = np.random.default_rng(fov)
    batch = [drop_repeats(rng.integers(0, 9, size=(int(rng.integers(3, 12)), 2)).astype(float)) for _ in range(60)]
    batch += batch[:10]  # equal paths: their cells would be shared
    ours = ev.sweep_swept(batch, 9, 9, fov)
    monkeypatch.setattr(ev, "PRUNE_MIN", 10**9)
    monkeypatch.setattr(ev, "FILTER_EVENTS", 10**9)
    monkeypatch.setattr(ev, "_shared_cells", lambda sel, sk, first, count, *rest: (sel, sk[:0], first[:0]))
    assert np.array_equal(ours, ev.sweep_swept(batch, 9, 9, fov))
    # and their cap: a chromosome flying one leg six times has cells of more than
    # SPANNING_MAX_PIECES pieces, and goes to GEOS as before
    monkeypatch.undo()
    loop = np.array([[1.0, 1.0], [6.0, 3.0]] * 6)
    assert list(ev._sweep_cells([batch[0], loop], 9, 9, fov)[2]) == [1]
    assert np.abs(ev.sweep_swept([loop], 9, 9, fov)[0] - geos_swept(loop, 9, 9, fov)).max() <= 1e-9


@pytest.mark.parametrize("fov", [1, 3])
@pytest.mark.parametrize("path", [
    # one segment flown three times: equal pieces, of which the pruning keeps exactly one
    [[1, 1], [Fraction(9, 2), Fraction(7, 3)], [1, 1], [Fraction(9, 2), Fraction(7, 3)]],
    # a short zig-zag over a longer leg: pieces inside others, bands that overlap
    [[0, 3], [6, Fraction(13, 4)], [5, Fraction(11, 4)], [4, Fraction(13, 4)], [3, Fraction(11, 4)],
     [2, Fraction(13, 4)], [1, 3]],
    # a loop whose legs cross one another inside cells
    [[1, 1], [5, 2], [Fraction(3, 2), 5], [Fraction(9, 2), Fraction(1, 2)], [3, Fraction(11, 2)], [1, 1]],
])
def test_pruned_cells_match_the_exact_reference(fov, path, monkeypatch):
    ev = importlib.import_module("cbpp_opt.evaluate")
    monkeypatch.setattr(ev, "PRUNE_MIN", 2)
    monkeypatch.setattr(ev, "FILTER_EVENTS", 2)
    pts = np.array([[float(x), float(y)] for x, y in path])
    ours = ev.sweep_swept([pts], 7, 7, fov)[0]
    ref = np.array(reference_H(path, 7, 7, fov), dtype=float)
    assert np.abs(ours - ref).max() <= 1e-12


@pytest.mark.parametrize("path", [
    [[0, 0], [6, 3]], [[0.5, 0.25], [3.75, 5.5], [6, 0]], [[1, 1], [1.5, 4], [5, 4.5], [5, 1], [1, 1]],
    [[3, 3], [3, 3]], [[0, 6], [6, 0], [0, 0], [6, 6]],
])
def test_cli_evaluate_agrees_with_reference_to_1e6(path, tmp_path):
    import json
    import subprocess
    import sys
    inst = make_instance(7, 7, pattern="squarel", fov=3, start=(0, 0), goal=(6, 6), moves=8)
    ip, pp = tmp_path / "i.json", tmp_path / "p.json"
    ip.write_text(json.dumps(inst.to_dict()))
    pp.write_text(json.dumps(path))
    out = subprocess.run([sys.executable, "-m", "cbpp_opt.cli", "evaluate", str(ip), str(pp)],
                         capture_output=True, text=True, check=True)
    got = json.loads(out.stdout)["coverage"]
    ref = np.array(reference_H([[Fraction(x), Fraction(y)] for x, y in path], 7, 7, 3), dtype=float)
    assert got == pytest.approx(float((inst.weights * ref).sum()), abs=1e-6)


# --- properties --------------------------------------------------------------------------------

def walk(start, steps, king):
    pts = [start]
    for s in steps:
        d = (KING if king else KING[:4])[s]
        pts.append((pts[-1][0] + d[0], pts[-1][1] + d[1]))
    return pts


walks4 = st.lists(st.integers(0, 3), max_size=25)
walks8 = st.lists(st.integers(0, 7), max_size=25)


@settings(max_examples=60, deadline=None)
@given(walks4, st.sampled_from([1, 3, 5]), st.sampled_from(["squarel", "back_and_forth"]))
def test_lattice_kernel_equals_sweep_on_4_moves(steps, fov, kind):
    inst = make_instance(8, 8, pattern=kind, fov=fov, start=(3, 3), goal=(4, 4))
    p = walk((3, 3), steps, king=False)
    a = swept_fraction(inst, p, kernel="lattice")
    b = swept_fraction(inst, p, kernel="sweep")
    assert np.abs(a - b).max() <= 1e-9
    assert set(np.unique(a)) <= {0.0, 1.0}  # H is 0 or 1 on a 4-lattice


@settings(max_examples=60, deadline=None)
@given(walks8, st.sampled_from([1, 3, 5]))
def test_lattice_kernel_equals_sweep_on_8_moves(steps, fov):
    inst = make_instance(8, 8, pattern="squarel", fov=fov, start=(3, 3), goal=(4, 4), moves=8)
    p = walk((3, 3), steps, king=True)
    a = swept_fraction(inst, p, kernel="lattice")
    b = swept_fraction(inst, p, kernel="sweep")
    assert np.abs(a - b).max() <= 1e-9


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 8), st.floats(-1, 8)), min_size=1, max_size=8),
       st.tuples(st.floats(-1, 8), st.floats(-1, 8)), st.sampled_from([1, 3]))
def test_coverage_bounded_and_monotone_under_extension(path, extra, fov):
    inst = make_instance(7, 7, pattern="back_and_forth", fov=fov, moves=8)
    c0 = evaluate(inst, path).coverage
    c1 = evaluate(inst, path + [extra]).coverage
    assert -1e-12 <= c0 <= inst.weights.sum() + 1e-9
    assert c1 >= c0 - 1e-9
    assert c1 <= inst.weights.sum() + 1e-9


@settings(max_examples=40, deadline=None)
@given(st.lists(walks8, min_size=1, max_size=6))
def test_batch_equals_single(walk_steps):
    inst = make_instance(8, 8, pattern="squarel", start=(3, 3), goal=(3, 3), moves=8,
                         eps_length=12, eps_smoothness=math.pi / 2)
    paths = [np.array(walk((3, 3), s, king=True)) for s in walk_steps]
    bm = lattice_batch(inst, pad_paths(paths))
    eb = evaluate_batch(inst, paths)
    for i, p in enumerate(paths):
        m = evaluate(inst, p)
        assert bm.coverage[i] == pytest.approx(m.coverage, abs=1e-9)
        assert bm.length[i] == pytest.approx(m.length, abs=1e-9)
        assert bm.smoothness[i] == pytest.approx(m.smoothness, abs=1e-9)
        assert bool(bm.feasible[i]) == m.feasible
        assert eb.coverage[i] == pytest.approx(m.coverage, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(w=st.integers(2, 9), h=st.integers(2, 9), fov=st.sampled_from([1, 3, 5]), k=st.integers(0, 6),
       seed=st.integers(0, 10**6))
def test_any_angle_batch_equals_single_paths(w, h, fov, k, seed):
    inst = make_instance(w, h, fov=fov, start=(0, 0), goal=(w - 1, h - 1), moves=8)
    rng = np.random.default_rng(seed)
    paths = [np.vstack([rng.integers(0, [w, h]), rng.uniform(0, [w - 1, h - 1], size=(k, 2)),
                        rng.integers(0, [w, h])]) for _ in range(3)]
    bm = evaluate_batch(inst, paths)
    for p, c in zip(paths, bm.coverage):
        assert c == pytest.approx(evaluate(inst, p, kernel="sweep").coverage, abs=1e-9)


def test_swept_region_with_a_hole():
    # a loop around the centre with fov 1 leaves cell (3, 3) unseen: the union has a hole
    loop = [[0.5, 0.5], [5.5, 0.5], [5.5, 5.5], [0.5, 5.5], [0.5, 0.5]]
    inst = make_instance(7, 7, fov=1, moves=8)
    ours = swept_fraction(inst, loop, kernel="sweep")
    ref = np.array(reference_H([[Fraction(x), Fraction(y)] for x, y in loop], 7, 7, 1), dtype=float)
    assert ours[3, 3] == 0.0 and np.abs(ours - ref).max() <= 1e-9


def test_long_straight_segments_take_the_lattice_kernel():
    p = np.array([[0, 0], [3, 0], [5, 2], [5, 5]], float)
    lat = lattice_points(p)
    assert lat is not None and len(lat) == 9  # 3 + 2 + 3 unit steps
    assert lattice_points(np.array([[0, 0], [2, 1]], float)) is None
    assert lattice_points(np.array([[0, 0], [0.5, 0]], float)) is None


def test_mixed_batch_routes_both_kernels():
    inst = make_instance(7, 7, fov=3, moves=8)
    paths = [[[0, 0], [6, 6]], [[0, 0], [2, 5], [6, 6]], [[0, 0], [0.5, 0.5], [6, 6]]]
    bm = evaluate_batch(inst, paths)
    for i, p in enumerate(paths):
        assert bm.coverage[i] == pytest.approx(evaluate(inst, p).coverage, abs=1e-9)


# --- one feasibility rule, one lattice test -------------------------------------------------------

def _verdicts(inst, paths):
    """The feasibility of every path by each entry point: evaluate, is_feasible, evaluate_batch and,
    for the lattice paths, lattice_batch (None where a path is not one)."""
    single = [evaluate(inst, p) for p in paths]
    cleaned = [drop_repeats(np.asarray(p, float)) for p in paths]
    by_is = [is_feasible(inst, c, m.length, m.smoothness) for c, m in zip(cleaned, single)]
    batch = evaluate_batch(inst, paths).feasible
    lat = [lattice_points(c) for c in cleaned]
    li = [i for i, u in enumerate(lat) if u is not None]
    by_lat = [None] * len(paths)
    if li:
        for i, f in zip(li, lattice_batch(inst, pad_paths([lat[i] for i in li])).feasible):
            by_lat[i] = bool(f)
    return [m.feasible for m in single], by_is, [bool(f) for f in batch], by_lat


def test_every_entry_point_gives_the_same_verdict_for_each_condition():
    inst = make_instance(6, 6, start=(0, 0), goal=(5, 5), eps_length=12, eps_smoothness=math.pi / 2)
    cases = [  # (path, feasible): each infeasible one breaks one condition only
        ([[0, 0], [5, 0], [5, 5]], True),
        ([[0, 0], [2.5, 0.3], [5, 5]], True),  # any-angle
        ([[0, 0], [0, -1], [5, -1], [5, 5]], False),  # outside the area, within the budget
        ([[0, 0], [2.5, -0.2], [5, 5]], False),  # any-angle, outside
        ([[0, 0], [2.5, -1e-10], [5, 5]], True),  # outside by less than the tolerance
        ([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [5, 2], [5, 5]], False),  # 14 > eps_length 12
        ([[0, 0], [4, 0], [3, 1], [3, 5], [5, 5]], False),  # a 3 pi / 4 turn > eps_smoothness
        ([[1, 0], [5, 0], [5, 5]], False),  # does not start at S
        ([[0, 0], [5, 0], [5, 4]], False),  # does not end at G
        ([[3e-9, 0], [5, 0], [5, 5]], False),  # S missed by more than the tolerance
        ([[1e-10, 0], [5, 0], [5, 5]], True),  # S within it
        ([[0, 0], [0, 0], [5, 0], [5, 5], [5, 5]], True),  # repeats are dropped
    ]
    paths = [p for p, _ in cases]
    want = [f for _, f in cases]
    single, by_is, batch, by_lat = _verdicts(inst, paths)
    assert single == want and by_is == want and batch == want
    assert all(f is None or f == w for f, w in zip(by_lat, want))
    assert sum(f is not None for f in by_lat) == 7  # the lattice ones also went through lattice_batch


def _rule(inst, pts, length, smoothness):
    """The contract's rule (sections 2 and 8) written out plainly for one path, the zones by
    shapely."""
    tol = 1e-9
    inside = all(-tol <= x <= inst.width - 1 + tol and -tol <= y <= inst.height - 1 + tol
                 for x, y in pts)
    ends = (max(abs(pts[0][0] - inst.start[0]), abs(pts[0][1] - inst.start[1])) <= tol
            and max(abs(pts[-1][0] - inst.goal[0]), abs(pts[-1][1] - inst.goal[1])) <= tol)
    return (inside and ends and length <= inst.eps_length + tol
            and smoothness <= inst.eps_smoothness + tol
            and not (inst.no_fly and _touches_a_zone(inst, pts)))


def _agree_with_the_rule(inst, specs):
    """King walks from S = (1, 1) (some leaving the area), some on to G = (4, 4), their middle
    point shifted (off the lattice, or by less or more than the tolerance): every entry point
    gives :func:`_rule`'s verdict."""
    paths = []
    for steps, to_goal, shift in specs:
        p = np.array(walk((1, 1), steps, king=True), float)
        if to_goal:
            p = np.vstack([p, [4, 4]])
        p[len(p) // 2] += shift
        paths.append(p)
    single, by_is, batch, by_lat = _verdicts(inst, paths)
    want = [_rule(inst, drop_repeats(p).tolist(), m.length, m.smoothness)
            for p, m in zip(paths, (evaluate(inst, p) for p in paths))]
    assert single == want and by_is == want and batch == want
    assert all(f is None or f == w for f, w in zip(by_lat, want))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(st.integers(0, 7), max_size=12), st.booleans(),
                          st.sampled_from([0.0, 0.4, 1e-10, -1e-10, 3e-9])), min_size=1, max_size=6),
       st.floats(6, 16), st.sampled_from([math.pi / 4, math.pi / 2, 3 * math.pi / 4, math.pi]))
def test_entry_points_agree_with_the_rule_on_random_paths(specs, eps_length, eps_smoothness):
    inst = make_instance(6, 6, start=(1, 1), goal=(4, 4), moves=8, eps_length=eps_length,
                         eps_smoothness=eps_smoothness)
    _agree_with_the_rule(inst, specs)


def _with_zones(inst, cells):
    return instance_from_dict({**inst.to_dict(), "no_fly": cells})


def _touches_a_zone(inst, pts):
    """Whether the polyline touches a closed no-fly cell, by shapely (boundary included)."""
    cells = shapely.union_all([shapely.box(x - 0.5, y - 0.5, x + 0.5, y + 0.5) for x, y in inst.no_fly])
    line = shapely.Point(pts[0]) if len(pts) == 1 else shapely.LineString(pts)
    return bool(shapely.intersects(line, cells))


def test_no_fly_cells_make_a_path_infeasible_at_every_entry_point():
    free = make_instance(5, 5, fov=1, start=(0, 0), goal=(4, 4), eps_length=20, moves=8)
    inst = _with_zones(free, [[2, 2]])
    cases = [
        ([[0, 0], [4, 0], [4, 4]], True),
        ([[0, 0], [4, 4]], False),  # through the cell
        ([[0, 0], [1, 1], [2, 1], [3, 2], [3, 3], [4, 4]], False),  # (2,1)->(3,2) cuts its corner
        ([[0, 0], [1, 0], [1, 1], [2, 1], [3, 1], [3, 3], [4, 4]], True),  # around it, on cell centres
        ([[0, 0], [1.5, 0], [1.5, 4], [4, 4]], False),  # along its boundary x = 1.5
        ([[0, 0], [1.4, 0], [1.4, 4], [4, 4]], True),  # 0.1 beside it
    ]
    paths = [p for p, _ in cases]
    want = [f for _, f in cases]
    single, by_is, batch, by_lat = _verdicts(inst, paths)
    assert single == want and by_is == want and batch == want
    assert all(f is None or f == w for f, w in zip(by_lat, want))
    assert sum(f is not None for f in by_lat) == 4
    assert _verdicts(free, paths)[0] == [True] * len(paths)  # without the zone, all of them
    assert [evaluate(free, p).coverage for p in paths] == [evaluate(inst, p).coverage for p in paths]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.lists(st.integers(0, 7), max_size=10), st.booleans(),
                          st.sampled_from([0.0, 0.4, 0.25])), min_size=1, max_size=5),
       st.sets(st.tuples(st.integers(0, 5), st.integers(0, 5)), max_size=6))
def test_entry_points_agree_with_the_rule_and_shapely_on_random_zones(specs, cells):
    cells = sorted(c for c in cells if c not in ((1, 1), (4, 4)))
    inst = _with_zones(make_instance(6, 6, start=(1, 1), goal=(4, 4), moves=8, eps_length=30),
                       [list(c) for c in cells])
    _agree_with_the_rule(inst, specs)


def test_feasible_batch_is_one_rule_for_int_and_float_points():
    inst = make_instance(4, 4, start=(0, 0), goal=(3, 0), eps_length=3, eps_smoothness=0.0)
    pts = np.array([[[0, 0], [1, 0], [3, 0]], [[0, 0], [0, -1], [3, 0]], [[0, 0], [3, 0], [3, 0]]])
    length, smooth = np.array([3.0, 4.2, 3.0]), np.array([0.0, 1.0, 0.0])
    for arr in (pts, pts.astype(float)):
        assert feasible_batch(inst, arr, length, smooth).tolist() == [True, False, True]
    assert feasible_batch(inst, pts, length + 2e-9, smooth).tolist() == [False, False, False]
    assert feasible_batch(inst, pts, length, smooth + 0.5e-9).tolist() == [True, False, True]


def test_lattice_mask_is_the_lattice_test():
    paths = [[[0, 0], [3, 0], [5, 2], [5, 5]], [[0, 0], [2, 1]], [[0, 0], [0.5, 0]], [[2, 2]],
             [[0, 0], [-4, 4], [-4, -6]]]
    padded = pad_paths([np.array(p, float) for p in paths])
    assert lattice_mask(padded).tolist() == [True, False, False, True, True]
    assert lattice_mask(padded, max_steps=8).tolist() == [True, False, False, True, False]  # 8, 14 steps
    assert [lattice_points(np.array(p, float)) is not None for p in paths] == lattice_mask(padded).tolist()


# --- the kernels by name ------------------------------------------------------------------------

def test_kernels_by_name_and_an_unknown_name_is_an_input_error():
    inst = make_instance(7, 7, fov=3, moves=8)
    path = [[0, 0], [2.5, 1.0], [6, 6]]
    sweep = swept_fraction(inst, path, kernel="sweep")
    assert np.abs(swept_fraction(inst, path, kernel="geos") - sweep).max() <= 1e-9
    assert np.array_equal(swept_fraction(inst, path, kernel="geometric"), sweep)  # the former name
    assert np.array_equal(swept_fraction(inst, path), sweep)  # auto: not a lattice path
    for bad in ("geometrc", "GEOS", "", None, 3):
        with pytest.raises(InputError) as err:
            swept_fraction(inst, path, kernel=bad)
        assert err.value.field == "kernel" and "auto, lattice, sweep, geos" in err.value.message
    with pytest.raises(InputError) as err:
        evaluate(inst, path, kernel="lattices")
    assert err.value.field == "kernel"
    with pytest.raises(InputError) as err:
        swept_fraction(inst, path, kernel="lattice")
    assert err.value.field == "path" and "not a lattice path" in err.value.message


def test_a_batch_of_arrays_is_cleaned_as_path_by_path():
    """evaluate_batch's whole-batch cleaning of numeric arrays (a GA's population) equals
    ``drop_repeats(as_path(p))`` path by path (repeats inside a path and across two paths' seams,
    int and float arrays, one-point paths); a batch with a bad point is refused naming it, as before."""
    from cbpp_opt.evaluate import _cleaned, as_path, drop_repeats

    rng = np.random.default_rng(3)
    for _ in range(200):
        paths = [np.round(rng.random((int(rng.integers(1, 8)), 2)) * 3) for _ in range(int(rng.integers(1, 6)))]
        if rng.random() < 0.3:
            paths = [p.astype(np.int64) for p in paths]
        got, want = _cleaned(paths), [drop_repeats(as_path(p)) for p in paths]
        assert len(got) == len(want)
        assert all(g.dtype == np.float64 and np.array_equal(g, w) for g, w in zip(got, want))
    inst = instance_from_dict({"weights": [[1.0] * 4] * 4, "start": [0, 0], "goal": [3, 3],
                               "eps_length": 10, "eps_smoothness": math.pi})
    bad = [np.array([[0.0, 0.0], [3.0, 3.0]]), np.array([[0.0, 0.0], [np.inf, 1.0], [3.0, 3.0]])]
    with pytest.raises(InputError, match=r"path\[1\]: coordinates must be finite"):
        evaluate_batch(inst, bad)


def test_sweep_equals_geos_for_every_count_of_pieces_in_a_cell(monkeypatch):
    # The sweep groups a cell's pieces by their number (one by its closed form, two and three by
    # inclusion and exclusion, four or more padded into one group) and marks the cells a stretch covers whole
    # by range: every group, even and odd fields of view, single-point paths in the same batch
    # the module (the package's attribute of that name is the function)
    ev = importlib.import_module("cbpp_opt.evaluate")
    seen = set()
    union, piece = ev._union_area, ev._piece_area

    def spy_union(ta, *rest):
        seen.add(ta.shape[1])
        return union(ta, *rest)

    def spy_piece(*args):
        seen.add(1)
        return piece(*args)

    monkeypatch.setattr(ev, "_union_area", spy_union)
    monkeypatch.setattr(ev, "_piece_area", spy_piece)
    rng = np.random.default_rng(11)
    for fov in (1, 2, 3, 4, 5):
        for _ in range(12):
            w, h = (int(v) for v in rng.integers(3, 10, 2))
            paths = [np.array([[rng.uniform(0, w - 1), rng.uniform(0, h - 1)]])]
            for n in (2, 4, 7):
                paths.append(np.c_[rng.integers(0, w, n), rng.integers(0, h, n)].astype(float))
                paths.append(np.c_[rng.uniform(-0.5, w - 0.5, n), rng.uniform(-0.5, h - 0.5, n)])
            paths = [drop_repeats(p) for p in paths]
            for p, H in zip(paths, sweep_swept(paths, w, h, fov)):
                assert np.abs(H - geos_swept(p, w, h, fov)).max() <= 1e-9
    assert {1, 2, 3} <= seen and max(seen) >= 5


def test_infeasibility_names_the_one_condition_each_path_breaks():
    from cbpp_opt.evaluate import infeasibility

    inst = make_instance(6, 6, start=(0, 0), goal=(5, 5), eps_length=12, eps_smoothness=math.pi / 2)
    cases = [([[0, 0], [5, 0], [5, 5]], []),
             ([[0, 0], [0, -1], [5, -1], [5, 5]], ["inside"]),
             ([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [5, 2], [5, 5]], ["length"]),
             ([[0, 0], [4, 0], [3, 1], [3, 5], [5, 5]], ["smoothness"]),
             ([[1, 0], [5, 0], [5, 5]], ["start"]),
             ([[0, 0], [5, 0], [5, 4]], ["goal"])]
    for path, names in cases:
        assert [n for n, _ in infeasibility(inst, path)] == names
        assert evaluate(inst, path).feasible == (not names)
    assert infeasibility(inst, cases[1][0])[0][1].startswith("point [0.0, -1.0] lies outside")
    empty = evaluate_batch(inst, [])  # an empty population: empty figures, no error
    assert empty.coverage.shape == empty.feasible.shape == (0,)
    zoned = instance_from_dict({**inst.to_dict(), "no_fly": [[3, 0]], "min_leg": 2})
    assert [n for n, _ in infeasibility(zoned, [[0, 0], [5, 0], [5, 5]])] == ["no_fly"]
    assert [n for n, _ in infeasibility(zoned, [[0, 0], [1, 0], [1, 5], [5, 5]])] == ["min_leg"]
    got = infeasibility(zoned, [[0, 0], [4, 0], [4, 1], [5, 1], [5, 5]])
    assert [n for n, _ in got] == ["no_fly", "min_leg"]
    assert got[1][1] == "a leg of 1 cells < min_leg 2"


# --- the table of integer steps (NBE's chromosomes) --------------------------------------------------


def _direct(monkeypatch, ev, paths, w, h, fov):
    """``sweep_swept`` with every segment cut by ``_segment_pieces`` itself (no table)."""
    with monkeypatch.context() as m:
        m.setattr(ev, "_stencils", lambda fov: None)
        return ev.sweep_swept(paths, w, h, fov)


@pytest.mark.parametrize("fov", [1, 2, 3, 4, 5, 7])
def test_integer_segments_from_the_table_are_the_segments_own_pieces(monkeypatch, fov):
    # the table shifts a step's pieces to the segment's start and drops the cells off the grid:
    # the same cells and figures as cutting the segment itself, at the borders (points off the
    # area), for steps beyond its squares (17-32 cells) and beyond its reach (> 32: cut directly),
    # with integer and real segments in one path and one batch
    ev = importlib.import_module("cbpp_opt.evaluate")
    ev._stencils.cache_clear()
    rng = np.random.default_rng(fov)
    for w, h in ((7, 5), (12, 12), (45, 40)):
        paths = [rng.integers(-2, [w + 2, h + 2], size=(int(n), 2)).astype(float)
                 for n in rng.integers(1, 8, 12)]
        paths.append(np.array([[0.0, 0.0], [float(w - 1), float(h - 1)], [0.0, float(h - 1)]]))
        mixed = rng.integers(0, [w, h], size=(5, 2)).astype(float)
        mixed[2] += 0.37
        paths += [mixed, rng.uniform(0, [w - 1, h - 1], size=(3, 2))]
        paths = [drop_repeats(p) for p in paths]
        ours = ev.sweep_swept(paths, w, h, fov)
        assert np.abs(ours - _direct(monkeypatch, ev, paths, w, h, fov)).max() <= 1e-12
        for p, H in zip(paths[-3:], ours[-3:]):
            assert np.abs(H - geos_swept(p, w, h, fov)).max() <= 1e-9
    table = ev._stencils(fov)
    assert table.state[0].sum() >= 33 ** 2  # both squares were made
    # a batch of integer paths alone (the sweep's other branch: every segment from the table)
    for w, h in ((6, 9), (30, 25)):
        paths = [drop_repeats(rng.integers(-1, [w + 1, h + 1], size=(int(n), 2)).astype(float))
                 for n in rng.integers(1, 7, 15)]
        ours = ev.sweep_swept(paths, w, h, fov)
        assert np.abs(ours - _direct(monkeypatch, ev, paths, w, h, fov)).max() <= 1e-12
        assert all(np.abs(H - geos_swept(p, w, h, fov)).max() <= 1e-9 for p, H in zip(paths, ours))


def test_the_table_does_not_change_the_figures(monkeypatch):
    # what the table holds (fresh, full of other steps, or started afresh when full) changes no
    # figure by a single bit: a GA's run does not depend on the runs before it in the process
    ev = importlib.import_module("cbpp_opt.evaluate")
    rng = np.random.default_rng(5)
    paths = [rng.integers(0, 20, size=(6, 2)).astype(float) for _ in range(30)]
    ev._stencils.cache_clear()
    fresh = ev.sweep_swept(paths, 20, 20, 3)
    others = [rng.integers(-30, 50, size=(4, 2)).astype(float) for _ in range(30)]
    ev.sweep_swept(others, 20, 20, 3)
    assert np.array_equal(ev.sweep_swept(paths, 20, 20, 3), fresh)
    ev._stencils.cache_clear()
    monkeypatch.setattr(ev, "STENCIL_PIECES", 5000)  # about every batch starts the table afresh
    starts, empty = [], ev._empty_state
    monkeypatch.setattr(ev, "_empty_state", lambda reach: (starts.append(1), empty(reach))[1])
    for batch in (others, paths, others):
        out = ev.sweep_swept(batch, 20, 20, 3)
    assert np.array_equal(out, ev.sweep_swept(others, 20, 20, 3))
    assert np.array_equal(ev.sweep_swept(paths, 20, 20, 3), fresh)
    assert len(starts) >= 3  # restarted (the first state, and at least two fresh ones)
    ev._stencils.cache_clear()


def test_a_table_state_lost_to_another_thread_costs_nothing_but_time():
    # two threads add steps at once: the one whose new state is overwritten still cuts its
    # segments from the state it built (it once read the table again, found its step missing and
    # gave the segment no coverage)
    ev = importlib.import_module("cbpp_opt.evaluate")
    table = ev._Stencils(3)
    table.pieces(np.array([[0, 0]]), np.array([[1, 1]]), 40, 40)
    table.pieces(np.array([[0, 0]]), np.array([[12, 1]]), 40, 40)
    before, add = table.state, ev._Stencils.add

    def racing_add(state, need):  # our state is written, then another thread's (made from before)
        ours = add(table, state, need)
        add(table, before, table.code(np.array([[25, 1]])))
        return ours

    table.add = racing_add
    seg = (np.array([[5, 5]]), np.array([[20, 3]]), 40, 40)
    got = table.pieces(*seg)[1]
    expected = ev._Stencils(3).pieces(*seg)[1]
    assert len(got[0]) == len(expected[0]) > 0
    assert all(np.array_equal(a, b) for a, b in zip(got, expected))


def test_the_batch_entry_points_refuse_what_they_cannot_score():
    """evaluate_batch and lattice_batch given the wrong kinds raised TypeError, AttributeError or
    ValueError, and lattice_batch cut 1.5 to 1 and scored a jump of 3 cells as a unit step."""
    from cbpp_opt.evaluate import evaluate_batch, lattice_batch

    inst = make_instance(6, 6, eps_length=20)
    walk = [[0, 0], [1, 0], [2, 0], [2, 1]]
    for paths in (5, "ab", {"a": 1}, (p for p in [walk])):
        with pytest.raises(InputError) as e:
            evaluate_batch(inst, paths)
        assert e.value.field == "paths"
    for bad in ("x", None, inst.to_dict()):
        for call in (lambda: evaluate_batch(bad, [walk]), lambda: lattice_batch(bad, np.array([walk])),
                     lambda: evaluate(bad, walk)):
            with pytest.raises(InputError) as e:
                call()
            assert e.value.field == "instance"
    as_array = evaluate_batch(inst, np.array([walk, walk]))  # a (P, N, 2) array is P paths
    assert as_array.coverage.tolist() == [evaluate(inst, walk).coverage] * 2
    for points, words in ((np.array([[[0, 0], [1.5, 0], [2, 0]]]), "integer points; path 0, point 1"),
                          (np.array([[[0, 0], [3, 0]]]), "unit steps"),
                          (np.array([[0, 0], [1, 0]]), "shape (P, N, 2)"),
                          (np.zeros((1, 0, 2), dtype=int), "shape (P, N, 2)"),
                          ("abc", "shape (P, N, 2)"),
                          (np.array([[[0, 0], [np.nan, 0]]]), "finite")):
        with pytest.raises(InputError) as e:
            lattice_batch(inst, points)
        assert e.value.field == "points" and words in e.value.message and "\n" not in e.value.message
    ok = lattice_batch(inst, [walk])  # a list of integer points is fine
    assert ok.coverage[0] == evaluate(inst, walk).coverage
    assert lattice_batch(inst, np.array([walk], dtype=float)).coverage[0] == ok.coverage[0]
