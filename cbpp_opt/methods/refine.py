"""``refine``: continuous refinement of another method's path (casadi Opti + IPOPT), any-angle.

The base method (``base``, any registered method but ``refine``) runs first through
:func:`cbpp_opt.registry.solve` with the same seed and a share of the time limit. Its waypoints
become the continuous variables ``X`` of a nonlinear program; the model is written out in
``formulations/nlp_refine.md`` (names there match the code here):

- start: the base path loses repeated points and the interior points where it goes straight on
  (:func:`simplify`; lattice paths shrink most); then up to ``extra_waypoints`` midpoints are
  inserted, each on the then longest segment while it is longer than ``split_length``
  (:func:`add_waypoints`), so that long straight runs can bend. Neither changes the geometry.
- objective: a smooth surrogate of the coverage ``f_c = sum W H`` (paper eq. 3). ``H`` is the area
  of each cell inside the union of the fov squares centred on the path; the surrogate replaces the
  area by the mean over ``quad x quad`` quadrature points ``q`` of the cell, the union by a noisy-or
  ``1 - prod_k (1 - B(q - p_k))`` over samples ``p_k`` taken along the segments (``samples`` per
  unit length, fixed fractions of each segment, so they are linear in ``X``), and the square's
  indicator ``B`` by the product of four logistic steps of sharpness ``beta``. As ``beta``,
  ``samples`` and ``quad`` grow it tends to ``f_c`` (:func:`surrogate_coverage` is the numpy twin
  of the casadi expression, which keeps only the point-sample pairs that can interact within the
  trust region, :func:`interacting_pairs`, so that the model grows with the path, not the grid).
- trust region: in each stage every interior waypoint stays within ``trust`` cells (per axis) of
  where the stage started; a refinement is local by nature, and this bounds the model's size.
- constraints, exact or conservative: S and G fixed; every point in ``[0, w-1] x [0, h-1]``;
  ``sum_i sqrt(|d_i|^2 + DELTA) <= eps_l - LENGTH_MARGIN`` (eq. 4-5); at every junction
  ``u.v >= cos(eps_s - ANGLE_MARGIN) |u|_delta |v|_delta`` (eq. 7; left out when ``eps_s >= pi``);
  ``|d_i|^2 >= l_min^2`` against degenerate segments; with the instance's ``min_leg``,
  ``l_min >= min_leg + LENGTH_MARGIN`` on every segment (so every leg, one or more segments, is
  long enough), and the start's short legs merged into chords first
  (:func:`cbpp_opt.evaluate.merge_short_legs`; its midpoints only where the halves are long enough).
- continuation: each start is solved for ``beta = sharpness * 2^j``, ``j < rounds``, each stage
  warm-started from the last with the samples re-spaced on the new segment lengths; IPOPT uses the
  L-BFGS Hessian (an exact one costs about 10x more per iteration on 11x11). Starts: the base path,
  then ``starts - 1`` copies with Gaussian noise (``jitter``, from the solve's rng) on the interior
  points.

No-fly zones ([contract, section 8][contract-8]): corridor constraints keep every vertex and segment
out of them. Before each stage the path, which touches no zone, is cut into pieces that each lie in
a box of free cells (:func:`corridors`: a segment whose box of the cells it meets holds a zone is
halved, up to ``CORRIDOR_SPLITS`` times; lattice steps never need it), each box is grown cell by
cell within the free cells and the trust region, and shrunk by :data:`ZONE_MARGIN`. Both ends of a
piece must stay in its box (bounds on the vertices: a vertex shared by two pieces lies in the
intersection of their boxes, which holds it), so the piece, a segment between two points of a convex
free box, stays in it and out of the zones. A piece that no box takes after the halvings (it passes
a zone closer than the margin) keeps both ends where they are. The evaluator checks the zones too,
so a point that touched one anyway would be pulled back or dropped like any infeasible point; a
jittered start that touches a zone is pulled back towards the base path until it touches none; a
base path that touches one is not refined (and not returned). Without zones nothing of this runs:
the same model as before.

Every stage's point is clipped into the area and scored by the exact evaluator; a point that
breaks a constraint (IPOPT stopped early) is pulled back towards the last feasible one by
bisection (:func:`pull_back`). The best feasible point is returned only if it beats the base
coverage (or the base path is infeasible); otherwise the base path comes back unchanged and the
message says why. Status ``feasible``, ``time_limit`` when the limit stopped the base or IPOPT;
rise 1; no bound; ``history`` holds one record per IPOPT stage. A base without a path passes its
status through.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..status import NO_FEASIBLE
from ..errors import InputError
from ..evaluate import (as_path, evaluate, is_feasible, legs, merge_short_legs,
                        path_length, path_smoothness)
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, keep_interrupts, param
from ..status import FEASIBLE, NOT_FOUND, PROVEN, TIME_LIMIT
from ..zones import segments_blocked

LENGTH_MARGIN = 1e-6  # cells, kept off eps_l so IPOPT's tolerance cannot break the exact check
ANGLE_MARGIN = 1e-6  # radians, likewise for eps_s
DELTA = 1e-10  # |u|_delta = sqrt(u.u + DELTA): differentiable at u = 0
#: grids with more quadrature points than this list only the cells near the path in
#: :func:`interacting_pairs` (the same pairs; the whole grid's points would cost a grid's memory)
QUAD_NEAR = 1 << 16
#: most point-sample pairs of one IPOPT stage's model, and most per second of the time left: the
#: build is uninterruptible (casadi, about 10 microseconds a pair) and each iteration evaluates
#: them all (about 1 microsecond a pair); a stage that would need more is not run
MAX_PAIRS = 1_000_000
PAIRS_PER_SECOND = 100_000
TOO_LARGE = "model too large"
#: cells kept between a corridor box and the zones: well above IPOPT's bound relaxation (1e-8)
#: and the zones' TOUCH_TOL, so that a point IPOPT returns within its box touches no zone
ZONE_MARGIN = 1e-6
#: most halvings of a segment whose cells hold a zone (up to 2^5 pieces), before it is kept fixed
CORRIDOR_SPLITS = 5


def _base_method(name) -> str | None:
    """What is wrong with ``name`` as refine's ``base`` (a registered method other than refine):
    checked with the parameters, so that a bad base is bad input."""
    from ..registry import get

    if name == "refine":
        return "the base must be another method than refine"
    try:
        get(name)
    except InputError as exc:
        return exc.message
    return None


@dataclass(frozen=True)
class Params(CheckedParams):
    """Refinement parameters (none are the paper's: section 4's NBE is the usual base)."""

    base: str = param("nbe", _base_method)  #: the method whose path is refined
    base_params: str = ""  #: its parameters, "KEY=VALUE,KEY=VALUE"
    #: share of the time limit the base may use
    base_share: float = param(0.5, Interval(0, 1, closed="neither"))
    samples: float = param(2.0, Interval(0, closed="neither"))  #: samples per unit length along the path
    quad: int = param(2, Interval(1))  #: quadrature points per cell side
    sharpness: float = param(4.0, Interval(0, closed="neither"))  #: beta of the first stage (1 / cells)
    rounds: int = param(3, Interval(1))  #: continuation stages, beta doubling each time
    max_iter: int = param(150, Interval(1))  #: IPOPT iterations per stage
    #: most midpoints inserted on the longest segments
    extra_waypoints: int = param(4, Interval(0))
    #: only segments longer than this get a midpoint (cells)
    split_length: float = param(2.0, Interval(0, closed="neither"))
    #: l_min, shortest segment allowed (cells)
    min_segment: float = param(0.25, Interval(0, closed="neither"))
    starts: int = param(1, Interval(1))  #: the base path plus starts - 1 perturbed copies
    #: std dev of the perturbation of interior points (cells)
    jitter: float = param(0.5, Interval(0))
    #: trust region: per stage, each waypoint moves at most this far per axis
    trust: float = param(3.0, Interval(0, closed="neither"))

    def relations(self):
        from ..registry import nested_params

        # the base's parameters are checked here too, so that a bad one is bad input
        nested_params("base_params", self.base, self.base_params)  # raises the InputError
        return ()


# --- the starting waypoints ------------------------------------------------------------------------

def simplify(pts: np.ndarray) -> np.ndarray:
    """Drop repeated points and interior points where the path goes straight on (same swept area,
    length and turns): the ends of its legs, :func:`cbpp_opt.evaluate.legs` (straight on means the
    sine of the turn is below 1e-12 relative to the two segments' lengths, so that a cluster of
    nearly repeated points, whose turns are real however short the segments, is kept: dropping it
    could make a sharper turn than eps_s)."""
    return legs(pts)


def add_waypoints(pts: np.ndarray, k: int, split_length: float) -> np.ndarray:
    """Insert up to ``k`` midpoints, each on the then longest segment while it is longer than
    ``split_length``."""
    pts = np.asarray(pts, dtype=np.float64)
    for _ in range(k):
        if len(pts) < 2:
            break
        d = np.hypot(*np.diff(pts, axis=0).T)
        i = int(np.argmax(d))
        if d[i] <= split_length:
            break
        pts = np.insert(pts, i + 1, (pts[i] + pts[i + 1]) / 2.0, axis=0)
    return pts


def pull_back(instance: Instance, anchor: np.ndarray, x: np.ndarray, steps: int = 30, ok=None):
    """Largest ``lam`` found by bisection with ``anchor + lam (x - anchor)`` feasible (exact
    length and smoothness; the area is convex, so the points stay in it); ``anchor`` is feasible.
    Used when IPOPT stops (iterations, time) at a point that breaks a constraint. ``ok(y)``
    replaces feasibility as the test when given (``anchor`` passes it)."""
    if ok is None:
        def ok(y):
            return is_feasible(instance, y, path_length(y), path_smoothness(y))
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        y = anchor + mid * (x - anchor)
        if ok(y):
            lo = mid
        else:
            hi = mid
    return anchor + lo * (x - anchor)


# --- the corridors around the zones ---------------------------------------------------------------

def touches_zone(instance: Instance, pts: np.ndarray) -> bool:
    """Whether the path ``pts`` touches a no-fly cell (:func:`cbpp_opt.zones.segments_blocked`)."""
    if not instance.no_fly:
        return False
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    return bool(segments_blocked(pts[:max(len(pts) - 1, 1)], pts[min(1, len(pts) - 1):],
                                 instance.blocked).any())


def _cell_box(blocked: np.ndarray, a: np.ndarray, b: np.ndarray, margin: float):
    """The cells ``(i0, i1, j0, j1)`` (columns, rows, inclusive) whose closed squares, shrunk by
    ``margin``, are needed to hold the segment ``[a, b]``'s bounding box; None if one is a zone."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    i0, j0 = np.floor(lo + 0.5 - margin).astype(int)
    i1, j1 = np.ceil(hi - 0.5 + margin).astype(int)
    h, w = blocked.shape
    i0, j0, i1, j1 = max(i0, 0), max(j0, 0), min(i1, w - 1), min(j1, h - 1)
    return None if blocked[j0:j1 + 1, i0:i1 + 1].any() else [i0, i1, j0, j1]


def _grow(blocked: np.ndarray, box: list, cap: list) -> list:
    """``box`` grown one row or column of free cells at a time, within ``cap`` (same layout)."""
    i0, i1, j0, j1 = box
    grew = True
    while grew:  # each pass grows a side or ends; the cap bounds the passes
        grew = False
        if i0 > cap[0] and not blocked[j0:j1 + 1, i0 - 1].any():
            i0, grew = i0 - 1, True
        if i1 < cap[1] and not blocked[j0:j1 + 1, i1 + 1].any():
            i1, grew = i1 + 1, True
        if j0 > cap[2] and not blocked[j0 - 1, i0:i1 + 1].any():
            j0, grew = j0 - 1, True
        if j1 < cap[3] and not blocked[j1 + 1, i0:i1 + 1].any():
            j1, grew = j1 + 1, True
    return [i0, i1, j0, j1]


def corridors(instance: Instance, x: np.ndarray, trust: float, margin: float = ZONE_MARGIN):
    """The corridor constraints of a path that touches no zone (module docstring).

    Returns ``(x', lo, hi)``: the path with the vertices inserted where a segment was halved (the
    same geometry), and per vertex the box ``lo <= x'_i <= hi`` (shape ``(n', 2)``) that is the
    intersection of the boxes of its pieces (a point for the ends of a piece kept fixed).
    """
    blocked = instance.blocked
    h, w = blocked.shape
    pts, boxes = [x[0]], []
    for a, b in zip(x[:-1], x[1:]):
        todo = [(a, b, 0)]  # a stack, last piece first: the pieces come out in order
        while todo:
            p, q, depth = todo.pop()
            # half the margin for the fit: a piece IPOPT left on its box's edge (at the margin
            # from a zone, up to rounding) fits the next stage's box without being cut again
            box = _cell_box(blocked, p, q, margin / 2)
            if box is None and depth < CORRIDOR_SPLITS:
                m = (p + q) / 2.0
                todo += [(m, q, depth + 1), (p, m, depth + 1)]
                continue
            if box is not None:
                lo, hi = np.minimum(p, q) - trust, np.maximum(p, q) + trust
                cap = [max(int(math.floor(lo[0])), 0), min(int(math.ceil(hi[0])), w - 1),
                       max(int(math.floor(lo[1])), 0), min(int(math.ceil(hi[1])), h - 1)]
                i0, i1, j0, j1 = _grow(blocked, box, cap)
                box = (np.array([i0 - 0.5 + margin, j0 - 0.5 + margin]),
                       np.array([i1 + 0.5 - margin, j1 + 0.5 - margin]))
            pts.append(q)
            boxes.append(box)
    pts = np.array(pts)
    lo, hi = np.full(pts.shape, -np.inf), np.full(pts.shape, np.inf)
    for i, box in enumerate(boxes):  # piece i joins vertices i and i + 1
        for v in (i, i + 1):
            if box is None:  # no box holds this piece: its ends stay
                lo[v], hi[v] = pts[v], pts[v]
            else:
                lo[v], hi[v] = np.maximum(lo[v], box[0]), np.minimum(hi[v], box[1])
    # the boxes hold the pieces, so every vertex lies in its bounds; rounding must not say otherwise
    return pts, np.minimum(lo, pts), np.maximum(hi, pts)


# --- the surrogate ---------------------------------------------------------------------------------

def sample_matrix(pts: np.ndarray, samples: float) -> np.ndarray:
    """``M`` (K, n): row k interpolates sample ``p_k`` between two waypoints, ``P = M X``.

    Segment i gets ``max(1, ceil(samples * |d_i|))`` equal pieces; all its piece ends are samples,
    and each shared waypoint is taken once.
    """
    n = len(pts)
    rows = [np.eye(n)[0]]
    for i in range(n - 1):
        L = float(np.hypot(*(pts[i + 1] - pts[i])))
        m = max(1, math.ceil(samples * L - 1e-9))
        for j in range(1, m + 1):
            t = j / m
            r = np.zeros(n)
            r[i], r[i + 1] = 1.0 - t, t
            rows.append(r)
    return np.array(rows)


def quadrature(instance: Instance, quad: int, near: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells that can matter (W > 0, within reach of a path of length eps_l) and their points.

    ``near``: only these cells (sorted flat indices) are considered, None: all of the grid.
    Returns ``cells`` (C,) flat indices, ``Wq`` (C*quad^2,) the cell weight over quad^2 per point,
    and ``Q`` (C*quad^2, 2) the points.
    """
    h, w = instance.height, instance.width
    idx = np.arange(h * w) if near is None else np.asarray(near, dtype=np.int64)
    c = np.stack([idx % w, idx // w], axis=1).astype(np.float64)
    W = instance.weights.ravel()[idx]
    reach = instance.fov / 2.0 * math.sqrt(2) + math.sqrt(0.5) + 1e-9
    s, g = np.asarray(instance.start, float), np.asarray(instance.goal, float)
    ell = np.hypot(*(c - s).T) + np.hypot(*(c - g).T)
    keep = np.flatnonzero((W > 0) & (ell <= instance.eps_length + 2 * reach))
    cells, c, W = idx[keep], c[keep], W[keep]
    off = (np.arange(quad) + 0.5) / quad - 0.5
    ox, oy = np.meshgrid(off, off)
    o = np.stack([ox.ravel(), oy.ravel()], axis=1)
    Q = (c[:, None, :] + o[None]).reshape(-1, 2)
    Wq = np.repeat(W / len(o), len(o))
    return cells, Wq, Q


def cells_near(instance: Instance, pts: np.ndarray, radius: float) -> np.ndarray:
    """The cells (sorted flat indices) with a point within ``radius`` (per axis) of a point of
    ``pts``, plus half a cell: those whose quadrature points can be that close."""
    h, w = instance.height, instance.width
    R = radius + 0.5
    k = int(math.ceil(2 * R)) + 2
    lo = np.floor(np.asarray(pts, dtype=np.float64) - R).astype(np.int64)
    off = np.arange(k)
    out = []
    for i in range(0, len(lo), 4096):  # bounded memory on long paths
        p, b = np.asarray(pts[i: i + 4096], dtype=np.float64), lo[i: i + 4096]
        cx = b[:, 0:1] + off[None]
        cy = b[:, 1:2] + off[None]
        okx = (cx >= 0) & (cx < w) & (np.abs(cx - p[:, 0:1]) <= R)
        oky = (cy >= 0) & (cy < h) & (np.abs(cy - p[:, 1:2]) <= R)
        keys = cy[:, :, None] * w + cx[:, None, :]
        out.append(np.unique(keys[oky[:, :, None] & okx[:, None, :]]))
    return np.unique(np.concatenate(out)) if out else np.zeros(0, dtype=np.int64)


def _sig(z):
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def surrogate_coverage(instance: Instance, pts, samples: float, quad: int, beta: float) -> float:
    """The surrogate objective in numpy (the casadi model builds the same expression)."""
    pts = np.asarray(pts, dtype=np.float64)
    _, Wq, Q = quadrature(instance, quad)
    P = sample_matrix(pts, samples) @ pts
    r = instance.fov / 2.0
    dx = Q[:, :1] - P[None, :, 0]
    dy = Q[:, 1:] - P[None, :, 1]
    B = _sig(beta * (r - dx)) * _sig(beta * (r + dx)) * _sig(beta * (r - dy)) * _sig(beta * (r + dy))
    U = 1.0 - np.exp(np.sum(np.log1p(-B * (1 - 1e-12)), axis=1))
    return float(Wq @ U)


# --- the NLP ---------------------------------------------------------------------------------------

def interacting_pairs(instance: Instance, P0: np.ndarray, params: Params, beta: float):
    """Quadrature points and (point, sample) pairs that can interact within the trust region.

    A sample is a fixed convex combination of two waypoints, so within a stage it moves at most
    ``trust`` per axis; a point farther than ``fov/2 + trust + 6/beta`` (per axis) from a sample's
    start contributes ``B < sig(-6) = 0.0025`` for that sample at any point of the stage and is
    left out. This makes the model grow with the path, not with the grid.
    Returns ``(Wq, Q, qi, kj)``: weights and points kept, and the pair index arrays.
    """
    from scipy.spatial import cKDTree

    radius = instance.fov / 2.0 + params.trust + 6.0 / beta
    near = None
    if instance.width * instance.height * params.quad ** 2 > QUAD_NEAR:  # large grids
        near = cells_near(instance, P0, radius)
    _, Wq, Q = quadrature(instance, params.quad, near)
    pairs = cKDTree(Q).sparse_distance_matrix(cKDTree(P0), radius, p=np.inf,
                                              output_type="ndarray")
    qi, kj = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    used, qi = np.unique(qi, return_inverse=True)
    return Wq[used], Q[used], qi, kj


def _solve_stage(instance: Instance, x0: np.ndarray, params: Params, beta: float,
                 seconds: float, box: tuple | None = None) -> tuple[np.ndarray, str, int]:
    """One IPOPT solve from ``x0`` within ``seconds`` (the model's build included); returns
    (point, IPOPT return status, iterations). ``box``: the corridors' bounds ``(lo, hi)`` on
    every vertex (:func:`corridors`), None without zones. A model of more pairs than :data:`MAX_PAIRS`, or
    than :data:`PAIRS_PER_SECOND` times ``seconds``, is not built (status :data:`TOO_LARGE`)."""
    import casadi as ca
    import scipy.sparse as sp

    t0 = time.perf_counter()
    n = len(x0)
    M = sample_matrix(x0, params.samples)
    # a cheap estimate first (samples x points in reach of each): the pair search is one C call
    reach = (2 * (instance.fov / 2.0 + params.trust + 6.0 / beta) + 1) ** 2
    est = len(M) * min(reach, instance.width * instance.height) * params.quad ** 2
    if est > 2 * min(MAX_PAIRS, PAIRS_PER_SECOND * seconds):
        return x0.copy(), (f"{TOO_LARGE}{' for the time left' if est <= 2 * MAX_PAIRS else ''}: "
                           f"about {est:,.0f} point-sample pairs"), 0
    Wq, Q, qi, kj = interacting_pairs(instance, M @ x0, params, beta)
    if len(qi) == 0 or not np.any(Wq > 0):  # no weight the path could reach: nothing to refine
        return x0.copy(), "no weight within reach", 0
    if len(qi) > MAX_PAIRS:
        return x0.copy(), f"{TOO_LARGE}: {len(qi):,} point-sample pairs (at most {MAX_PAIRS:,})", 0
    left = max(seconds - (time.perf_counter() - t0), 0.0)
    if len(qi) > PAIRS_PER_SECOND * left:
        return x0.copy(), (f"{TOO_LARGE} for the time left: {len(qi):,} point-sample pairs in "
                           f"{left:.3g} s"), 0
    r = instance.fov / 2.0
    seg = np.hypot(*np.diff(x0, axis=0).T)
    l_min = min(params.min_segment, 0.999 * float(np.min(seg)))
    if instance.min_leg:
        # every leg at least min_leg: each segment at least that long (conservative: a leg is one
        # or more segments); with zones, a shorter segment of the start (a piece of a segment the
        # corridors cut) is only kept from shrinking
        leg = np.full(len(seg), instance.min_leg + LENGTH_MARGIN)
        l_min = ca.DM(np.maximum(l_min, leg if box is None else np.minimum(leg, seg)))

    opti = ca.Opti()
    X = opti.variable(n, 2)
    opti.subject_to(X[0, :] == ca.DM(x0[:1]))
    opti.subject_to(X[n - 1, :] == ca.DM(x0[-1:]))
    if n > 2:  # inside the area, and inside the stage's trust region
        t = params.trust
        for col, top in ((0, instance.width - 1), (1, instance.height - 1)):
            lo = np.maximum(0.0, x0[1:n - 1, col] - t)
            hi = np.minimum(float(top), x0[1:n - 1, col] + t)
            if box is not None:
                lo = np.maximum(lo, box[0][1:n - 1, col])
                hi = np.minimum(hi, box[1][1:n - 1, col])
            opti.subject_to(opti.bounded(ca.DM(lo), X[1:n - 1, col], ca.DM(hi)))
    D = X[1:, :] - X[:-1, :]
    sq = D[:, 0] ** 2 + D[:, 1] ** 2
    norm = ca.sqrt(sq + DELTA)
    opti.subject_to(ca.sum1(norm) <= instance.eps_length - LENGTH_MARGIN)
    opti.subject_to(sq >= l_min ** 2)
    if n > 2 and instance.eps_smoothness < math.pi - ANGLE_MARGIN:
        u, v = D[:-1, :], D[1:, :]
        dot = u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]
        c = math.cos(max(instance.eps_smoothness - ANGLE_MARGIN, 0.0))
        opti.subject_to(dot - c * norm[:-1] * norm[1:] >= 0)

    # one entry per interacting pair: the sample's position is row kj of M X (linear in X)
    Mp = ca.DM(sp.csc_matrix(sp.csr_matrix(M)[kj]))  # rows picked sparse: paths cut by corridors are long
    dx = ca.DM(Q[qi, 0]) - ca.mtimes(Mp, X[:, 0])
    dy = ca.DM(Q[qi, 1]) - ca.mtimes(Mp, X[:, 1])
    S = ca.DM(sp.csc_matrix((np.ones(len(qi)), (qi, np.arange(len(qi)))), shape=(len(Q), len(qi))))

    def sig(z):
        return 0.5 * (1.0 + ca.tanh(0.5 * z))

    B = sig(beta * (r - dx)) * sig(beta * (r + dx)) * sig(beta * (r - dy)) * sig(beta * (r + dy))
    U = 1.0 - ca.exp(ca.mtimes(S, ca.log1p(-B * (1 - 1e-12))))  # noisy-or per point
    opti.minimize(-ca.mtimes(ca.DM(Wq[None, :]), U))
    opti.set_initial(X, x0)
    opti.solver("ipopt", {"print_time": False, "error_on_fail": False},
                {"print_level": 0, "sb": "yes", "max_iter": params.max_iter,
                 "max_wall_time": max(float(seconds) - (time.perf_counter() - t0), 1e-3), "tol": 1e-6,
                 "constr_viol_tol": 1e-9, "hessian_approximation": "limited-memory"})
    try:
        with keep_interrupts():  # casadi turns a Ctrl-C into a warning
            sol = opti.solve_limited()
        x = np.asarray(sol.value(X), dtype=np.float64).reshape(n, 2)
    except RuntimeError:
        try:  # IPOPT's last iterate
            x = np.asarray(opti.debug.value(X), dtype=np.float64).reshape(n, 2)
        except RuntimeError:  # no iterate at all: the stage leaves the point as it was
            return x0.copy(), "the solver returned no iterate", 0
    stats = opti.stats()
    x[:, 0] = np.clip(x[:, 0], 0, instance.width - 1)
    x[:, 1] = np.clip(x[:, 1], 0, instance.height - 1)
    x[0], x[-1] = x0[0], x0[-1]
    return x, str(stats.get("return_status", "")), int(stats.get("iter_count", 0))


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    from ..registry import get, nested_params, solve

    if params.base == "refine":
        raise InputError("param.base", "the base must be another method than refine")
    try:
        get(params.base)
    except InputError as exc:
        raise InputError("param.base", exc.message) from None
    base_params = nested_params("base_params", params.base, params.base_params)
    share = (max(params.base_share * deadline.remaining(), 1e-3) if deadline.seconds is not None
             else None)
    try:
        base = solve(instance, params.base, seed=_seed(rng), time_limit=share, params=base_params)
    except InputError as exc:  # name the refine parameter that caused it
        field = "param.base" if exc.field in ("moves", "min_leg") else "param.base_params"
        raise InputError(field, f"{exc.field}: {exc.message}") from None
    if base.path is None:
        # a lattice base's proof (infeasible) proves nothing about the any-angle problem
        st = NOT_FOUND if base.status in PROVEN else base.status
        return MethodOutput(st, None, message=f"base {params.base}: {base.message or base.status}")
    base_pts = as_path(base.path)
    base_m = evaluate(instance, base_pts)
    limited = base.status == TIME_LIMIT

    x_start = add_waypoints(simplify(base_pts), params.extra_waypoints, params.split_length)
    best, best_cov, history, lim, too_large = refine_starts(instance, x_start, params, rng, deadline)
    limited |= lim
    stages = len(history)
    status = TIME_LIMIT if limited else FEASIBLE
    if not base_m.feasible and best is None:
        # a path that touches a zone is never returned, not even as the best infeasible one
        zoned = touches_zone(instance, base_pts)
        return MethodOutput(TIME_LIMIT if limited else NOT_FOUND, None if zoned else base.path,
                            message=f"{NO_FEASIBLE}: the base {params.base} path is infeasible"
                                    f"{' (it touches a no-fly zone: not given)' if zoned else ''}"
                                    f" and the refinement found no feasible path")
    if best is not None and (not base_m.feasible or best_cov > base_m.coverage + 1e-9):
        gain = best_cov - base_m.coverage
        return MethodOutput(status, best, rise=1.0, history=history,
                            message=f"refined {params.base} path: coverage {base_m.coverage:.6g} -> "
                                    f"{best_cov:.6g} ({gain:+.6g}) in {stages} IPOPT stages")
    why = (f"the NLP is too large ({too_large})" if too_large and stages == 0 else
           "no stage ran before the time limit" if stages == 0 else
           "no refined path was feasible" if best is None else
           f"no refined path beat the base coverage {base_m.coverage:.6g} (best {best_cov:.6g})")
    return MethodOutput(status, base.path, rise=1.0, history=history, message=f"base {params.base} path kept: {why}")


def refine_starts(instance: Instance, x_start: np.ndarray, params: Params, rng: np.random.Generator,
                  deadline: Deadline, starts: int | None = None, seconds: float | None = None):
    """The refinement proper: ``x_start`` (the simplified base path with its midpoints), then
    ``starts - 1`` (default ``params.starts - 1``) copies with Gaussian noise (``jitter``) on the
    interior points, each through the ``rounds`` continuation stages (``beta = sharpness 2^j``);
    every stage's point is scored by the evaluator and pulled back towards the last feasible one if
    it breaks a constraint. Within ``seconds`` (default: the deadline's time left).

    Returns ``(best, best_cov, history, limited, too_large)``: the best feasible point as a list
    (None if none), its coverage, one record per IPOPT stage, whether the time cut a stage short,
    and the status of a stage whose model was too large (it ends the refinement), else None.
    """
    starts = params.starts if starts is None else starts
    if instance.min_leg:
        # every segment at least min_leg long (the NLP keeps them so): short legs merged into
        # chords, then the midpoints again, only on segments whose halves are long enough
        x_start = add_waypoints(merge_short_legs(x_start, instance.min_leg), params.extra_waypoints,
                                max(params.split_length, 2.0 * instance.min_leg))
    if touches_zone(instance, x_start):  # no corridor around it: nothing to refine
        return None, -math.inf, [], False, None
    stop = deadline.elapsed() + (deadline.remaining() if seconds is None
                                 else min(seconds, deadline.remaining()))
    best, best_cov, history, limited, too_large = None, -math.inf, [], False, None
    for s in range(starts):
        if too_large:
            break
        if deadline.elapsed() >= stop:
            limited = True
            break
        x = x_start.copy()
        if s > 0 and len(x) > 2:
            x[1:-1] += rng.normal(0.0, params.jitter, size=(len(x) - 2, 2))
            x[1:-1, 0] = np.clip(x[1:-1, 0], 0, instance.width - 1)
            x[1:-1, 1] = np.clip(x[1:-1, 1], 0, instance.height - 1)
            if touches_zone(instance, x):  # back towards the base path, out of the zones
                x = pull_back(instance, x_start, x, ok=lambda y: not touches_zone(instance, y))
        if len(x) < 2 or np.min(np.hypot(*np.diff(x, axis=0).T)) <= 0:
            continue
        anchor = x if is_feasible(instance, x, path_length(x), path_smoothness(x)) else None
        for j in range(params.rounds):
            left = stop - deadline.elapsed()
            if left <= 0:
                limited = True
                break
            beta = params.sharpness * 2.0 ** j
            box = None
            if instance.no_fly:
                if touches_zone(instance, x):  # a stage left the corridors (and no anchor)
                    break
                x, lo, hi = corridors(instance, x, params.trust)
                box = (lo, hi)
                # the anchor is None or x itself here (a stage ends feasible, pulled back or
                # without one), and the cut pieces keep x's geometry: it stays the anchor
                anchor = None if anchor is None else x
            x, ipopt_status, iters = _solve_stage(instance, x, params, beta, left, box)
            if ipopt_status.startswith(TOO_LARGE):
                too_large = ipopt_status
                limited |= "time left" in ipopt_status
                break
            limited |= "Wall" in ipopt_status or "CPU" in ipopt_status
            m = evaluate(instance, x.tolist())
            pulled = False
            if not m.feasible and anchor is not None:
                x, pulled = pull_back(instance, anchor, x), True
                m = evaluate(instance, x.tolist())
            if m.feasible:
                anchor = x
                if m.coverage > best_cov:
                    best, best_cov = x.tolist(), m.coverage
            history.append({"start": s, "stage": j, "beta": beta, "ipopt": ipopt_status,
                            "iterations": iters, "coverage": m.coverage, "feasible": m.feasible,
                            "pulled_back": pulled, "elapsed_s": deadline.elapsed()})
    return best, best_cov, history, limited, too_large


def _seed(rng: np.random.Generator) -> int | None:
    """The seed the solve's rng was made from, so the base runs exactly as it would alone."""
    entropy = getattr(rng.bit_generator.seed_seq, "entropy", None)
    return entropy if isinstance(entropy, int) else int(rng.integers(2**31))
