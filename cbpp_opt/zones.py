"""No-fly zones ([contract, section 8][contract-8]): which cells are blocked, which segments touch
them, and the shortest walk around them.

A no-fly cell ``(x, y)`` is the **closed** square ``[x - 0.5, x + 0.5] x [y - 0.5, y + 0.5]``; the
zones of an instance are the boolean mask ``blocked[y, x]`` (row-major like ``weights``), built by
:func:`blocked_mask`. This module owns these rules of [contract, section 8][contract-8]:

- *a feasible path has no point in a closed no-fly cell*: :func:`segments_blocked` (any segments,
  points as segments of length 0) and :func:`paths_blocked` (a padded batch of paths) say whether
  a segment touches one, boundary and corners included;
- *a 4-move only between free cells, an 8-move diagonal only when its target and both cells that
  share the corner it passes are free*: :func:`lattice_steps_blocked`, the same predicate on
  unit steps between cell centres. A step from ``u`` to ``v = u + d`` lies in the union of the
  closed cells ``u`` and ``v`` (axis step), or passes through the corner ``u + d / 2`` shared by
  the four cells ``u``, ``v``, ``u + (dx, 0)``, ``u + (0, dy)`` (diagonal step); every other cell
  is at least 0.5 away. So the lattice rule *is* the exact predicate on these segments, not a
  second rule (the tests check the two agree on every step around every 3 x 3 configuration);
- *d_min for N_l is the shortest walk of the instance's moves around the zones*:
  :func:`walk_distance`.

Tolerance. Coordinates are floats, so "touches" is decided with a slack that errs on the side of
blocked: a segment is blocked when it comes within :data:`TOUCH_TOL` (max-norm) of a closed no-fly
cell, i.e. when it meets the cell grown by ``TOUCH_TOL`` on every side. Every segment that touches
a zone exactly is therefore reported blocked despite rounding (which is some 1e-13 on areas of
2000 cells), and one reported free keeps a clearance of about ``TOUCH_TOL`` from every zone. On
lattice steps the slack changes nothing (their clearance is 0 or at least 0.5).

Cells outside the area are no zones: whether a point lies in the area is the evaluator's other
rule ([contract, section 2][contract-2]).
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import DIRECTIONS, STEP_LENGTH, headings

#: the slack of "touches" (cells): a segment within this max-norm distance of a closed no-fly cell
#: is blocked (boundary included, [contract, section 8][contract-8], errs on the side of blocked)
TOUCH_TOL = 1e-9
#: (segment, column) pairs examined at once by the any-angle predicate: bounds its memory
_CHUNK_PAIRS = 1 << 18


def blocked_mask(no_fly, width: int, height: int) -> np.ndarray:
    """The zones as a read-only boolean mask ``blocked[y, x]`` of shape ``(height, width)``.

    Parameters
    ----------
    no_fly : sequence of (int, int)
        The no-fly cells ``(x, y)``, inside the area (as validated by the instance).
    width, height : int
        The area.

    Examples
    --------
    >>> blocked_mask([(1, 0)], 3, 2).astype(int)
    array([[0, 1, 0],
           [0, 0, 0]])
    """
    mask = np.zeros((height, width), dtype=bool)
    cells = np.asarray(no_fly, dtype=np.int64).reshape(-1, 2)
    mask[cells[:, 1], cells[:, 0]] = True
    mask.setflags(write=False)
    return mask


def _step_blocked(pad: np.ndarray, ux, uy, vx, vy) -> np.ndarray:
    """The lattice rule on the zones padded by one cell (``pad[y + 1, x + 1]``, coordinates in
    ``-1 .. width`` and ``-1 .. height``): a unit step touches its cells ``u`` and ``v`` and, on a
    diagonal, the two cells sharing the corner it passes; on an axis step those are ``u`` and
    ``v`` again, so no case split is needed."""
    return (pad[uy + 1, ux + 1] | pad[vy + 1, vx + 1]
            | pad[uy + 1, vx + 1] | pad[vy + 1, ux + 1])


def lattice_steps_blocked(U, V, blocked: np.ndarray) -> np.ndarray:
    """Whether each unit lattice step ``U[i] -> V[i]`` touches a no-fly cell
    ([contract, section 8][contract-8]).

    An axis step (or a step of length 0) is blocked when one of its two cells is; a diagonal step
    when one of the four cells around the corner it passes through is: its target, its origin, or
    one of the two cells sharing that corner (no corner cutting).

    Parameters
    ----------
    U, V : array_like of int, shape (n, 2)
        Cell centres ``(x, y)`` with ``|V - U| <= 1`` in each coordinate.
    blocked : ndarray of bool, shape (height, width)
        The zones, ``blocked[y, x]``.

    Returns
    -------
    ndarray of bool, shape (n,)

    Examples
    --------
    >>> zones = blocked_mask([(1, 0)], 2, 2)
    >>> lattice_steps_blocked([[0, 0], [0, 0]], [[0, 1], [1, 1]], zones)
    array([False,  True])
    """
    blocked = np.asarray(blocked, dtype=bool)
    h, w = blocked.shape
    # a coordinate beyond the area is moved to the padding next to it (before the cast, so that
    # even 1e300 stays outside): the same cells inside, still free outside
    U = np.clip(np.asarray(U).reshape(-1, 2), -1, [w, h]).astype(np.int64)
    V = np.clip(np.asarray(V).reshape(-1, 2), -1, [w, h]).astype(np.int64)
    return _step_blocked(np.pad(blocked, 1), U[:, 0], U[:, 1], V[:, 0], V[:, 1])


def _major_axis_blocked(pu, pv, qu, qv, mask: np.ndarray, tol: float) -> np.ndarray:
    """The any-angle predicate for segments whose extent along ``u`` is at least that along ``v``;
    ``mask[v, u]``. Column by column: the part of a segment inside the column strip
    ``|u - a| <= 0.5 + tol`` is one sub-segment, and it meets the grown cell ``(a, b)`` exactly when
    its ``v``-range meets ``|v - b| <= 0.5 + tol``. The slope is at most 1, so a column holds at
    most 3 such cells."""
    nv, nu = mask.shape
    half = 0.5 + tol
    umin, umax = np.minimum(pu, qu), np.maximum(pu, qu)
    vmin, vmax = np.minimum(pv, qv), np.maximum(pv, qv)
    a0 = np.maximum(np.ceil(umin - half), 0.0)
    a1 = np.minimum(np.floor(umax + half), nu - 1.0)
    count = np.maximum(a1 - a0 + 1.0, 0.0).astype(np.int64)  # computed in floats: no overflow
    du = qu - pu
    slope = np.divide(qv - pv, du, out=np.zeros_like(du), where=du != 0)  # du = 0: a point
    out = np.zeros(len(pu), dtype=bool)
    # chunks of whole segments, each of at most _CHUNK_PAIRS columns (a single longer one alone)
    ends = np.cumsum(count)
    start = 0
    while start < len(pu):
        stop = max(int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _CHUNK_PAIRS,
                                       side="right")), start + 1)
        seg = np.repeat(np.arange(start, stop), count[start:stop])
        if seg.size:
            first = np.cumsum(count[start:stop]) - count[start:stop]
            a = a0[seg] + (np.arange(seg.size) - np.repeat(first, count[start:stop]))
            u_lo = np.maximum(a - half, umin[seg])
            u_hi = np.minimum(a + half, umax[seg])
            v1 = pv[seg] + (u_lo - pu[seg]) * slope[seg]
            v2 = pv[seg] + (u_hi - pu[seg]) * slope[seg]
            # the interpolation may overshoot the segment's own v-range by a rounding: clamp
            v_lo = np.clip(np.minimum(v1, v2), vmin[seg], vmax[seg])
            v_hi = np.clip(np.maximum(v1, v2), vmin[seg], vmax[seg])
            b0 = np.maximum(np.ceil(v_lo - half), 0.0)
            b1 = np.minimum(np.floor(v_hi + half), nv - 1.0)
            ai = a.astype(np.int64)
            hit = np.zeros(seg.size, dtype=bool)
            for k in range(int(max((b1 - b0).max(), -1.0)) + 1):  # 3 rows at most (slope <= 1)
                b = b0 + k
                ok = b <= b1
                hit[ok] |= mask[b[ok].astype(np.int64), ai[ok]]
            out[np.unique(seg[hit])] = True
        start = stop
    return out


def segments_blocked(P, Q, blocked: np.ndarray, tol: float = TOUCH_TOL,
                     lattice: bool = True) -> np.ndarray:
    """Whether each segment ``[P[i], Q[i]]`` touches a closed no-fly cell
    ([contract, section 8][contract-8]).

    Exact up to the slack ``tol`` (module docstring): a segment that touches a zone, at a corner or
    along an edge, is blocked. Unit lattice steps go through :func:`lattice_steps_blocked`, the
    others through a column-by-column scan of the cells they can reach (memory bounded by
    chunks; time linear in the segments' lengths).

    Parameters
    ----------
    P, Q : array_like of float, shape (n, 2)
        Segment ends ``(x, y)``; ``P[i] == Q[i]`` asks about a point.
    blocked : ndarray of bool, shape (height, width)
        The zones, ``blocked[y, x]``.
    tol : float
        The slack of "touches", default :data:`TOUCH_TOL`.
    lattice : bool
        Hand unit lattice steps to :func:`lattice_steps_blocked` (default); False scans them as
        any other segment (the same answer, slower: the tests compare the two).

    Returns
    -------
    ndarray of bool, shape (n,)

    Examples
    --------
    >>> zones = blocked_mask([(1, 1)], 3, 3)
    >>> segments_blocked([[0, 0.5], [0, 0.4], [0, 0]], [[2, 0.5], [2, 0.4], [0.5, 0.5]], zones)
    array([ True, False,  True])
    """
    P = np.asarray(P, dtype=np.float64).reshape(-1, 2)
    Q = np.asarray(Q, dtype=np.float64).reshape(-1, 2)
    blocked = np.asarray(blocked, dtype=bool)
    out = np.zeros(len(P), dtype=bool)
    if not blocked.any() or not len(P):
        return out
    d = np.abs(Q - P)
    unit = (np.all(P == np.round(P), axis=1) & np.all(Q == np.round(Q), axis=1)
            & np.all(d <= 1, axis=1) & lattice)
    if unit.any():
        out[unit] = lattice_steps_blocked(P[unit], Q[unit], blocked)
    for rows, (u, v), mask in (((~unit) & (d[:, 0] >= d[:, 1]), (0, 1), blocked),
                               ((~unit) & (d[:, 0] < d[:, 1]), (1, 0), blocked.T)):
        if rows.any():
            out[rows] = _major_axis_blocked(P[rows, u], P[rows, v], Q[rows, u], Q[rows, v],
                                            mask, tol)
    return out


def points_blocked(P, blocked: np.ndarray, tol: float = TOUCH_TOL) -> np.ndarray:
    """Whether each point lies in a closed no-fly cell: :func:`segments_blocked` of ``[p, p]``."""
    return segments_blocked(P, P, blocked, tol)


def paths_blocked(paths, blocked: np.ndarray, lengths=None, tol: float = TOUCH_TOL) -> np.ndarray:
    """Whether each path of a padded batch touches a no-fly cell anywhere
    ([contract, section 8][contract-8]).

    Parameters
    ----------
    paths : array_like of float, shape (n, N, 2)
        Paths padded to ``N`` points, e.g. by :func:`cbpp_opt.evaluate.pad_paths` (repeating the
        last point, which is harmless here).
    blocked : ndarray of bool, shape (height, width)
        The zones, ``blocked[y, x]``.
    lengths : array_like of int, shape (n,), optional
        The number of points of each path (at least 1); points beyond it are ignored. Default:
        all ``N``.
    tol : float
        The slack of "touches", default :data:`TOUCH_TOL`.

    Returns
    -------
    ndarray of bool, shape (n,)

    Examples
    --------
    >>> zones = blocked_mask([(1, 0)], 2, 2)
    >>> paths_blocked([[[0, 0], [0, 1], [1, 1]], [[0, 0], [1, 1], [1, 1]]], zones)
    array([False,  True])
    """
    paths = np.asarray(paths, dtype=np.float64)
    blocked = np.asarray(blocked, dtype=bool)
    n, N = paths.shape[:2]
    if not blocked.any() or n == 0:
        return np.zeros(n, dtype=bool)
    lengths = np.full(n, N) if lengths is None else np.asarray(lengths, dtype=np.int64)
    # every segment, and the first point as a segment of length 0 (a path of one point has none)
    use = np.arange(N - 1)[None, :] < (lengths[:, None] - 1)
    which = np.concatenate([np.arange(n), np.nonzero(use)[0]])
    P = np.concatenate([paths[:, 0], paths[:, :-1][use]])
    Q = np.concatenate([paths[:, 0], paths[:, 1:][use]])
    hit = segments_blocked(P, Q, blocked, tol)
    return np.bincount(which[hit], minlength=n) > 0


def walk_distance(start, goal, moves: int, blocked: np.ndarray) -> float:
    """The length of the shortest S-G lattice walk of ``moves`` that touches no zone
    ([contract, section 8][contract-8]: ``d_min`` for ``N_l``); ``math.inf`` when the zones leave
    none.

    Steps of cost 1 (axis) and sqrt(2) (diagonal) allowed by :func:`lattice_steps_blocked`.
    Dijkstra in buckets of width 1 (delta-stepping with delta = the cheapest step): a node within 1
    of the nearest open one cannot be improved by any other open node, so each bucket is settled in
    one vectorised relaxation; the work is linear in the cells reached.

    Parameters
    ----------
    start, goal : (int, int)
        Free cells ``(x, y)`` in the area.
    moves : {4, 8}
    blocked : ndarray of bool, shape (height, width)

    Returns
    -------
    float

    Examples
    --------
    A zone in the middle of a 3 x 3 area: no diagonal may pass its corners, so the 8-move walk
    goes around it as a 4-move one would (2 sqrt(2) without the zone):

    >>> walk_distance((0, 0), (2, 2), 8, blocked_mask([(1, 1)], 3, 3))
    4.0
    """
    h, w = blocked.shape
    blocked = np.asarray(blocked, dtype=bool)
    steps, cost = DIRECTIONS[headings(moves)], STEP_LENGTH[headings(moves)]
    walls = np.pad(blocked, 1, constant_values=True)  # beyond the area is no walk either
    if walls[start[1] + 1, start[0] + 1] or walls[goal[1] + 1, goal[0] + 1]:
        return math.inf
    s, g = start[1] * w + start[0], goal[1] * w + goal[0]
    dist = np.full(h * w, np.inf)
    settled = np.zeros(h * w, dtype=bool)
    dist[s] = 0.0
    frontier = np.array([s])
    for _ in range(h * w):  # each round settles at least one cell
        if not frontier.size:
            break
        fd = dist[frontier]
        now = fd < fd.min() + 1.0
        bucket, frontier = frontier[now], frontier[~now]
        settled[bucket] = True
        if settled[g]:
            return float(dist[g])
        ux = np.repeat(bucket % w, len(steps))
        uy = np.repeat(bucket // w, len(steps))
        vx, vy = ux + np.tile(steps[:, 0], len(bucket)), uy + np.tile(steps[:, 1], len(bucket))
        ok = ~_step_blocked(walls, ux, uy, vx, vy)
        v = vy[ok] * w + vx[ok]
        nd = (np.repeat(dist[bucket], len(steps)) + np.tile(cost, len(bucket)))[ok]
        keep = nd < dist[v]  # settled cells are never improved (and frontier ones seldom)
        v, nd = v[keep], nd[keep]
        np.minimum.at(dist, v, nd)
        frontier = np.union1d(frontier, v)
    return math.inf


def open_steps(width: int, height: int, blocked: np.ndarray | None = None) -> np.ndarray:
    """The lattice moves a walk may take: ``ok[b, y, x]`` is True when the unit step from cell
    ``(x, y)`` along heading ``b`` (:data:`cbpp_opt.geometry.DIRECTIONS`) ends in the area and, with
    zones, touches none (:func:`lattice_steps_blocked`; [contract, sections 2][contract-2] and
    [8][contract-8]).

    Every lattice graph of the package (the exact solvers' time graph, the shortest walk, the
    Dijkstra grid, lns's windows, the bounds' relaxations) takes its moves from here, so the zones
    enter each of them in this one place. A step *from* a no-fly cell is closed too.

    Parameters
    ----------
    width, height : int
        The area.
    blocked : ndarray of bool, shape (height, width), optional
        The zones (:attr:`cbpp_opt.instance.Instance.blocked`); None or all False: none.

    Returns
    -------
    ndarray of bool, shape (8, height, width)

    Examples
    --------
    >>> ok = open_steps(2, 2, blocked_mask([(1, 0)], 2, 2))
    >>> bool(ok[2, 0, 0]), bool(ok[1, 0, 0]), bool(ok[0, 1, 0])  # up; diagonal cuts (1, 0); right
    (True, False, True)
    """
    ys, xs = np.mgrid[0:height, 0:width]
    ok = np.empty((8, height, width), dtype=bool)
    pad = None if blocked is None or not np.any(blocked) else np.pad(np.asarray(blocked, bool), 1)
    for b, (dx, dy) in enumerate(DIRECTIONS):
        vx, vy = xs + dx, ys + dy
        ok[b] = (vx >= 0) & (vx < width) & (vy >= 0) & (vy < height)
        if pad is not None:
            ok[b] &= ~_step_blocked(pad, xs, ys, np.clip(vx, -1, width), np.clip(vy, -1, height))
    return ok


def instance_steps(instance) -> np.ndarray:
    """:func:`open_steps` of an instance (its area and its zones)."""
    return open_steps(instance.width, instance.height, instance.blocked if instance.no_fly else None)
