"""Shared model data of the exact lattice solvers (``milp``, ``milp-casadi``, ``bnb``).

Everything here is solver-independent: the pruned time-expanded state graph, the coverage
incidence of its arcs on cells and quarter cells, and the Euler-trail extraction of a walk from a
multiset of chosen arcs. Each solver builds its own model on top (see ``formulations/milp.md``,
where every symbol below is defined with its code name).

The state of a walk after ``t`` steps is ``(t, x, y, a)``: the cell it stands on and the heading
``a`` of the step that brought it there, so the smoothness limit (paper eq. 7) is a property of
the arcs alone: an arc ``(t, c, a) -> (t+1, c + d_b, b)`` exists only when ``turn(a, b) <= eps_s``.
The start node ``(0, S, -1)`` may take any heading. Every step is at least 1 long, so a feasible
walk has at most ``T = floor(eps_l)`` steps (paper eq. 4-5 with ``f_l <= eps_l``).

Pruning (exact): ``f[t][c, a]`` is the least length of a walk from S reaching state ``(c, a)`` in
exactly ``t`` steps, ``g[t][c, a]`` the least length of a continuation from there to G; a node or an
arc is kept only if some walk through it fits the budget ``eps_l``. No feasible walk is lost.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..instance import TOL, Instance
from ..runtime import Deadline, DeadlineExpired
from ..zones import instance_steps
from ..geometry import (DIRECTIONS, STEP_LENGTH, allowed_turns, half_cells, headings, in_block,
                        shift)

START = -1  # heading index of the start node (no incoming step)


@dataclass(frozen=True)
class TimeGraph:
    """The pruned time-expanded graph. Node 0 is the start ``(0, S, -1)``, node 1 the end ``E``.

    Arcs ``j`` (``n_arcs`` of them): ``tail[j] -> head[j]``; a *move* arc steps from cell
    ``frm[j]`` to cell ``to[j]`` with heading ``dirn[j]`` and length ``length[j]``; an *end* arc
    (``is_end[j]``) goes from a node on G to ``E`` with length 0. ``prev[j]`` is the cell before
    ``frm[j]`` (``-1`` for a first step); cells are numbered ``y * width + x``.
    """

    instance: Instance
    T: int
    node_t: np.ndarray  # (n_nodes,) layer of each node (E: T + 1)
    node_cell: np.ndarray  # (n_nodes,) cell index (E: -1)
    node_heading: np.ndarray  # (n_nodes,) incoming heading (start, E: -1)
    tail: np.ndarray
    head: np.ndarray
    t: np.ndarray  # layer of the arc's tail
    frm: np.ndarray
    to: np.ndarray  # E for end arcs: -1
    prev: np.ndarray
    dirn: np.ndarray  # heading of a move arc, -1 for end arcs
    length: np.ndarray
    is_end: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.node_t)

    @property
    def n_arcs(self) -> int:
        return len(self.tail)

    @property
    def feasible(self) -> bool:
        """True iff some feasible walk exists (the pruning keeps one arc into E exactly then)."""
        return bool(self.is_end.any())

    def incidence(self) -> sp.csr_matrix:
        """Node-arc incidence ``N`` (n_nodes x n_arcs): +1 at the head, -1 at the tail."""
        n, j = self.n_nodes, np.arange(self.n_arcs)
        data = np.concatenate([np.ones(self.n_arcs), -np.ones(self.n_arcs)])
        return sp.csr_matrix((data, (np.concatenate([self.head, self.tail]), np.concatenate([j, j]))),
                             shape=(n, self.n_arcs))


class GraphTooLarge(ValueError):
    """The time graph would exceed the size :func:`build_time_graph` was allowed (``max_states``,
    ``max_arcs``): nothing is allocated beyond it."""


#: default cap on the dense state arrays of :func:`build_time_graph` (``(T + 1) x cells x
#: headings`` entries, about 25 bytes each): 16.8 million, about 420 MB
MAX_STATES = 1 << 24


def time_graph_states(instance: Instance) -> int:
    """``(T + 1) x cells x headings``: the entries of the dense arrays :func:`build_time_graph`
    allocates (``T = floor(eps_l)``), before any pruning."""
    T = int(math.floor(instance.eps_length + TOL))
    return (T + 1) * instance.width * instance.height * len(headings(instance.moves))


def build_time_graph(instance: Instance, *, start_heading: int | None = None,
                     end_headings=None, mask: np.ndarray | None = None, deadline=None,
                     max_states: int | None = MAX_STATES, max_arcs: int | None = None) -> TimeGraph:
    """The pruned time-expanded state graph of ``instance`` (see the module docstring).

    The keywords restrict the walks to those of a sub-walk between two kept parts of a longer walk
    (the windows of ``lns``); their defaults give the whole problem:

    - ``start_heading``: the heading of the step that brought the walk to S; the first step must be
      an allowed turn from it (None: any first heading);
    - ``end_headings``: the headings the last step into G may have (None: any); the empty walk
      (S = G) is allowed only if ``start_heading`` is None or in this set;
    - ``mask``: (height, width) bool, the cells the walk may stand on after S (None: all).

    And the limits of the set-up (the graph of ``eps_l = 1e6`` on 5x5 has a million layers):

    - ``deadline`` (a :class:`cbpp_opt.runtime.Deadline`): checked at every layer of the three
      passes; :class:`cbpp_opt.runtime.DeadlineExpired` when it has passed;
    - ``max_states``: :class:`GraphTooLarge` before anything is allocated when
      :func:`time_graph_states` exceeds it (None: no cap);
    - ``max_arcs``: :class:`GraphTooLarge` as soon as the arcs built exceed it (None: no cap).
    """
    if max_states is not None and time_graph_states(instance) > max_states:
        raise GraphTooLarge(f"the time graph would hold {time_graph_states(instance):,} states "
                            f"(T = {int(math.floor(instance.eps_length + TOL))} layers of "
                            f"{instance.width}x{instance.height} cells x headings), more than "
                            f"{max_states:,}")
    check = Deadline.of(deadline).check
    w, h = instance.width, instance.height
    hs = headings(instance.moves)
    nh = len(hs)
    hidx = {a: i for i, a in enumerate(hs)}
    turns = allowed_turns(instance.moves, instance.eps_smoothness)
    pred = {b: [a for a in hs if b in turns[a]] for b in hs}
    first = hs if start_heading is None else turns[start_heading]
    last = set(hs) if end_headings is None else set(end_headings) & set(hs)
    last_i = [hidx[a] for a in sorted(last)]
    empty_ok = start_heading is None or end_headings is None or start_heading in last
    allowed = np.ones((h, w), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    # the moves a walk may take (in the area, touching no no-fly zone: contract, section 8)
    open_ = instance_steps(instance)
    eps = instance.eps_length + TOL
    T = int(math.floor(eps))
    sx, sy = instance.start
    gx, gy = instance.goal
    inf = math.inf

    # forward: f[t][y, x, i] least length reaching (x, y) with heading hs[i] after t steps
    f = np.full((T + 1, h, w, nh), inf)
    for b in first:
        x, y = sx + DIRECTIONS[b][0], sy + DIRECTIONS[b][1]
        if T >= 1 and open_[b, sy, sx] and allowed[y, x]:
            f[1, y, x, hidx[b]] = STEP_LENGTH[b]
    for t in range(1, T):
        check("building the time graph (forward pass)")
        for b in hs:
            best = np.min(f[t][..., [hidx[a] for a in pred[b]]], axis=-1) if pred[b] else \
                np.full((h, w), inf)
            moved = shift(np.where(open_[b], best, inf), DIRECTIONS[b][0], DIRECTIONS[b][1],
                          inf) + STEP_LENGTH[b]
            f[t + 1, ..., hidx[b]] = np.minimum(f[t + 1, ..., hidx[b]], moved)
        f[t + 1][~allowed] = inf
    f[f > eps] = inf

    # backward: g[t][y, x, i] least length of a continuation to G (ending there or passing by)
    g = np.full((T + 2, h, w, nh), inf)
    for t in range(T, 0, -1):
        check("building the time graph (backward pass)")
        g[t, gy, gx, last_i] = 0.0
        for a in hs:
            for b in turns[a]:
                nxt = shift(g[t + 1][..., hidx[b]], -DIRECTIONS[b][0], -DIRECTIONS[b][1], inf)
                nxt = np.where(open_[b], nxt, inf)
                g[t, ..., hidx[a]] = np.minimum(g[t, ..., hidx[a]], nxt + STEP_LENGTH[b])
        g[t][~allowed] = inf
    g0 = 0.0 if (sx, sy) == (gx, gy) and empty_ok else inf
    for b in first:
        x, y = sx + DIRECTIONS[b][0], sy + DIRECTIONS[b][1]
        if T >= 1 and open_[b, sy, sx]:
            g0 = min(g0, STEP_LENGTH[b] + g[1, y, x, hidx[b]])

    keep = f[1:] + g[1:T + 1] <= eps  # (T, h, w, nh) for layers 1..T
    node_id = np.full((T + 1, h, w, nh), -1, dtype=np.int64)
    ts, ys, xs, iis = np.nonzero(keep)
    n_inner = len(ts)
    node_id[ts + 1, ys, xs, iis] = np.arange(2, 2 + n_inner)
    node_t = np.concatenate([[0, T + 1], ts + 1])
    node_cell = np.concatenate([[sy * w + sx, -1], ys * w + xs])
    hs_arr = np.array(hs)
    node_heading = np.concatenate([[START, START], hs_arr[iis]])

    cols = defaultdict(list)
    n_arcs = [0]

    def add(tail, head, t, frm, to, prev, dirn, length, is_end):
        n_arcs[0] += int(np.size(tail))
        if max_arcs is not None and n_arcs[0] > max_arcs:
            raise GraphTooLarge(f"the time graph has more than {max_arcs:,} arcs "
                                f"(T = {T} layers of {w}x{h} cells)")
        for k, v in zip(("tail", "head", "t", "frm", "to", "prev", "dirn", "length", "is_end"),
                        (tail, head, t, frm, to, prev, dirn, length, is_end)):
            cols[k].append(np.broadcast_to(np.asarray(v), np.shape(tail)).copy())

    if g0 <= eps:
        if (sx, sy) == (gx, gy) and empty_ok:
            add(np.array([0]), np.array([1]), 0, sy * w + sx, -1, -1, -1, 0.0, True)
        for b in first:
            x, y = sx + DIRECTIONS[b][0], sy + DIRECTIONS[b][1]
            if T >= 1 and open_[b, sy, sx] and node_id[1, y, x, hidx[b]] >= 0:
                add(np.array([0]), np.array([node_id[1, y, x, hidx[b]]]), 0, sy * w + sx,
                    y * w + x, -1, b, STEP_LENGTH[b], False)
    yy, xx = np.mgrid[0:h, 0:w]
    for t in range(1, T + 1):
        check("building the time graph (arcs)")
        for a in hs:
            ia = hidx[a]
            for b in turns[a] if t < T else []:
                dx, dy = DIRECTIONS[b]
                nx_, ny_ = xx + dx, yy + dy
                ok = open_[b] & (node_id[t, ..., ia] >= 0)
                ok[ok] &= (f[t, yy[ok], xx[ok], ia] + STEP_LENGTH[b]
                           + g[t + 1, ny_[ok], nx_[ok], hidx[b]] <= eps)
                ys_, xs_ = np.nonzero(ok)
                if len(ys_) == 0:
                    continue
                px, py = xs_ - DIRECTIONS[a][0], ys_ - DIRECTIONS[a][1]
                add(node_id[t, ys_, xs_, ia], node_id[t + 1, ys_ + dy, xs_ + dx, hidx[b]], t,
                    ys_ * w + xs_, (ys_ + dy) * w + xs_ + dx, py * w + px, b, STEP_LENGTH[b], False)
            if a in last and node_id[t, gy, gx, ia] >= 0:
                add(np.array([node_id[t, gy, gx, ia]]), np.array([1]), t, gy * w + gx, -1,
                    (gy - DIRECTIONS[a][1]) * w + gx - DIRECTIONS[a][0], -1, 0.0, True)

    def cat(k, dtype):
        return np.concatenate(cols[k]).astype(dtype) if cols[k] else np.zeros(0, dtype=dtype)

    return TimeGraph(instance=instance, T=T, node_t=node_t, node_cell=node_cell,
                     node_heading=node_heading, tail=cat("tail", np.int64), head=cat("head", np.int64),
                     t=cat("t", np.int64), frm=cat("frm", np.int64), to=cat("to", np.int64),
                     prev=cat("prev", np.int64), dirn=cat("dirn", np.int64),
                     length=cat("length", np.float64), is_end=cat("is_end", bool))


#: most arcs of the time graph an exact MILP (``milp``, ``milp-casadi``) is built on (about 1 GB
#: with the cvxpy model); a larger one is not built: it could not be solved in any practical time
MILP_MAX_ARCS = 400_000
#: most dense states (:func:`time_graph_states`) of an exact MILP's time graph
MILP_MAX_STATES = 1 << 23
#: seconds per arc that building the model, compiling it and HiGHS's presolve take together
#: (measured about 55 microseconds on ``milp``'s cvxpy model; the presolve does not watch the time
#: limit): a model that would not get through them in the time left is not built
SECONDS_PER_ARC = 5e-5


def guarded_time_graph(instance: Instance, deadline, *, max_states: int | None = MILP_MAX_STATES,
                       max_arcs: int | None = MILP_MAX_ARCS,
                       seconds_per_arc: float = SECONDS_PER_ARC,
                       **restrict) -> tuple[TimeGraph | None, str]:
    """The time graph of an exact MILP on ``instance``, if the MILP's set-up fits its limits.

    :func:`build_time_graph` with ``deadline``, ``max_states`` and ``max_arcs``; then, when some
    walk exists, the model must get through its build and presolve (``n_arcs * seconds_per_arc``
    seconds) in the time ``deadline`` leaves.

    Parameters
    ----------
    instance : Instance
    deadline : cbpp_opt.runtime.Deadline
    max_states, max_arcs : int or None
        The caps of :func:`build_time_graph` (None: no cap).
    seconds_per_arc : float
        Predicted set-up seconds per arc (:data:`SECONDS_PER_ARC`).
    **restrict
        ``start_heading``, ``end_headings``, ``mask`` of :func:`build_time_graph` (a window of
        ``lns``).

    Returns
    -------
    (graph, "")
        The graph fits (``graph.feasible`` False: no walk exists, whatever the time left).
    (None, why)
        It was not built (too large, or the deadline passed) or would not fit in the time left;
        ``why`` says which in one line.
    """
    try:
        tg = build_time_graph(instance, deadline=deadline, max_states=max_states, max_arcs=max_arcs,
                              **restrict)
    except GraphTooLarge as exc:
        return None, f"model too large to build: {exc}"
    except DeadlineExpired as exc:
        return None, str(exc)
    need = tg.n_arcs * seconds_per_arc
    if tg.feasible and need > deadline.remaining():
        return None, (f"the model ({tg.n_arcs:,} arcs) would take about {need:.2g} s to build and "
                      f"presolve, {max(deadline.remaining(), 0):.2g} s are left")
    return tg, ""


# --- coverage incidence ---------------------------------------------------------------------------

def _ring_cells(x, y, m: int, width: int, height: int):
    """The cells at Chebyshev distance exactly ``m`` from the positions ``(x, y)`` (shape ``S``),
    as arrays of shape ``S + (k,)``, cells outside the area included (callers clip); ``k = 0`` when
    ``m`` exceeds ``max(width, height) - 1`` (the ring lies outside the area).

    A unit step ``u -> v`` newly enters only blocks ``B(c)`` of cells on this ring around ``v``:
    ``|c - u| <= |c - v| + 1``, so ``c`` in ``B(v)`` and not in ``B(u)`` has ``|c - v| = m``. The
    entry and exit matrices list these ``8 m`` cells per arc, not the ``(2 m + 1)^2`` of the
    block (a large field of view made them the slowest part of building a model)."""
    if m > max(width, height) - 1:
        o = np.zeros((2, 0), dtype=np.int64)
    else:
        oy, ox = np.mgrid[-m:m + 1, -m:m + 1]
        ring = np.maximum(np.abs(ox), np.abs(oy)) == m
        o = np.stack([ox[ring], oy[ring]])
    return np.asarray(x)[..., None] + o[0], np.asarray(y)[..., None] + o[1]


def entry_matrix(instance: Instance, frm, to, prev) -> sp.csr_matrix:
    """``E`` (n_cells x n_moves): ``E[c, j] = 1`` when move ``j`` enters the block ``B(c)``.

    ``B(c)`` is the ``fov`` x ``fov`` block of positions whose field of view covers cell ``c`` in
    full. Move ``j`` enters it when ``to[j]`` lies in ``B(c)`` and neither ``frm[j]`` nor ``prev[j]``
    does (``prev = -1``: no previous cell). The first visit of a walk to ``B(c)`` after S is such a
    move, so ``y_c <= [S in B(c)] + sum_j E[c, j] x_j`` holds for every walk (see milp.md).
    """
    w, h, m = instance.width, instance.height, instance.m
    frm, to, prev = (np.asarray(a, dtype=np.int64) for a in (frm, to, prev))
    tx, ty = to % w, to // w
    fx, fy = frm % w, frm // w
    has_p = prev >= 0
    px, py = np.where(has_p, prev % w, 10 ** 6), np.where(has_p, prev // w, 10 ** 6)
    cx, cy = _ring_cells(tx, ty, m, w, h)  # the only cells a unit step can newly cover
    ok = ((cx >= 0) & (cx < w) & (cy >= 0) & (cy < h) & ~in_block(cx, cy, fx[:, None], fy[:, None], m)
          & ~in_block(cx, cy, px[:, None], py[:, None], m))
    r, c = (cy * w + cx)[ok], np.nonzero(ok)[0]
    return sp.csr_matrix((np.ones(len(r)), (r, c)), shape=(w * h, len(to)))


def start_cover(instance: Instance) -> np.ndarray:
    """``s0[c] = 1`` when the start position covers cell ``c`` in full (``S in B(c)``)."""
    w, h, m = instance.width, instance.height, instance.m
    yy, xx = np.mgrid[0:h, 0:w]
    return in_block(xx, yy, *instance.start, m).astype(np.float64).ravel()


def exit_matrix(instance: Instance, frm, to) -> tuple[sp.csr_matrix, np.ndarray]:
    """``X`` (n_cells x n_arcs) and ``g0``: ``X[c, j] = 1`` when move ``j`` leaves ``B(c)`` (``frm``
    in it, ``to`` not; end arcs, ``to = -1``, leave nothing), ``g0[c] = [G in B(c)]``. A walk whose
    last visit to ``B(c)`` is not G leaves it by such a move, so ``y_c <= g0[c] + X[c] x``."""
    w, h, m = instance.width, instance.height, instance.m
    frm, to = np.asarray(frm, dtype=np.int64), np.asarray(to, dtype=np.int64)
    j = np.flatnonzero(to >= 0)
    fx, fy, tx, ty = frm[j] % w, frm[j] // w, to[j] % w, to[j] // w
    cx, cy = _ring_cells(fx, fy, m, w, h)  # the only cells a unit step can leave
    ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h) & ~in_block(cx, cy, tx[:, None], ty[:, None], m)
    r, c = (cy * w + cx)[ok], j[np.nonzero(ok)[0]]
    X = sp.csr_matrix((np.ones(len(r)), (r, c)), shape=(w * h, len(to)))
    yy, xx = np.mgrid[0:h, 0:w]
    return X, in_block(xx, yy, *instance.goal, m).astype(np.float64).ravel()


def quarter_matrix(instance: Instance, frm, to) -> sp.csr_matrix:
    """``Q`` (4 n_cells x n_moves): ``Q[4c + k, j] = 1`` when diagonal move ``j`` sweeps quarter
    ``k`` of cell ``c`` (:func:`cbpp_opt.geometry.half_cells`)."""
    w, h, m = instance.width, instance.height, instance.m
    frm, to = np.asarray(frm, dtype=np.int64), np.asarray(to, dtype=np.int64)
    fx, fy = frm % w, frm // w
    sx, sy = to % w - fx, to // w - fy
    diag = (sx != 0) & (sy != 0)
    j = np.flatnonzero(diag)
    rows, cols_ = [], []
    for cx, cy, ka, kb in half_cells(fx[j], fy[j], sx[j], sy[j], m):
        inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
        for k in (ka, kb):
            rows.append(((cy * w + cx) * 4 + k)[inside])
            cols_.append(j[inside])
    r, c = np.concatenate(rows), np.concatenate(cols_)
    return sp.csr_matrix((np.ones(len(r)), (r, c)), shape=(4 * w * h, len(frm)))


@dataclass(frozen=True)
class Coverage:
    """Coverage incidence of a set of arcs (move arcs and zero-length end arcs alike).

    ``entry`` (n_cells x n_arcs), ``s0`` (n_cells,), ``quarter`` (n_q x n_arcs) restricted to the
    ``n_q`` quarters some arc sweeps, ``q_cell[i]`` the cell of quarter row ``i``; ``weight`` the
    cell weights ``W`` (flattened). Objective (paper eq. 3):
    ``sum_c W_c y_c + sum_i W_{q_cell[i]} / 4 * r_i``, with ``y_c + r_i <= 1``.
    """

    weight: np.ndarray
    s0: np.ndarray
    entry: sp.csr_matrix
    quarter: sp.csr_matrix
    q_cell: np.ndarray


def coverage(instance: Instance, frm, to, prev) -> Coverage:
    """The :class:`Coverage` of arcs given by their cells (``to = -1``: an end arc, sweeps nothing)."""
    frm, to, prev = (np.asarray(a, dtype=np.int64) for a in (frm, to, prev))
    move = to >= 0
    n = len(to)
    sel = sp.csr_matrix((np.ones(move.sum()), (np.flatnonzero(move), np.arange(move.sum()))),
                        shape=(n, int(move.sum())))  # move-arc columns -> all-arc columns
    E = (entry_matrix(instance, frm[move], to[move], prev[move]) @ sel.T).tocsr()
    Q = (quarter_matrix(instance, frm[move], to[move]) @ sel.T).tocsr()
    used = np.flatnonzero(Q.getnnz(axis=1) > 0)
    return Coverage(weight=np.asarray(instance.weights, dtype=np.float64).ravel(),
                    s0=start_cover(instance), entry=E, quarter=Q[used].tocsr(), q_cell=used // 4)


# --- the state graph (time projected out) -----------------------------------------------------------

@dataclass(frozen=True)
class StateGraph:
    """The pruned state graph: the time-expanded arcs projected onto states ``(cell, heading)``.

    Node 0 is the start S, node 1 the end E, the others states; arc ``j`` is ``tail[j] -> head[j]``
    with the same cell fields as :class:`TimeGraph`. Every walk of the time graph is a walk here.
    """

    instance: Instance
    node_cell: np.ndarray
    node_heading: np.ndarray
    tail: np.ndarray
    head: np.ndarray
    frm: np.ndarray
    to: np.ndarray
    prev: np.ndarray
    length: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.node_cell)

    @property
    def n_arcs(self) -> int:
        return len(self.tail)

    def incidence(self) -> sp.csr_matrix:
        j = np.arange(self.n_arcs)
        data = np.concatenate([np.ones(self.n_arcs), -np.ones(self.n_arcs)])
        return sp.csr_matrix((data, (np.concatenate([self.head, self.tail]), np.concatenate([j, j]))),
                             shape=(self.n_nodes, self.n_arcs))


def project_states(tg: TimeGraph) -> StateGraph:
    """Project the time graph onto ``(cell, heading)`` states (the start node stays apart)."""
    nh = 8
    key = np.where(tg.node_t == 0, -2, np.where(tg.node_t == tg.T + 1, -1,
                                                tg.node_cell * nh + tg.node_heading))
    uniq, state_of = np.unique(key, return_inverse=True)  # -2 (S) -> 0, -1 (E) -> 1
    tail, head = state_of[tg.tail], state_of[tg.head]
    arcs = np.stack([tail, head, tg.frm, tg.to, tg.prev], axis=1)
    arcs_u, first = np.unique(arcs, axis=0, return_index=True)
    cell = np.where(uniq >= 0, uniq // nh, -1)
    cell[0] = tg.node_cell[0]
    return StateGraph(instance=tg.instance, node_cell=cell,
                      node_heading=np.where(uniq >= 0, uniq % nh, START),
                      tail=arcs_u[:, 0], head=arcs_u[:, 1], frm=arcs_u[:, 2], to=arcs_u[:, 3],
                      prev=arcs_u[:, 4], length=tg.length[first])


# --- walks ----------------------------------------------------------------------------------------

class TrailError(ValueError):
    """The chosen arcs do not form one trail from the start node to the end node."""


def euler_trail(tail, head, mult, start: int = 0, end: int = 1) -> list[int]:
    """An Euler trail ``start -> end`` using arc ``j`` exactly ``mult[j]`` times (Hierholzer).

    Returns the arc indices in walk order. Raises :class:`TrailError` if the arcs are unbalanced or
    not connected to ``start`` (a subtour).
    """
    mult = np.rint(np.asarray(mult, dtype=np.float64)).astype(np.int64)
    out: dict[int, list[int]] = defaultdict(list)
    bal: dict[int, int] = defaultdict(int)
    total = 0
    for j in np.flatnonzero(mult > 0):
        out[int(tail[j])].extend([int(j)] * int(mult[j]))
        bal[int(tail[j])] += int(mult[j])
        bal[int(head[j])] -= int(mult[j])
        total += int(mult[j])
    want = defaultdict(int, {start: 1, end: -1}) if start != end else defaultdict(int)
    if any(bal[v] != want[v] for v in set(bal) | {start, end}):
        raise TrailError("chosen arcs are not balanced")
    stack, trail = [(start, -1)], []
    while stack:
        v, j = stack[-1]
        if out[v]:
            k = out[v].pop()
            stack.append((int(head[k]), k))
        else:
            stack.pop()
            if j >= 0:
                trail.append(j)
    trail.reverse()
    if len(trail) != total:
        raise TrailError("chosen arcs are not connected (a subtour)")
    return trail


def trail_path(instance: Instance, frm, to, trail: list[int]) -> list[list[int]]:
    """The cell-centre points of a trail of arcs (end arcs, ``to = -1``, add no point)."""
    w = instance.width
    pts = [list(instance.start)]
    for j in trail:
        if to[j] >= 0:
            if frm[j] != pts[-1][1] * w + pts[-1][0]:
                raise TrailError("consecutive arcs do not share a cell")
            pts.append([int(to[j] % w), int(to[j] // w)])
    return pts
