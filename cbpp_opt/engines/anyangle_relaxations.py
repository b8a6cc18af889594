"""Upper bounds on the any-angle optimum ([contract, sections 2-3][contract-2]; proofs in
formulations/anyangle_bound.md).

The any-angle problem: paths with real vertices anywhere in the area, from S to G, within the
instance's ``eps_l`` and ``eps_s``; coverage ``f_c = sum_c W_c H_c`` with ``H_c`` the area of cell
``c`` inside ``R = P (+) Q``, the path dilated by the ``fov x fov`` square ``Q`` (the union over
segments of the convex hull of the squares at their ends). Four bounds, the smallest reported:

- **Straight bound** (:func:`straight_bound`). With ``eps_s = 0`` no junction may turn, so the only
  feasible path is the segment S-G; its coverage is the optimum.
- **Mass bound** (:func:`mass_bound`). ``area(R) <= f^2 + sum_i f (|dx_i| + |dy_i|) <=
  f^2 + sqrt2 f eps_l``, of which the part of the squares at S and G outside the cells is lost and
  their cells are swept for sure; only cells within Chebyshev ``(f + 1)/2`` of a point ``p`` with
  ``|S p| + |p G| <= eps_l`` can be touched. A fractional knapsack by weight over those cells.
- **Slice bound** (:func:`slice_bound`). On every horizontal line, ``R`` is the path's part within
  ``f/2`` of the line, projected and dilated by ``f/2``: at most its x-variation there plus ``f/2``
  per crossing of the band's two edges (and per end S, G inside the band), and likewise for
  vertical lines and wider bands. An LP over pixel coverages and the path's x- and y-variation per
  height and per abscissa slab, each slab's length at least the norm of its two variations.
- **Checkpoint bound** (:func:`checkpoint_bound`). The path is cut at checkpoints ``q_0 = S,
  q_1, ...``: ``q_{k+1}`` is the first point after ``q_k`` at Chebyshev distance ``g`` from it, so
  every piece between checkpoints is at least ``g`` long, stays in the square of radius ``g`` around
  its start, and ``R = (S (+) Q) U N_1 U N_2 ...`` with ``N_k`` what piece ``k`` sweeps beyond the
  square at its start (the union telescopes). The checkpoints are rounded to a lattice of spacing
  ``h`` (``g`` a multiple of ``h``), which makes consecutive rounded checkpoints exactly ``g`` apart
  in Chebyshev distance; each piece's ``N_k`` lies in a region determined by the two rounded
  checkpoints and by how much longer than its chord the piece is (an ellipse argument), and its
  area is at most ``f`` times the piece's L1 length, itself at most ``l psi(g / l)``. Each step's
  reward is a fractional knapsack of the cell weights over its region under that mass cap, with the
  piece's length priced by ``lambda`` (the length budget dualised). A dynamic program over rounded
  checkpoint walks maximises the sum of step rewards, which dominate every such piece; each cell's
  double counting is priced by multipliers ``0 <= mu_c <= W_c`` as in
  :func:`cbpp_opt.engines.lattice_relaxations.lagrangian_bound`. Every ``(mu, lambda)`` gives a valid bound;
  the bound is convex in them, and cutting planes in a trust region (:func:`minimise_convex`)
  search for a small one.

With no-fly zones ([contract, section 8][contract-8]) each bound stays valid as it is (the zones
only remove paths; a zone cell still counts its weight where seen), and :func:`zone_reach` tightens them: lower
bounds on the distance from S and to G *around* the zones (a visibility graph of the zones'
convex corners, per sub-cell of the area) replace the Euclidean ones in the touchable cells of
the mass and slice bounds and in the checkpoint programme's masks, so checkpoints never sit in a
zone. ``-inf`` then proves that no feasible path exists (:class:`AnyAngleBound` ``proof``;
formulations/anyangle_bound.md, 5).

The smoothness limit is used only by the straight bound: a path may turn by up to ``eps_s`` at
each of arbitrarily many junctions, so any ``eps_s > 0`` allows tight turns.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.optimize import linprog  # at import, not in a solve's time: about 0.3 s

from ..evaluate import cell_areas, evaluate
from ..geometry import in_block
from ..instance import TOL, Instance
from ..runtime import Deadline, DeadlineExpired

SQRT2 = math.sqrt(2.0)
#: the checkpoint bound is skipped (inf) beyond these: fields of view whose stencil windows would be
#: huge, dynamic programmes of more array operations than this (seconds each), and programmes whose
#: arrays would take more bytes than this (:func:`program_size`; checked before anything is built)
MAX_FOV_CHECKPOINT = 41
MAX_WORK = 2e9
MAX_BYTES = 2 ** 30
#: most bytes of one array of the step pricing (:meth:`CheckpointProgram._chunks`)
CHUNK_BYTES = 64 * 2 ** 20


@dataclass(frozen=True)
class AnyAngleBound:
    """The any-angle bounds of one instance (``inf`` where not computed)."""

    value: float  #: the smallest of the others
    mass: float
    checkpoint: float = math.inf
    straight: float = math.inf
    lower: float = 0.0  #: best feasible coverage seen (incumbent or a walk the search scored)
    iterations: int = 0  #: checkpoint programs solved
    slice: float = math.inf
    #: why no feasible path exists, when ``value`` is ``-inf`` (a proof, formulations/anyangle_bound.md, 5.1)
    proof: str = ""
    zones: str = ""  #: how the zones were used (empty without zones)


# --- the straight and mass bounds -----------------------------------------------------------------

def straight_bound(instance: Instance) -> float:
    """The coverage of the segment S-G when ``eps_s = 0`` (the only candidate path), else ``inf``;
    ``-inf`` when that segment is infeasible (it touches a zone: then no feasible path exists)."""
    if instance.eps_smoothness > TOL:
        return math.inf
    m = evaluate(instance, [list(instance.start), list(instance.goal)])
    return m.coverage if m.feasible else -math.inf


def _box_distance(px, py, cx, cy, r):
    """Euclidean distance from the point ``(px, py)`` to the squares of half-side ``r`` at
    ``(cx, cy)`` (arrays)."""
    dx = np.maximum(np.abs(cx - px) - r, 0.0)
    dy = np.maximum(np.abs(cy - py) - r, 0.0)
    return np.hypot(dx, dy)


def touchable_cells(instance: Instance, reach: "ZoneReach | None" = None) -> np.ndarray:
    """Cells that some feasible path can sweep: within Chebyshev ``(f + 1)/2`` (open) of a point
    ``p`` of the area with ``|S p| + |p G| <= eps_l``. Boolean (height, width). With ``reach``
    (:func:`zone_reach`), also of a sub-cell that a path around the zones reaches within ``eps_l``
    (formulations/anyangle_bound.md, 5.4)."""
    r = (instance.fov + 1) / 2.0
    # p lies in the square of half-side r around the cell centre, clipped to the area; the sum of
    # the distances to S and G over that box is at least the sum of the two box distances. The box
    # is a product of an x and a y interval, so each distance is hypot(x part, y part) (two rows)
    def axis(n, s, g):
        c = np.arange(n, dtype=np.float64)
        lo, hi = np.maximum(c - r, 0.0), np.minimum(c + r, n - 1.0)
        mid, half = (lo + hi) / 2, (hi - lo) / 2
        return np.maximum(np.abs(mid - s) - half, 0.0), np.maximum(np.abs(mid - g) - half, 0.0)

    (sx, sy), (gx, gy) = instance.start, instance.goal
    xs, xg = axis(instance.width, sx, gx)
    ys, yg = axis(instance.height, sy, gy)
    d = np.hypot(xs[None, :], ys[:, None])
    d += np.hypot(xg[None, :], yg[:, None])
    touch = d <= instance.eps_length + TOL
    return touch if reach is None else touch & reach.touchable(instance)


def end_squares(instance: Instance) -> tuple[np.ndarray, float]:
    """The cells inside ``Sq(S, f/2) ∪ Sq(G, f/2)`` (boolean (height, width); ``f`` odd and S, G cell
    centres, so each square is a block of whole cells) and the area of that union outside the cells.
    Every path sweeps both squares (formulations/anyangle_bound.md, 1)."""
    f, m = instance.fov, instance.m
    (sx, sy), (gx, gy) = instance.start, instance.goal
    cy, cx = np.mgrid[0: instance.height, 0: instance.width]
    inside = in_block(cx, cy, sx, sy, m) | in_block(cx, cy, gx, gy, m)
    union = 2.0 * f * f - max(f - abs(sx - gx), 0) * max(f - abs(sy - gy), 0)
    return inside, float(union - inside.sum())


def mass_bound(instance: Instance, threshold: bool = False, reach: "ZoneReach | None" = None):
    """``sum_c W_c H_c`` over ``sum_c H_c <= f^2 + sqrt2 f eps_l - a_out``, ``H_c = 1`` on the cells of
    the squares at S and G, ``0 <= H_c <= 1`` elsewhere, ``H_c = 0`` off the touchable cells; ``a_out``
    the area of those two squares outside the cells (formulations/anyangle_bound.md, 1). The largest
    weights first. With ``threshold``, ``(bound, tau)``: ``tau`` the weight of the marginal cell (the
    knapsack's dual price; 0 when every touchable cell fits). ``reach``: the touchable cells around
    the zones (:func:`touchable_cells`)."""
    f = instance.fov
    ends, outside = end_squares(instance)
    W = instance.weights
    mass = max(f * f + SQRT2 * f * instance.eps_length - outside - float(ends.sum()), 0.0)
    forced = float(W[ends].sum())
    w = W[touchable_cells(instance, reach) & ~ends]
    n = int(math.floor(mass))
    if n >= len(w):
        tau, value = 0.0, float(w.sum())
    else:  # the n largest weights and the next one, in linear time
        part = -np.partition(-w, n)
        tau = float(part[n])
        value = float(part[:n].sum() + (mass - n) * tau)
    return (forced + value, tau) if threshold else forced + value


# --- the zones: reach around them (formulations/anyangle_bound.md, 5) ----------------------------

#: sub-cells per cell side of the zone distance field, finest first: the finest whose sub-cells
#: number at most :data:`ZONE_QUERIES` is used
ZONE_SUBS = (4, 2, 1)
ZONE_QUERIES = 20_000
#: most corners of the visibility graph (its edges are tested pairwise); beyond it no zone field
ZONE_NODES = 1500
#: most share of the time left for the zone field (the slice and checkpoint bounds get the rest)
ZONE_SHARE = 0.25
#: the zones' interior is shrunk by this (cells) in the visibility test: a segment that only grazes
#: a zone (a corner, an edge) is visible despite rounding; one that enters the interior deeper
#: than this is not. Erring towards visible only lowers the distances (still lower bounds)
ZONE_EPS = 1e-9
#: (queries x candidate corners) floats held at once by the query rounds
ZONE_CHUNK = 4_000_000
#: corner pairs of the visibility graph tested between two deadline checks (20,000 took 0.6-1.2 s
#: on a 21 x 39 area with 130 zone cells, so a deadline of 0.1 s was passed by a second)
ZONE_PAIRS = 2_000


@dataclass(frozen=True)
class ZoneReach:
    """Lower bounds on the distance a feasible path flies from S and to G around the zones, per
    sub-cell (formulations/anyangle_bound.md, 5). Sub-cell ``(i, j)`` is the closed box
    ``[xlo[j], xhi[j]] x [ylo[i], yhi[i]]`` (each cell clipped to the area, cut into ``sub x sub``);
    every path point ``p`` in it has ``dist(S, p) >= dS[i, j]`` and ``dist(p, G) >= dG[i, j]``
    along the path, or lies within no feasible path (``inf`` in zones and in free cells that S
    cannot reach)."""

    sub: int
    xlo: np.ndarray
    xhi: np.ndarray
    ylo: np.ndarray
    yhi: np.ndarray
    dS: np.ndarray  #: (height * sub, width * sub)
    dG: np.ndarray
    geodesic: float  #: lower bound on the length of every feasible path (inf: none exists)
    proof: str = ""  #: why no feasible path exists, when ``geodesic`` exceeds the budget

    def _ranges(self, lo, hi, a0, a1, closed: bool):
        """Sub-cell index ranges ``[j0, j1]`` meeting ``[a0, a1]`` (closed) or ``(a0, a1)``."""
        side = ("left", "right") if closed else ("right", "left")
        return np.searchsorted(hi, a0, side[0]), np.searchsorted(lo, a1, side[1]) - 1

    def lower(self, x0, x1, y0, y1) -> tuple[np.ndarray, np.ndarray]:
        """``(dS, dG)`` of boxes ``[x0, x1] x [y0, y1]`` (arrays of one shape): the least over the
        sub-cells the closed box meets (``inf`` where it meets none)."""
        j0, j1 = self._ranges(self.xlo, self.xhi, x0, x1, True)
        i0, i1 = self._ranges(self.ylo, self.yhi, y0, y1, True)
        out = []
        for d in (self.dS, self.dG):
            best = np.full(np.shape(x0), np.inf)
            for di in range(int(np.max(i1 - i0, initial=-1)) + 1):
                for dj in range(int(np.max(j1 - j0, initial=-1)) + 1):
                    ok = (i0 + di <= i1) & (j0 + dj <= j1)
                    ii = np.clip(i0 + di, 0, d.shape[0] - 1)
                    jj = np.clip(j0 + dj, 0, d.shape[1] - 1)
                    best = np.where(ok, np.minimum(best, d[ii, jj]), best)
            out.append(best)
        return out[0], out[1]

    def touchable(self, instance: Instance) -> np.ndarray:
        """Cells within Chebyshev ``(f + 1)/2`` (open) of a sub-cell with ``dS + dG <= eps_l``:
        boolean (height, width); by a summed-area table of those sub-cells."""
        r = (instance.fov + 1) / 2.0
        reach = (self.dS + self.dG <= instance.eps_length + TOL).astype(np.int64)
        sat = np.zeros((reach.shape[0] + 1, reach.shape[1] + 1), dtype=np.int64)
        sat[1:, 1:] = reach.cumsum(0).cumsum(1)
        cx, cy = np.arange(instance.width, dtype=np.float64), np.arange(instance.height, dtype=np.float64)
        j0, j1 = self._ranges(self.xlo, self.xhi, cx - r, cx + r, False)
        i0, i1 = self._ranges(self.ylo, self.yhi, cy - r, cy + r, False)
        i0, i1, j0, j1 = i0[:, None], i1[:, None] + 1, j0[None, :], j1[None, :] + 1
        count = sat[i1, j1] - sat[i0, j1] - sat[i1, j0] + sat[i0, j0]
        return count > 0


def _pieces(n: int, sub: int):
    """Along one axis: cell ``i``'s extent ``[i - 1/2, i + 1/2]`` clipped to ``[0, n - 1]``, cut
    into ``sub`` equal pieces: ``(lo, hi, cell)`` per piece, in order."""
    i = np.repeat(np.arange(n), sub)
    k = np.tile(np.arange(sub), n)
    lo, hi = np.maximum(i - 0.5, 0.0), np.maximum(np.minimum(i + 0.5, n - 1.0), np.maximum(i - 0.5, 0.0))
    step = (hi - lo) / sub
    return lo + k * step, lo + (k + 1) * step, i


class _Sight:
    """Whether segments stay out of the zones' open interior and off their pinches (two zone cells
    meeting at a corner only, whose corner no path crosses): the visibility of 5.2."""

    def __init__(self, blocked: np.ndarray):
        ys, xs = np.nonzero(blocked)
        union = shapely.union_all(shapely.box(xs - 0.5, ys - 0.5, xs + 0.5, ys + 0.5))
        self.inner = shapely.buffer(union, -ZONE_EPS, join_style="mitre")
        shapely.prepare(self.inner)
        pad = np.pad(blocked, 1)
        sw, se, nw, ne = pad[:-1, :-1], pad[:-1, 1:], pad[1:, :-1], pad[1:, 1:]  # around corner (j, i)
        plugs = []
        for a, sgn in ((sw & ne & ~se & ~nw, 1.0), (se & nw & ~sw & ~ne, -1.0)):
            jy, ix = np.nonzero(a)
            cx, cy = ix - 0.5, jy - 0.5  # corner (ix - 1/2, jy - 1/2) of the padded index
            # the pinch's plug: the diagonal through it between the two zone cells' centres, inside
            # the closed zones (so no feasible path touches it), crossed by every segment through it
            plugs += [((x - 0.5, y - 0.5 * sgn), (x + 0.5, y + 0.5 * sgn)) for x, y in zip(cx, cy)]
        self.plugs = shapely.multilinestrings(plugs) if plugs else None
        if self.plugs is not None:
            shapely.prepare(self.plugs)

    def __call__(self, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
        out = np.all(P == Q, axis=1)  # a point of the free area sees itself
        lines = shapely.linestrings(np.stack([P[~out], Q[~out]], axis=1))
        hit = shapely.intersects(lines, self.inner)
        if self.plugs is not None:
            hit |= shapely.intersects(lines, self.plugs)
        out[~out] = ~hit
        return out


def _rounds(src, D, nodes, Q, limit, sight, deadline) -> np.ndarray:
    """Lower bounds on the distance from ``src`` to the points ``Q`` (5.3): the least
    ``D[v] + |v q|`` over ``src`` (``D = 0``) and the corners ``v`` that see ``q``, tested cheapest
    first. A point whose cheapest untested candidate costs more than its ``limit`` keeps that cost
    (every cheaper one was tested and does not see it); one seen by none, ``inf``."""
    pts = np.vstack([np.asarray(src, dtype=np.float64)[None], nodes])
    Dv = np.r_[0.0, D]
    keep = np.isfinite(Dv)
    pts, Dv = pts[keep], Dv[keep]
    out = np.full(len(Q), np.inf)
    size = max(1, ZONE_CHUNK // max(len(pts), 1))
    for a in range(0, len(Q), size):
        q, lim = Q[a: a + size], limit[a: a + size]
        cost = Dv[None, :] + np.hypot(q[:, None, 0] - pts[None, :, 0], q[:, None, 1] - pts[None, :, 1])
        order = np.argsort(cost, axis=1, kind="stable")
        cost = np.take_along_axis(cost, order, 1)
        res = np.full(len(q), np.inf)
        todo = np.arange(len(q))
        for r in range(len(pts)):
            deadline.check("the distances around the zones")
            c = cost[todo, r]
            over = c > lim[todo]
            res[todo[over]] = c[over]
            todo = todo[~over]
            if not todo.size:
                break
            seen = sight(q[todo], pts[order[todo, r]])
            res[todo[seen]] = cost[todo[seen], r]
            todo = todo[~seen]
            if not todo.size:
                break
        out[a: a + size] = res
    return out


def zone_reach(instance: Instance, deadline=None) -> ZoneReach | None:
    """The :class:`ZoneReach` of an instance with zones (formulations/anyangle_bound.md, 5): the
    free cells S reaches (4-connected), the visibility graph of the zones' convex corners, and per
    sub-cell the distances of its centre less its half-diagonal. None without zones, beyond
    :data:`ZONE_NODES` corners, or when the deadline passes (the Euclidean reach then stands)."""
    from scipy.ndimage import label
    from scipy.sparse.csgraph import dijkstra

    if not instance.no_fly:
        return None
    deadline = Deadline.of(deadline)
    B = np.asarray(instance.blocked, dtype=bool)
    H, Wd = B.shape
    el = instance.eps_length
    (sx, sy), (gx, gy) = instance.start, instance.goal
    sub = next((s for s in ZONE_SUBS if H * Wd * s * s <= ZONE_QUERIES), ZONE_SUBS[-1])
    xlo, xhi, xc = _pieces(Wd, sub)
    ylo, yhi, yc = _pieces(H, sub)
    inf = np.full((H * sub, Wd * sub), np.inf)
    comp, _ = label(~B)  # 4-connected free cells: the open pieces of the free area (5.1)
    if comp[sy, sx] != comp[gy, gx]:
        return ZoneReach(sub, xlo, xhi, ylo, yhi, inf, inf.copy(), math.inf,
                         "S and G lie in different pieces of the free area (4-connected free cells)")
    # convex corners of the zones strictly inside the area: one zone cell of the four around it
    pad = np.pad(B, 1)
    count = (pad[:-1, :-1].astype(int) + pad[:-1, 1:] + pad[1:, :-1] + pad[1:, 1:])
    jy, ix = np.nonzero(count == 1)
    cx, cy = ix - 0.5, jy - 0.5
    inside = (cx > 0) & (cx < Wd - 1) & (cy > 0) & (cy < H - 1)
    cx, cy = cx[inside], cy[inside]
    # corners whose every path is longer than the budget plus two sub-cell half-diagonals are
    # dropped: no point within that of a feasible path has a shortest path through them (5.3)
    slack = 2.0 * math.hypot(1.0 / sub, 1.0 / sub) / 2.0 + TOL
    near = np.hypot(cx - sx, cy - sy) + np.hypot(cx - gx, cy - gy) <= el + slack
    corners = np.c_[cx[near], cy[near]]
    if len(corners) + 2 > ZONE_NODES:
        return None
    try:
        sight = _Sight(B)
        pts = np.vstack([[sx, sy], [gx, gy], corners]).astype(np.float64)
        n = len(pts)
        iu, ju = np.triu_indices(n, 1)
        seen = np.zeros(len(iu), dtype=bool)
        for a in range(0, len(iu), ZONE_PAIRS):
            deadline.check("the visibility graph of the zones")
            b = a + ZONE_PAIRS
            seen[a: b] = sight(pts[iu[a: b]], pts[ju[a: b]])
        from scipy.sparse import coo_matrix

        length = np.hypot(*(pts[iu[seen]] - pts[ju[seen]]).T)
        graph = coo_matrix((np.maximum(length, 1e-300), (iu[seen], ju[seen])), shape=(n, n)).tocsr()
        D = dijkstra(graph, directed=False, indices=[0, 1])
        geodesic = float(D[0, 1])
        if geodesic > el + TOL:
            return ZoneReach(sub, xlo, xhi, ylo, yhi, inf, inf.copy(), geodesic,
                             f"the shortest way around the zones is {geodesic:.6g} long, "
                             f"more than eps_l = {el:.6g}")
        # the sub-cells to price: in S's piece of the free area, within the Euclidean ellipse
        mx, my = ((xlo + xhi) / 2)[None, :], ((ylo + yhi) / 2)[:, None]
        hx, hy = ((xhi - xlo) / 2)[None, :], ((yhi - ylo) / 2)[:, None]
        rad = np.broadcast_to(np.hypot(hx, hy), inf.shape)
        eS = np.hypot(np.maximum(np.abs(mx - sx) - hx, 0.0), np.maximum(np.abs(my - sy) - hy, 0.0))
        eG = np.hypot(np.maximum(np.abs(mx - gx) - hx, 0.0), np.maximum(np.abs(my - gy) - hy, 0.0))
        free = comp[yc[:, None], xc[None, :]] == comp[sy, sx]
        ask = free & (eS + eG <= el + TOL)
        q = np.c_[np.broadcast_to(mx, inf.shape)[ask], np.broadcast_to(my, inf.shape)[ask]]
        r = rad[ask]
        dq = _rounds((sx, sy), D[0, 2:], corners, q, el + r - eG[ask] + TOL, sight, deadline)
        dS = np.maximum(dq - r, eS[ask])
        dq = _rounds((gx, gy), D[1, 2:], corners, q, el + r - dS + TOL, sight, deadline)
        dG = np.maximum(dq - r, eG[ask])
    except DeadlineExpired:
        return None
    outS, outG = inf.copy(), inf.copy()
    outS[ask], outG[ask] = np.maximum(dS, 0.0), np.maximum(dG, 0.0)
    return ZoneReach(sub, xlo, xhi, ylo, yhi, outS, outG, geodesic)


# --- the slice bound ------------------------------------------------------------------------------

#: (1 / delta, most pixels): the slice bound's pixel size delta, finest first; the finest whose
#: pixel count (cells / delta^2) is at most the second number is used, none beyond the last.
#: Measured (2 cores): 10,560 pixels (11x15 at 1/8) 2.1 s, 3,600 (30x30 at 1/2) 0.9 s, but
#: 14,400 (30x30 at 1/4) 23 s
SLICE_GRIDS = ((8, 12_000), (4, 12_000), (2, 12_000))
#: most share of the time left that the slice bound's LP may take (the checkpoint relaxation
#: gets the rest). 0.45: on paper-bf-fig4 the LP takes 3.2 s on an idle machine, more than 0.3 of
#: the 10 s default (about 3 s), so the main job's bound there flipped between the slice's 105.94
#: and the mass bound's 112.64 with the load (NBE's gaps 0.25 or 0.30); at 0.45 every bundled
#: scenario and both 30x30 grids give the same bounds as at 0.3 when the LP fits
SLICE_SHARE = 0.45
#: band widenings s (cells, multiples of 1/2) of the slice bound's line inequalities
SLICE_WIDEN = (0.0, 0.5, 1.0, 2.0, 3.0)
SLICE_ANGLES = 16  #: directions of the polyhedral lower bound on sqrt(a^2 + b^2)
SLICE_MARGIN = 1e-6  #: added to the LP's optimum per unit of the total weight (tolerances)


def slice_bound(instance: Instance, sub: int | None = None, widen: tuple[float, ...] = SLICE_WIDEN,
                angles: int = SLICE_ANGLES, deadline=None, reach: "ZoneReach | None" = None) -> float:
    """The slice bound (formulations/anyangle_bound.md, 3): an LP over the coverage of
    ``delta x delta`` pixels (``delta = 1 / sub``) and the path's x- and y-variation per height
    slab and per abscissa slab, whose line inequalities hold for every horizontal and vertical line
    of the area and whose slab lengths are at least the Euclidean norm of their variations.
    ``sub`` None: the finest of :data:`SLICE_GRIDS` that fits (``inf``, not computed, beyond them).
    Also ``inf`` when the deadline passes or HiGHS does not prove the LP's optimum. ``reach``: the
    touchable cells around the zones (:func:`touchable_cells`)."""
    from scipy.sparse import coo_matrix, vstack

    deadline = Deadline.of(deadline)
    W = np.asarray(instance.weights, dtype=np.float64)
    H, Wd = W.shape
    if sub is None:
        sub = next((m for m, most in SLICE_GRIDS if H * Wd * m * m <= most), None)
        if sub is None:
            return math.inf
    if deadline.expired():
        return math.inf
    m, f = int(sub), instance.fov
    r, d = f / 2.0, 1.0 / m
    qs = sorted({int(round(w * m)) for w in widen if w >= 0 and abs(w * m - round(w * m)) < 1e-9})
    touch = touchable_cells(instance, reach)
    ends, _ = end_squares(instance)
    nx, ny = Wd * m, H * m  # pixel columns and rows
    nsx, nsy = (Wd - 1) * m + 1, (H - 1) * m + 1  # abscissa and height slabs [j d, (j + 1) d)
    npix = nx * ny
    # variables: pixels v (row-major, y outer); per height slab: a (x-variation), b (y-variation),
    # l (length); per abscissa slab: c (y-variation), e (x-variation), k (length)
    o_a = npix
    o_b, o_l = o_a + nsy, o_a + 2 * nsy
    o_c = o_a + 3 * nsy
    o_e, o_k = o_c + nsx, o_c + 2 * nsx
    nvar = o_c + 3 * nsx
    up, dn = (f + 1) // 2, (f - 1) // 2
    rows, cols, vals, rhs = [], [], [], []

    def lines(n_lines, n_pix_line, n_slabs, pixels, o_var, o_cross, s_c, g_c):
        # line family: integral over the pixel row (column) k of the covered measure is at most
        # delta a(window) + r (b(slab below) + b(slab above)) + r |k's rows within r + s of S, G|
        for k in range(n_lines):
            lo_y, hi_y = -0.5 + k * d, -0.5 + (k + 1) * d
            for q in qs:
                idx = len(rhs)
                win = np.arange(max(k - m * up - q, 0), min(k + 1 + m * dn + q, n_slabs))
                ends_ = [j for j in (k - m * up - q, k + m * dn + q) if 0 <= j < n_slabs]
                c_ = np.r_[pixels(k), o_var + win, o_cross + np.asarray(ends_, dtype=np.int64)]
                v_ = np.r_[np.full(n_pix_line, d * d), np.full(len(win), -d), np.full(len(ends_), -r)]
                rows.append(np.full(len(c_), idx))
                cols.append(c_)
                vals.append(v_)
                rq = r + q * d
                rhs.append(r * sum(max(0.0, min(hi_y, c + rq) - max(lo_y, c - rq)) for c in (s_c, g_c)))

    (sx, sy), (gx, gy) = instance.start, instance.goal
    lines(ny, nx, nsy, lambda k: k * nx + np.arange(nx), o_a, o_b, sy, gy)
    lines(nx, ny, nsx, lambda i: np.arange(ny) * nx + i, o_c, o_e, sx, gx)
    n_lines = len(rhs)
    A_lines = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n_lines, nvar))
    # slab lengths: a cos t + b sin t <= l for t in [0, pi/2], and the lengths sum to at most eps_l
    th = np.linspace(0.0, math.pi / 2, max(int(angles), 2))
    blocks = []
    for o_x, o_y, o_len, n in ((o_a, o_b, o_l, nsy), (o_e, o_c, o_k, nsx)):
        j = np.repeat(np.arange(n), len(th))
        t = np.tile(th, n)
        rr = np.arange(len(j))
        blocks.append(coo_matrix((np.r_[np.cos(t), np.sin(t), -np.ones(len(j))],
                                  (np.r_[rr, rr, rr], np.r_[o_x + j, o_y + j, o_len + j])),
                                 shape=(len(j), nvar)))
        blocks.append(coo_matrix((np.ones(n), (np.zeros(n, dtype=np.int64), o_len + np.arange(n))),
                                 shape=(1, nvar)))
    A_ub = vstack([A_lines] + blocks).tocsr()
    b_ub = np.r_[rhs, np.zeros(nsy * len(th)), instance.eps_length, np.zeros(nsx * len(th)),
                 instance.eps_length]
    # the same path: its x-variation counted by heights and by abscissae, likewise y
    A_eq = np.zeros((2, nvar))
    A_eq[0, o_a: o_a + nsy], A_eq[0, o_e: o_e + nsx] = 1.0, -1.0
    A_eq[1, o_b: o_b + nsy], A_eq[1, o_c: o_c + nsx] = 1.0, -1.0
    bounds = np.zeros((nvar, 2))
    bounds[:, 1] = np.inf
    block = np.ones((m, m))
    bounds[:npix, 0] = np.kron(ends.astype(np.float64), block).ravel()  # the end squares are swept
    bounds[:npix, 1] = np.kron(touch.astype(np.float64), block).ravel()

    def crossed(n, a0, a1):  # every height (abscissa) between S's and G's is crossed at least once
        t = np.arange(n) * d
        return np.clip(np.minimum(t + d, max(a0, a1)) - np.maximum(t, min(a0, a1)), 0.0, None)

    bounds[o_b: o_b + nsy, 0] = crossed(nsy, sy, gy)
    bounds[o_e: o_e + nsx, 0] = crossed(nsx, sx, gx)
    cost = np.zeros(nvar)
    cost[:npix] = -np.kron(W, block).ravel() * d * d
    options = {}
    if deadline.seconds is not None:
        if deadline.expired():
            return math.inf
        options["time_limit"] = max(deadline.remaining(), 1e-3)
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=np.zeros(2), bounds=bounds,
                  method="highs", options=options)
    if res.status != 0:  # not proven optimal (time limit, or numerical trouble): no bound
        return math.inf
    # HiGHS proves the optimum to its tolerances (1e-7 on feasibility): a margin of 1e-6 per unit
    # of the weights keeps the reported value above the LP's exact optimum
    return float(-res.fun) + SLICE_MARGIN * (1.0 + float(W.sum()))


# --- the checkpoint bound: geometry ---------------------------------------------------------------

def psi(m: float) -> float:
    """Largest L1 length of a curve of Euclidean length 1 whose ends are ``m`` apart in Chebyshev
    distance (formulations/anyangle_bound.md, 2.3): ``sqrt2`` for ``m <= 1/sqrt2``, else
    ``m + sqrt(1 - m^2)``."""
    if m <= 1.0 / SQRT2:
        return SQRT2
    return m + math.sqrt(max(0.0, 1.0 - m * m))


def l1_cap(g: float, length: float) -> float:
    """``length * psi(g / length)``: the largest L1 length of a piece of that length whose ends are
    ``g`` apart in Chebyshev distance (``length >= g``)."""
    return length * psi(g / length)


def l1_tangent(g: float, length: float) -> tuple[float, float]:
    """``(c, s)`` of the tangent of the concave ``l -> l1_cap(g, l)`` at ``length > g``:
    ``l1_cap(g, l) <= c + s l`` for every ``l >= g``."""
    if length <= g:
        raise ValueError("the tangent at l = g is vertical")
    if length >= SQRT2 * g:
        return 0.0, SQRT2
    slope = length / math.sqrt(length * length - g * g)
    return l1_cap(g, length) - slope * length, slope


@dataclass(frozen=True)
class Stencils:
    """The step regions of the checkpoint program for one ``(fov, 1/h, g/h, betas)``
    (formulations/anyangle_bound.md, 2.4).

    A lattice point is ``a = n + p h`` (``n`` its cell, ``p`` in ``0 .. sub - 1`` per axis). For a
    move ``o`` (``|o|_inf = g``, in units of ``h``) and a length level ``j < J`` (``J = len(betas)``):
    piece lengths in ``[ell[o, j], ell[o, j+1])``, region ``(hex(a, a + o, f/2 + h/2 + beta_j) ∩
    Sq(a, f/2 + g + h/2)) \\ Sq(a, f/2 - h/2)``, mass cap ``cap[o, j]``. Level ``J``: lengths from
    ``ell[o, J]`` on, region the frame ``Sq(a, f/2 + g + h/2) \\ Sq(a, f/2 - h/2)``, mass cap
    ``sqrt2 f l``. In level ``j`` the mass cap ``f l1_cap(g, l)`` is replaced by its tangent at the
    level's top, ``f (capc + caps l)``, which lets the length be optimised in the level. The areas
    of the regions in the cells ``n + d``, ``d`` in ``lo .. hi`` per axis (``kk = k^2`` of them,
    row-major, ``dy`` outer), are the columns of ``areas[py, px]`` and ``frame[py, px]``.
    """

    fov: int
    sub: int  #: 1 / h
    steps: int  #: g / h
    betas: tuple[float, ...]
    moves: np.ndarray  #: (n_moves, 2) int, in units of h
    dmin: np.ndarray  #: (n_moves,) least chord of a piece whose rounded checkpoints differ by o
    ell: np.ndarray  #: (n_moves, J + 1) lower ends of the length levels
    capc: np.ndarray  #: (n_moves, J) intercept of the tangent of l1_cap at ell[:, j + 1]
    caps: np.ndarray  #: (n_moves, J) its slope
    lo: int
    hi: int
    areas: np.ndarray  #: (sub, sub, kk, n_moves * J)
    frame: np.ndarray  #: (sub, sub, kk)

    @property
    def h(self) -> float:
        return 1.0 / self.sub

    @property
    def g(self) -> float:
        return self.steps / self.sub

    @property
    def k(self) -> int:
        return self.hi - self.lo + 1


def step_region(a, o, beta: float | None, fov: int, h: float, g: float) -> shapely.Geometry:
    """Where a piece whose rounded checkpoints are ``a`` and ``a + o`` can sweep beyond its start
    square (formulations/anyangle_bound.md, 2.4), the one definition of the step regions:
    ``(hex(a, a + o; f/2 + h/2 + beta) ∩ Sq(a, f/2 + g + h/2)) \\ Sq(a, f/2 - h/2)`` for a length
    level ``beta``, or the frame ``Sq(a, f/2 + g + h/2) \\ Sq(a, f/2 - h/2)`` when ``beta`` is None
    (the last level and the final piece).

    Parameters
    ----------
    a, o : the start lattice point and the move, in cells.
    beta : the level's half-width ``B'`` of Lemma 3, or None for the frame.
    fov, h, g : the field of view, the lattice spacing and the checkpoint spacing.

    Returns
    -------
    shapely.Geometry
        The region, a polygon.
    """
    half = fov / 2.0
    ax, ay = (float(v) for v in a)
    outer, inner = half + g + h / 2.0, half - h / 2.0
    box = shapely.box(ax - outer, ay - outer, ax + outer, ay + outer)
    hole = shapely.box(ax - inner, ay - inner, ax + inner, ay + inner)
    if beta is None:
        return shapely.difference(box, hole)
    R = half + h / 2.0 + beta
    c = np.array([[-R, -R], [R, -R], [R, R], [-R, R]])
    hexa = shapely.convex_hull(shapely.multipoints(np.concatenate([c + (ax, ay), c + (ax + o[0], ay + o[1])])))
    return shapely.difference(shapely.intersection(hexa, box), hole)


@functools.lru_cache(maxsize=8)
def stencils(fov: int, sub: int, steps: int, betas: tuple[float, ...]) -> Stencils:
    """Build the step regions and their exact cell areas (shapely polygons, the evaluator's
    :func:`cbpp_opt.evaluate.cell_areas`)."""
    if sub < 1 or steps < 1:
        raise ValueError("sub and steps must be at least 1")
    betas = tuple(sorted(float(b) for b in betas))
    if not betas or betas[0] <= 0:
        raise ValueError("betas must be positive")
    h, g, half = 1.0 / sub, steps / sub, fov / 2.0
    M = steps
    moves = np.array([(x, y) for y in range(-M, M + 1) for x in range(-M, M + 1)
                      if max(abs(x), abs(y)) == M], dtype=np.int64)
    perp = np.minimum(np.abs(moves[:, 0]), np.abs(moves[:, 1])) * h
    dmin = np.hypot(g, np.maximum(perp - h, 0.0))
    J = len(betas)
    ell = np.empty((len(moves), J + 1))
    ell[:, 0] = dmin
    for j, b in enumerate(betas):
        ell[:, j + 1] = np.hypot(dmin, 2.0 * b)
    tang = np.array([[l1_tangent(g, float(ell[i, j + 1])) for j in range(J)] for i in range(len(moves))])
    capc, caps = tang[..., 0], tang[..., 1]
    outer, inner = half + g + h / 2.0, half - h / 2.0
    # cells n + d that a region of a point a in [n, n + 1 - h] can meet (positive area)
    lo = int(math.floor(-outer - 0.5)) + 1
    hi = int(math.ceil(1.5 - h + outer)) - 1
    k = hi - lo + 1
    polys, frames = [], []
    for py in range(sub):
        for px in range(sub):
            a = (px * h - lo, py * h - lo)  # local frame: cell n + d has index d - lo
            frames.append(step_region(a, None, None, fov, h, g))
            for o in moves * h:
                for b in betas:
                    polys.append(step_region(a, o, b, fov, h, g))
    areas = cell_areas(polys, k, k)
    frame = cell_areas(frames, k, k)
    # the window must hold each region whole
    assert np.allclose(areas.sum(axis=(1, 2)), shapely.area(np.asarray(polys)), atol=1e-7)
    assert np.allclose(frame.sum(axis=(1, 2)), shapely.area(np.asarray(frames)), atol=1e-7)
    areas = areas.reshape(sub, sub, len(moves) * J, k * k).transpose(0, 1, 3, 2).copy()
    frame = frame.reshape(sub, sub, k * k)
    return Stencils(fov, sub, steps, betas, moves, dmin, ell, capc, caps, lo, hi, areas, frame)


def program_size(instance: Instance, sub: int = 4, steps: int = 2,
                 betas: tuple[float, ...] = (1 / 32, 1 / 8, 1 / 4)) -> tuple[float, float]:
    """``(work, bytes)`` of one :class:`CheckpointProgram` of ``instance``, from its dimensions
    alone (nothing is allocated): the array operations of one dynamic programme (steps x moves x
    lattice points) and the peak bytes of its arrays (per lattice point: the step rewards and levels
    of every move, about 30 float64 and int64 arrays of the set-up and the DP, and one int16 back
    pointer per step when a walk is tracked)."""
    nx, ny = (instance.width - 1) * sub + 1, (instance.height - 1) * sub + 1
    K = math.floor(instance.eps_length / (steps / sub) + TOL)
    n_moves = 8 * steps
    points = float(nx) * ny
    return float(K) * n_moves * points, points * (n_moves * (9 + len(betas)) + 240 + 2 * min(K, 10 ** 9))


class CheckpointProgram:
    """The checkpoint relaxation of one instance (formulations/anyangle_bound.md, 2): :meth:`solve`
    gives the bound ``U(mu, lam)`` and a walk attaining it, :meth:`claims` that walk's ``A_c``.
    With ``reach`` (:func:`zone_reach`), the distances from S and to G of each lattice point are
    those around the zones (5.5). With a ``deadline``, :meth:`rewards` and :meth:`solve` raise
    :class:`cbpp_opt.runtime.DeadlineExpired` once it has passed (a dynamic programme cut short
    proves nothing, so there is no partial value)."""

    def __init__(self, instance: Instance, sub: int = 4, steps: int = 2,
                 betas: tuple[float, ...] = (1 / 32, 1 / 8, 1 / 4), deadline=None,
                 reach: "ZoneReach | None" = None):
        self.inst = instance
        self.deadline = Deadline.of(deadline)
        self.st = st = stencils(instance.fov, int(sub), int(steps), tuple(betas))
        self.W = np.asarray(instance.weights, dtype=np.float64)
        H, Wd = self.W.shape
        self.nx, self.ny = (Wd - 1) * st.sub + 1, (H - 1) * st.sub + 1
        self.K = int(math.floor(instance.eps_length / st.g + TOL))
        self.pad = max(-st.lo, st.hi) + 1
        iy, ix = np.mgrid[0: self.ny, 0: self.nx]
        self.cell_y, self.cell_x = iy // st.sub, ix // st.sub
        self.off_y, self.off_x = iy % st.sub, ix % st.sub
        ax, ay = ix / st.sub, iy / st.sub
        h = st.h
        (sx, sy), (gx, gy) = instance.start, instance.goal
        self.dS = _box_distance(sx, sy, ax, ay, h / 2.0)
        self.dG = _box_distance(gx, gy, ax, ay, h / 2.0)
        if reach is not None:  # around the zones: the lattice point's rounding box (5.5)
            x0, x1 = np.maximum(ax - h / 2.0, 0.0), np.minimum(ax + h / 2.0, Wd - 1.0)
            y0, y1 = np.maximum(ay - h / 2.0, 0.0), np.minimum(ay + h / 2.0, H - 1.0)
            zS, zG = reach.lower(x0, x1, y0, y1)
            # inf (no path point rounds there) becomes a finite distance beyond the budget: as
            # valid, masked all the same, and no inf * 0 in the final pieces' pricing
            big = 2.0 * instance.eps_length + 1.0
            self.dS = np.minimum(np.maximum(self.dS, zS), big)
            self.dG = np.minimum(np.maximum(self.dG, zG), big)
        self.s_idx = (sy * st.sub, sx * st.sub)
        self.final_ok = np.maximum(np.abs(ax - gx), np.abs(ay - gy)) <= st.g + 1e-12
        self.groups = []  # lattice points by sub-offset: (py, px, iy, ix, flat cell index)
        for py in range(st.sub):
            for px in range(st.sub):
                sel = (self.off_y == py) & (self.off_x == px)
                if sel.any():
                    yy, xx = np.nonzero(sel)
                    self.groups.append((py, px, yy, xx, self.cell_y[sel] * Wd + self.cell_x[sel]))
        d = np.arange(st.lo, st.hi + 1)
        cy, cx = np.mgrid[0:H, 0:Wd]
        self._py = (cy.ravel()[:, None, None] + d[:, None] + self.pad)
        self._px = (cx.ravel()[:, None, None] + d[None, :] + self.pad)
        m = instance.m
        self.block = (slice(sy - m + self.pad, sy + m + 1 + self.pad),
                      slice(sx - m + self.pad, sx + m + 1 + self.pad))
        self._dSG = (self.dS, self.dG, instance.eps_length + 1e-9)

    def mask(self, k: int) -> np.ndarray:
        """The lattice points where checkpoint ``k`` may lie: ``max(k g, dist(S, a)) + dist(a, G)
        <= eps_l`` (formulations/anyangle_bound.md, 2.6), computed per step (a list of them all
        would take ``K`` grids)."""
        dS, dG, el = self._dSG
        return np.maximum(k * self.st.g, dS) + dG <= el

    def _check(self, what: str) -> None:
        self.deadline.check(what)

    def _patches(self, Wm: np.ndarray) -> np.ndarray:
        """(cells, kk): the weights of the cells ``n + d`` around every cell ``n``."""
        Wp = np.pad(Wm, self.pad)
        return Wp[self._py, self._px].reshape(self._py.shape[0], -1)

    def _sorted(self, Wm: np.ndarray):
        """The window weights of every cell, largest first, and their order (for the knapsacks)."""
        P = self._patches(Wm)
        order = np.argsort(-P, axis=1, kind="stable")
        return np.take_along_axis(P, order, 1), order

    def _priced(self, Ps, As, lam, c, slope, lo, hi):
        """``max_{lo <= l <= hi} K(f (c + slope l)) - lam l`` per column, ``K`` the fractional
        knapsack of the sorted weights ``Ps`` (n, kk) over the region areas ``As`` (n, kk, S);
        ``c, slope, lo, hi`` broadcast to (n, S) (``hi`` may be inf). The function is concave in
        ``l``: its maximiser is the length whose capacity holds the cells worth more than
        ``lam / (f slope)``, clipped to ``[lo, hi]``. Returns (value, length, taken (n, kk, S))."""
        f = self.inst.fov
        c, slope, lo, hi = (np.atleast_2d(np.asarray(v, dtype=np.float64)) for v in (c, slope, lo, hi))
        above = Ps[:, :, None] > (lam / (f * slope))[:, None, :]
        cstar = (As * above).sum(axis=1)
        ell = np.clip((cstar / f - c) / slope, lo, hi)
        taken = _taken(Ps, As, f * (c + slope * ell))
        return np.einsum("nk,nks->ns", Ps, taken) - lam * ell, ell, taken

    def rewards(self, Wm: np.ndarray, lam: float):
        """Step rewards for the cell weights ``Wm = W - mu >= 0`` and the length price ``lam``
        (formulations/anyangle_bound.md, 2.5): ``best (ny, nx, n_moves)`` (the best level, the
        length priced), the level chosen, the final pieces' rewards ``(ny, nx)`` and the start
        square's weight. Every reward is a fractional knapsack of the cell weights over the level's
        region under its mass cap, maximised over the level's lengths: convex in ``(mu, lam)``."""
        st = self.st
        J, nm = len(st.betas), len(st.moves)
        Ps_all, order = self._sorted(Wm)
        c = np.c_[st.capc, np.zeros(nm)].reshape(-1)
        slope = np.c_[st.caps, np.full(nm, SQRT2)].reshape(-1)
        lo = st.ell.reshape(-1)
        hi = np.c_[st.ell[:, 1:], np.full(nm, np.inf)].reshape(-1)
        best = np.full((self.ny, self.nx, nm), -np.inf)
        level = np.zeros((self.ny, self.nx, nm), dtype=np.int8)
        final = np.full((self.ny, self.nx), -np.inf)
        for py, px, yy, xx, cells in self._chunks():
            self._check("pricing the checkpoint steps")
            Ps, oc = Ps_all[cells], order[cells]
            As = st.areas[py, px][oc]  # (n, kk, nm * J), rows in each cell's weight order
            Fs = st.frame[py, px][oc]
            As = np.concatenate([As.reshape(len(cells), -1, nm, J),
                                 np.broadcast_to(Fs[:, :, None, None], (len(cells), Fs.shape[1], nm, 1))],
                                axis=-1).reshape(len(cells), Fs.shape[1], nm * (J + 1))
            v, _, _ = self._priced(Ps, As, lam, c, slope, lo, hi)
            v = v.reshape(len(cells), nm, J + 1)
            lv = np.argmax(v, axis=-1)
            best[yy, xx] = np.take_along_axis(v, lv[..., None], -1)[..., 0]
            level[yy, xx] = lv
            fin, _, _ = self._priced(Ps, Fs[..., None], lam, np.zeros((1, 1)), np.full((1, 1), SQRT2),
                                     self.dG[yy, xx][:, None], np.full((1, 1), np.inf))
            final[yy, xx] = np.where(self.final_ok[yy, xx], fin[:, 0], -np.inf)
        start = float(np.pad(Wm, self.pad)[self.block].sum())
        return best, level, final, start

    def _chunks(self, size: int = 1024):
        """The groups of lattice points by sub-offset, in chunks of at most ``size`` points, fewer
        for wide fields of view: the knapsacks hold ``size * kk * n_moves * (J + 1)`` float64 at
        once, in a few arrays, kept under :data:`CHUNK_BYTES` each."""
        st = self.st
        per_point = 8 * st.k * st.k * len(st.moves) * (len(st.betas) + 1)
        size = max(1, min(size, CHUNK_BYTES // per_point))
        for py, px, yy, xx, cells in self.groups:
            for a in range(0, len(cells), size):
                yield py, px, yy[a: a + size], xx[a: a + size], cells[a: a + size]

    def work(self) -> float:
        """Array operations of one dynamic program (steps x moves x lattice points)."""
        return float(self.K) * len(self.st.moves) * self.nx * self.ny

    def _step(self, y: int, x: int, i: int | None, lv: int | None, Wm: np.ndarray, lam: float,
              patches: np.ndarray | None = None):
        """One step's claimed areas (k, k) in its window and its priced length; ``i`` None: the
        final piece. ``patches``: :meth:`_patches` of ``Wm``, if computed already."""
        st = self.st
        J = len(st.betas)
        cell = self.cell_y[y, x] * self.W.shape[1] + self.cell_x[y, x]
        P = (self._patches(Wm) if patches is None else patches)[cell]
        order = np.argsort(-P, kind="stable")
        Ps = P[order][None]
        py, px = self.off_y[y, x], self.off_x[y, x]
        one = np.ones((1, 1))
        if i is None or lv == J:
            As = st.frame[py, px][order][None, :, None]
            lo = (self.dG[y, x] if i is None else st.ell[i, J]) * one
            args = (0.0 * one, SQRT2 * one, lo, np.inf * one)
        else:
            As = st.areas[py, px][:, i * J + lv][order][None, :, None]
            args = (st.capc[i, lv] * one, st.caps[i, lv] * one, st.ell[i, lv] * one, st.ell[i, lv + 1] * one)
        _, ell, taken = self._priced(Ps, As, lam, *args)
        out = np.zeros(len(order))
        out[order] = taken[0, :, 0]
        return out.reshape(st.k, st.k), float(ell[0, 0])

    def solve(self, mu: np.ndarray, lam: float, track: bool = True, others: int = 0):
        """``(U(mu, lam), walk)``: the bound, valid for every ``0 <= mu <= W`` and ``lam >= 0``,
        and (with ``track``) a maximising walk as a dict, else None. ``-inf`` if no rounded
        checkpoint walk reaches G (then no feasible path exists either). With ``others``, the walk
        dict also holds (key ``others``) up to that many further walks: the best ones with other
        numbers of steps (each gives a cutting plane of the bound)."""
        st = self.st
        Wm = self.W - mu
        best, level, final, start = self.rewards(Wm, lam)
        ny, nx = self.ny, self.nx
        V = np.full((ny, nx), -np.inf)
        V[self.s_idx] = start
        top = V + final
        j = int(np.argmax(top))
        best_val, best_at = float(top.flat[j]), (0, np.unravel_index(j, top.shape))
        came, ends = [], [(best_val, 0, best_at[1])]
        for k in range(1, self.K + 1):
            self._check("the checkpoint programme")
            new = np.full((ny, nx), -np.inf)
            arg = np.zeros((ny, nx), dtype=np.int16) if track else None
            live = np.isfinite(V)
            for i, (ox, oy) in enumerate(st.moves):
                cand = _shift(np.where(live, V + best[..., i], -np.inf), int(ox), int(oy))
                better = cand > new
                new = np.where(better, cand, new)
                if track:
                    arg[better] = i
            new[~self.mask(k)] = -np.inf
            V = new
            if track:
                came.append(arg)
            top = V + final
            j = int(np.argmax(top))
            ends.append((float(top.flat[j]), k, np.unravel_index(j, top.shape)))
            if top.flat[j] > best_val:
                best_val, best_at = float(top.flat[j]), (k, np.unravel_index(j, top.shape))
            if not np.isfinite(V).any():
                break
        if not np.isfinite(best_val):
            return -math.inf, None
        value = best_val + lam * self.inst.eps_length + float(mu.sum())
        if not track:
            return value, None

        def back(k, end):
            pos, mv = [(int(end[0]), int(end[1]))], []
            while k >= 1:
                i = int(came[k - 1][pos[-1]])
                ox, oy = st.moves[i]
                mv.append(i)
                pos.append((pos[-1][0] - int(oy), pos[-1][1] - int(ox)))
                k -= 1
            pos, mv = pos[::-1], mv[::-1]
            return {"pos": pos, "moves": mv, "levels": [int(level[p][i]) for p, i in zip(pos[:-1], mv)],
                    "Wm": Wm, "lam": lam}

        walk = back(*best_at)
        if others:
            rest = sorted((e for e in ends if np.isfinite(e[0]) and e[1] != best_at[0]),
                          key=lambda e: -e[0])[:others]
            walk["others"] = [back(k, end) for _, k, end in rest]
        return value, walk

    def claims(self, walk: dict) -> tuple[np.ndarray, float]:
        """``(A, length)`` of a walk: ``A_c`` the area each cell gets from the start square, every
        step's knapsack and the final piece's, and the length the steps stand for (the lower ends
        of their levels, or the length a free piece buys). The walk's value is ``sum mu +
        lam eps_l + sum (W - mu) A - lam length``, so ``1 - A`` and ``eps_l - length`` are
        subgradients of the bound in ``mu`` and ``lam``."""
        st, pad = self.st, self.pad
        H, Wd = self.W.shape
        A = np.zeros((H + 2 * pad, Wd + 2 * pad))
        Wm, lam = walk["Wm"], walk["lam"]
        d = np.arange(st.lo, st.hi + 1)
        A[self.block] += 1.0
        total = 0.0
        steps = list(zip(walk["pos"][:-1], walk["moves"], walk["levels"])) + [(walk["pos"][-1], None, None)]
        patches = self._patches(Wm)
        for (y, x), i, lv in steps:
            taken, ell = self._step(y, x, i, lv, Wm, lam, patches)
            ys = self.cell_y[y, x] + d[:, None] + pad
            xs = self.cell_x[y, x] + d[None, :] + pad
            A[ys, xs] += taken
            total += ell
        return A[pad: pad + H, pad: pad + Wd], total

    def path_of(self, walk: dict) -> list[list[float]]:
        """The walk's rounded checkpoints, then G, as a polyline (a candidate incumbent)."""
        pts = [[x / self.st.sub, y / self.st.sub] for y, x in walk["pos"]]
        return pts + [[float(v) for v in self.inst.goal]]

    def pieces(self, path) -> list[tuple[int, int, int | None, int | None, float]]:
        """A path's rounded checkpoint walk (formulations/anyangle_bound.md, 2.1-2.2): per piece
        ``(y, x, move, level, length)``, ``(y, x)`` the lattice point of its rounded start (in units
        of ``h``), ``move`` and ``level`` its step of the programme (None for the final piece to G).
        Raises ValueError if a rounded move is no move of the programme (Lemma 1 says it always is)."""
        st, g = self.st, self.st.g
        pts = np.asarray(path, dtype=np.float64)
        q, acc, out, rest = pts[0], 0.0, [], []
        J = len(st.betas)

        def rounded(p):
            return np.floor(p * st.sub + 0.5).astype(np.int64)  # r(x) = h floor(x / h + 1/2)

        for a, b in zip(pts[:-1], pts[1:]):
            while True:
                d = b - a
                L = float(np.hypot(*d))
                if L <= 0.0:
                    break
                ts = [(q[i] + sgn * g - a[i]) / d[i] for i in (0, 1) if d[i] != 0 for sgn in (1.0, -1.0)]
                ts = [t for t in ts if 1e-12 < t <= 1.0]
                if not ts:
                    acc += L
                    break
                t = min(ts)
                nxt = a + t * d
                acc += t * L
                rest.append((q, nxt, acc))
                q, a, acc = nxt, nxt, 0.0
        for q0, q1, length in rest:
            (x0, y0), (x1, y1) = rounded(q0), rounded(q1)
            hit = np.nonzero((st.moves[:, 0] == x1 - x0) & (st.moves[:, 1] == y1 - y0))[0]
            if len(hit) != 1:
                raise ValueError(f"rounded checkpoints {(x0, y0)} -> {(x1, y1)} are no move")
            i = int(hit[0])
            lv = int(np.searchsorted(st.ell[i, 1:], length, side="right"))  # J for the frame level
            out.append((int(y0), int(x0), i, min(lv, J), length))
        x, y = rounded(q)
        out.append((int(y), int(x), None, None, acc))
        return out

    def path_relaxation(self, path, pixels: int = 1) -> float:
        """The relaxation's value for one path: the largest coverage the claims of its rounded
        checkpoint walk allow (each piece's region and mass cap of 2.5, the start square claimed
        whole), with each pixel of side ``1 / pixels`` of a cell counted at most once (``pixels =
        1``: each cell), an LP (HiGHS). At least the path's coverage (the true areas ``|p ∩ N_k|``
        are such claims); what it exceeds the coverage by is the step model's own looseness, which
        no search over walks can remove (formulations/anyangle_bound.md, 4 and 7).

        Parameters
        ----------
        path : the polyline, (n, 2) in cells.
        pixels : the pixels per cell side of the count-once rule.

        Returns
        -------
        float
            The LP's optimum.
        """
        from scipy.sparse import coo_matrix

        st, f, ps = self.st, self.inst.fov, int(pixels)
        if ps < 1:
            raise ValueError("pixels must be at least 1")
        H, Wd = self.W.shape
        J = len(st.betas)
        regions, caps = [], []
        for y, x, i, lv, length in self.pieces(path):
            a = (x * st.h, y * st.h)
            if i is None or lv == J:
                regions.append(step_region(a, None, None, f, st.h, st.g))
                caps.append(SQRT2 * f * length)
            else:
                regions.append(step_region(a, st.moves[i] * st.h, st.betas[lv], f, st.h, st.g))
                caps.append(f * (st.capc[i, lv] + st.caps[i, lv] * length))
        sx, sy = self.inst.start
        regions.append(shapely.box(sx - f / 2, sy - f / 2, sx + f / 2, sy + f / 2))
        # pixel p of cell c: the cells' lattice scaled by ps (cell_areas works on unit cells)
        scaled = [shapely.transform(r, lambda xy: (xy + 0.5) * ps - 0.5) for r in regions]
        areas = cell_areas(scaled, Wd * ps, H * ps).reshape(len(regions), -1) / ps ** 2
        pa = 1.0 / ps ** 2
        base = np.minimum(areas[-1], pa)
        piece, pix = np.nonzero(areas[:-1] > 1e-15)
        u = areas[:-1][piece, pix]
        nz, npx = len(u), areas.shape[1]
        # y_p - sum_k z_kp <= base_p ; sum_p z_kp <= cap_k ; 0 <= z <= area, 0 <= y <= pixel area
        r = np.r_[pix, npx + piece, np.arange(npx)]
        c = np.r_[np.arange(nz), np.arange(nz), nz + np.arange(npx)]
        v = np.r_[-np.ones(nz), np.ones(nz), np.ones(npx)]
        A = coo_matrix((v, (r, c)), shape=(npx + len(caps), nz + npx)).tocsr()
        bounds = np.c_[np.zeros(nz + npx), np.r_[u, np.full(npx, pa)]]
        Wp = np.kron(self.W, np.ones((ps, ps))).ravel()
        res = linprog(np.r_[np.zeros(nz), -Wp], A_ub=A, b_ub=np.r_[base, caps],
                      bounds=bounds, method="highs")
        if res.status != 0:
            raise RuntimeError(f"path relaxation LP: {res.message}")
        return float(-res.fun)


def _taken(Ps: np.ndarray, As: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """How much of each item a fractional knapsack takes: items sorted by weight (``Ps`` (n, kk),
    largest first), sizes ``As`` (n, kk, S), capacities ``cap`` broadcast to (n, S)."""
    before = np.cumsum(As, axis=1) - As
    cap = np.asarray(cap, dtype=np.float64)
    cap = cap[..., None, :] if cap.ndim > 1 else cap[None, None, :]
    return np.clip(cap - before, 0.0, As)


def _shift(arr: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``out[y, x] = arr[y - dy, x - dx]``, ``-inf`` where nothing arrives."""
    out = np.full_like(arr, -np.inf)
    h, w = arr.shape
    if abs(dx) >= w or abs(dy) >= h:
        return out
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = arr[ys, xs]
    return out


def minimise_convex(oracle, starts, lo: np.ndarray, hi: np.ndarray, iterations: int = 80,
                    radius: float = 0.25, tol: float = 1e-4, deadline=None, max_cuts: int = 400,
                    stall: int = 0):
    """Minimise a convex function over the box ``[lo, hi]`` by cutting planes in a trust region
    (Kelley's method stabilised around the best point): every ``oracle(x) -> (value, subgradient)``
    adds a cut (an oracle may return a third item, further cuts ``(value at x, gradient)`` of
    affine minorants); the next point minimises the cuts' maximum within ``radius * (hi - lo)`` of the best
    point (an LP, HiGHS), the region growing after a step that improves the best value and
    shrinking after one that does not. Stops when the model predicts no decrease beyond ``tol``
    (relative), after ``iterations`` oracle calls, after ``stall`` calls in a row (0: no such
    stop) that did not lower the best value by ``tol`` (relative), or at the deadline: an oracle
    that raises :class:`cbpp_opt.runtime.DeadlineExpired` ends the search, its call not counted.
    Returns ``(best value, best point, oracle calls)``; every value returned by the oracle is kept,
    so the result is the smallest value met."""
    deadline = Deadline.of(deadline)
    cuts_u, cuts_g, cuts_x = [], [], []
    best_u, best_x, calls, stale = math.inf, None, 0, 0

    class _Stop(Exception):
        pass

    def call(x):
        nonlocal best_u, best_x, calls, stale
        try:
            u, g, *more = oracle(x)
        except DeadlineExpired:
            raise _Stop from None
        calls += 1
        if not np.isfinite(u):
            return u
        cuts_u.append(u), cuts_g.append(g), cuts_x.append(x.copy())
        for v, gv in (more[0] if more else ()):  # further cutting planes at x
            cuts_u.append(v), cuts_g.append(gv), cuts_x.append(x.copy())
        stale = 0 if u < best_u - tol * max(1.0, abs(best_u)) or best_x is None else stale + 1
        if u < best_u:
            best_u, best_x = u, x.copy()
        return u

    try:
        for x in starts:
            if deadline.expired():
                break
            if call(np.clip(np.asarray(x, dtype=np.float64), lo, hi)) == -math.inf:
                return -math.inf, None, calls
    except _Stop:
        return best_u, best_x, calls
    if best_x is None:
        return best_u, best_x, calls
    span = np.maximum(hi - lo, 1e-12)
    r = radius
    n = len(lo)
    while (calls < iterations and not (stall and stale >= stall)
           and not deadline.expired()):
        if len(cuts_u) > max_cuts:  # keep the best point's cut and the latest ones
            keep = sorted(set([int(np.argmin(cuts_u))]) | set(range(len(cuts_u) - max_cuts + 1, len(cuts_u))))
            cuts_u = [cuts_u[i] for i in keep]
            cuts_g = [cuts_g[i] for i in keep]
            cuts_x = [cuts_x[i] for i in keep]
        G = np.array(cuts_g)
        c0 = np.array(cuts_u) - np.einsum("ij,ij->i", G, np.array(cuts_x))
        # min t  s.t.  G x - t <= -c0
        A_ub = np.hstack([G, -np.ones((len(G), 1))])
        bounds = [(max(lo[i], best_x[i] - r * span[i]), min(hi[i], best_x[i] + r * span[i]))
                  for i in range(n)] + [(None, None)]
        options = ({} if deadline.seconds is None
                   else {"time_limit": max(deadline.remaining(), 1e-3)})
        res = linprog(np.r_[np.zeros(n), 1.0], A_ub=A_ub, b_ub=-c0, bounds=bounds, method="highs",
                      options=options)
        if res.status != 0:  # infeasible cannot happen; a time limit or a numerical failure
            break
        x, pred = res.x[:n], float(res.x[n])
        gap = best_u - pred
        if gap <= tol * max(1.0, abs(best_u)):
            if r >= radius:  # no decrease predicted over a full region: optimal (convexity)
                break
            r = min(radius, 2.0 * r)
            continue
        before = best_u
        try:
            u = call(x)
        except _Stop:
            break
        if u < before - 0.1 * gap:
            r = min(1.0, 1.5 * r)
        else:
            r = max(1e-4, 0.6 * r)
    return best_u, best_x, calls


def checkpoint_bound(instance: Instance, sub: int = 4, steps: int = 2,
                     betas: tuple[float, ...] = (1 / 32, 1 / 8, 1 / 4), iterations: int = 80,
                     incumbent: float = 0.0, others: int = 4, deadline=None, stall: int = 6,
                     reach: "ZoneReach | None" = None):
    """The Lagrangian checkpoint bound (formulations/anyangle_bound.md, 2.6): the smallest
    ``U(mu, lam)`` that :func:`minimise_convex` meets, from the mass bound's dual point and from
    ``mu = W, lam = 0`` (worth ``sum W``), ending after ``iterations`` relaxations, ``stall`` in a
    row without progress, or at the ``deadline``; ``inf`` (not computed) for fields of view beyond
    :data:`MAX_FOV_CHECKPOINT`, programmes beyond :data:`MAX_WORK` or :data:`MAX_BYTES` (checked
    before anything is allocated), or when the deadline passes before the first relaxation ends.
    Returns ``(bound, lower, oracle calls)``; ``lower`` is the best feasible coverage known
    (``incumbent``, or a walk's checkpoint polyline the evaluator finds feasible). ``reach``: the
    distances around the zones (:class:`CheckpointProgram`); ``-inf`` then proves that no feasible
    path exists (no rounded walk does)."""
    deadline = Deadline.of(deadline)
    if instance.fov + 2 * steps / sub > MAX_FOV_CHECKPOINT:
        return math.inf, float(incumbent), 0
    work, size = program_size(instance, sub, steps, betas)
    if work > MAX_WORK or size > MAX_BYTES:
        return math.inf, float(incumbent), 0
    if deadline.expired():
        return math.inf, float(incumbent), 0
    try:
        prog = CheckpointProgram(instance, sub, steps, betas, deadline=deadline, reach=reach)
    except DeadlineExpired:
        return math.inf, float(incumbent), 0
    W = prog.W.ravel()
    n = W.size
    scale = instance.fov * (float(W.max()) if n else 0.0)
    lo, hi = np.zeros(n + 1), np.r_[W, 2.0 * SQRT2 * max(scale, 1e-9)]
    lower = float(incumbent)

    def oracle(x):
        nonlocal lower
        mu, lam = x[:n].reshape(prog.W.shape), float(x[n])
        u, walk = prog.solve(mu, lam, track=True, others=others)
        if walk is None:
            return u, None
        cuts = []
        for w in [walk] + walk.get("others", []):
            met = evaluate(instance, prog.path_of(w))
            if met.feasible:
                lower = max(lower, met.coverage)
            A, used = prog.claims(w)
            v = float(mu.sum() + lam * instance.eps_length + ((prog.W - mu) * A).sum() - lam * used)
            cuts.append((v, np.r_[(1.0 - A).ravel(), instance.eps_length - used]))
        return u, cuts[0][1], cuts[1:]

    # the mass bound's dual point (cell prices above its marginal weight tau, length priced at the
    # mass it buys, sqrt2 f tau) is worth about the mass bound; mu = W, lam = 0 is worth sum W
    _, tau = mass_bound(instance, threshold=True, reach=reach)
    starts = [np.r_[np.maximum(W - tau, 0.0), SQRT2 * instance.fov * tau], np.r_[W, 0.0]]
    best, _, calls = minimise_convex(oracle, starts, lo, hi, iterations=iterations, deadline=deadline,
                                     stall=stall)
    return best, lower, calls


def upper_bound(instance: Instance, checkpoint: bool = True, incumbent: float = 0.0, deadline=None,
                mass: float | None = None, slices: bool = True, **kwargs) -> AnyAngleBound:
    """The smallest of the any-angle bounds (``kwargs`` go to :func:`checkpoint_bound`; ``mass``, if
    given, is :func:`mass_bound` of the instance, computed already). The slice bound (one LP) runs
    before the checkpoint relaxation, which gets the time left. With zones, :func:`zone_reach`
    runs first (at most :data:`ZONE_SHARE` of the time left) and every bound uses it; a value of
    ``-inf`` proves that no feasible path exists (``proof`` says why)."""
    deadline = Deadline.of(deadline)
    mass = mass_bound(instance) if mass is None else float(mass)
    straight = straight_bound(instance)
    reach, zones = None, ""
    if straight == -math.inf:  # eps_s = 0 and the segment S-G touches a zone (5.1)
        return AnyAngleBound(-math.inf, mass, straight=straight, lower=float(incumbent),
                             proof="eps_s = 0 and the segment S-G, the only candidate, touches a zone",
                             zones="segment S-G blocked")
    if instance.no_fly and straight == math.inf:
        sub = (None if deadline.seconds is None
               else Deadline(max(min(deadline.remaining(), ZONE_SHARE * deadline.remaining()), 0.0)))
        reach = zone_reach(instance, deadline=sub)
        if reach is None:
            zones = "distances around the zones not computed (time or size): Euclidean reach"
        elif reach.geodesic > instance.eps_length + TOL:
            return AnyAngleBound(-math.inf, mass, lower=float(incumbent), proof=reach.proof,
                                 zones=f"geodesic {reach.geodesic:.6g}")
        else:
            mass = min(mass, mass_bound(instance, reach=reach))
            zones = f"geodesic {reach.geodesic:.6g}, reach at 1/{reach.sub} cell"
    cp, sl, lower, n = math.inf, math.inf, float(incumbent), 0
    if straight == math.inf:
        if slices:
            sub = (None if deadline.seconds is None
                   else Deadline(max(min(deadline.remaining(), SLICE_SHARE * deadline.remaining()), 0.0)))
            sl = slice_bound(instance, deadline=sub, reach=reach)
        if checkpoint:
            cp, lower, n = checkpoint_bound(instance, incumbent=incumbent, deadline=deadline,
                                            reach=reach, **kwargs)
            if cp == -math.inf and reach is None:  # no rounded walk: impossible, S-G is feasible
                cp = math.inf
    proof = "no rounded checkpoint walk reaches G around the zones" if cp == -math.inf else ""
    return AnyAngleBound(min(mass, cp, straight, sl), mass, cp, straight, lower, n, sl, proof, zones)
