"""Valid upper bounds on the lattice optimum for instances too large to prove (formulations/bounds.md).

Three relaxations of [contract, section 3][contract-3]'s lattice problem, all cheap for any grid
size; the bound reported is the smallest of them:

- **Entering-line walk bound** (:func:`walk_bound`). Every cell a walk covers is either in the
  start block ``B(S)`` or enters the field-of-view block at some step: the first time the walk
  covers it in full, the step moves into a block holding it from one that does not; a cell only
  ever partly covered gets its halves from diagonal steps. So
  ``f_c(P) <= W(B(S)) + sum over steps of r(step)``, where ``r`` of a step into ``v`` along ``d``
  is the weight of ``B(v) \\ B(v - d)`` (paper eq. 23's ``W^dir`` on 4 moves) plus half the weight
  of the two half cells a diagonal step sweeps. Maximising the right-hand side over
  ``eps_s``-smooth walks S -> G of at most ``T = floor(eps_l)`` steps is a longest path in the
  layered graph (step, cell, heading), solved exactly by dynamic programming. On 8 moves the length
  budget is dualised: for any ``lambda >= 0``, ``lambda eps_l + max_P sum (r - lambda len)`` is
  an upper bound; the minimum over a grid of ``lambda`` is taken.
- **Distinct-cell bound** (:func:`cell_bound`). A walk's covered mass ``sum H`` is at most
  ``|B(S)| + fov`` per axis step and ``2 fov`` per diagonal step, so at most
  ``fov^2 + fov T`` (4 moves) or ``fov^2 + sqrt2 fov eps_l`` (8 moves); only cells within ``m``
  (8 moves: ``m + 1``, for the half cells) of a point the walk can reach
  (``d(S,p) + d(p,G) <= eps_l``) can be covered. The best such
  fractional selection takes the largest weights first.
- **Lagrangian walk bound** (:func:`lagrangian_bound`). The walk bound counts a cell each time the
  walk enters it; pricing every cell's count above one by a multiplier ``mu_c`` in ``[0, W_c]`` and
  running the same DP on the weights ``W - mu`` is valid for every ``mu``, and the best ``mu`` is
  sought by projected subgradient steps. It is never weaker than the walk bound and much tighter
  where the budget is generous enough for the walk bound to re-enter high cells.

No-fly zones ([contract, section 8][contract-8]) only remove walks, so every bound above stays valid
with them; the walk DPs take their moves from :func:`cbpp_opt.zones.instance_steps` (a relaxation
over the open moves only is still one of the problem with zones, and tighter), and the DPs and the
distinct-cell bound measure the steps to S and G around the zones (:func:`_open_steps_to`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..instance import TOL, Instance
from ..runtime import Deadline
from ..zones import instance_steps
from ..geometry import (DIRECTIONS, STEP_LENGTH, allowed_turns, block_rect, half_cells, headings, shift,
                        listed_radius, sweep_reach)


@dataclass(frozen=True)
class Bound:
    value: float  #: the smallest of the three
    walk: float
    cells: float
    lagrangian: float = math.inf  #: inf when not computed


def _prefix(W: np.ndarray) -> np.ndarray:
    P = np.zeros((W.shape[0] + 1, W.shape[1] + 1))
    P[1:, 1:] = W.cumsum(0).cumsum(1)
    return P


def _rect_sums(W: np.ndarray, x0, x1, y0, y1, P: np.ndarray | None = None) -> np.ndarray:
    """Sum of ``W`` over the rectangles [x0, x1] x [y0, y1] (inclusive, clipped to the grid);
    ``P``: :func:`_prefix` of ``W``, if already made. The bounds broadcast (``x`` bounds of shape
    ``(1, w)`` and ``y`` bounds of shape ``(h, 1)`` give the grid's rectangles cheaply)."""
    h, w = W.shape
    P = _prefix(W) if P is None else P
    cx0, cx1 = np.clip(x0, 0, w), np.clip(x1 + 1, 0, w)
    cy0, cy1 = np.clip(y0, 0, h), np.clip(y1 + 1, 0, h)
    s = P[cy1, cx1] - P[cy0, cx1] - P[cy1, cx0] + P[cy0, cx0]
    return np.where((cx1 > cx0) & (cy1 > cy0), s, 0.0)


def _weight_at(W: np.ndarray, x, y) -> np.ndarray:
    h, w = W.shape
    ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    return np.where(ok, W[np.clip(y, 0, h - 1), np.clip(x, 0, w - 1)], 0.0)


def step_rewards(instance: Instance, weights: np.ndarray | None = None) -> dict[int, np.ndarray]:
    """``r[d][y, x]``: the weight a step along heading ``d`` into cell ``(x, y)`` can newly cover
    (with the instance's weights, or ``weights``)."""
    W, m = (instance.weights if weights is None else weights), instance.m
    P = _prefix(W)
    x1d, y1d = np.arange(instance.width)[None, :], np.arange(instance.height)[:, None]
    block = _rect_sums(W, *block_rect(x1d, y1d, m), P=P)
    out = {}
    for d in headings(instance.moves):
        dx, dy = DIRECTIONS[d]
        r = block - _rect_sums(W, *block_rect(x1d, y1d, m, dx, dy), P=P)  # B(v) less B(v) ∩ B(v - d)
        if dx and dy:  # the two half cells of a diagonal step from u = v - d
            # (each at a fixed offset from v: the weights shifted, 0 beyond the area)
            (c1x, c1y, _, _), (c2x, c2y, _, _) = half_cells(-dx, -dy, dx, dy, m)
            r = r + 0.5 * (_shifted(W, int(c1x), int(c1y)) + _shifted(W, int(c2x), int(c2y)))
        out[d] = r
    return out


def _shifted(W: np.ndarray, ox: int, oy: int) -> np.ndarray:
    """``out[y, x] = W[y + oy, x + ox]``, 0 where that lies outside the area (:func:`_weight_at`
    at a fixed offset)."""
    h, w = W.shape
    if abs(ox) >= w or abs(oy) >= h:
        return np.zeros_like(W)
    return shift(W, -ox, -oy, 0.0)


def _axis_distances(instance: Instance, target):
    """``|x - tx|`` of shape (1, width) and ``|y - ty|`` of shape (height, 1): they broadcast."""
    return (np.abs(np.arange(instance.width) - target[0])[None, :],
            np.abs(np.arange(instance.height) - target[1])[:, None])


def _steps_to(instance: Instance, target) -> np.ndarray:
    ax, ay = _axis_distances(instance, target)
    return ax + ay if instance.moves == 4 else np.maximum(ax, ay)


def _open_steps_to(instance: Instance, open_: np.ndarray, target, cap: int) -> np.ndarray:
    """Fewest open moves (:func:`cbpp_opt.zones.instance_steps`) from each cell to ``target``
    (``inf`` beyond ``cap`` or where none leads there): breadth first, one shift per heading and
    layer. A move is open in both directions (its cells and corners are the same), so this is
    also the count from ``target`` to each cell. Each step is at least 1 long, so it bounds the
    length around the zones from below (on 4 moves it is that length)."""
    dist = np.full((instance.height, instance.width), np.inf)
    dist[target[1], target[0]] = 0.0
    hs = headings(instance.moves)
    for k in range(int(cap)):
        new = np.zeros(dist.shape, dtype=bool)
        for b in hs:  # a cell one open step before a cell at distance k
            dx, dy = DIRECTIONS[b]
            new |= open_[b] & (shift(dist, -int(dx), -int(dy), np.inf) == k)
        new &= np.isinf(dist)
        if not new.any():
            break
        dist[new] = k + 1
    return dist


#: most entries (layers x headings x cells, one byte each) of the walk DP's back pointers; a DP
#: that would need more tracks no walk (:func:`lagrangian_bound` is then not computed)
TRACK_MAX = 1 << 28


def _walk_dp(instance: Instance, weights: np.ndarray, lam: float, track: bool, deadline=None,
             stop_at: float = math.inf, rewards: dict | None = None):
    """Longest entering-line walk (module docstring) with the cell weights ``weights``.

    Returns ``(value, walk)``: the bound ``lam eps_l + max_P sum (r - lam len)`` (-inf when no
    smooth walk of at most ``floor(eps_l)`` steps reaches G) and, with ``track``, a walk that attains
    it (points, (k+1, 2) int), else None.

    The DP runs layer by layer (one per step). It stops early, with a value that is still a valid
    bound but no walk, when the deadline passes, when ``track`` would need more than
    :data:`TRACK_MAX` back pointers (it then does not track), or once the walks that reached G
    already score ``stop_at`` (the caller has a bound that good): after ``t`` of ``T`` layers, every
    walk longer than ``t`` steps is worth at most the best value of a ``t``-step state plus the
    largest step reward for each of the ``T - t`` steps left.
    """
    deadline = Deadline.of(deadline)
    T = int(math.floor(instance.eps_length + TOL))
    hs = headings(instance.moves)
    h, w = weights.shape
    if track and T * len(hs) * h * w > TRACK_MAX:
        track = False
    if deadline.expired():
        return math.inf, None  # not computed: the trivial bound
    turns = allowed_turns(instance.moves, instance.eps_smoothness)
    r = step_rewards(instance, weights) if rewards is None else rewards  # (they do not depend on lam)
    gx, gy = instance.goal
    sx, sy = instance.start
    m = instance.m
    to_goal = _steps_to(instance, instance.goal)
    open_ = None
    if instance.no_fly:  # only the moves around the zones, and the steps to G around them
        open_ = instance_steps(instance)
        to_goal = _open_steps_to(instance, open_, instance.goal, T)
    start_val = float(_rect_sums(weights, *block_rect(np.array(sx), np.array(sy), m)))
    best, best_at = (start_val, (0, None)) if (sx, sy) == (gx, gy) else (-np.inf, None)
    r_max = max(float(r[b].max()) - lam * STEP_LENGTH[b] for b in hs)  # the most one step adds
    V = None  # V[b]: best value of a walk standing on each cell after t steps, last heading b
    came: list[dict] = []  # came[t-1][b][v]: the heading of the step before, -1: none
    def partial(done: int):
        """The valid bound after ``done`` complete layers (docstring)."""
        top = start_val if V is None else max(float(V[b].max()) for b in hs)
        rest = T - done
        value = max(best, top + (rest * r_max if r_max >= 0 else r_max))
        return (value + lam * instance.eps_length if np.isfinite(value) else -math.inf), None

    for t in range(1, T + 1):
        if deadline.expired() or best + lam * instance.eps_length >= stop_at:
            return partial(t - 1)
        reach = to_goal <= T - t  # a state that cannot still reach G in time is useless
        new, arg = {}, {}
        for b in hs:
            if deadline.expired():  # a layer of a large grid: stop in it
                return partial(t - 1)
            dx, dy = DIRECTIONS[b]
            if V is None:
                src = np.full(weights.shape, -np.inf)
                src[sy, sx] = start_val
                which = np.full(weights.shape, -1, dtype=np.int8)
            else:
                preds = [a for a in hs if b in turns[a]]
                if not preds:
                    new[b] = np.full(weights.shape, -np.inf)
                    arg[b] = np.full(weights.shape, -1, dtype=np.int8)
                    continue
                if track:
                    stack = np.stack([V[a] for a in preds])
                    k = np.argmax(stack, axis=0)
                    src = np.take_along_axis(stack, k[None], 0)[0]
                    del stack
                    which = np.asarray(preds, dtype=np.int8)[k]
                else:  # the same maxima, without a stack of grids (8 of them on 8 moves)
                    src = V[preds[0]].copy()
                    for a in preds[1:]:
                        np.maximum(src, V[a], out=src)
            if open_ is not None:  # a step that touches a zone is no move
                src = np.where(open_[b], src, -np.inf)
            val = shift(src, dx, dy, -np.inf) + r[b] - lam * STEP_LENGTH[b]
            new[b] = np.where(reach, val, -np.inf)
            if track:
                arg[b] = shift(which, dx, dy, -1)
        V = new
        if track:
            came.append(arg)
        b_best = max(hs, key=lambda b: V[b][gy, gx])
        if V[b_best][gy, gx] > best:
            best, best_at = float(V[b_best][gy, gx]), (t, b_best)
        if all(np.isneginf(V[b]).all() for b in hs):
            break
    if not np.isfinite(best):
        return -math.inf, None
    value = best + lam * instance.eps_length
    if not track:
        return value, None
    t, b = best_at
    pts = [(gx, gy)]
    while t >= 1:
        x, y = pts[-1]
        a = int(came[t - 1][b][y, x])
        dx, dy = DIRECTIONS[b]
        pts.append((x - dx, y - dy))
        b, t = a, t - 1
    return value, np.asarray(pts[::-1], dtype=np.int64)


def walk_bound(instance: Instance, lam: float = 0.0, deadline=None, stop_at: float = math.inf,
               rewards: dict | None = None) -> float:
    """The entering-line walk bound for one multiplier ``lam`` (module docstring); -inf if no
    smooth walk of at most ``floor(eps_l)`` steps reaches G. With a ``deadline`` or ``stop_at``
    (:func:`_walk_dp`) it may be a weaker, still valid bound. ``rewards``: :func:`step_rewards`
    of the instance, if already made."""
    return _walk_dp(instance, instance.weights, lam, track=False, deadline=deadline,
                    stop_at=stop_at, rewards=rewards)[0]


def entries(instance: Instance, walk: np.ndarray) -> np.ndarray:
    """``a_c``: how often the walk's terms in the walk bound count cell ``c`` (full entries, plus 1/2
    per half cell of a diagonal step; the start block counts once). ``a_c >= H_c``."""
    h, w = instance.height, instance.width
    m = instance.m
    D = np.zeros((h + 1, w + 1))

    def rects(x0, x1, y0, y1, sign):
        x0, x1 = np.clip(x0, 0, w), np.clip(x1 + 1, 0, w)
        y0, y1 = np.clip(y0, 0, h), np.clip(y1 + 1, 0, h)
        ok = (x1 > x0) & (y1 > y0)
        x0, x1, y0, y1, sg = x0[ok], x1[ok], y0[ok], y1[ok], np.broadcast_to(sign, ok.shape)[ok]
        for ys, xs, s in ((y0, x0, 1), (y0, x1, -1), (y1, x0, -1), (y1, x1, 1)):
            np.add.at(D, (ys, xs), s * sg)

    v, u = walk[1:], walk[:-1]
    d = v - u
    vx = np.concatenate([walk[:1, 0], v[:, 0]])
    vy = np.concatenate([walk[:1, 1], v[:, 1]])
    rects(*block_rect(vx, vy, m), 1.0)
    rects(*block_rect(v[:, 0], v[:, 1], m, d[:, 0], d[:, 1]), -1.0)
    a = D.cumsum(0).cumsum(1)[:h, :w]
    diag = (d[:, 0] != 0) & (d[:, 1] != 0)
    if diag.any():
        for cx, cy, _, _ in half_cells(u[diag, 0], u[diag, 1], d[diag, 0], d[diag, 1], m):
            ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
            np.add.at(a, (cy[ok], cx[ok]), 0.5)
    return a


def lagrangian_bound(instance: Instance, lam: float = 0.0, iterations: int = 150, patience: int = 20,
                     theta0: float = 0.5, halve: int = 4, incumbent: float = 0.0,
                     deadline=None) -> tuple[float, float]:
    """The walk bound with the cells' double counting priced out (formulations/bounds.md, 3).

    For multipliers ``0 <= mu_c <= W_c``, ``W_c min(1, a_c) <= mu_c + (W_c - mu_c) a_c``, so
    ``U(mu) = sum mu + walk bound with weights W - mu`` is valid for every ``mu`` (and ``lam``).
    ``U`` is convex; it is minimised by projected subgradient steps (Polyak's rule towards the best
    coverage known, ``incumbent`` or a walk the DP returns that the evaluator finds feasible, with
    the factor ``theta0``, halved after ``halve`` iterations without a new best; the search stops
    after ``patience`` of them, or ``iterations`` in all, or at the deadline). The defaults were the
    best of five settings tried on six 12x12-20x20 instances (formulations/bounds.md). Returns ``(bound, lower)``: the best ``U``
    seen and the best feasible coverage seen. At ``mu = 0`` it is the walk bound, so it is never
    weaker.
    """
    from ..evaluate import evaluate  # the one evaluator scores the DP's walks

    deadline = Deadline.of(deadline)
    W = np.asarray(instance.weights, dtype=np.float64)
    mu = np.zeros_like(W)
    best_u, lower = math.inf, float(incumbent)
    T = int(math.floor(instance.eps_length + TOL))
    if T * len(headings(instance.moves)) * W.size > TRACK_MAX:  # the DP cannot track its walks
        return best_u, lower
    theta, stall, since_best = theta0, 0, 0
    for _ in range(iterations):
        if deadline.expired():
            break
        val, walk = _walk_dp(instance, W - mu, lam, track=True, deadline=deadline)
        if not np.isfinite(val):
            return -math.inf, lower
        u = float(mu.sum()) + val
        if walk is None:  # the deadline stopped the DP: its value is still a valid bound
            best_u = min(best_u, u)
            break
        if u < best_u - 1e-9:
            best_u, stall, since_best = u, 0, 0
        else:
            stall, since_best = stall + 1, since_best + 1
            if stall >= halve:
                theta, stall = theta / 2.0, 0
        met = evaluate(instance, walk)
        if met.feasible:
            lower = max(lower, met.coverage)
        g_mu = 1.0 - entries(instance, walk)
        g_mu[((mu <= 0.0) & (g_mu > 0)) | ((mu >= W) & (g_mu < 0))] = 0.0  # the projected direction
        g_lam = (instance.eps_length - met.length) if instance.moves == 8 else 0.0
        norm2 = float(np.sum(g_mu ** 2) + g_lam ** 2)
        if norm2 == 0.0 or best_u - lower <= 1e-9 or since_best >= patience:
            break
        step = theta * max(u - lower, 1e-9) / norm2
        mu = np.clip(mu - step * g_mu, 0.0, W)
        lam = max(0.0, lam - step * g_lam)
    return best_u, lower


def cell_bound(instance: Instance) -> float:
    """The distinct-cell bound (module docstring)."""
    fov, m = instance.fov, instance.m
    T = math.floor(instance.eps_length + TOL)
    mass = fov * fov + (fov * T if instance.moves == 4 else math.sqrt(2) * fov * instance.eps_length)
    if instance.moves == 8:  # octile distances for the length test
        def octile(target):
            ax, ay = _axis_distances(instance, target)
            return np.maximum(ax, ay) + (math.sqrt(2) - 1) * np.minimum(ax, ay)
        from_s, from_g = octile(instance.start), octile(instance.goal)
    else:
        from_s = _steps_to(instance, instance.start).astype(float)
        from_g = _steps_to(instance, instance.goal).astype(float)
    if instance.no_fly:  # the walk stands only on cells it can reach around the zones
        open_ = instance_steps(instance)
        from_s = np.maximum(from_s, _open_steps_to(instance, open_, instance.start, T))
        from_g = np.maximum(from_g, _open_steps_to(instance, open_, instance.goal, T))
    reach = (from_s + from_g <= instance.eps_length + TOL).astype(np.int32)
    # the cells within Chebyshev r of a reachable point (every cell is, once r reaches across the
    # area: a larger r only pads the arrays)
    r = listed_radius(sweep_reach(m, instance.moves), instance.width, instance.height)
    c = np.pad(reach, r).cumsum(0).cumsum(1)
    c = np.pad(c, ((1, 0), (1, 0)))
    k = 2 * r + 1
    near = (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) > 0
    w = np.sort(instance.weights[near])[::-1]
    n = int(math.floor(mass))
    return float(w[:n].sum() + (mass - n) * (w[n] if n < len(w) else 0.0))


def upper_bound(instance: Instance, lams: tuple[float, ...] | None = None, lagrangian: bool = True,
                incumbent: float = 0.0, deadline=None) -> Bound:
    """The smallest of the bounds; on 8 moves the walk bound is minimised over ``lams`` and the
    Lagrangian search starts from the best of them.

    Every DP stops at the deadline with a valid but weaker value (:func:`_walk_dp`), and the
    Lagrangian search runs only where the DP can track its walks (:data:`TRACK_MAX`; else
    ``lagrangian`` is inf)."""
    cells = cell_bound(instance)  # first: cheap, and then the DPs may use the time to the deadline
    if instance.moves == 4:
        lam, walk = 0.0, walk_bound(instance, 0.0, deadline=deadline)
    else:
        fov = instance.fov
        grid = lams if lams is not None else (0.0, 0.25 * fov, 0.5 * fov, 0.75 * fov, fov, 1.5 * fov)
        r = step_rewards(instance)
        walk, lam = min((walk_bound(instance, lam, deadline=deadline, rewards=r), lam) for lam in grid)
        del r
    lag = math.inf
    if lagrangian and np.isfinite(walk):
        lag = lagrangian_bound(instance, lam, incumbent=incumbent, deadline=deadline)[0]
    return Bound(min(walk, cells, lag), walk, cells, lag)
