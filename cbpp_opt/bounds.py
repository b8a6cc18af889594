"""Valid upper bounds on the lattice optimum for instances too large to prove (formulations/bounds.md).

Two relaxations of SPEC section 3's lattice problem, both cheap for any grid size; the bound
reported is the smaller of the two:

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .instance import TOL, Instance
from .lattice import DIRECTIONS, STEP_LENGTH, allowed_turns, headings


@dataclass(frozen=True)
class Bound:
    value: float
    walk: float
    cells: float


def _rect_sums(W: np.ndarray, x0, x1, y0, y1) -> np.ndarray:
    """Sum of ``W`` over the rectangles [x0, x1] x [y0, y1] (inclusive, clipped to the grid)."""
    h, w = W.shape
    P = np.zeros((h + 1, w + 1))
    P[1:, 1:] = W.cumsum(0).cumsum(1)
    cx0, cx1 = np.clip(x0, 0, w), np.clip(x1 + 1, 0, w)
    cy0, cy1 = np.clip(y0, 0, h), np.clip(y1 + 1, 0, h)
    s = P[cy1, cx1] - P[cy0, cx1] - P[cy1, cx0] + P[cy0, cx0]
    return np.where((cx1 > cx0) & (cy1 > cy0), s, 0.0)


def _weight_at(W: np.ndarray, x, y) -> np.ndarray:
    h, w = W.shape
    ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    return np.where(ok, W[np.clip(y, 0, h - 1), np.clip(x, 0, w - 1)], 0.0)


def step_rewards(instance: Instance) -> dict[int, np.ndarray]:
    """``r[d][y, x]``: the weight a step along heading ``d`` into cell ``(x, y)`` can newly cover."""
    W, m = instance.weights, instance.m
    ys, xs = np.mgrid[0: instance.height, 0: instance.width]
    block = _rect_sums(W, xs - m, xs + m, ys - m, ys + m)
    out = {}
    for d in headings(instance.moves):
        dx, dy = DIRECTIONS[d]
        # B(v) ∩ B(v - d) is a rectangle: subtract it from B(v)
        inter = _rect_sums(W, xs - m + max(0, -dx), xs + m - max(0, dx),
                           ys - m + max(0, -dy), ys + m - max(0, dy))
        r = block - inter
        if dx and dy:  # the two half cells of a diagonal step from u = v - d (see evaluate.py)
            ux, uy = xs - dx, ys - dy
            r = r + 0.5 * (_weight_at(W, ux + dx * (m + 1), uy - dy * m)
                           + _weight_at(W, ux - dx * m, uy + dy * (m + 1)))
        out[d] = r
    return out


def _steps_to(instance: Instance, target) -> np.ndarray:
    ys, xs = np.mgrid[0: instance.height, 0: instance.width]
    ax, ay = np.abs(xs - target[0]), np.abs(ys - target[1])
    return ax + ay if instance.moves == 4 else np.maximum(ax, ay)


def _shift(a: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``out[y, x] = a[y - dy, x - dx]`` (values move along (dx, dy)); -inf where nothing arrives."""
    out = np.full_like(a, -np.inf)
    h, w = a.shape
    ys = slice(max(0, dy), h + min(0, dy))
    xs = slice(max(0, dx), w + min(0, dx))
    yd = slice(max(0, -dy), h + min(0, -dy))
    xd = slice(max(0, -dx), w + min(0, -dx))
    out[ys, xs] = a[yd, xd]
    return out


def walk_bound(instance: Instance, lam: float = 0.0) -> float:
    """The entering-line walk bound for one multiplier ``lam`` (module docstring); -inf if no
    smooth walk of at most ``floor(eps_l)`` steps reaches G."""
    T = int(math.floor(instance.eps_length + TOL))
    hs = headings(instance.moves)
    turns = allowed_turns(instance.moves, instance.eps_smoothness)
    r = step_rewards(instance)
    gx, gy = instance.goal
    sx, sy = instance.start
    to_goal = _steps_to(instance, instance.goal)
    start_val = float(_rect_sums(instance.weights, np.array(sx - instance.m), np.array(sx + instance.m),
                                 np.array(sy - instance.m), np.array(sy + instance.m)))
    best = start_val if (sx, sy) == (gx, gy) else -np.inf
    V = None  # V[d]: best value of a walk standing on each cell after t steps, last heading d
    for t in range(1, T + 1):
        reach = to_goal <= T - t  # a state that cannot still reach G in time is useless
        new = {}
        for b in hs:
            dx, dy = DIRECTIONS[b]
            if V is None:
                src = np.full(instance.weights.shape, -np.inf)
                src[sy, sx] = start_val
            else:
                preds = [V[a] for a in hs if b in turns[a]]
                if not preds:
                    new[b] = np.full(instance.weights.shape, -np.inf)
                    continue
                src = np.maximum.reduce(preds)
            val = _shift(src, dx, dy) + r[b] - lam * STEP_LENGTH[b]
            new[b] = np.where(reach, val, -np.inf)
        V = new
        best = max(best, max(float(V[b][gy, gx]) for b in hs))
        if all(np.isneginf(V[b]).all() for b in hs):
            break
    return best + lam * instance.eps_length if np.isfinite(best) else -math.inf


def cell_bound(instance: Instance) -> float:
    """The distinct-cell bound (module docstring)."""
    fov, m = instance.fov, instance.m
    T = math.floor(instance.eps_length + TOL)
    mass = fov * fov + (fov * T if instance.moves == 4 else math.sqrt(2) * fov * instance.eps_length)
    from_s = _steps_to(instance, instance.start).astype(float)
    from_g = _steps_to(instance, instance.goal).astype(float)
    if instance.moves == 8:  # octile distances for the length test
        def octile(target):
            ys, xs = np.mgrid[0: instance.height, 0: instance.width]
            ax, ay = np.abs(xs - target[0]), np.abs(ys - target[1])
            return np.maximum(ax, ay) + (math.sqrt(2) - 1) * np.minimum(ax, ay)
        from_s, from_g = octile(instance.start), octile(instance.goal)
    reach = (from_s + from_g <= instance.eps_length + TOL).astype(np.int32)
    # cells within Chebyshev m of a reachable point (m + 1 on 8 moves: a diagonal step's half cells)
    r = m if instance.moves == 4 else m + 1
    c = np.pad(reach, r).cumsum(0).cumsum(1)
    c = np.pad(c, ((1, 0), (1, 0)))
    k = 2 * r + 1
    near = (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) > 0
    w = np.sort(instance.weights[near])[::-1]
    n = int(math.floor(mass))
    return float(w[:n].sum() + (mass - n) * (w[n] if n < len(w) else 0.0))


def upper_bound(instance: Instance, lams: tuple[float, ...] | None = None) -> Bound:
    """The smaller of the two bounds; on 8 moves the walk bound is minimised over ``lams``."""
    if instance.moves == 4:
        walk = walk_bound(instance, 0.0)
    else:
        fov = instance.fov
        grid = lams if lams is not None else (0.0, 0.25 * fov, 0.5 * fov, 0.75 * fov, fov, 1.5 * fov)
        walk = min(walk_bound(instance, lam) for lam in grid)
    cells = cell_bound(instance)
    return Bound(min(walk, cells), walk, cells)
