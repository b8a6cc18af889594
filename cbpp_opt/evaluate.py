"""The one evaluator: length, smoothness, coverage and feasibility of a path
([contract, section 2][contract-2]).

Every figure the toolkit reports comes from here (paper eq. 3-7, 11):

- ``f_l``: sum of segment lengths (eq. 4-5).
- ``f_s = pi - min_i theta_i`` (eq. 7): the largest turning angle between consecutive non-zero
  segments; 0 for a path with no junction or a straight one.
- ``f_c = sum W * H`` (eq. 3) with ``H`` the exact fraction of each cell swept by the ``fov`` x ``fov``
  square along the path: the union over segments of the convex hull of the squares at its two ends
  (that hull is the Minkowski sum of the segment and the square).

Three exact computations of ``H`` share one entry point, :func:`swept_fraction`, whose ``kernel``
names them (``auto`` picks the lattice kernel for a lattice path, else the sweep):

- *lattice* (integer points, every segment along an axis or a diagonal): an axis step covers whole
  cells; a diagonal step covers the two ``fov`` blocks plus one half of two further cells, two of
  their four quarter triangles each (:func:`cbpp_opt.geometry.half_cells`), so a 4-bit quarter mask
  per cell makes unions exact. This kernel is pure numpy and batched over a whole population
  (:func:`lattice_batch`).
- *sweep* (any real points, the default for non-lattice paths): every hexagon is cut at the cell
  lines into pieces on which its lower and upper chains are straight (:func:`_pieces`); a cell one
  piece spans is covered in full, a cell of one piece gets that piece's area in closed form
  (:func:`_piece_area`), and any other cell the area of the union of its pieces by integrating
  the covered length of vertical lines, which is linear between the pieces' ends and the crossings
  of their lines, so the midpoint rule over those events is exact (:func:`_union_area`; the length
  at a midpoint by inclusion and exclusion for two or three pieces). Pure numpy and batched over a
  population (:func:`sweep_swept`); exact up to floating-point rounding. On NBE's chromosomes
  (grid nodes) every piece spans a whole cell column, and a segment between two integer points
  takes its pieces, and the area of each alone, from a table of the steps ``q - p`` met so far
  (:class:`_Stencils`: a step's pieces are the same wherever it lies, shifted with it). On long,
  self-overlapping paths (anyangle's dense search) a cell is crossed by 10-30 pieces: there the
  pieces a cell does not need are dropped first (:func:`_prune`: bands of full height merged,
  pieces inside another dropped), only the events that bend the covered length are integrated
  over, and a cell that another path of the batch has with the same segments through it is done
  once (:func:`_shared_cells`: the neighbours of one path share most of their cells). Cells whose
  pieces all span their column (NBE's chromosomes at an odd field of view) are left to the rules
  before these: a batch of such paths has the figures it had before, bit for bit.
  ``benchmarks/evaluator.py`` compares the sweep with GEOS.
- *geos* (any real points): the hexagons are built and unioned with shapely (GEOS); the area of the
  union inside every cell follows from its boundary by Green's theorem (:func:`cell_areas`,
  batched; :func:`geos_swept` for one path); exact up to floating-point rounding (about 1e-12 per cell). The sweep hands it the
  paths with a cell that keeps more than :data:`SWEEP_MAX_PIECES` pieces after the pruning (a
  guard: no path measured gets there), or has more than :data:`PRUNE_MAX` to prune, where the
  sweep's work and memory grow with the square of that number or faster.

Feasibility is one rule, :func:`feasible_batch` (no-fly zones and the shortest leg ``min_leg``
included; the legs of a path are :func:`legs`), and "is this a lattice
path" one test, :func:`lattice_mask`: every entry point (:func:`evaluate`, :func:`evaluate_batch`,
:func:`lattice_batch`, :func:`is_feasible`) calls them.

The tests check every kernel against an exact rational-arithmetic reference and against each other.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np
import shapely

from .errors import InputError, brief
from .geometry import POPCOUNT4, half_cells, sweep_reach
from .instance import TOL, Instance, require_instance
from .zones import paths_blocked


@dataclass(frozen=True)
class Metrics:
    """The evaluator's verdict on one path.

    Attributes
    ----------
    coverage : float
        ``f_c``, the weighted swept area (paper eq. 3).
    length : float
        ``f_l``, in cells (eq. 4-5).
    smoothness : float
        ``f_s = pi - min_i theta_i``, in radians (eq. 7).
    feasible : bool
        From S to G, inside the area, within ``eps_length`` and ``eps_smoothness``.
    """

    coverage: float
    length: float
    smoothness: float
    feasible: bool

    def to_dict(self) -> dict:
        return asdict(self)


# --- path handling --------------------------------------------------------------------------------

#: the largest coordinate a path point may have, in cells (beyond the sides of any area, at most
#: 4,000,000 cells): a point beyond it is refused (an InputError naming it), so that the kernels
#: never meet overflowing or absurd numbers. Any point outside the area makes the path
#: infeasible; its coverage stays exact up to floating-point rounding, which grows with the
#: coordinates (the sweep's error stays near 1e-15 per cell up to this bound; GEOS's reaches
#: about 3e-9)
MAX_COORD = 1e7

_NUMBER = (int, float, np.integer, np.floating)


def as_path(value: Any, field: str = "path") -> np.ndarray:
    """Validate a path given as a sequence of ``[x, y]`` points (lists, tuples or numpy arrays of
    Python or numpy numbers, or one ``(n, 2)`` array); returns a float (n, 2) array.

    Raises :class:`InputError` naming ``path`` or the point ``path[i]`` at fault: not a pair of
    numbers, not finite, or a coordinate beyond :data:`MAX_COORD` in absolute value."""
    if isinstance(value, np.ndarray) and value.dtype.kind == "O":
        value = value.tolist()  # an object array: checked point by point
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise InputError(field, f"must be an array of numbers, got dtype {value.dtype}")
        arr = value.astype(np.float64, copy=False)
    else:
        if not isinstance(value, (list, tuple)) or len(value) == 0:
            raise InputError(field, "must be a non-empty list of [x, y] points")
        for i, p in enumerate(value):
            if isinstance(p, np.ndarray):
                p = p.tolist() if p.dtype != bool and p.dtype.kind in "iuf" else None
            if (not isinstance(p, (list, tuple)) or len(p) != 2
                    or any(isinstance(v, (bool, np.bool_)) or not isinstance(v, _NUMBER) for v in p)):
                raise InputError(f"{field}[{i}]", f"must be a pair of numbers [x, y], got {brief(value[i])}")
            if any(abs(v) > MAX_COORD for v in p):  # before float(): a 400-digit integer
                raise InputError(f"{field}[{i}]", f"coordinates must lie within +-{MAX_COORD:.0e} cells, "
                                                  f"got {brief(list(p))}")
        arr = np.array([[float(v) for v in (p.tolist() if isinstance(p, np.ndarray) else p)]
                        for p in value], dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise InputError(field, f"must have shape (n, 2), got {arr.shape}")
    nonfinite, far = _point_faults(arr)
    bad, far = np.flatnonzero(nonfinite), np.flatnonzero(far)
    if bad.size:
        raise InputError(f"{field}[{bad[0]}]", "coordinates must be finite")
    if far.size:
        raise InputError(f"{field}[{far[0]}]", f"coordinates must lie within +-{MAX_COORD:.0e} cells, "
                                               f"got {arr[far[0]].tolist()}")
    return arr


def _point_faults(arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which points (rows of an (n, 2) float array) are not finite, and which lie beyond
    :data:`MAX_COORD`: the checks of :func:`as_path`, also run on a whole batch at once."""
    x, y = arr[:, 0], arr[:, 1]  # by component: a reduction over an axis of 2 costs more
    return ~(np.isfinite(x) & np.isfinite(y)), (np.abs(x) > MAX_COORD) | (np.abs(y) > MAX_COORD)


def _kept(pts: np.ndarray) -> np.ndarray:
    """Which points :func:`drop_repeats` keeps: the first, and each that differs from the one
    before it."""
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = (pts[1:, 0] != pts[:-1, 0]) | (pts[1:, 1] != pts[:-1, 1])
    return keep


def drop_repeats(pts: np.ndarray) -> np.ndarray:
    """Drop repeated consecutive points ([contract, section 2][contract-2])."""
    return pts[_kept(pts)]


def _previous_steps(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a batch of step arrays (P, K, 2): which steps are non-zero (P, K), the index of the last
    non-zero step before each (-1: none), and that step (P, K, 2; step 0 where there is none).
    Zero steps (padding, repeats) are skipped: the turns and the legs both compare a step with it.
    The last two are meant for the non-zero steps only (both users mask by the first): at a zero
    step they may hold anything."""
    nz = (steps[..., 0] != 0) | (steps[..., 1] != 0)  # by component: a reduction over an axis
    k = np.arange(steps.shape[1])                     # of 2 costs numpy far more
    if not (nz[:, 1:] & ~nz[:, :-1]).any():
        # zero steps only after the last non-zero one (a padded batch of walks): the step before
        prev = np.broadcast_to(k - 1, nz.shape)
        a = np.concatenate([np.zeros_like(steps[:, :1]), steps[:, :-1]], axis=1)
        return nz, prev, a
    last = np.maximum.accumulate(np.where(nz, k, -1), axis=1)
    prev = np.concatenate([np.full((steps.shape[0], 1), -1), last[:, :-1]], axis=1)
    return nz, prev, np.take_along_axis(steps, np.maximum(prev, 0)[..., None], axis=1)


def _turns(steps: np.ndarray) -> np.ndarray:
    """Turning angle (pi - theta) at every junction of a batch of step arrays (P, K, 2).

    Zero steps (padding, repeats) are skipped: a step turns against the last non-zero step before
    it. Returns (P, K) with 0 where there is no junction.
    """
    nz, prev, a = _previous_steps(steps)
    has = nz & (prev >= 0)
    cross = a[..., 0] * steps[..., 1] - a[..., 1] * steps[..., 0]
    dot = a[..., 0] * steps[..., 0] + a[..., 1] * steps[..., 1]
    return np.where(has, np.arctan2(np.abs(cross), dot), 0.0)


# --- legs: the straight runs of a path -----------------------------------------------------------

#: two consecutive segments go straight on (they lie in one leg) when they point the same way and
#: the sine of their turn is at most this: relative to the two segments' lengths, so that a cluster
#: of nearly repeated points, whose turns are real however short its segments, is no leg of its own
STRAIGHT_SINE = 1e-12


def _leg_starts(steps: np.ndarray) -> np.ndarray:
    """Which steps of a batch of step arrays (P, K, 2) begin a leg, a bool array (P, K): a non-zero
    step after no non-zero step, or one that does not go straight on (:data:`STRAIGHT_SINE`) from
    the last non-zero step before it. Zero steps (padding, repeats) begin none."""
    nz, prev, a = _previous_steps(steps)
    cross = a[..., 0] * steps[..., 1] - a[..., 1] * steps[..., 0]
    dot = a[..., 0] * steps[..., 0] + a[..., 1] * steps[..., 1]
    straight = ((np.abs(cross) <= STRAIGHT_SINE * np.hypot(a[..., 0], a[..., 1])
                 * np.hypot(steps[..., 0], steps[..., 1])) & (dot > 0))
    return nz & ((prev < 0) | ~straight)


def legs(path: Any) -> np.ndarray:
    """The legs of a path: its points with the repeated ones dropped and the interior ones where it
    goes straight on (:data:`STRAIGHT_SINE`) left out, shape (n, 2) float.

    A *leg* is a maximal run of consecutive collinear, same-direction segments; the points returned
    are the ends of the legs, so leg ``i`` runs from point ``i`` to point ``i + 1`` (the same
    polyline: the same swept area, length and turns). A reversal (U-turn) ends a leg: two legs. A
    path of one point (S = G) has no leg. The one statement of "the legs of a path": the
    ``min_leg`` rule (:func:`shortest_leg`), the mission formats' waypoints
    (:mod:`cbpp_opt.export`) and ``refine``'s start (:func:`cbpp_opt.methods.refine.simplify`).

    Examples
    --------
    >>> legs([[0, 0], [1, 0], [2, 0], [2, 0], [2, 1], [2, 0]]).tolist()
    [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 0.0]]
    """
    pts = drop_repeats(np.asarray(path, dtype=np.float64).reshape(-1, 2))
    if len(pts) < 3:
        return pts
    start = _leg_starts(np.diff(pts, axis=0)[None])[0]
    return pts[np.concatenate(([0], np.flatnonzero(start[1:]) + 1, [len(pts) - 1]))]


def shortest_leg(points: np.ndarray) -> np.ndarray:
    """The length of the shortest leg (:func:`legs`) of every path of a padded batch (P, N, 2)
    (:func:`pad_paths`: the repeated points add no leg), an array (P,); ``inf`` for a path
    without a leg (one point)."""
    steps = np.diff(np.asarray(points, dtype=np.float64), axis=1)
    P, K = steps.shape[:2]
    if K == 0:
        return np.full(P, np.inf)
    start = _leg_starts(steps)
    leg = np.maximum(np.cumsum(start, axis=1) - 1, 0)  # zero steps before the first leg add 0
    flat = (np.arange(P)[:, None] * K + leg).ravel()
    total = np.bincount(flat, weights=np.hypot(steps[..., 0], steps[..., 1]).ravel(),
                        minlength=P * K).reshape(P, K)
    real = np.arange(K)[None, :] < start.sum(axis=1)[:, None]
    return np.where(real, total, np.inf).min(axis=1)


def short_legs(instance: Instance, points: np.ndarray) -> np.ndarray:
    """Which paths of a padded batch (P, N, 2) have a leg shorter than ``instance.min_leg`` (to
    :data:`~cbpp_opt.instance.TOL`), a bool array (P,): the ``min_leg`` rule of
    :func:`feasible_batch`, which NBE also uses to reject its candidates. All False when
    ``min_leg`` is 0, computed then not at all."""
    if not instance.min_leg:
        return np.zeros(len(points), dtype=bool)
    return shortest_leg(points) < instance.min_leg - TOL


def merge_short_legs(path: Any, min_leg: float) -> np.ndarray:
    """A path with the ends of ``path`` whose every segment, hence every leg, is at least
    ``min_leg`` long: the ends of its legs (:func:`legs`), each dropped that lies closer than
    ``min_leg`` to the last one kept, then the last ones kept dropped while G is closer than
    ``min_leg`` to them. A path whose legs are all long enough comes back as its legs (the same
    polyline); otherwise chords replace the short legs, so the length never grows, while the turns
    and the swept area change (the caller scores the result). Only S and G are left when no leg
    fits; that path is feasible only if ``|S G| >= min_leg``."""
    pts = legs(path)
    if min_leg <= 0 or len(pts) < 2:
        return pts
    keep = [pts[0]]
    for p in pts[1:-1]:
        if math.hypot(*(p - keep[-1])) >= min_leg:
            keep.append(p)
    while len(keep) > 1 and math.hypot(*(pts[-1] - keep[-1])) < min_leg:
        keep.pop()
    keep.append(pts[-1])
    return legs(np.array(keep))


def path_length(pts: np.ndarray) -> float:
    """``f_l`` (paper eq. 4-5)."""
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0


def path_smoothness(pts: np.ndarray) -> float:
    """``f_s = pi - min theta_i`` (paper eq. 7)."""
    if len(pts) < 3:
        return 0.0
    return float(_turns(np.diff(pts, axis=0)[None])[0].max())


# --- coverage: the lattice kernel ------------------------------------------------------------------

def lattice_mask(points: np.ndarray, max_steps: float = np.inf) -> np.ndarray:
    """Which paths of a batch (P, N, 2) are lattice paths: integer points, every segment along an
    axis or a diagonal, at most ``max_steps`` unit steps in all; a bool array (P,).

    The one test of "is this a lattice path". Paths padded by repeating their last point
    (:func:`pad_paths`) are judged as they are: a zero step is along an axis and adds no step.
    """
    d = np.abs(np.diff(points, axis=1))
    return (np.all(points == np.round(points), axis=(1, 2))
            & np.all((d[..., 0] == 0) | (d[..., 1] == 0) | (d[..., 0] == d[..., 1]), axis=1)
            & (np.maximum(d[..., 0], d[..., 1]).sum(axis=1) <= max_steps))


def lattice_points(pts: np.ndarray) -> np.ndarray | None:
    """Unit-step integer points equivalent to ``pts``, or None if ``pts`` is not a lattice path
    (:func:`lattice_mask`)."""
    return _unit_points(pts) if lattice_mask(pts[None])[0] else None


def _unit_points(pts: np.ndarray) -> np.ndarray:
    """The unit-step integer points of a lattice path ``pts`` (n, 2).

    A segment between integer points along an axis or a diagonal sweeps the same area as its unit
    steps (the Minkowski sum distributes over the union of sub-segments), so it is split into them.
    """
    p = pts.astype(np.int64)
    d = np.diff(p, axis=0)
    n = np.abs(d).max(axis=1)
    if np.all(n <= 1):
        return p
    unit = np.sign(d)
    seg = np.repeat(np.arange(len(d)), n)
    offs = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + 1
    return np.concatenate([p[:1], p[seg] + unit[seg] * offs[:, None]])


#: a lattice path of more unit steps than this (a segment reaching far outside the area) is
#: scored by the sweep kernel instead, which is as exact and whose work does not grow with it
LATTICE_MAX_STEPS = 2_000_000


def _dilate(a: np.ndarray, m: int, axis: int) -> np.ndarray:
    """Boolean dilation of ``a`` by ``m`` cells both ways along ``axis``."""
    if m == 0:
        return a
    out = a.copy()
    n = a.shape[axis]
    if m <= 4:  # a few shifted ORs beat a running sum for the usual small fields of view
        for k in range(1, min(m, n - 1) + 1):
            lo = [slice(None)] * a.ndim
            hi = [slice(None)] * a.ndim
            lo[axis], hi[axis] = slice(0, n - k), slice(k, n)
            out[tuple(lo)] |= a[tuple(hi)]
            out[tuple(hi)] |= a[tuple(lo)]
        return out
    c = np.cumsum(a, axis=axis, dtype=np.int32)
    c = np.moveaxis(np.pad(c, [(0, 0)] * axis + [(m + 1, m)] + [(0, 0)] * (a.ndim - axis - 1),
                           mode="edge"), axis, -1)
    c[..., : m + 1] = 0  # the leading pad holds no sum
    win = c[..., 2 * m + 1: 2 * m + 1 + n] - c[..., :n]
    return np.moveaxis(win > 0, -1, axis)


def lattice_swept(points: np.ndarray, width: int, height: int, fov: int) -> np.ndarray:
    """Exact ``H`` for a batch of unit-step lattice paths, points (P, N, 2) int -> (P, height, width).

    Paths of different lengths are padded by repeating their last point (a zero step sweeps
    nothing new). Moves must be 4- or 8-neighbour steps or zero. The work is done on the grid
    plus a margin of ``sweep_reach(m, 8) = m + 1`` cells (a centre or half cell beyond it cannot
    reach the grid); where that canvas would be too large (:func:`_lattice_pad`), only as wide as
    the farthest point outside the grid needs: none for paths inside it, whatever the field of view.
    """
    P, N, _ = points.shape
    m = (fov - 1) // 2
    pad = _lattice_pad(points, width, height, m)
    cw, ch = width + 2 * pad, height + 2 * pad
    px, py = points[..., 0] + pad, points[..., 1] + pad
    pid = np.broadcast_to(np.arange(P)[:, None], (P, N))
    ok = (px >= 0) & (px < cw) & (py >= 0) & (py < ch)
    centres = np.zeros((P, ch, cw), dtype=bool)
    centres.ravel()[((pid * ch + py) * cw + px)[ok]] = True  # flat: faster than three indices
    full = _dilate(_dilate(centres, m, 1), m, 2)

    d = np.diff(points, axis=1)
    diag = (d[..., 0] != 0) & (d[..., 1] != 0)
    if diag.any():
        p_i = pid[:, :-1][diag]
        x0, y0 = px[:, :-1][diag], py[:, :-1][diag]
        sx, sy = d[..., 0][diag], d[..., 1][diag]
        # the two half cells of each diagonal step and their quarter masks
        (c1x, c1y, k1a, k1b), (c2x, c2y, k2a, k2b) = half_cells(x0, y0, sx, sy, m)
        cx, cy = np.concatenate([c1x, c2x]), np.concatenate([c1y, c2y])
        bits = np.concatenate([(1 << k1a) | (1 << k1b), (1 << k2a) | (1 << k2b)]).astype(np.uint8)
        pp = np.concatenate([p_i, p_i])
        inside = (cx >= 0) & (cx < cw) & (cy >= 0) & (cy < ch)
        cx, cy, bits, pp = cx[inside], cy[inside], bits[inside], pp[inside]
        quarters = np.zeros((P, ch, cw), dtype=np.uint8)
        for k in range(4):  # one bit at a time: a cell repeated in the index gets it once
            sel = (bits & (1 << k)) != 0
            quarters[pp[sel], cy[sel], cx[sel]] |= 1 << k
        h = np.where(full, 1.0, POPCOUNT4[quarters] / 4.0)
    else:
        h = full.astype(np.float64)
    return h[:, pad: pad + height, pad: pad + width]


def _lattice_pad(points: np.ndarray, width: int, height: int, m: int) -> int:
    """The margin of the dense lattice kernel's canvas: ``m + 1`` (every centre or half cell that
    can reach the grid), unless that canvas would exceed :data:`DENSE_CELLS` cells for the batch
    (a field of view far larger than the grid); then only as wide as the farthest point outside
    the grid needs (Chebyshev), which gives the same ``H``."""
    reach = sweep_reach(m, 8)
    if points.shape[0] * (height + 2 * reach) * (width + 2 * reach) <= DENSE_CELLS or points.size == 0:
        return reach if points.size else 0
    x, y = points[..., 0], points[..., 1]
    out = max(int(-x.min()), int(x.max()) - (width - 1), int(-y.min()), int(y.max()) - (height - 1), 0)
    return min(out, reach)


#: most grid cells (paths times canvas cells) the dense kernels hold at once; a larger batch is
#: scored in chunks, or sparsely (cells near the path only), so that memory stays bounded on large
#: grids (a 2000 x 2000 grid: one path per chunk)
DENSE_CELLS = 1 << 22


def _lattice_coverage_sparse(points: np.ndarray, weights: np.ndarray, fov: int) -> np.ndarray:
    """``f_c`` of unit-step lattice paths (P, N, 2) from the cells near them only: the same union
    of blocks and quarter masks as :func:`lattice_swept`, held as sorted cell keys (work and memory
    ``P N fov^2`` instead of ``P`` grids)."""
    P, N, _ = points.shape
    h, w = weights.shape
    cells = h * w
    m = (fov - 1) // 2
    W = weights.ravel()
    x, y = points[..., 0], points[..., 1]
    pid = np.broadcast_to(np.arange(P)[:, None], (P, N))
    near = (x >= -m) & (x < w + m) & (y >= -m) & (y < h + m)
    cw = w + 2 * m
    c = np.unique((pid[near] * (h + 2 * m) + y[near] + m) * cw + x[near] + m)  # distinct centres
    cp, rest = np.divmod(c, (h + 2 * m) * cw)
    cy, cx = np.divmod(rest, cw)
    cy, cx = cy - m, cx - m
    o = np.arange(-m, m + 1)
    k = len(o)
    bx = np.broadcast_to(cx[:, None, None] + o[None, None, :], (len(c), k, k)).reshape(len(c), k * k)
    by = np.broadcast_to(cy[:, None, None] + o[None, :, None], (len(c), k, k)).reshape(len(c), k * k)
    inside = (bx >= 0) & (bx < w) & (by >= 0) & (by < h)
    full = np.unique((np.broadcast_to(cp[:, None], bx.shape)[inside] * cells + by[inside] * w + bx[inside]))
    cov = np.bincount(full // cells, weights=W[full % cells], minlength=P).astype(np.float64)
    d = np.diff(points, axis=1)
    diag = (d[..., 0] != 0) & (d[..., 1] != 0)
    if diag.any():
        p_i = pid[:, :-1][diag]
        x0, y0 = x[:, :-1][diag], y[:, :-1][diag]
        (c1x, c1y, k1a, k1b), (c2x, c2y, k2a, k2b) = half_cells(x0, y0, d[..., 0][diag], d[..., 1][diag], m)
        qx, qy = np.concatenate([c1x, c2x]), np.concatenate([c1y, c2y])
        bits = np.concatenate([(1 << k1a) | (1 << k1b), (1 << k2a) | (1 << k2b)]).astype(np.uint8)
        pp = np.concatenate([p_i, p_i])
        ok = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
        key = pp[ok] * cells + qy[ok] * w + qx[ok]
        bits = bits[ok]
        order = np.argsort(key, kind="stable")
        key, bits = key[order], bits[order]
        if len(key):
            first = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
            key, bits = key[first], np.bitwise_or.reduceat(bits, first)
            part = ~np.isin(key, full, assume_unique=True)
            key, bits = key[part], bits[part]
            cov += np.bincount(key // cells, weights=W[key % cells] * POPCOUNT4[bits] / 4.0,
                               minlength=P)
    return cov


def lattice_coverage(points: np.ndarray, weights: np.ndarray, fov: int) -> np.ndarray:
    """``f_c`` of a batch of unit-step lattice paths (P, N, 2) int (padded): the dense kernel
    (:func:`lattice_swept`) in chunks of at most :data:`DENSE_CELLS` cells, or the sparse one where
    the paths touch fewer cells than the grid has (long grids, short fields of view); the two
    are the same union of blocks and quarters."""
    points = np.asarray(points, dtype=np.int64)
    P, N, _ = points.shape
    h, w = weights.shape
    m = (fov - 1) // 2
    pad = _lattice_pad(points, w, h, m)
    canvas = (h + 2 * pad) * (w + 2 * pad)
    if P * canvas <= DENSE_CELLS:  # small instances: one dense batch
        return np.einsum("pyx,yx->p", lattice_swept(points, w, h, fov), weights)
    sparse = 4 * N * (2 * m + 1) ** 2 < canvas
    per = max(1, (DENSE_CELLS // max(4 * N * (2 * m + 1) ** 2, 1)) if sparse else DENSE_CELLS // canvas)
    out = np.empty(P)
    for a in range(0, P, per):
        chunk = points[a: a + per]
        out[a: a + per] = (_lattice_coverage_sparse(chunk, weights, fov) if sparse else
                           np.einsum("pyx,yx->p", lattice_swept(chunk, w, h, fov), weights))
    return out


# --- coverage: the GEOS kernel ----------------------------------------------------------------------

def swept_region(pts: np.ndarray, fov: int) -> shapely.Geometry:
    """The area swept by the ``fov`` square along the polyline ``pts`` (a shapely geometry)."""
    h = fov / 2.0
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    if len(pts) == 1:
        return shapely.Polygon(pts[0] + corners)
    ends = np.concatenate([pts[:-1, None, :] + corners, pts[1:, None, :] + corners], axis=1)
    hulls = shapely.convex_hull(shapely.multipoints(ends))
    return shapely.union_all(hulls)


#: integer lines beyond the grid (in cells) at which :func:`cell_areas` still splits the edges:
#: more than any field of view reaches, so paths in the area are split exactly as at every line
SPLIT_MARGIN = 8192


def cell_areas(regions: Sequence[shapely.Geometry], width: int, height: int) -> np.ndarray:
    """Area of each region inside each cell, (P, height, width), by Green's theorem.

    With coordinates shifted by 1/2 (cell ``(x, y)`` is ``[x, x+1] x [y, y+1]``), the area of a
    polygon inside a cell is the sum, over its boundary pieces in that cell's row, of
    ``dy * (the part of [x, x+1] right of the piece)``, signed by the ring's orientation (holes
    subtract). Every edge is split at the integer lines so that each piece lies in one cell; a piece
    of column ``c`` adds ``dy (c + 1 - x_mid)`` to its cell (exact, the piece is straight) and ``dy``
    to every cell right of it (one running sum). Exact up to floating-point rounding.
    """
    P = len(regions)
    H = np.zeros((P, height, width + 1))
    polys, pidx = shapely.get_parts(np.asarray(regions, dtype=object), return_index=True)
    if len(polys) == 0:
        return H[..., :width]
    rings, ridx = shapely.get_rings(polys, return_index=True)
    first = np.concatenate([[0], np.cumsum(shapely.get_num_interior_rings(polys) + 1)[:-1]])
    exterior = np.zeros(len(rings), dtype=bool)
    exterior[first] = True
    xy, cidx = shapely.get_coordinates(rings, return_index=True)
    xy = xy + 0.5
    same = cidx[1:] == cidx[:-1]  # consecutive coordinates of one ring form an edge
    e_ring = cidx[:-1][same]
    x0, y0, x1, y1 = xy[:-1, 0][same], xy[:-1, 1][same], xy[1:, 0][same], xy[1:, 1][same]
    area2 = np.bincount(e_ring, weights=x0 * y1 - x1 * y0, minlength=len(rings))
    e_sign = (np.where(exterior, -1.0, 1.0) * np.sign(area2))[e_ring]
    e_path = pidx[ridx[e_ring]]
    # split every edge at the integer x and y lines strictly inside it
    # (only the lines up to SPLIT_MARGIN beyond the grid: a piece farther out adds nothing but its
    # dy to the cells right of it, whatever its length, so an edge reaching 1e9 stays cheap)
    ts, owners = [np.zeros(len(x0)), np.ones(len(x0))], [np.arange(len(x0))] * 2
    for a0, a1, top in ((x0, x1, width), (y0, y1, height)):
        k0 = np.maximum(np.floor(np.minimum(a0, a1)) + 1, -SPLIT_MARGIN)
        k1 = np.minimum(np.ceil(np.maximum(a0, a1)), top + SPLIT_MARGIN + 1)
        n = np.maximum(k1 - k0, 0).astype(np.int64)
        if n.sum():
            own = np.repeat(np.arange(len(x0)), n)
            k = k0[own] + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
            ts.append((k - a0[own]) / (a1[own] - a0[own]))
            owners.append(own)
    t, own = np.concatenate(ts), np.concatenate(owners)
    order = np.lexsort((t, own))
    t, own = t[order], own[order]
    ok = own[1:] == own[:-1]
    e, ta, tb = own[:-1][ok], t[:-1][ok], t[1:][ok]
    dx, dy_e = x1[e] - x0[e], y1[e] - y0[e]
    xm = x0[e] + 0.5 * (ta + tb) * dx
    ym = y0[e] + 0.5 * (ta + tb) * dy_e
    dy = (tb - ta) * dy_e * e_sign[e]
    row, col = np.floor(ym).astype(np.int64), np.floor(xm).astype(np.int64)
    keep = (row >= 0) & (row < height) & (col < width) & (dy != 0)
    row, col, dy, xm, p = row[keep], col[keep], dy[keep], xm[keep], e_path[e][keep]
    inside = col >= 0
    np.add.at(H, (p[inside], row[inside], col[inside]), dy[inside] * (col[inside] + 1 - xm[inside]))
    right = np.zeros_like(H)
    np.add.at(right, (p, row, np.clip(col + 1, 0, width)), dy)
    H += np.cumsum(right, axis=2)
    return np.clip(H[..., :width], 0.0, 1.0)


def geos_swept(pts: np.ndarray, width: int, height: int, fov: int) -> np.ndarray:
    """Exact ``H`` (height, width) of one any-angle path by the GEOS kernel (shapely's union of
    :func:`swept_region`, then :func:`cell_areas`)."""
    return cell_areas([swept_region(pts, fov)], width, height)[0]


# --- coverage: the column-sweep kernel ---------------------------------------------------------------

#: most pieces of one cell, after :func:`_prune`, the sweep integrates; a path with a cell of more
#: goes to the GEOS kernel instead (a guard: the dense search's paths of up to 60 points keep at
#: most 20, random walks of 200 points in a 7 x 7 area 15)
SWEEP_MAX_PIECES = 32
#: the same for a batch all of whose cells are left to the rules before the pruning (pieces that
#: all span their column: NBE's chromosomes at an odd field of view), as before it
SPANNING_MAX_PIECES = 8


#: integer segments (both ends on integer points) of at most this many cells along each axis take
#: their pieces from :class:`_Stencils`, the table of the pieces of each step ``q - p``
STENCIL_REACH = 32
#: the table's steps are made a square at a time: the first step of at most 8 cells along each
#: axis brings all those of at most 8 (1-2 ms), the first of 9-16 all those of at most 16 (6-13
#: ms); longer ones come one by one
STENCIL_SQUARES = (8, 16)
#: most pieces :class:`_Stencils` holds for one field of view; past it, it starts afresh with the
#: steps in use. Every step within the reach holds about 250,000 pieces together (25 MB with
#: their offsets and full runs), whatever the field of view, so this is a guard
STENCIL_PIECES = 1 << 18


def _empty_state(reach: int) -> tuple:
    """A :class:`_Stencils` state that holds no step."""
    side = (2 * reach + 1) ** 2
    return (np.zeros(side, dtype=bool), *np.zeros((4, side), dtype=np.int64), np.zeros((9, 0)),
            np.zeros((2, 0), dtype=np.int64), np.zeros((3, 0), dtype=np.int64))


class _Stencils:
    """The pieces (:func:`_segment_pieces`) of the integer steps met so far, for one field of view.

    A segment from an integer point ``p`` to an integer point ``q`` is cut at the cell lines (the
    integer lines shifted by 1/2) into the same pieces, in their cells' own coordinates, wherever it
    lies: only its cells move with ``p``, and the grid clips some of them away. (Every break point
    ``p + 1/2 +- fov/2`` of the columns is an integer or a half-integer, exact at any position, so
    the columns and the pieces' ends ``ta``, ``tb`` are the same; the rows clip by whole rows.) So
    the pieces of a step ``d = q - p`` are made once, by :func:`_segment_pieces` itself on the
    segment from a point far inside a grid large enough, each with its area alone
    (:func:`_piece_area`), and every later segment of that step takes them from the table: its
    cells shifted by ``p``, those off the grid dropped (which is all the clipping in
    :func:`_segment_pieces` does). NBE's chromosomes (grid nodes) are made of such segments.

    The figures are those of :func:`_segment_pieces` up to rounding: its chains round at the size
    of the coordinates, the table's at the canonical position (3.6e-15 on small grids; on a grid
    3,000 cells tall the direct figures are off by 2e-13, the table's are not). They do not depend
    on what else the table holds. The table changes by whole new states (:attr:`state`, one
    tuple): a caller works from the one state it read or built, so another thread's change never
    leaves it half a table, and a change lost to another thread's is made again when needed.
    """

    def __init__(self, fov: int, reach: int = STENCIL_REACH):
        self.fov, self.h, self.reach = fov, fov / 2.0, reach
        self.margin = reach + int(math.ceil(self.h)) + 2  # the canonical p: (margin, margin)
        #: (known, pstart, pcount, fstart, fcount, part, offsets, full): per step, whether it is in
        #: the table, its first piece and full run and how many; per piece, ``part`` = (drow,
        #: dcol, ta, tb, La, Lb, Ua, Ub, its area alone) and ``offsets`` = (drow, dcol) as
        #: integers; per full run, ``full`` = (drow0, drow1, dcol)
        self.state = _empty_state(reach)

    def code(self, d: np.ndarray) -> np.ndarray:
        """The table index of each integer step ``d`` (n, 2), each coordinate within the reach."""
        return (d[:, 0] + self.reach) * (2 * self.reach + 1) + (d[:, 1] + self.reach)

    def add(self, state: tuple, need: np.ndarray) -> tuple:
        """``state`` with the steps ``need`` (distinct codes) in it, as a new state, which also
        becomes :attr:`state`; if it would hold more than :data:`STENCIL_PIECES`, a fresh state
        with ``need`` alone."""
        known, pstart, pcount, fstart, fcount, part, _, full = state
        codes = need[~known[need]]
        side = 2 * self.reach + 1
        d = np.stack([codes // side, codes % side], axis=1).astype(np.float64) - self.reach
        m = self.margin
        p = np.full((len(codes), 2), m + 0.5)
        (fseg, f0, f1, fcol), (seg, row, col, *lines) = _segment_pieces(p, p + d, self.h, 2 * m + 1, 2 * m + 1)
        if part.shape[1] and part.shape[1] + len(seg) > STENCIL_PIECES:
            return self.add(_empty_state(self.reach), need)
        order, fo = np.argsort(seg, kind="stable"), np.argsort(fseg, kind="stable")
        lines = [v[order] for v in lines]
        n_part, n_full = np.bincount(seg, minlength=len(codes)), np.bincount(fseg, minlength=len(codes))
        known, pstart, pcount, fstart, fcount = (a.copy() for a in (known, pstart, pcount, fstart, fcount))
        pstart[codes] = part.shape[1] + np.cumsum(n_part) - n_part
        fstart[codes] = full.shape[1] + np.cumsum(n_full) - n_full
        pcount[codes], fcount[codes], known[codes] = n_part, n_full, True
        new = np.stack([row[order] - m, col[order] - m, *lines, _piece_area(*lines)])
        part = np.concatenate([part, new], axis=1)
        full = np.concatenate([full, np.stack([f0[fo] - m, f1[fo] - m, fcol[fo] - m])], axis=1)
        self.state = state = (known, pstart, pcount, fstart, fcount, part, part[:2].astype(np.int64), full)
        return state

    def pieces(self, p: np.ndarray, d: np.ndarray, width: int, height: int):
        """:func:`_segment_pieces` of the integer segments from ``p`` (integer points, not shifted)
        by the steps ``d`` (within the reach), from the table. Returns ``(full, pieces, areas)``:
        ``full`` and ``pieces`` as :func:`_segment_pieces` gives them, and the area of each piece
        alone."""
        d = d.astype(np.int64)
        code = self.code(d)
        state = self.state
        unknown = ~state[0][code]
        if unknown.any():
            need = np.unique(code)
            norm = np.abs(d[unknown]).max(axis=1)
            fit = norm[norm <= STENCIL_SQUARES[-1]]
            if fit.size:  # every step of the smallest square that holds them
                square = next(s for s in STENCIL_SQUARES if fit.max() <= s)
                r = np.arange(-square, square + 1)
                need = np.union1d(self.code(np.stack(np.meshgrid(r, r), axis=-1).reshape(-1, 2)), need)
            state = self.add(state, need)
        _, pstart, pcount, fstart, fcount, part, offsets, full = state
        px, py = p[:, 0].astype(np.int64), p[:, 1].astype(np.int64)
        # (np.take along the table's rows: several times faster than fancy indexing here)
        seg, gid = _ranges(pstart[code], pstart[code] + pcount[code])
        drow, dcol = np.take(offsets, gid, axis=1)
        row, col = np.take(py, seg) + drow, np.take(px, seg) + dcol
        keep = np.flatnonzero((row >= 0) & (row < height) & (col >= 0) & (col < width))
        seg, gid, row, col = seg[keep], gid[keep], row[keep], col[keep]
        fseg, fi = _ranges(fstart[code], fstart[code] + fcount[code])
        r0, r1, c = np.take(full, fi, axis=1)
        y = np.take(py, fseg)
        r0, r1, c = np.maximum(r0 + y, 0), np.minimum(r1 + y, height), c + np.take(px, fseg)
        fk = np.flatnonzero((r1 > r0) & (c >= 0) & (c < width))
        *lines, area = np.take(part[2:], gid, axis=1)
        return (fseg[fk], r0[fk], r1[fk], c[fk]), (seg, row, col, *lines), area


@functools.lru_cache(maxsize=8)
def _stencils(fov: int) -> _Stencils:
    """The :class:`_Stencils` table of a field of view, kept for the process (the last 8 fields of
    view used)."""
    return _Stencils(fov)


def _pieces(paths: Sequence[np.ndarray], fov: int, width: int, height: int):
    """The hexagon pieces of a batch of paths, cut at every cell boundary.

    Coordinates are shifted by 1/2, so cell ``(c, r)`` is ``[c, c+1] x [r, r+1]``. The hexagon of a
    segment ``p q`` is the box of its two squares intersected with the slab between the two lines
    parallel to ``p q`` through the squares' outer corners (the Minkowski sum of two convex sets is
    bounded by the support lines of both sets' edge normals). Over ``x`` it has a lower chain
    ``L(x) = max(y_bottom, slab_lo(x))`` and an upper chain ``U(x) = min(y_top, slab_hi(x))``, both
    linear between the squares' four ``x`` coordinates. Each piece is one such linear stretch inside
    one cell ``(c, r)``, in the cell's local coordinates: it covers ``t`` in ``[ta, tb]`` and there
    ``y`` from ``L`` to ``U``, lines given at ``ta`` and ``tb``.

    Returns ``(full, pieces, area, (seg, pq))``: ``full = (path, row0, row1, col)``, the cells one stretch
    covers whole (it spans the cell's column and its chains stay below and above the cell's row),
    rows ``row0 .. row1 - 1`` of column ``col`` for each stretch that covers any;
    ``pieces = (path, row, col, ta, tb, La, Lb, Ua, Ub)``, the stretches in the other cells they
    cross; and each piece's area alone where the table of integer steps gave it
    (:class:`_Stencils`: the segments with both ends on integer points), else NaN; ``seg``, the
    segment of each piece, a row of ``pq`` (the batch's segments, ``[px, py, qx, qy]``).
    """
    h = fov / 2.0
    # the segments of all paths at once: a point starts one unless it ends its path; a path of
    # one point is one segment of zero length
    lens = np.fromiter((len(pts) for pts in paths), dtype=np.int64, count=len(paths))
    flat = np.concatenate(paths).astype(np.float64, copy=False)
    last = np.cumsum(lens) - 1
    starts, ends = np.ones(len(flat), dtype=bool), np.ones(len(flat), dtype=bool)
    starts[last[lens > 1]] = False
    ends[(last - lens + 1)[lens > 1]] = False
    pq = np.concatenate([np.compress(starts, flat, axis=0), np.compress(ends, flat, axis=0)], axis=1)
    seg_path = np.repeat(np.arange(len(paths)), np.maximum(lens - 1, 1))
    d = pq[:, 2:] - pq[:, :2]
    table = _stencils(fov) if fov == int(fov) else None
    t = None  # the segments the table gives: both ends integer, the step within its reach
    if table is not None:
        whole = pq == np.round(pq)
        if whole.all() and np.abs(d).max(initial=0) <= table.reach:  # NBE's chromosomes
            full, pieces, area = table.pieces(pq[:, :2], d, width, height)
            return (seg_path[full[0]],) + full[1:], (seg_path[pieces[0]],) + pieces[1:], area, (pieces[0], pq)
        t = whole[:, 0] & whole[:, 1] & whole[:, 2] & whole[:, 3]
        t &= (np.abs(d[:, 0]) <= table.reach) & (np.abs(d[:, 1]) <= table.reach)
    if t is None or not t.any():
        full, pieces = _segment_pieces(pq[:, :2] + 0.5, pq[:, 2:] + 0.5, h, width, height)
        area = np.full(len(pieces[0]), np.nan)  # NaN: not known yet
    else:
        t, o = np.flatnonzero(t), np.flatnonzero(~t)
        full, pieces = _segment_pieces(pq[o, :2] + 0.5, pq[o, 2:] + 0.5, h, width, height)
        tf, tp, ta = table.pieces(pq[t, :2], d[t], width, height)
        full = tuple(np.concatenate([a, b]) for a, b in zip((o[full[0]],) + full[1:], (t[tf[0]],) + tf[1:]))
        pieces = tuple(np.concatenate([a, b]) for a, b in zip((o[pieces[0]],) + pieces[1:], (t[tp[0]],) + tp[1:]))
        area = np.concatenate([np.full(len(pieces[0]) - len(ta), np.nan), ta])
    return (seg_path[full[0]],) + full[1:], (seg_path[pieces[0]],) + pieces[1:], area, (pieces[0], pq)


def _segment_pieces(p: np.ndarray, q: np.ndarray, h: float, width: int, height: int):
    """:func:`_pieces` of the segments ``p q`` (shifted coordinates), indexed by segment."""
    d = q - p
    slanted = (d[:, 0] != 0) & (d[:, 1] != 0)
    s = np.where(slanted, d[:, 1] / np.where(d[:, 0] != 0, d[:, 0], 1.0), 0.0)  # slope of p q
    y_bot, y_top = np.minimum(p[:, 1], q[:, 1]) - h, np.maximum(p[:, 1], q[:, 1]) + h
    # the slab's lines pass through corners of p's square: the lower one through (p_x + h, p_y - h)
    # when s > 0, else (p_x - h, p_y - h); the upper one through the opposite corner. Written from
    # those corners, s (x - corner) stays within the box on the hexagon's slanted stretch, so steep
    # segments lose no precision (a slab half-height h (1 + |s|) would cancel catastrophically).
    up = np.sign(s)
    lo_x, hi_x = p[:, 0] + h * up, p[:, 0] - h * up
    lo_y, hi_y = p[:, 1] - h, p[:, 1] + h
    # the linear stretches: between consecutive sorted x coordinates of the two squares
    # (sorted: with a <= b the x of the two squares' centres, a - h <= a + h, b - h <= b + h)
    a, b = np.minimum(p[:, 0], q[:, 0]), np.maximum(p[:, 0], q[:, 0])
    xs = np.stack([a - h, np.minimum(a + h, b - h), np.maximum(a + h, b - h), b + h], axis=1)
    seg = np.repeat(np.arange(len(p)), 3)
    xa, xb = xs[:, :3].ravel(), xs[:, 1:].ravel()
    ok = xb > xa
    seg, xa, xb = seg[ok], xa[ok], xb[ok]
    # ... cut at the cell columns they cross
    c0 = np.maximum(np.floor(xa).astype(np.int64), 0)
    c1 = np.minimum(np.ceil(xb).astype(np.int64), width)
    n = np.maximum(c1 - c0, 0)
    k = np.repeat(np.arange(len(seg)), n)
    col = c0[k] + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
    seg = seg[k]
    xa, xb = np.maximum(xa[k], col), np.minimum(xb[k], col + 1)
    ok = xb > xa
    seg, col, xa, xb = seg[ok], col[ok], xa[ok], xb[ok]

    ss, lx, ly, hx, hy = s[seg], lo_x[seg], lo_y[seg], hi_x[seg], hi_y[seg]
    sloped, yb, yt = ss != 0, y_bot[seg], y_top[seg]

    def chains(x):
        lo = np.where(sloped, ly + ss * (x - lx), -np.inf)
        hi = np.where(sloped, hy + ss * (x - hx), np.inf)
        return np.maximum(yb, lo), np.minimum(yt, hi)

    La, Ua = chains(xa)
    Lb, Ub = chains(xb)
    # ... and at the cell rows they cross: rows r0 .. r1 - 1, of which f0 .. f1 - 1 lie wholly
    # between the chains when the stretch spans its whole column (the cells it covers in full)
    r0 = np.maximum(np.floor(np.minimum(La, Lb)).astype(np.int64), 0)
    r1 = np.minimum(np.ceil(np.maximum(Ua, Ub)).astype(np.int64), height)
    whole = (xa == col) & (xb == col + 1)
    f0 = np.clip(np.ceil(np.maximum(La, Lb)).astype(np.int64), r0, r1)
    f1 = np.clip(np.floor(np.minimum(Ua, Ub)).astype(np.int64), f0, r1)
    f1 = np.where(whole, f1, f0)
    k, row = _ranges(np.concatenate([r0, f1]), np.concatenate([f0, r1]))
    k %= len(seg)
    kf = np.flatnonzero(f1 > f0)
    return (seg[kf], f0[kf], f1[kf], col[kf]), (seg[k], row, col[k], xa[k] - col[k], xb[k] - col[k],
                                       La[k] - row, Lb[k] - row, Ua[k] - row, Ub[k] - row)


def _ranges(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every ``(i, v)`` with ``lo[i] <= v < hi[i]``, as two arrays, in the order of ``i``."""
    n = hi - lo
    nz = np.flatnonzero(n > 0)  # most ranges of the sweep are empty: repeat only the others
    m = n[nz]
    return np.repeat(nz, m), np.repeat(lo[nz] - (np.cumsum(m) - m), m) + np.arange(m.sum())


def _union_area(ta, tb, La, Lb, Ua, Ub) -> np.ndarray:
    """Area of the union of ``k`` pieces inside the unit cell, for ``G`` cells at once, (G, k) -> (G,).

    Piece ``i`` covers, at ``t`` in ``(ta_i, tb_i)``, the ``y`` interval between two lines, clipped to
    ``[0, 1]``. The covered length ``f(t)`` is the union length of these intervals; it is linear
    between consecutive *events*: the pieces' ends, a line crossing ``y = 0`` or ``y = 1``, two
    lines of different pieces crossing (a piece's own two lines do not cross inside it: its lower
    line is below its upper one at both ends). So the midpoint rule over the events integrates it
    exactly. The union length at a midpoint: by inclusion and exclusion for up to three intervals
    (each intersection is an interval), else, with the intervals sorted by their low ends,
    ``sum_i max(0, hi_i - max(lo_i, max_{j<i} hi_j))``. From :data:`FILTER_EVENTS` pieces on (unless
    they all span their column), only the events inside their pieces (and, for a crossing, inside
    the row) are kept: the others do not bend ``f``, and most of the ``O(k^2)`` crossings are such.
    """
    G, k = ta.shape
    span = tb - ta
    BL, BU = (Lb - La) / span, (Ub - Ua) / span
    AL, AU = La - BL * ta, Ua - BU * ta  # for the events only: a steep line's A may be large
    A, B = np.concatenate([AL, AU], axis=1), np.concatenate([BL, BU], axis=1)
    i, j = _line_pairs(k)
    whole = bool(_spans_column(ta, tb).all())  # every piece spans its column (NBE's grid nodes)
    filtered = k >= FILTER_EVENTS and not whole
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        edge = np.concatenate([-A / B, (1.0 - A) / B], axis=1)  # a line crossing y = 0 or y = 1
        cross = (A[:, j] - A[:, i]) / (B[:, i] - B[:, j])  # two lines crossing
        if filtered:
            # only the events inside their lines' pieces (both pieces, and inside the row, for a
            # crossing) bend f: the others (most: 3 of 264 crossings are left in a cell of 12
            # pieces of a dense path) become NaN, sorted last and cut off. Parallel lines (a
            # division by 0) give NaN or an infinity, which the comparisons drop. The margin keeps
            # an event that rounding put just outside; one too many only cuts a stretch in two.
            y = A[:, i] + B[:, i] * cross
            T0, T1 = np.concatenate([ta, ta], axis=1), np.concatenate([tb, tb], axis=1)  # each line's piece
            T0e, T1e = np.concatenate([T0, T0], axis=1) - EVENT_MARGIN, np.concatenate([T1, T1], axis=1) + EVENT_MARGIN
            edge[~((edge >= T0e) & (edge <= T1e))] = np.nan
            lo_t, hi_t = np.maximum(T0[:, i], T0[:, j]) - EVENT_MARGIN, np.minimum(T1[:, i], T1[:, j]) + EVENT_MARGIN
            cross[~((cross >= lo_t) & (cross <= hi_t) & (y >= -EVENT_MARGIN) & (y <= 1.0 + EVENT_MARGIN))] = np.nan
    ev = np.concatenate([ta, tb, edge, cross], axis=1)
    if filtered:
        ev = np.sort(ev, axis=1)  # NaN last
        ev = ev[:, :max(int((~np.isnan(ev)).sum(axis=1).max()), 1)]
        ev[np.isnan(ev)] = 1.0  # past every piece's end (tb is always an event): f is 0 there
        np.fmin(np.fmax(ev, 0.0, out=ev), 1.0, out=ev)
    else:
        # clipped to the cell; parallel lines (a division by 0) give NaN, sent to 0, or an
        # infinity, sent to 0 or 1: an event more only cuts a stretch of the linear f in two
        ev = np.sort(np.fmin(np.fmax(ev, 0.0, out=ev), 1.0, out=ev), axis=1)
    mid, dt = ev[:, 1:] + ev[:, :-1], ev[:, 1:] - ev[:, :-1]
    mid *= 0.5
    t = mid[:, :, None]
    rel = t if whole else t - ta[:, None, :]  # the lines from the pieces' own ends: no cancellation
    lo, hi = La[:, None, :] + BL[:, None, :] * rel, Ua[:, None, :] + BU[:, None, :] * rel
    np.clip(lo, 0.0, 1.0, out=lo)  # (np.clip: one pass, which pays on the larger groups)
    np.clip(hi, 0.0, 1.0, out=hi)
    if not whole:  # no interval where a piece is not
        on = (t > ta[:, None, :]) & (t < tb[:, None, :])
        lo, hi = np.where(on, lo, 0.0), np.where(on, hi, 0.0)
    np.maximum(hi, lo, out=hi)  # an interval is never negative (roundoff at a piece's end)
    if k <= 3:  # by inclusion and exclusion, elementwise over the members (a reduction over an
        los, his = [lo[..., i] for i in range(k)], [hi[..., i] for i in range(k)]  # axis of two
        f = his[0] - los[0]                                      # or three costs numpy far more)
        for m in range(1, k):
            f += his[m] - los[m]
        for members in itertools.combinations(range(k), 2):
            a, b = members
            f -= np.maximum(np.minimum(his[a], his[b]) - np.maximum(los[a], los[b]), 0.0)
        if k == 3:
            f += np.maximum(np.minimum(np.minimum(his[0], his[1]), his[2])
                            - np.maximum(np.maximum(los[0], los[1]), los[2]), 0.0)
    else:
        order = np.argsort(lo, axis=2)
        lo, hi = np.take_along_axis(lo, order, 2), np.take_along_axis(hi, order, 2)
        before = np.maximum.accumulate(hi, axis=2)
        before = np.concatenate([np.zeros_like(before[..., :1]), before[..., :-1]], axis=2)
        f = np.maximum(hi - np.maximum(lo, before), 0.0).sum(axis=2)
    return np.einsum("gb,gb->g", f, dt)


def _piece_area(ta, tb, La, Lb, Ua, Ub) -> np.ndarray:
    """:func:`_union_area` of cells of one piece, (G,) arrays: the integral of the clipped upper
    line less that of the clipped lower one (the lower is below the upper all along the piece)."""
    span = tb - ta
    return np.maximum(_clipped_integral(Ua, Ub) - _clipped_integral(La, Lb), 0.0) * span


def _clipped_integral(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The mean over ``s`` in ``[0, 1]`` of ``clip(a + (b - a) s, 0, 1)``, exactly: the line's
    clipped value is linear between the points where it crosses 0 and 1, so the midpoint rule
    over the three stretches they make is exact."""
    d = b - a
    moving = d != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.where(moving, np.clip(-a / d, 0.0, 1.0), 0.0)
        s1 = np.where(moving, np.clip((1.0 - a) / d, 0.0, 1.0), 0.0)
    lo, hi = np.minimum(s0, s1), np.maximum(s0, s1)
    return (lo * np.clip(a + d * (0.5 * lo), 0.0, 1.0)
            + (hi - lo) * np.clip(a + d * (0.5 * (lo + hi)), 0.0, 1.0)
            + (1.0 - hi) * np.clip(a + d * (0.5 * (1.0 + hi)), 0.0, 1.0))


@functools.lru_cache(maxsize=None)
def _line_pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of the ``2 k`` lines of :func:`_union_area` (lower lines ``0..k-1``, upper lines
    ``k..2k-1``) that belong to different pieces."""
    i, j = np.triu_indices(2 * k, 1)
    other = (i % k) != (j % k)
    return i[other], j[other]


#: events of :func:`_union_area` this far outside their pieces are kept (rounding)
EVENT_MARGIN = 1e-9
#: :func:`_union_area` keeps only the events that bend its length in cells of this many pieces
FILTER_EVENTS = 4
#: most (cell, piece) work items of :func:`_union_area` held at once
UNION_BATCH = 1 << 21
#: most hexagon pieces (:func:`_pieces`) made at once; a path estimated to need more goes to GEOS
PIECES_MAX = 1 << 21


#: cells of at least this many pieces are pruned (:func:`_prune`) before their union is taken
PRUNE_MIN = 6
#: ... and of at most this many: a cell of more goes to GEOS with its path unpruned (the pruning
#: compares every two pieces of a cell: 1,572 pieces in one cell took 428 MB)
PRUNE_MAX = 256
#: most (cell, piece, piece) items of :func:`_prune` held at once
PRUNE_BATCH = 1 << 18


def _prune(cell: np.ndarray, idx: np.ndarray, ta, tb, La, Lb, Ua, Ub):
    """Fewer pieces with the same union, for the cells of many pieces (long, self-overlapping
    paths): ``cell`` (sorted) and ``idx`` are the cells and indices of their pieces.

    Two rules, each keeping the union of a cell's pieces as it is:

    - *bands*: a piece whose lines stay below and above the cell's row at both its ends covers
      the whole height of the cell over its ``t`` range; a cell's bands are merged into the union
      of their ranges, one band a stretch. A cell whose merged band spans ``[0, 1]`` is full, and
      a piece inside a merged band's range is dropped.
    - *containment*: piece ``i`` is dropped when another piece ``j`` of its cell contains it:
      ``j``'s range holds ``i``'s, and at both ends of ``i``'s range ``j``'s lower line is below
      ``i``'s (or below the row at both: ``j``'s clipped line is then 0 all along) and its upper
      line above (or above the row at both). The lines are straight, so what holds at both ends
      holds between them. Only a piece of a higher rank (the area between its clipped end values,
      then the position) drops another: the rank is a strict order, so a dropped piece is always
      inside a kept one, even among pieces equal to the last bit.

    Returns ``(keep, (bcell, ba, bb), full)``: the indices kept, the merged bands (cell, ``t``
    range) and the cells they cover in full (none of whose pieces are kept)."""
    band = (La[idx] <= 0.0) & (Lb[idx] <= 0.0) & (Ua[idx] >= 1.0) & (Ub[idx] >= 1.0)
    crank = np.cumsum(np.r_[False, cell[1:] != cell[:-1]])  # each piece's cell, numbered 0, 1, ...
    # the bands of a cell by their start, each cell's in a row of a matrix; a band starts a
    # stretch when it starts after every band before it ended
    bi, bc, br = idx[band], cell[band], crank[band]
    o = np.lexsort((ta[bi], br))
    bi, bc, br = bi[o], bc[o], br[o]
    bfirst, nb = _runs(bc)
    m = int(nb.max()) if len(nb) else 0
    row, pos = np.repeat(np.arange(len(nb)), nb), np.arange(len(bc)) - np.repeat(bfirst, nb)
    BA, BB = np.full((len(nb), m), np.inf), np.full((len(nb), m), -np.inf)
    BA[row, pos], BB[row, pos] = ta[bi], tb[bi]
    reach = np.maximum.accumulate(BB, axis=1)
    on = np.isfinite(BA)
    start = on & (BA > np.concatenate([np.full((len(nb), 1), -np.inf), reach[:, :-1]], axis=1))
    end = on & np.concatenate([start[:, 1:] | ~on[:, 1:], np.ones((len(nb), 1), bool)], axis=1)
    mrow = np.nonzero(start)[0]
    mcell, mrank, ma, mb = bc[bfirst][mrow], br[bfirst][mrow], BA[start], reach[end]
    whole = (ma <= 0.0) & (mb >= 1.0)
    full = mcell[whole]
    filled = np.zeros(int(crank[-1]) + 1 if len(crank) else 0, dtype=bool)
    filled[mrank[whole]] = True
    mcell, mrank, ma, mb = mcell[~whole], mrank[~whole], ma[~whole], mb[~whole]
    # the other pieces of the cells not full, but those inside a merged band of their cell (the
    # candidate band: the last of the cell to start at or before the piece; sorted by cell, start)
    rest = ~band & ~filled[crank]
    pi, pc, pr = idx[rest], cell[rest], crank[rest]
    if len(mcell):
        k = np.maximum(np.searchsorted(mrank * 4.0 + ma, pr * 4.0 + ta[pi], side="right") - 1, 0)
        inside = (mrank[k] == pr) & (ma[k] <= ta[pi]) & (tb[pi] <= mb[k])
        pi, pc = pi[~inside], pc[~inside]
    # containment among the rest, cell by cell: groups by the count's power of two, padded
    first, count = _runs(pc)
    keep = [pi[np.repeat(count == 1, count)]]
    octave = np.ceil(np.log2(np.maximum(count, 1))).astype(np.int64)
    for o in np.unique(octave[count > 1]).tolist():
        gs = np.flatnonzero((octave == o) & (count > 1))
        per = max(1, PRUNE_BATCH // int(count[gs].max()) ** 2)
        for c0 in range(0, len(gs), per):
            g = gs[c0:c0 + per]
            m = int(count[g].max())
            at = first[g][:, None] + np.arange(m)
            real = at < (first[g] + count[g])[:, None]
            I = pi[np.where(real, at, first[g][:, None])]
            A, B, LA, LB, UA, UB = ta[I], tb[I], La[I], Lb[I], Ua[I], Ub[I]
            # piece j (axis 1) contains piece i (axis 2)
            span = B - A
            sa = (A[:, None, :] - A[:, :, None]) / span[:, :, None]  # i's ends in j's own terms
            sb = (B[:, None, :] - A[:, :, None]) / span[:, :, None]
            dl, du = (LB - LA)[:, :, None], (UB - UA)[:, :, None]
            lja, ljb = LA[:, :, None] + dl * sa, LA[:, :, None] + dl * sb
            uja, ujb = UA[:, :, None] + du * sa, UA[:, :, None] + du * sb
            low = ((lja <= LA[:, None, :]) & (ljb <= LB[:, None, :])) | ((lja <= 0.0) & (ljb <= 0.0))
            high = ((uja >= UA[:, None, :]) & (ujb >= UB[:, None, :])) | ((uja >= 1.0) & (ujb >= 1.0))
            rank = span * (np.clip(UA, 0, 1) - np.clip(LA, 0, 1) + np.clip(UB, 0, 1) - np.clip(LB, 0, 1))
            r = np.arange(m)
            higher = (rank[:, :, None] > rank[:, None, :]) | (
                (rank[:, :, None] == rank[:, None, :]) & (r[:, None] < r[None, :]))
            holds = (A[:, :, None] <= A[:, None, :]) & (B[:, None, :] <= B[:, :, None]) & low & high
            dropped = (holds & higher & real[:, :, None]).any(axis=1)
            keep.append(I[real & ~dropped])
    return np.concatenate(keep), (mcell, ma, mb), full


def _spans_column(ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """Whether each piece spans its cell's column (``t`` from 0 to 1, in the cell's coordinates)."""
    return (ta == 0.0) & (tb == 1.0)


def _runs(sorted_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The start and length of each run of equal values in a sorted array."""
    if not len(sorted_values):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    first = np.flatnonzero(np.r_[True, sorted_values[1:] != sorted_values[:-1]])
    return first, np.diff(np.append(first, len(sorted_values)))


def _distinct(sorted_values: np.ndarray) -> np.ndarray:
    """The distinct values of a sorted array (``np.unique`` without its hashing and re-sorting)."""
    if len(sorted_values) < 2:
        return sorted_values
    return sorted_values[np.r_[True, sorted_values[1:] != sorted_values[:-1]]]


def _sweep_cells(paths: Sequence[np.ndarray], width: int, height: int, fov: int):
    """The sweep's cells: ``(keys, values, geos)``, ``keys = (path * height + row) * width + col``
    of every cell a path covers, its ``H`` (unclipped), and the paths (indices) with a cell of more
    than :data:`SWEEP_MAX_PIECES` pieces after :func:`_prune`, left to GEOS (their keys are left
    out)."""
    cells = height * width
    (fpath, f0, f1, fcol), (path, row, col, ta, tb, La, Lb, Ua, Ub), area, (pseg, pq) = _pieces(paths, fov, width, height)
    key = (path * height + row) * width + col
    n_full = int((f1 - f0).sum())
    if len(paths) * cells <= 16 * (len(key) + n_full) + (1 << 16):  # a mark per cell of every path
        # each stretch's rows f0 .. f1 - 1 of its column as +1 at f0 and -1 at f1, summed down the
        # rows (a difference array over (path, row, col), one row more)
        at = (fpath * (height + 1) + f0) * width + fcol
        size = len(paths) * (height + 1) * width
        d = np.bincount(at, minlength=size) - np.bincount(at + (f1 - f0) * width, minlength=size)
        mark = (d.reshape(len(paths), height + 1, width).cumsum(axis=1)[:, :height] > 0).ravel()
        full_keys, in_full = np.flatnonzero(mark), mark[key]
    else:  # a large grid: the keys of the full cells, sorted
        kf, frow = _ranges(f0, f1)
        full_keys = _distinct(np.sort((fpath[kf] * height + frow) * width + fcol[kf]))
        at = np.minimum(np.searchsorted(full_keys, key), max(len(full_keys) - 1, 0))
        in_full = (full_keys[at] == key) if len(full_keys) else np.zeros(len(key), dtype=bool)
    part = ~in_full
    part &= (np.maximum(Ua, Ub) > 0.0) & (np.minimum(La, Lb) < 1.0)  # pieces that meet the row

    # (both read key, ta and tb as they are when called: the pruning below extends them)
    def cells_of(sel):  # the pieces sel by cell: (sel, their keys, each cell's first, cells, counts)
        sel = sel[np.argsort(key[sel], kind="stable")]
        sorted_keys = key[sel]
        first, count = _runs(sorted_keys)
        return sel, sorted_keys, first, sorted_keys[first], count

    def spanning(sel, first):  # the cells all of whose pieces span their column
        if not len(sel):
            return np.zeros(0, dtype=bool)
        return np.add.reduceat((~_spans_column(ta[sel], tb[sel])).astype(np.int64), first) == 0

    sel, sorted_keys, first, keys, count = cells_of(np.flatnonzero(part))
    # Cells whose pieces all span their column (every cell of NBE's chromosomes at an odd field of
    # view) are left as they were before the rules below, in the groups and under the cap they
    # had: a batch of such paths gets the figures it got before, bit for bit
    spans = spanning(sel, first)
    copies = rep_keys = keys[:0]
    if len(paths) > 1 and not spans.all():
        # the same cell of two paths with the same segments through it (a batch of neighbours of
        # one path: 4.7 such cells a distinct one in anyangle's dense search) is done once
        sel, copies, copy_of = _shared_cells(sel, sorted_keys, first, count, spans, pseg, pq, cells)
        rep_keys = keys[copy_of]
        sel, sorted_keys, first, keys, count = cells_of(sel)
        spans = spanning(sel, first)
    # the cells of many pieces (long, self-overlapping paths) lose the pieces they do not need
    big = (count >= PRUNE_MIN) & (count <= PRUNE_MAX) & ~spans
    if big.any():
        member = np.repeat(big, count)
        kept, (bk, ba, bb), filled = _prune(sorted_keys[member], sel[member], ta, tb, La, Lb, Ua, Ub)
        n, z, u = len(key), np.zeros(len(bk)), np.ones(len(bk))  # merged bands: y from 0 to 1
        key, area = np.concatenate([key, bk]), np.concatenate([area, bb - ba])
        ta, tb, La, Lb, Ua, Ub = (np.concatenate(x) for x in ((ta, ba), (tb, bb), (La, z), (Lb, z), (Ua, u), (Ub, u)))
        sel, sorted_keys, first, keys, count = cells_of(np.concatenate([sel[~member], kept, n + np.arange(len(bk))]))
        spans = spanning(sel, first)
        full_keys = np.concatenate([full_keys, filled])
    # (a batch all of whose cells span their columns, NBE's, keeps the cap it had before)
    # (a pruned cell's cap is also PRUNE_MAX, for the cells too crowded to prune, which are over
    # it whatever SWEEP_MAX_PIECES is; cells left to the old rules keep their own cap)
    over = count > (SPANNING_MAX_PIECES if spans.all() else np.where(spans, SWEEP_MAX_PIECES, min(SWEEP_MAX_PIECES, PRUNE_MAX)))
    geos = keys[:0]
    if over.any():
        geos = _distinct(np.sort(np.concatenate([keys[over], copies[np.isin(rep_keys, keys[over])]]) // cells))
    out_k, out_v = [full_keys], [np.ones(len(full_keys))]
    # cells of one, two, three pieces each in a group of their own; those of more in groups
    # padded to the group's most pieces by empty ones (the line y = 0 over the whole cell): of
    # pieces that all span their column, 4-5 and 6 or more (as before the rules above); of
    # others, 4-5, 6-8, 9-16, 17 or more. A cell of one piece whose area the table of integer
    # steps gave (:class:`_Stencils`) takes it from there.
    group = np.where(count <= 3, count, np.where(spans, 4, 5))
    more = count > 5
    if more.any():  # (np.select costs 80 us a call)
        group[more] = np.where(spans, 6, np.where(count <= 8, 7, np.where(count <= 16, 9, 17)))[more]
    group[over] = 0  # to GEOS
    if len(geos):  # nor the other cells of GEOS's paths, but those that others copy
        group[np.isin(keys // cells, geos) & ~np.isin(keys, rep_keys)] = 0
    if len(sel):
        alone = area[sel[first]]
        g = np.flatnonzero((count == 1) & ~np.isnan(alone))
        out_k.append(keys[g])
        out_v.append(alone[g])
        group[g] = 0  # done
    pad = (ta, tb, La, Lb, Ua, Ub), (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    for kind in np.unique(group).tolist():
        if kind == 0:
            continue
        gi = np.flatnonzero(group == kind)
        k = int(count[gi].max())
        per = max(1, UNION_BATCH // (k * (2 + 6 * k + k * (2 * k - 1))))
        for a in range(0, len(gi), per):
            g = gi[a: a + per]
            at = first[g][:, None] + np.arange(k)
            out_k.append(keys[g])
            if kind == 1:
                i = sel[at[:, 0]]
                out_v.append(_piece_area(ta[i], tb[i], La[i], Lb[i], Ua[i], Ub[i]))
            elif kind < 4:
                idx = sel[at]
                out_v.append(_union_area(ta[idx], tb[idx], La[idx], Lb[idx], Ua[idx], Ub[idx]))
            else:
                real = at < (first[g] + count[g])[:, None]
                idx = sel[np.where(real, at, 0)]
                out_v.append(_union_area(*(np.where(real, v[idx], e) for v, e in zip(*pad))))
    K, V = np.concatenate(out_k), np.concatenate(out_v)
    if len(copies):  # each copied cell takes its first's figure
        order = np.argsort(K)
        keep = ~np.isin(copies // cells, geos)
        at = order[np.searchsorted(K, rep_keys[keep], sorter=order)]
        K, V = np.concatenate([K, copies[keep]]), np.concatenate([V, V[at]])
    if len(geos):
        mine = ~np.isin(K // cells, geos)
        K, V = K[mine], V[mine]
    return K, V, geos


def _fingerprint(sid: np.ndarray, first: np.ndarray) -> np.ndarray:
    """A number per cell from the segments of its pieces (``sid``, cell by cell from ``first``):
    the sum of a hash of each (modulo 2^64). Equal sets give equal numbers; unequal ones rarely
    do, and :func:`_shared_cells` compares those segment by segment."""
    if not len(first):
        return np.zeros(0, dtype=np.uint64)
    code = (sid.astype(np.uint64) + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
    code ^= code >> np.uint64(29)
    code *= np.uint64(0xBF58476D1CE4E5B9)
    return np.add.reduceat(code, first)


def _shared_cells(sel, sorted_keys, first, count, spans, pseg, pq, cells):
    """The cells of a batch that another path has too, with the same segments through it (the
    same cell of two neighbours of one path, away from where they differ): only one of each set
    is kept, the others become its copies. Their pieces are the same to the bit (a segment's
    pieces in a cell depend on the segment and the cell alone), so the copies take its figure.

    ``sel`` (the pieces, sorted by cell), ``sorted_keys``, ``first`` and ``count`` are as in
    :func:`_sweep_cells`; ``spans`` marks the cells left alone; ``pseg`` is each piece's segment,
    a row of ``pq``. Segments are the same when their end points are, to the bit. Returns
    ``(sel, copies, copy_of)``: the pieces of the cells kept, the keys of the copies and, for
    each, the index (into the cells before) of the one it copies."""
    n_cells = len(first)
    owner = np.repeat(np.arange(n_cells), count)
    sid = np.unique(pq, axis=0, return_inverse=True)[1].ravel()[pseg[sel]]  # each piece's segment
    # within each cell by segment (the cells left alone keep their order: their sums are as before)
    o = np.lexsort((np.where(np.repeat(spans, count), np.arange(len(sel)), sid), owner))
    sel, sid = sel[o], sid[o]
    # a cell's fingerprint: its place, its count and _fingerprint of its segments; cells of
    # equal fingerprints are then compared segment by segment
    mix = _fingerprint(sid, first)
    place = sorted_keys[first] % cells
    cand = ~spans
    ci = np.flatnonzero(cand)
    oc = np.lexsort((ci, mix[ci], count[ci], place[ci]))
    ci = ci[oc]
    same = np.r_[False, (place[ci][1:] == place[ci][:-1]) & (count[ci][1:] == count[ci][:-1]) & (mix[ci][1:] == mix[ci][:-1])]
    run = np.cumsum(~same) - 1
    head = ci[np.flatnonzero(~same)][run]  # the first cell of each run of equal fingerprints
    dup = ci[same]
    copy_of = head[same]
    # the segments, one by one, against the first's (a fingerprint shared by chance is no copy)
    if len(dup):
        m = count[dup]
        pos = np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m)
        a = np.repeat(first[dup], m) + pos
        b = np.repeat(first[copy_of], m) + pos
        bad = np.bincount(np.repeat(np.arange(len(dup)), m), weights=sid[a] != sid[b], minlength=len(dup)) > 0
        dup, copy_of = dup[~bad], copy_of[~bad]
    drop = np.zeros(n_cells, dtype=bool)
    drop[dup] = True
    keep = ~np.repeat(drop, count)
    return sel[keep], sorted_keys[first[dup]], copy_of


def sweep_swept(paths: Sequence[np.ndarray], width: int, height: int, fov: int) -> np.ndarray:
    """Exact ``H`` of a batch of any-angle paths, (P, height, width), by a sweep over cell columns.

    Every cell is covered in full when one piece spans it (see :func:`_pieces`); the others get the
    area of their one piece (:func:`_piece_area`) or of the union of their pieces
    (:func:`_union_area`), grouped by their number of pieces.
    Pure numpy; cells with more than :data:`SWEEP_MAX_PIECES` pieces after :func:`_prune` (or more
    than :data:`PRUNE_MAX` before it) send their path to the GEOS kernel.
    """
    P = len(paths)
    H = np.zeros((P, height, width))
    keys, values, geos = _sweep_cells(paths, width, height, fov)
    H.reshape(-1)[keys] = values
    if len(geos):
        H[geos] = cell_areas([swept_region(paths[i], fov) for i in geos], width, height)
    return np.clip(H, 0.0, 1.0)


def _pieces_estimate(pts: np.ndarray, width: int, height: int, fov: int) -> float:
    """About how many pieces :func:`_pieces` cuts a path into (columns crossed times rows per
    column, per segment): the size of its work and memory."""
    if len(pts) < 2:
        return float((fov + 3) ** 2)
    d = np.abs(np.diff(pts, axis=0))
    cols = np.minimum(width, d[:, 0] + fov) + 3.0
    per_col = np.minimum(height, fov + 2.0 + np.where(d[:, 0] >= 1, d[:, 1] / np.maximum(d[:, 0], 1), d[:, 1]))
    return float(np.sum(cols * per_col))


def sweep_coverage(paths: Sequence[np.ndarray], weights: np.ndarray, fov: int) -> np.ndarray:
    """``f_c`` of a batch of any-angle paths by the sweep (:func:`sweep_swept`), with bounded
    memory: one dense batch on small instances, else chunks of at most :data:`PIECES_MAX` pieces
    summed cell by cell without a grid per path; a path with more pieces alone (a field of view as
    large as the grid on a large grid) goes to GEOS, one at a time."""
    h, w = weights.shape
    P = len(paths)
    # a cheap bound first: no segment is cut into more pieces than its columns times rows
    segments = sum(max(len(p) - 1, 1) for p in paths)
    if P * h * w <= DENSE_CELLS and segments * (w + 3) * (h + 1) <= PIECES_MAX:
        return np.einsum("pyx,yx->p", sweep_swept(paths, w, h, fov), weights)
    est = [_pieces_estimate(p, w, h, fov) for p in paths]
    if P * h * w <= DENSE_CELLS and sum(est) <= PIECES_MAX:
        return np.einsum("pyx,yx->p", sweep_swept(paths, w, h, fov), weights)
    cells = h * w
    W = weights.ravel()
    out = np.zeros(P)
    alone = [i for i in range(P) if est[i] > PIECES_MAX]
    for i in alone:
        out[i] = float(np.sum(cell_areas([swept_region(paths[i], fov)], w, h)[0] * weights))
    rest = [i for i in range(P) if est[i] <= PIECES_MAX]
    a = 0
    while a < len(rest):
        b, work = a, 0.0
        while b < len(rest) and (b == a or work + est[rest[b]] <= PIECES_MAX):
            work += est[rest[b]]
            b += 1
        idx = rest[a:b]
        chunk = [paths[i] for i in idx]
        keys, values, geos = _sweep_cells(chunk, w, h, fov)
        cov = np.bincount(keys // cells, weights=np.clip(values, 0.0, 1.0) * W[keys % cells],
                          minlength=len(chunk)).astype(np.float64)  # (an empty bincount is int)
        for g in geos:
            cov[g] = float(np.sum(cell_areas([swept_region(chunk[g], fov)], w, h)[0] * weights))
        out[idx] = cov
        a = b
    return out


# --- the entry points --------------------------------------------------------------------------------

#: the kernels of :func:`swept_fraction`, all exact: ``auto`` picks one per path
KERNELS = ("auto", "lattice", "sweep", "geos")
#: former kernel names, still accepted: ``geometric`` was the sweep's name
KERNEL_ALIASES = {"geometric": "sweep"}


def swept_fraction(instance: Instance, path: Any, kernel: str = "auto") -> np.ndarray:
    """``H`` of every cell, shape (height, width).

    Parameters
    ----------
    instance : Instance
    path : sequence of [x, y] points
    kernel : {"auto", "lattice", "sweep", "geos"}
        ``auto``: lattice when the path is one (:func:`lattice_mask`) of at most
        :data:`LATTICE_MAX_STEPS` unit steps, else the sweep. ``lattice``: :func:`lattice_swept`
        (an InputError naming ``path`` if the path is not a lattice path). ``sweep``:
        :func:`sweep_swept` (``geometric`` is its former name). ``geos``: shapely's union,
        :func:`geos_swept`. The sweep hands a path it would cut into more than :data:`PIECES_MAX`
        pieces to GEOS. All are exact; any other name is an InputError naming ``kernel``.

    Returns
    -------
    numpy.ndarray
        ``H[y][x]`` in ``[0, 1]``, shape ``(height, width)``.
    """
    kernel = KERNEL_ALIASES.get(kernel, kernel) if isinstance(kernel, str) else kernel
    if kernel not in KERNELS:
        raise InputError("kernel", f"must be one of {', '.join(KERNELS)}, got {brief(kernel)}")
    pts = drop_repeats(as_path(path))
    if kernel == "lattice" and not lattice_mask(pts[None])[0]:
        raise InputError("path", "not a lattice path: the lattice kernel needs axis or diagonal "
                                 "steps between integer points")
    if kernel == "lattice" or (kernel == "auto" and lattice_mask(pts[None], LATTICE_MAX_STEPS)[0]):
        return lattice_swept(_unit_points(pts)[None], instance.width, instance.height, instance.fov)[0]
    if kernel == "geos" or (_pieces_estimate(pts, instance.width, instance.height, instance.fov)
                            > PIECES_MAX):  # the sweep would need too many pieces: GEOS
        return geos_swept(pts, instance.width, instance.height, instance.fov)
    return sweep_swept([pts], instance.width, instance.height, instance.fov)[0]


# --- feasibility: the one rule -------------------------------------------------------------------

def feasibility_conditions(instance: Instance, points: np.ndarray, length: np.ndarray,
                           smoothness: np.ndarray) -> dict[str, np.ndarray]:
    """Each condition of feasibility ([contract, section 2][contract-2]) for a batch of paths, by
    name, a bool array (P,) each, True where it holds: the one statement of every threshold
    (:func:`feasible_batch` is their conjunction, :func:`infeasibility` words the failed ones).

    Parameters
    ----------
    instance : Instance
    points : array (P, N, 2), int or float
        The paths' points in order, padded by repeating each path's last point (:func:`pad_paths`;
        a repeated point changes none of the conditions).
    length, smoothness : arrays (P,)
        Their ``f_l`` and ``f_s``.

    Returns
    -------
    dict of str to np.ndarray of bool
        ``inside`` (every point inside the area), ``start`` (it starts at S), ``goal`` (it ends at
        G), ``length`` (``f_l <= eps_length``), ``smoothness`` (``f_s <= eps_smoothness``), each
        to :data:`~cbpp_opt.instance.TOL`; with zones ``no_fly`` (no point of the path in a closed
        no-fly cell, [contract, section 8][contract-8], :func:`cbpp_opt.zones.paths_blocked`);
        with ``min_leg`` ``min_leg`` (every leg, :func:`legs`, at least ``min_leg - TOL`` long,
        :func:`short_legs`; a path of one point has no leg).
    """
    w, h = instance.width, instance.height
    x, y = points[..., 0], points[..., 1]
    out = {"inside": np.all((x >= -TOL) & (x <= w - 1 + TOL) & (y >= -TOL) & (y <= h - 1 + TOL),
                            axis=1),
           # by component (a reduction over an axis of 2 costs numpy more than the comparisons)
           "start": ((np.abs(points[:, 0, 0] - instance.start[0]) <= TOL)
                     & (np.abs(points[:, 0, 1] - instance.start[1]) <= TOL)),
           "goal": ((np.abs(points[:, -1, 0] - instance.goal[0]) <= TOL)
                    & (np.abs(points[:, -1, 1] - instance.goal[1]) <= TOL)),
           "length": np.asarray(length) <= instance.eps_length + TOL,
           "smoothness": np.asarray(smoothness) <= instance.eps_smoothness + TOL}
    # The no-fly zones (contract, section 8) and the shortest leg enter here, and only here.
    # Without zones, or with min_leg 0 (the paper's model), nothing is computed for them, so such
    # an instance is scored as before.
    if instance.no_fly:
        out["no_fly"] = ~paths_blocked(points, instance.blocked)
    if instance.min_leg:
        out["min_leg"] = ~short_legs(instance, points)
    return out


def feasible_batch(instance: Instance, points: np.ndarray, length: np.ndarray,
                   smoothness: np.ndarray) -> np.ndarray:
    """Feasibility of a batch of paths ([contract, section 2][contract-2]), a bool array (P,).

    The one rule: every condition of :func:`feasibility_conditions` holds. :func:`is_feasible`,
    :func:`lattice_batch` and :func:`evaluate_batch` all call it.

    Parameters
    ----------
    instance : Instance
    points : array (P, N, 2), int or float
        Padded by repeating each path's last point (:func:`pad_paths`).
    length, smoothness : arrays (P,)
        Their ``f_l`` and ``f_s``.

    Returns
    -------
    np.ndarray of bool
    """
    ok = np.ones(len(points), dtype=bool)
    for holds in feasibility_conditions(instance, points, length, smoothness).values():
        ok &= holds
    return ok


def _first_outside(instance: Instance, pts: np.ndarray) -> list:
    """The first point of ``pts`` outside the area: the ``inside`` condition on every point at once,
    each as a path of one point."""
    none = np.zeros(len(pts))
    out = np.flatnonzero(~feasibility_conditions(instance, pts[:, None], none, none)["inside"])
    return pts[out[0]].tolist() if out.size else []


def infeasibility(instance: Instance, path: Any) -> list[tuple[str, str]]:
    """Why a path is infeasible: ``(condition, words)`` for each condition of
    :func:`feasibility_conditions` that it fails, in their order; empty when it is feasible.

    Examples
    --------
    >>> from cbpp_opt.instance import instance_from_dict
    >>> inst = instance_from_dict({"name": "t", "weights": [[1.0] * 3] * 3, "start": [0, 0],
    ...                            "goal": [2, 2], "fov": 1, "eps_length": 6, "eps_smoothness": 1})
    >>> infeasibility(inst, [[0, 0], [2, 0], [2, 2]])
    [('smoothness', 'smoothness 1.5708 > eps_smoothness 1')]
    >>> infeasibility(inst, [[0, 0], [1, 1]])
    [('goal', 'it ends at [1.0, 1.0], not at G [2, 2]')]
    >>> infeasibility(inst, [[0, 0], [2, 2]])
    []
    """
    pts = drop_repeats(as_path(path))
    length, smooth = path_length(pts), path_smoothness(pts)
    held = feasibility_conditions(instance, pts[None], np.array([length]), np.array([smooth]))
    words = {"inside": lambda: (f"point {_first_outside(instance, pts)} lies outside the area "
                                f"(cell centres 0..{instance.width - 1} x 0..{instance.height - 1})"),
             "start": lambda: f"it starts at {pts[0].tolist()}, not at S {list(instance.start)}",
             "goal": lambda: f"it ends at {pts[-1].tolist()}, not at G {list(instance.goal)}",
             "length": lambda: f"length {length:.6g} > eps_length {instance.eps_length:.6g}",
             "smoothness": lambda: (f"smoothness {smooth:.6g} > eps_smoothness "
                                    f"{instance.eps_smoothness:.6g}"),
             "no_fly": lambda: "it enters a no-fly cell",
             "min_leg": lambda: (f"a leg of {shortest_leg(pts[None])[0]:.6g} cells < min_leg "
                                 f"{instance.min_leg:.6g}")}
    return [(name, words[name]()) for name, ok in held.items() if not ok[0]]


def is_feasible(instance: Instance, pts: np.ndarray, length: float, smoothness: float) -> bool:
    """Feasibility of one cleaned path ``pts`` (n, 2) of length ``length`` and smoothness
    ``smoothness`` (:func:`feasible_batch`)."""
    return bool(feasible_batch(instance, pts[None], np.array([length]), np.array([smoothness]))[0])


def evaluate(instance: Instance, path: Any, kernel: str = "auto") -> Metrics:
    """Score one path ([contract, section 2][contract-2]).

    Parameters
    ----------
    instance : Instance
        The problem the path is scored on.
    path : sequence of [x, y]
        The path's points; repeated consecutive points are dropped first.
    kernel : str
        As in :func:`swept_fraction`; ``"auto"`` picks the lattice kernel for lattice paths.

    Returns
    -------
    Metrics
        Coverage, length, smoothness and feasibility.

    Raises
    ------
    InputError
        ``path`` or ``path[i]`` when the path is not a sequence of finite points, or a point lies
        beyond :data:`MAX_COORD`.
    """
    require_instance(instance)
    pts = drop_repeats(as_path(path))
    length, smooth = path_length(pts), path_smoothness(pts)
    H = swept_fraction(instance, pts, kernel)
    coverage = float(np.sum(instance.weights * H))
    return Metrics(coverage, length, smooth, is_feasible(instance, pts, length, smooth))


@dataclass(frozen=True)
class BatchMetrics:
    """Figures of a whole population, one entry per path."""

    coverage: np.ndarray
    length: np.ndarray
    smoothness: np.ndarray
    feasible: np.ndarray


def pad_paths(paths: Sequence[np.ndarray]) -> np.ndarray:
    """Stack paths of different lengths into (P, N, 2), repeating each one's last point."""
    lens = np.fromiter(map(len, paths), dtype=np.int64, count=len(paths))
    flat = np.concatenate(paths)
    first = np.cumsum(lens) - lens
    at = np.minimum(np.arange(lens.max()), lens[:, None] - 1) + first[:, None]
    return np.take(flat, at, axis=0)  # (numpy's take is several times faster than flat[at] here)


def _measures(instance: Instance, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``f_l``, ``f_s`` and feasibility of a padded batch of paths (P, N, 2)."""
    steps = np.diff(points, axis=1).astype(np.float64)
    length = np.hypot(steps[..., 0], steps[..., 1]).sum(axis=1)
    smooth = _turns(steps).max(axis=1) if steps.shape[1] else np.zeros(len(points))
    return length, smooth, feasible_batch(instance, points, length, smooth)


def lattice_batch(instance: Instance, points: Any, *, check: bool = True) -> BatchMetrics:
    """Score a population of unit-step lattice paths at once.

    Pure numpy: no Python loop over paths or cells.

    Parameters
    ----------
    instance : Instance
        The problem the paths are scored on.
    points : numpy.ndarray
        Integer points, shape ``(P, N, 2)``: ``P`` paths of unit steps (axis or diagonal), each
        padded to ``N`` points by repeating its last one (:func:`pad_paths`).
    check : bool, default True
        Check ``points`` first (the caller's own kernels, whose points are unit steps by
        construction, skip it).

    Returns
    -------
    BatchMetrics
        Arrays of shape ``(P,)``: coverage, length, smoothness, feasible.

    Raises
    ------
    InputError
        ``instance`` not an :class:`Instance`; ``points`` not of shape ``(P, N, 2)`` with
        ``N >= 1``, not integers (``1.5`` was cut to ``1``), beyond :data:`MAX_COORD`, or with a
        step longer than one cell along an axis (the lattice kernel scores unit steps only; use
        :func:`evaluate_batch` for any path).
    """
    if check:
        require_instance(instance)
        points = _lattice_points(points)
    points = np.asarray(points, dtype=np.int64)
    coverage = lattice_coverage(points, instance.weights, instance.fov)
    return BatchMetrics(coverage, *_measures(instance, points))


def _lattice_points(points: Any) -> np.ndarray:
    """``points`` as lattice_batch takes them, checked: (P, N, 2) integers of unit steps."""
    try:
        arr = np.asarray(points)
    except (TypeError, ValueError):
        arr = np.empty(0, dtype=object)  # ragged
    if arr.dtype.kind not in "iuf" or arr.ndim != 3 or arr.shape[2] != 2 or arr.shape[1] == 0:
        got = (f"an array of shape {arr.shape} and dtype {arr.dtype}"
               if isinstance(points, np.ndarray) or arr.dtype.kind in "iuf" else brief(points))
        raise InputError("points", "must be an array of integer points of shape (P, N, 2), N >= 1 "
                                   f"(paths padded by pad_paths), got {got}")
    nonfinite, far = _point_faults(arr.reshape(-1, 2).astype(np.float64, copy=False))
    if nonfinite.any() or far.any():  # as_path's checks
        raise InputError("points", f"must be finite, within +-{MAX_COORD:.0e} cells")
    if arr.dtype.kind == "f" and (arr != np.round(arr)).any():
        p, n, _ = np.argwhere(arr != np.round(arr))[0]
        raise InputError("points", f"must be integer points; path {p}, point {n} is "
                                   f"{arr[p, n].tolist()} (evaluate_batch scores any path)")
    arr = arr.astype(np.int64, copy=False)
    far = np.abs(np.diff(arr, axis=1)).max(axis=2, initial=0) > 1
    if far.any():
        p, n = np.argwhere(far)[0]
        raise InputError("points", f"must be unit steps (axis or diagonal); path {p} steps from "
                                   f"{arr[p, n].tolist()} to {arr[p, n + 1].tolist()} "
                                   "(evaluate_batch scores any path)")
    return arr


def _cleaned(paths: Sequence[Any]) -> list[np.ndarray]:
    """``[drop_repeats(as_path(p)) for p in paths]``, for a batch of numeric ``(n, 2)`` arrays (a
    GA's population) in a few whole-batch numpy passes: ``as_path``'s checks (finite, within
    :data:`MAX_COORD`) on all points at once, the repeats dropped by one mask. Anything else, or a
    batch that fails a check, goes path by path, so that the error names ``path[i]`` as before."""
    if paths and all(isinstance(p, np.ndarray) and p.ndim == 2 and p.shape[1] == 2 and len(p)
                     and p.dtype.kind in "iuf" for p in paths):
        flat = np.concatenate(paths).astype(np.float64, copy=False)
        nonfinite, far = _point_faults(flat)
        if not (nonfinite.any() or far.any()):
            lens = np.fromiter((len(p) for p in paths), dtype=np.int64, count=len(paths))
            keep = _kept(flat)
            first = np.concatenate(([0], np.cumsum(lens)[:-1]))
            keep[first] = True  # each path's first point (the comparison above crosses paths)
            if keep.all():  # nothing to drop (a GA's chromosomes): the paths as they are, in floats
                bounds = np.cumsum(lens).tolist()  # (slices of the one float copy: the evaluator
            else:                                  # never writes to them)
                bounds = np.cumsum(np.add.reduceat(keep, first)).tolist()
                flat = flat[keep]
            return [flat[a:b] for a, b in zip([0] + bounds[:-1], bounds)]
    return [drop_repeats(as_path(p)) for p in paths]


def evaluate_batch(instance: Instance, paths: Sequence[Any]) -> BatchMetrics:
    """Score any population: lattice paths (:func:`lattice_mask`) together through
    :func:`lattice_batch`, the others together through the sweep (:func:`sweep_coverage`).

    Parameters
    ----------
    instance : Instance
        The problem the paths are scored on.
    paths : sequence of paths
        Each a sequence of ``[x, y]`` points, of any lengths.

    Returns
    -------
    BatchMetrics
        Arrays of shape ``(len(paths),)``: coverage, length, smoothness, feasible; equal to
        :func:`evaluate` path by path.
    """
    require_instance(instance)
    if isinstance(paths, np.ndarray) and paths.ndim == 3:
        paths = list(paths)  # a (P, N, 2) array: P paths of N points
    if not isinstance(paths, (list, tuple)):
        raise InputError("paths", f"must be a list of paths (each a list of [x, y] points), got "
                                  f"{brief(paths)}")
    if not len(paths):
        return BatchMetrics(*(np.zeros(0) for _ in range(3)), np.zeros(0, dtype=bool))
    cleaned = _cleaned(paths)
    padded = pad_paths(cleaned)
    is_lat = lattice_mask(padded, LATTICE_MAX_STEPS)  # the whole batch at once
    lat = [_unit_points(p) if ok else None for p, ok in zip(cleaned, is_lat)]
    out = np.zeros((4, len(cleaned)))
    li = [i for i, p in enumerate(lat) if p is not None]
    if li:
        bm = lattice_batch(instance, pad_paths([lat[i] for i in li]), check=False)
        out[:, li] = [bm.coverage, bm.length, bm.smoothness, bm.feasible]
    gi = [i for i, p in enumerate(lat) if p is None]
    if gi:
        others = [cleaned[i] for i in gi]
        out[0, gi] = sweep_coverage(others, instance.weights, instance.fov)
        # their rows of the padded batch (a longer padding repeats the last point: the same
        # measures)
        out[1:, gi] = _measures(instance, padded if len(gi) == len(cleaned) else padded[gi])
    return BatchMetrics(out[0], out[1], out[2], out[3].astype(bool))
