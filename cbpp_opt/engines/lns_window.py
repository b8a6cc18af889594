"""Exact enumeration solver of one ``lns`` window (branch and bound, breadth first, in numpy).

The window problem is the sub-MILP's (see :mod:`cbpp_opt.methods.lns`): among the lattice walks
``p_i -> p_j`` that stand only on the window's region after ``p_i`` (``mask``), whose first step is
an allowed turn from the heading into ``p_i`` (``start_heading``), whose last step is in
``end_headings``, whose every turn is within ``eps_s`` and whose length is at most the window's
budget ``sub.eps_length``, find one of largest *marginal* coverage (weights ``wy`` of full cells and
``wq`` of quarter cells given the kept parts), ties to the shorter walk (``lam`` per unit length,
as in the sub-MILP), among those that beat a given value ``beat``.

Every such walk is enumerated, layer by layer (one step per layer), as rows of numpy arrays: a row
holds the cell, the heading, the length so far, the marginal coverage so far and, packed in bits,
the crop cells covered in full and (8 moves) the quarter cells swept so far. A step adds the
weight of the cells of the new position's ``fov`` block not yet full (less the quarters already
counted) and, on a diagonal, the new quarters of its two half cells
(:func:`cbpp_opt.geometry.half_cells`). A partial walk is dropped, without loss, when

- its length plus the least length of a smooth continuation to ``p_j`` within the region
  (:func:`to_goal`, value iteration on ``(cell, heading)``, exact for the region and the end
  headings) exceeds the budget; or
- (once a layer holds more than ``BOUND_MIN`` rows) its value plus an upper bound on what the rest
  can add cannot beat the incumbent (``beat``, then the best complete walk found): the rest adds at
  most ``V[k, heading, cell]`` (:func:`future_bound`: the largest sum of single-step gains
  :func:`step_gains` along a smooth walk of at most ``k = floor(budget left)`` steps to ``p_j``; a
  step never adds more than its gain against the kept parts alone) and at most the marginal weight
  not yet covered; or
- (once a layer holds more than ``DEDUP_MIN`` rows) another row of the same layer stands on the
  same cell with the same heading, has covered the same full and quarter cells and is no longer
  (found by a 64-bit hash, confirmed on the bits, so a collision costs pruning, not exactness).

A row standing on ``p_j`` with an allowed last heading is a complete walk: its value is exact, the
best is kept, and the row may still continue. The search gives up (returns ``TOO_BIG``) when a layer
would hold more than ``max_states`` rows, so that the caller can fall back to the sub-MILP.
"""

from __future__ import annotations

import math

import numpy as np

from ..instance import TOL
from ..zones import instance_steps
from ..geometry import (DIRECTIONS, STEP_LENGTH, allowed_turns, block_cells, half_cells, headings,
                        in_block, listed_radius)

TOO_BIG = "too big"
DEDUP_MIN = 256  # layers with fewer partial walks skip the dominance test (it costs more than it saves)
BOUND_MIN = 64  # layers with fewer partial walks skip the coverage bound (same reason)


def _neighbour_views(pad: np.ndarray, hs, h: int, w: int):
    """Views of a (len(hs), h + 2, w + 2) padded array: entry ``k`` holds, at ``(y, x)``, the
    value of heading ``hs[k]``'s layer at the neighbour ``(x, y) + d_{hs[k]}``."""
    return [pad[k, 1 + DIRECTIONS[b][1]: 1 + DIRECTIONS[b][1] + h,
                1 + DIRECTIONS[b][0]: 1 + DIRECTIONS[b][0] + w] for k, b in enumerate(hs)]


def _allow(hs, turns) -> np.ndarray:
    """``allow[i, k]``: heading ``hs[k]`` may follow heading ``hs[i]``."""
    return np.array([[b in turns[a] for b in hs] for a in hs], dtype=bool)


def to_goal(mask: np.ndarray, goal, moves: int, eps_s: float, ends, cap: float,
            open_: np.ndarray | None = None) -> np.ndarray:
    """``g[a, y, x]``: least length of a smooth walk from cell ``(x, y)``, entered with heading
    ``a``, to ``goal`` entered with a heading in ``ends`` (None: any), standing only on ``mask``
    cells and taking only the moves ``open_`` allows (:func:`cbpp_opt.zones.open_steps`; None:
    every move in the crop); ``inf`` beyond ``cap``. Bellman-Ford by value iteration on the small
    crop."""
    hs = headings(moves)
    turns = allowed_turns(moves, eps_s)
    h, w = mask.shape
    nh = len(hs)
    allow = _allow(hs, turns)[:, :, None, None]
    steps = np.array([STEP_LENGTH[b] for b in hs])[:, None, None]
    last = hs if ends is None else [a for a in ends if a in hs]
    gx, gy = goal
    pad = np.full((nh, h + 2, w + 2), math.inf)  # g on the crop plus a border of inf
    g = pad[:, 1:-1, 1:-1]
    for a in last:
        g[hs.index(a), gy, gx] = 0.0
    blocked = ~mask
    views = _neighbour_views(pad, hs, h, w)
    closed = None if open_ is None else ~open_[hs]  # the moves that touch a no-fly zone
    for _ in range(int(math.floor(cap)) + 2):
        # S[k, y, x]: step hs[k] from (x, y), then the best continuation from the neighbour
        S = np.stack(views) + steps
        if closed is not None:
            S[closed] = math.inf
        new = np.where(allow, S[None], math.inf).min(axis=1)
        new[:, blocked] = math.inf
        new = np.minimum(g, new)
        new[new > cap + TOL] = math.inf
        if np.array_equal(new, g):
            break
        g[...] = new
    out = np.full((8, h, w), math.inf)
    out[hs] = g
    return out


def _block_index(ch: int, cw: int, m: int) -> np.ndarray:
    """``B[y * cw + x]``: the crop cells of the block of ``(x, y)`` (:func:`block_cells`), the
    dummy ``ch * cw`` for those outside the crop."""
    yy, xx = np.mgrid[0:ch, 0:cw]
    x, y = block_cells(xx.ravel(), yy.ravel(), listed_radius(m, cw, ch))  # cells beyond: outside
    return np.where((x >= 0) & (x < cw) & (y >= 0) & (y < ch), y * cw + x, ch * cw)


def enumerate_window(win, max_states: int, beat: float, lam: float, value: list | None = None):
    """Best sub-walk ``p_i -> p_j`` (points in the full grid) of value above ``beat``, or None if
    none beats it, or :data:`TOO_BIG`. ``win``: an ``lns.Window``; value = marginal coverage minus
    ``lam`` per unit length (the sub-MILP's objective), appended to ``value`` if given."""
    sub = win.sub
    moves, fov = sub.moves, sub.fov
    m = (fov - 1) // 2
    ch, cw = sub.height, sub.width
    n_cells = ch * cw
    budget = float(sub.eps_length)
    mask = win.mask
    goal = tuple(int(v) for v in sub.goal)
    sx, sy = (int(v) for v in sub.start)
    hs = headings(moves)
    turns = allowed_turns(moves, sub.eps_smoothness)
    last = set(hs) if win.end_headings is None else set(win.end_headings) & set(hs)
    # the moves around the no-fly zones ([contract, section 8][contract-8]); without zones the crop
    # test alone
    open_ = instance_steps(sub) if sub.no_fly else None
    g = to_goal(mask, goal, moves, sub.eps_smoothness, win.end_headings, budget, open_)

    wy = np.concatenate([np.asarray(win.wy, dtype=np.float64), [0.0]])  # dummy cell weighs 0
    if moves == 8:
        wq = np.asarray(win.wq, dtype=np.float64).reshape(n_cells, 4)
        # qv[c, bits]: marginal weight of the quarters ``bits`` (quarter mask: k -> bit 1 << k)
        qv = np.zeros((n_cells + 1, 16))
        for bits in range(16):
            for k in range(4):
                if bits & (1 << k):
                    qv[:n_cells, bits] += wq[:, k]
    B = _block_index(ch, cw, m)
    dirs = np.asarray(DIRECTIONS, dtype=np.int64)
    K = int(math.floor(budget + TOL))
    V = None  # the future bound, computed once a layer is large enough to pay for it
    U0 = float(wy.sum())  # the value of covering every crop cell in full

    # allowed next headings: row a (incoming heading), row 8 (no heading yet)
    allow = np.zeros((9, 8), dtype=bool)
    for a in hs:
        allow[a, turns[a]] = True
    allow[8, turns[win.start_heading] if win.start_heading is not None else hs] = True

    # coverage of a partial walk, packed in bits: bit c = cell c covered in full (c = n_cells: a
    # dummy cell, always set, for the blocks' and half cells' positions outside the crop), bit
    # n_cells + 1 + 4 c + k = quarter k of cell c swept (8 moves)
    n_bits = (n_cells + 1) * (5 if moves == 8 else 1)
    nw = (n_bits + 63) // 64
    one = np.uint64(1)
    full_w, full_s = np.arange(n_cells + 1) >> 6, (np.arange(n_cells + 1) & 63).astype(np.uint64)
    qidx = n_cells + 1 + 4 * np.arange(n_cells + 1)[:, None] + np.arange(4)[None, :]
    q_w, q_s = qidx >> 6, (qidx & 63).astype(np.uint64)
    blockmask = np.zeros((n_cells, nw), dtype=np.uint64)  # the bits of each position's block
    for k in range(B.shape[1]):
        c = B[:, k]
        np.bitwise_or.at(blockmask, (np.arange(n_cells), full_w[c]), one << full_s[c])

    def full_bit(words, r, c):
        return ((words[r, full_w[c]] >> full_s[c]) & one).astype(bool)

    def nibble(words, r, c):
        out = np.zeros(np.shape(c), dtype=np.int64)
        for k in range(4):
            out |= (((words[r, q_w[c, k]] >> q_s[c, k]) & one).astype(np.int64) << k)
        return out

    # layer state
    x = np.array([sx]); y = np.array([sy]); hd = np.array([8])
    ln = np.zeros(1)
    words = blockmask[[sy * cw + sx]].copy()
    words[0, full_w[n_cells]] |= one << full_s[n_cells]
    gain = np.array([float(wy[B[sy * cw + sx]].sum())])
    # per layer: the expanded rows' cells, their parents (rows kept by the layer before) and the
    # rows kept for the next layer
    hist = [(x, y, np.array([-1]), np.array([0]))]
    best_val, best_at = beat, None
    if (sx, sy) == goal and (win.start_heading is None or win.end_headings is None
                             or win.start_heading in last):
        v = float(gain[0])
        if v > best_val + 1e-9:
            best_val, best_at = v, (0, 0)
    is_last = np.zeros(8, dtype=bool)
    is_last[sorted(last)] = True
    hs_arr = np.array(hs)
    layer = 0
    while len(x):
        layer += 1
        # expand every row by every heading, keep the moves that stay in the region and can still
        # reach p_j within the budget
        P = len(x)
        rows = np.repeat(np.arange(P), len(hs))
        b = np.tile(hs_arr, P)
        ok = allow[hd[rows], b]
        rows, b = rows[ok], b[ok]
        nx, ny = x[rows] + dirs[b, 0], y[rows] + dirs[b, 1]
        if open_ is None:
            inside = (nx >= 0) & (nx < cw) & (ny >= 0) & (ny < ch)
        else:
            inside = open_[b, y[rows], x[rows]]
        rows, b, nx, ny = rows[inside], b[inside], nx[inside], ny[inside]
        nl = ln[rows] + STEP_LENGTH[b]
        ok = mask[ny, nx] & (nl + g[b, ny, nx] <= budget + TOL)
        rows, b, nx, ny, nl = rows[ok], b[ok], nx[ok], ny[ok], nl[ok]
        if len(rows) == 0:
            break
        if len(rows) > max_states:
            return TOO_BIG
        nwords = words[rows]
        ngain = gain[rows].copy()
        ar = np.arange(len(rows))
        q = ny * cw + nx
        blk = B[q]  # (R, fov^2) cells of the new position's block
        fresh = ~full_bit(nwords, ar[:, None], blk)
        if moves == 4:
            ngain += (fresh * wy[blk]).sum(axis=1)
        else:
            ngain += (fresh * (wy[blk] - qv[blk, nibble(nwords, ar[:, None], blk)])).sum(axis=1)
        nwords |= blockmask[q]
        if moves == 8:
            sxs, sys_ = dirs[b, 0], dirs[b, 1]
            diag = np.flatnonzero((sxs != 0) & (sys_ != 0))
            if len(diag):
                x0, y0 = x[rows][diag], y[rows][diag]
                dx_, dy_ = sxs[diag], sys_[diag]
                # the two half cells of a diagonal step, as quarter indices k (bit 1 << k)
                for cx, cy, ka, kb in half_cells(x0, y0, dx_, dy_, m):
                    ins = (cx >= 0) & (cx < cw) & (cy >= 0) & (cy < ch)
                    c = np.where(ins, cy * cw + cx, n_cells)
                    old = nibble(nwords, diag, c)
                    new = old | (1 << ka) | (1 << kb)
                    ngain[diag] += np.where(full_bit(nwords, diag, c), 0.0, qv[c, new] - qv[c, old])
                    for k in (ka, kb):  # one bit per row at a time: no repeated index
                        nwords[diag, q_w[c, k]] |= one << q_s[c, k]
        # complete walks: standing on p_j with an allowed last heading
        done = (nx == goal[0]) & (ny == goal[1]) & is_last[b]
        if done.any():
            val = ngain[done] - lam * nl[done]
            k = int(np.argmax(val))
            if val[k] > best_val + 1e-9:
                best_val, best_at = float(val[k]), (layer, int(np.flatnonzero(done)[k]))
        # bound: the rest adds at most the best step gains for the steps the budget leaves, and at
        # most the weight not yet covered
        if V is None and len(rows) > BOUND_MIN:
            V = future_bound(step_gains(mask, B, wy, qv if moves == 8 else None, hs, dirs, m),
                             goal, last, turns, hs, K)
        if V is None:
            ub = np.full(len(rows), U0)
        else:
            k_left = np.floor(budget - nl + TOL).astype(np.int64)
            ub = ngain + np.minimum(V[np.clip(k_left, 0, K), b, ny, nx], U0 - ngain)
        keep = ub - lam * nl > best_val + 1e-9
        if keep.sum() > DEDUP_MIN:
            keep &= _undominated(nx, ny, b, nl, nwords)
        sel = np.flatnonzero(keep)
        x, y, hd, ln, gain = nx[sel], ny[sel], b[sel], nl[sel], ngain[sel]
        words = nwords[sel]
        hist.append((nx, ny, rows, sel))
    if best_at is None:
        return None
    if value is not None:
        value.append(best_val)
    return _trace(hist, best_at, win.offset)



def step_gains(mask, B, wy, qv, hs, dirs, m) -> np.ndarray:
    """``G[b, y, x]``: the most a step with heading ``b`` into region cell ``(x, y)`` can add (``-inf``
    off the region): the weight of the cells of its block that the block it comes from lacks
    (what the partial walk covered itself only lowers it), plus its half cells' quarters."""
    ch, cw = mask.shape
    n_cells = ch * cw
    G = np.full((8, ch, cw), -math.inf)
    qy, qx = np.nonzero(mask)
    for b in hs:
        px, py = qx - dirs[b, 0], qy - dirs[b, 1]
        ok = (px >= 0) & (px < cw) & (py >= 0) & (py < ch)
        qx_, qy_, px, py = qx[ok], qy[ok], px[ok], py[ok]
        blk = B[qy_ * cw + qx_]
        bx, by = blk % cw, blk // cw
        new = (blk < n_cells) & ~in_block(bx, by, px[:, None], py[:, None], m)
        val = np.where(new, wy[blk], 0.0).sum(axis=1)
        if qv is not None and dirs[b, 0] != 0 and dirs[b, 1] != 0:
            for cx, cy, _, _ in half_cells(px, py, dirs[b, 0], dirs[b, 1], m):
                ins = (cx >= 0) & (cx < cw) & (cy >= 0) & (cy < ch)
                val = val + np.where(ins, qv[np.where(ins, cy * cw + cx, n_cells), 15], 0.0)
        G[b, qy_, qx_] = val
    return G


def future_bound(G, goal, last, turns, hs, K: int) -> np.ndarray:
    """``V[k, a, y, x]``: the most the step gains ``G`` can sum to along a smooth walk of at most
    ``k`` steps from ``(x, y)``, entered with heading ``a``, to ``goal`` entered with a heading in
    ``last`` (``-inf``: none). Every step of a walk adds at most its ``G`` (a repeated step adds
    nothing, the sum counts it again), so this bounds what the rest of a partial walk can add."""
    _, h, w = G.shape
    nh = len(hs)
    allow = _allow(hs, turns)[:, :, None, None]
    V = np.full((K + 1, 8, h, w), -math.inf)
    base = np.full((nh, h, w), -math.inf)
    gx, gy = goal
    for a in last:
        base[hs.index(a), gy, gx] = 0.0
    pad = np.full((nh, h + 2, w + 2), -math.inf)  # G + V[k - 1] plus a border of -inf
    views = _neighbour_views(pad, hs, h, w)
    Gc = G[hs]
    cur = base
    V[0, hs] = base
    for k in range(1, K + 1):
        pad[:, 1:-1, 1:-1] = Gc + cur
        cur = np.maximum(base, np.where(allow, np.stack(views)[None], -math.inf).max(axis=1))
        V[k, hs] = cur
    return V


def _undominated(nx, ny, b, nl, words) -> np.ndarray:
    """Rows not dominated by a no-longer row with the same cell, heading and coverage.

    Rows are grouped by a 64-bit hash of (cell, heading, coverage bits), then a row is dropped only
    if the row before it in (hash, length) order has the same hash *and* the same key (so a hash
    collision costs pruning, never exactness)."""
    key = np.concatenate([words, (nx * 4096 + ny * 8 + b).astype(np.uint64)[:, None]], axis=1)
    mult = np.uint64(0x9E3779B97F4A7C15)
    h = np.zeros(len(key), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for k in range(key.shape[1]):
            h = (h ^ key[:, k]) * mult
            h ^= h >> np.uint64(29)
    order = np.lexsort((nl, h))
    hs_, ks = h[order], key[order]
    same = np.zeros(len(order), dtype=bool)
    same[1:] = hs_[1:] == hs_[:-1]
    idx = np.flatnonzero(same)
    same[idx] = np.all(ks[idx] == ks[idx - 1], axis=1)
    keep = np.zeros(len(order), dtype=bool)
    keep[order[~same]] = True
    return keep


def _trace(hist, at, offset) -> np.ndarray:
    layer, row = at
    pts = []
    while True:
        nx, ny, parents, _ = hist[layer]
        pts.append((int(nx[row]), int(ny[row])))
        if layer == 0:
            break
        row = int(hist[layer - 1][3][parents[row]])  # parents index the kept rows of the layer before
        layer -= 1
    pts.reverse()
    return np.asarray(pts, dtype=np.int64) + np.asarray(offset, dtype=np.int64)
