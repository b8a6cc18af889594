"""The closure of the exact lattice solver ``exact``: Lagrangian arc fixing and a layered branch and
bound over the time graph (``formulations/exact.md``).

Both work on the pruned time graph of :mod:`cbpp_opt.engines.lattice_model` and the walk model of
:mod:`cbpp_opt.engines.walk_model` (``formulations/milp.md``), given a *target* ``L``: the value of
the best walk known (the incumbent). Their job is to find a walk better than ``L + tol`` or to
prove that none exists, in which case the incumbent is optimal (to ``tol``).

- :class:`Multipliers`: non-negative multipliers of the walk model's rows other than the flow
  rows, indexed by what each row is about (a cell, a quarter), so one set carries over to the model
  of any subgraph. :func:`lagrangian` turns a set into a reward per arc and a constant with
  ``f(P) <= const + sum_{j in P} reward_j`` for every walk ``P`` (Lagrangian relaxation);
- :func:`through_bounds`: for each arc, the best such bound of a walk *through* it (forward and
  backward dynamic programme over the time layers);
- :func:`fixing_keep` and :func:`restrict`: drop every arc whose through-bound cannot beat ``L +
  tol`` (Lagrangian or reduced-cost fixing) and every arc left on no start-end path;
- :func:`branch_and_bound`: every walk of the reduced graph, breadth first, with exact coverage
  (full cells, and quarter cells on 8 moves), pruned by a per-row Lagrangian bound and by
  dominance; with a beam width, the same code is a beam-search heuristic.

Everything here is numpy; the linear programme whose row duals give good multipliers is solved by
the caller (:mod:`cbpp_opt.methods.exact`). Any multipliers ``>= 0`` are valid: better ones only
prune more.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..geometry import block_cells, half_cells, in_block, listed_radius
from ..runtime import Deadline
from .lattice_model import TimeGraph, trail_path
from .walk_model import WalkModel

#: absolute tolerance of the fixing and the search: only walks better than ``L + TOL`` are sought
TOL = 1e-6
#: seconds per entry that :func:`branch_and_bound` lists (:func:`coverage_bits`: the bits of every
#: arc) and packs (a row of words per arc) before its first layer, in one pass the deadline cannot
#: stop (measured 0.5-2.3e-7 on the shared 2-core machine): a search whose listing would not fit
#: in the time left, or in ``max_bytes``, does not start (a field of view as wide as the area
#: lists ``4 fov^2`` bits per arc)
SECONDS_PER_BIT = 1e-7


# --- multipliers and the Lagrangian relaxation ----------------------------------------------------

@dataclass(frozen=True, eq=False)
class Multipliers:
    """Multipliers ``>= 0`` of the walk model's non-flow rows (``formulations/milp.md`` 3.1).

    Indexed by what a row is about, not by its position in one model, so a set found on one graph
    applies to the model of any subgraph (whose rows are a subset: fewer quarters, the same cells):

    Attributes
    ----------
    length : float
        The length row ``sum_j len_j x_j <= eps_l``.
    entry, exit : ndarray, shape ``(n_cells,)``
        The entry rows ``y_c - entry_c x <= s0_c`` and the exit rows ``y_c - exit_c x <= g0_c``,
        by cell ``c = y * width + x`` (cells without a row are ignored).
    quarter, pair : ndarray, shape ``(4 n_cells,)``
        The quarter rows ``r_i - quarter_i x <= 0`` and the pair rows ``r_i + y_{c(i)} <= 1``, by
        quarter ``i = 4 c + k`` (8 moves).
    """

    length: float
    entry: np.ndarray
    exit: np.ndarray
    quarter: np.ndarray
    pair: np.ndarray

    @classmethod
    def zeros(cls, n_cells: int) -> Multipliers:
        return cls(0.0, np.zeros(n_cells), np.zeros(n_cells), np.zeros(4 * n_cells),
                   np.zeros(4 * n_cells))

    @classmethod
    def walk_bound(cls, model: WalkModel, length: float = 0.0) -> Multipliers:
        """The multipliers of the entering-line walk bound (``formulations/bounds.md`` 1): each
        entry row priced at its cell's weight, each quarter row at its quarter's weight, all else
        0. No linear programme is needed; the bound they give on the time graph is at most the walk
        bound of :func:`cbpp_opt.engines.lattice_relaxations.walk_bound` with the same ``lam = length`` (the
        model's entry links do not count a block re-entered one step after leaving it). On 8 moves
        a positive ``length`` prices the length row, which the time graph alone does not enforce."""
        n = model.graph.instance.width * model.graph.instance.height
        m = dataclasses.replace(cls.zeros(n), length=max(float(length), 0.0))
        m.entry[model.cells] = model.c[model.cols["y"]]
        m.quarter[model.quarters] = model.c[model.cols["r"]]
        return m

    @classmethod
    def from_rows(cls, model: WalkModel, values) -> Multipliers:
        """The multipliers of one value per row of ``model`` (e.g. an LP's row duals; the flow rows'
        values are ignored, negative values are clipped to 0)."""
        v = np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=0.0,
                                  neginf=0.0), 0.0, None)
        n = model.graph.instance.width * model.graph.instance.height
        m = cls.zeros(n)
        R = model.rows
        ln = v[R["length"]]
        m = dataclasses.replace(m, length=float(ln[0]) if len(ln) else 0.0)
        m.entry[model.cells] = v[R["entry"]]
        if R["exit"].stop > R["exit"].start:
            m.exit[model.cells] = v[R["exit"]]
        m.quarter[model.quarters] = v[R["quarter"]]
        m.pair[model.quarters] = v[R["pair"]]
        return m

    def rows(self, model: WalkModel) -> np.ndarray:
        """The multiplier of each row of ``model`` (0 on the flow rows)."""
        lam = np.zeros(model.n_rows)
        R = model.rows
        if R["length"].stop > R["length"].start:
            lam[R["length"]] = self.length
        lam[R["entry"]] = self.entry[model.cells]
        if R["exit"].stop > R["exit"].start:
            lam[R["exit"]] = self.exit[model.cells]
        lam[R["quarter"]] = self.quarter[model.quarters]
        lam[R["pair"]] = self.pair[model.quarters]
        return np.clip(lam, 0.0, None)


def lagrangian(model: WalkModel, mult: Multipliers) -> tuple[np.ndarray, float]:
    """Arc rewards and constant of the Lagrangian relaxation of ``model`` under ``mult``.

    Rule: with ``lam = mult.rows(model) >= 0`` on the rows ``A v <= hi`` other than the flow rows,

        ``reward = (c - lam A)[x columns]``,
        ``const = lam hi + sum over the continuous columns k of max(red_k lo_k, red_k hi_k)``,

    ``red = c - lam A`` the reduced costs.

    Validity: for every walk ``P`` (a 0/1 ``x`` that satisfies the flow rows) and every ``y, r``
    that satisfy the other rows, ``c v <= c v + lam (hi - A v) = lam hi + red v`` because
    ``lam >= 0`` and ``A v <= hi``; the continuous part of ``red v`` is at most the constant's
    sum (each column within its bounds). So ``f(P) = max_{y, r} c v <= const + sum_{j in P}
    reward_j``: the value of a walk (its coverage, ``formulations/milp.md`` section 4) never exceeds
    its Lagrangian bound.

    Returns
    -------
    reward : ndarray, shape ``(n_arcs,)``
    const : float
    """
    lam = mult.rows(model)
    red = model.c - model.A.T @ lam
    nz = lam > 0
    const = float(lam[nz] @ model.row_hi[nz])
    k = slice(model.n_x, model.n_cols)
    rc = red[k]
    const += float(np.maximum(rc * model.col_lo[k], rc * model.col_hi[k]).sum())
    return red[: model.n_x].copy(), const


# --- through-bounds on the layers -------------------------------------------------------------------

def arc_layers(graph: TimeGraph) -> list[np.ndarray]:
    """The arcs of ``graph`` grouped by the layer of their tail (``0 .. T``, in order)."""
    at = graph.node_t[graph.tail]
    order = np.argsort(at, kind="stable")
    cuts = np.searchsorted(at[order], np.arange(graph.T + 2))
    return [order[cuts[t]: cuts[t + 1]] for t in range(graph.T + 1)]


@dataclass(frozen=True, eq=False)
class Through:
    """Through-bounds of one reward vector: ``arc[j]`` (``node[v]``) is ``const`` plus the best
    reward sum of a start-end path through arc ``j`` (node ``v``), ``-inf`` if none; ``value`` the
    best of all paths, the Lagrangian bound on the graph."""

    arc: np.ndarray
    node: np.ndarray
    value: float
    forward: np.ndarray
    backward: np.ndarray


def through_bounds(graph: TimeGraph, reward, const: float, layers=None) -> Through:
    """Forward and backward longest paths of ``reward`` over the layers of ``graph``.

    ``F[v]``: the best reward sum of a path from the start node to ``v``; ``B[v]``: of a path from
    ``v`` to the end node. The best path through arc ``j = (u, v)`` has ``F[u] + reward_j + B[v]``
    (the time graph is acyclic and layered, so one pass each way is exact). With
    :func:`lagrangian`'s rewards, every walk through ``j`` has value at most ``arc[j]``.
    """
    reward = np.asarray(reward, dtype=np.float64)
    layers = arc_layers(graph) if layers is None else layers
    F = np.full(graph.n_nodes, -np.inf)
    F[0] = 0.0
    B = np.full(graph.n_nodes, -np.inf)
    B[1] = 0.0
    tail, head = graph.tail, graph.head
    for j in layers:
        if len(j):
            np.maximum.at(F, head[j], F[tail[j]] + reward[j])
    for j in reversed(layers):
        if len(j):
            np.maximum.at(B, tail[j], B[head[j]] + reward[j])
    arc = const + F[tail] + reward + B[head]
    return Through(arc=arc, node=const + F + B, value=float(const + F[1]), forward=F, backward=B)


def fixing_keep(graph: TimeGraph, relaxations, L: float, tol: float = TOL, layers=None):
    """Lagrangian fixing: the arcs that some walk better than ``L + tol`` may use.

    Rule: arc ``j`` is dropped when, for some ``(reward, const)`` of ``relaxations`` (each from
    :func:`lagrangian`), ``const + max over walks through j of sum reward <= L + tol``.

    Validity: every walk ``P`` through ``j`` has ``f(P) <= const + sum_{P} reward <= arc[j]``
    (:func:`lagrangian`, :func:`through_bounds`), so no walk through a dropped arc beats
    ``L + tol``: every walk that does survives, and the optimum, if above ``L + tol``, is the
    optimum of the reduced graph. Each relaxation is valid on its own, so dropping what any one
    of them excludes is valid too.

    Returns
    -------
    keep : ndarray of bool, shape ``(n_arcs,)``
    bound : float
        ``min`` over the relaxations of the Lagrangian bound on ``graph`` (``-inf``: no walk).
    """
    layers = arc_layers(graph) if layers is None else layers
    keep = np.ones(graph.n_arcs, dtype=bool)
    bound = math.inf
    for reward, const in relaxations:
        th = through_bounds(graph, reward, const, layers)
        bound = min(bound, th.value)
        keep &= th.arc > L + tol
    return keep, bound


def restrict(graph: TimeGraph, keep) -> tuple[TimeGraph, np.ndarray]:
    """The subgraph of the kept arcs that lie on some start-end path (graph cleaning).

    Rule: an arc stays iff it is kept, its tail is reachable from the start node and the end node
    from its head, by kept arcs. Validity: a walk is a start-end path, so it uses no arc that fails
    this; one forward and one backward pass over the layers compute both reachabilities exactly
    (the graph is acyclic and layered). Nodes are renumbered (start 0 and end 1 stay).

    Returns
    -------
    graph : TimeGraph
        The subgraph (same fields; node 0 the start, node 1 the end).
    arcs : ndarray of int
        For each arc of the subgraph, its index in ``graph``.
    """
    keep = np.asarray(keep, dtype=bool).copy()
    layers = arc_layers(graph)
    fwd = np.zeros(graph.n_nodes, dtype=bool)
    fwd[0] = True
    for j in layers:
        j = j[keep[j]]
        fwd[graph.head[j[fwd[graph.tail[j]]]]] = True
    bwd = np.zeros(graph.n_nodes, dtype=bool)
    bwd[1] = True
    for j in reversed(layers):
        j = j[keep[j]]
        bwd[graph.tail[j[bwd[graph.head[j]]]]] = True
    keep &= fwd[graph.tail] & bwd[graph.head]
    used = np.zeros(graph.n_nodes, dtype=bool)
    used[[0, 1]] = True
    used[graph.tail[keep]] = True
    used[graph.head[keep]] = True
    new_id = np.full(graph.n_nodes, -1, dtype=np.int64)
    new_id[used] = np.arange(int(used.sum()))
    a = np.flatnonzero(keep)
    sub = TimeGraph(instance=graph.instance, T=graph.T, node_t=graph.node_t[used],
                    node_cell=graph.node_cell[used], node_heading=graph.node_heading[used],
                    tail=new_id[graph.tail[a]], head=new_id[graph.head[a]], t=graph.t[a],
                    frm=graph.frm[a], to=graph.to[a], prev=graph.prev[a], dirn=graph.dirn[a],
                    length=graph.length[a], is_end=graph.is_end[a])
    return sub, a


# --- the layered branch and bound -------------------------------------------------------------------

def coverage_bits(instance, graph: TimeGraph):
    """The coverage state of a walk as a bitset, and what each arc of ``graph`` sets in it.

    4 moves: one bit per cell (``c``), set when the cell is covered in full. 8 moves: four bits
    per cell, one per quarter triangle (``4 c + k``, :data:`cbpp_opt.geometry.Q_TOP` ...): a cell
    covered in full has all four set, a half cell of a diagonal step (:func:`cbpp_opt.geometry.
    half_cells`) gets its two quarters. Then ``H_c = (bits of c set) / k`` exactly
    ([contract, section 2][contract-2]: ``H = 1`` in full, else swept quarters / 4; all four
    quarters swept is ``H = 1`` as well), so a walk's coverage is the weighted count of its bits,
    each bit of cell ``c`` weighing ``W_c / k``.

    Returns
    -------
    k : int
        Bits per cell (1 or 4).
    arc_bits : ndarray of int, shape ``(n_arcs, P)``
        The bits a move arc sets (the block of its head cell, its half cells' quarters), padded
        with -1; end arcs set none.
    start_bits : ndarray of int
        The bits the start position sets (its block).
    """
    w, h, m = instance.width, instance.height, instance.m
    k = 4 if instance.moves == 8 else 1
    to = graph.to
    move = to >= 0
    tx, ty = np.where(move, to % w, 0), np.where(move, to // w, 0)
    r = listed_radius(m, w, h)  # a field of view beyond the area lists only the area
    cx, cy = block_cells(tx, ty, r)
    ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h) & move[:, None]
    cell = np.where(ok, cy * w + cx, -1)
    if k == 1:
        arc_bits = cell
    else:
        q = np.arange(4)
        arc_bits = np.where(ok[:, :, None], 4 * cell[:, :, None] + q, -1).reshape(len(to), -1)
        fx, fy = graph.frm % w, graph.frm // w
        dx, dy = tx - fx, ty - fy
        diag = move & (dx != 0) & (dy != 0)
        half = np.full((len(to), 4), -1, dtype=np.int64)
        j = np.flatnonzero(diag)
        col = 0
        for hx, hy, ka, kb in half_cells(fx[j], fy[j], dx[j], dy[j], m):
            inside = (hx >= 0) & (hx < w) & (hy >= 0) & (hy < h)
            c = hy * w + hx
            for kk in (ka, kb):
                half[j, col] = np.where(inside, 4 * c + kk, -1)
                col += 1
        arc_bits = np.concatenate([arc_bits, half], axis=1)
    sx, sy = instance.start
    bx, by = block_cells(np.array(sx), np.array(sy), r)
    inside = (bx >= 0) & (bx < w) & (by >= 0) & (by < h)
    sc = (by * w + bx)[inside]
    start_bits = sc if k == 1 else (4 * sc[:, None] + np.arange(4)).ravel()
    return k, arc_bits.astype(np.int64), start_bits.astype(np.int64)


def _to_words(bit_lists, n_words: int) -> np.ndarray:
    """Rows of bit indices (-1: none) as rows of ``n_words`` uint64 words."""
    bit_lists = np.asarray(bit_lists, dtype=np.int64)
    out = np.zeros((len(bit_lists), n_words), dtype=np.uint64)
    r, c = np.nonzero(bit_lists >= 0)
    b = bit_lists[r, c]
    np.bitwise_or.at(out, (r, b >> 6), np.left_shift(np.uint64(1), (b & 63).astype(np.uint64)))
    return out


class _ByteSum:
    """Weighted counts of bitsets by byte tables: ``table[i][byte]`` for the ``i``-th byte.

    ``per_bit(v)``: the sum of ``v[b]`` over the set bits ``b``. ``per_cell(v, k)``: the sum of
    ``v[c]`` over the cells ``c`` with at least one of their ``k`` bits (``k c .. k c + k - 1``) set
    (``k`` in 1, 2, 4, 8, so that a byte holds whole cells)."""

    def __init__(self, tab):
        self.tab = tab
        self.nb = tab.shape[0]
        self.ar = np.arange(self.nb)[None, :]

    @classmethod
    def per_bit(cls, v, n_words: int) -> _ByteSum:
        nb = 8 * n_words
        pad = np.zeros(nb * 8)
        pad[: len(v)] = v
        bitsof = ((np.arange(256)[:, None] >> np.arange(8)[None, :]) & 1).astype(np.float64)
        return cls(pad.reshape(nb, 8) @ bitsof.T)

    @classmethod
    def per_cell(cls, v, k: int, n_words: int) -> _ByteSum:
        if k == 1:
            return cls.per_bit(v, n_words)
        nb, per = 8 * n_words, 8 // k
        pad = np.zeros(nb * per)
        pad[: len(v)] = v
        byte = np.arange(256)
        any_of = np.stack([((byte >> (k * i)) & ((1 << k) - 1)) != 0 for i in range(per)], axis=1)
        return cls(pad.reshape(nb, per) @ any_of.T.astype(np.float64))

    def __call__(self, words):
        by = np.ascontiguousarray(words).view(np.uint8).reshape(len(words), self.nb)
        return self.tab[self.ar, by].sum(axis=1)


@dataclass(frozen=True, eq=False)
class SearchResult:
    """What :func:`branch_and_bound` found.

    ``value``/``path``: the best walk better than ``L + tol`` (its exact coverage, its points), or
    None. ``complete``: the search ended (every walk better than ``L + tol`` was examined), so
    ``value`` is the optimum, or no walk beats ``L + tol``. ``bound``: a proven upper bound on the
    walks of the graph (``value`` or ``L`` when complete; else the best of ``value``, ``L`` and the
    row bounds of the last layer; ``inf`` after a beam cut rows). ``layers``: rows per layer;
    ``reason``: why it stopped early.
    """

    value: float | None
    path: list | None
    complete: bool
    bound: float
    layers: list
    seconds: float
    reason: str = ""


def _row_bound_terms(model: WalkModel, mult: Multipliers, layers, k, bcells, n_words):
    """The pieces of the row bound of :func:`branch_and_bound` for one multiplier set: the
    weighted count of the free cells (``kappa``) and ``Bs(v) - sub(v)`` per node."""
    tg = model.graph
    inst = tg.instance
    n = inst.width * inst.height
    reward, _ = lagrangian(model, mult)
    W = np.asarray(inst.weights, dtype=np.float64).ravel()
    has_exit = model.rows["exit"].stop > model.rows["exit"].start
    nu = np.where(np.isin(np.arange(n), model.cells), mult.entry, 0.0)
    rho = np.where(np.isin(np.arange(n), model.cells), mult.exit, 0.0) if has_exit else np.zeros(n)
    yy, xx = np.mgrid[0: inst.height, 0: inst.width]
    g0 = in_block(xx, yy, *inst.goal, inst.m).astype(np.float64).ravel()  # G in B(c)
    alpha, beta = np.zeros(4 * n), np.zeros(4 * n)
    alpha[model.quarters] = mult.quarter[model.quarters]
    beta[model.quarters] = mult.pair[model.quarters]
    qw = np.zeros(4 * n)
    qw[model.quarters] = np.repeat(W, 4)[model.quarters] / 4.0
    beta_c = beta.reshape(n, 4).sum(axis=1)
    kappa = (np.maximum(0.0, W - nu - rho - beta_c) + rho * g0
             + (np.maximum(0.0, qw - alpha - beta) + beta).reshape(n, 4).sum(axis=1))
    kappa[W <= 0] = 0.0
    B = np.full(tg.n_nodes, -np.inf)
    B[1] = 0.0
    for j in reversed(layers):
        if len(j):
            np.maximum.at(B, tg.tail[j], B[tg.head[j]] + reward[j])
    if has_exit:
        rf = rho * (1.0 - g0)
        cellsum = np.where(bcells >= 0, rf[np.clip(bcells, 0, None)], 0.0).sum(axis=1)
        inner = tg.node_cell >= 0
        inner[:2] = False
        B[inner] -= cellsum[tg.node_cell[inner]]
    return _ByteSum.per_cell(kappa, k, n_words), B, max(mult.length, 0.0)


def branch_and_bound(model: WalkModel, multipliers, L: float, *, tol: float = TOL,
                     max_rows: int = 2_000_000, leaders: int = 16, beam: int | None = None,
                     deadline=None, max_bytes: int = 2 << 30) -> SearchResult:
    """The best walk of ``model.graph`` better than ``L + tol``, by a layered branch and bound
    (``model``: the walk model of the graph with the instance's own weights, 4 or 8 moves).

    A *row* of layer ``t`` is a partial walk from S to a node ``v`` of layer ``t``: ``v``, its
    length ``len``, its coverage state ``S`` (:func:`coverage_bits`: the cells covered in full, on
    8 moves also the quarters of half cells) *restricted to* ``Rc(v)``, the bits some continuation
    from ``v`` can still set, and its exact coverage ``cov`` (of the whole state). Layer by layer
    every row takes every arc out of its node; an end arc completes a walk, whose coverage is
    exact. Rules, each with why it keeps every walk better than the best one known (``L`` at first):

    - *Length* (8 moves). A row is dropped when ``len`` plus the least length from ``v`` to the end
      exceeds ``eps_l`` (no continuation is feasible). On 4 moves every path of the time graph has
      at most ``T`` unit steps, so this never fires.
    - *Bound*. For each multiplier set (entry ``nu``, exit ``rho``, quarter ``alpha``, pair
      ``beta``, length ``lam0``), a row's best completion is worth at most

          ``cov + sum_{c free} kappa_c + lam0 (eps_l - len) + Bs(v) - sub(v)``,

      ``kappa_c = max(0, W_c - nu_c - rho_c - sum_{i in c} beta_i) + rho_c g0_c + sum_{i in c}
      (max(0, W_c/4 - alpha_i - beta_i) + beta_i)``, the free cells those not covered in full
      with a bit in ``Rc(v)``, ``Bs(v)`` the best sum of the Lagrangian arc rewards
      (:func:`lagrangian`) of a path ``v -> E``, ``sub(v) = sum rho_c (1 - g0_c)`` over the block
      of ``v``'s position. Valid: a cell ``c`` not covered in full has no earlier position in
      ``B(c)``, so the continuation covers it in full (``z_c = 1``) only through an entry move
      (``z_c <= E_c``) and, unless ``G in B(c)``, leaves it afterwards (``z_c <= g0_c + X_c``); it
      sweeps a new quarter ``i`` (``r_i = 1``) only by a diagonal move (``r_i <= Q_i``), and
      ``z_c + r_i <= 1``; its gain is at most ``W_c z_c + sum (W_c/4) r_i``, and the Lagrangian of
      these rows is at most ``kappa_c`` plus the terms ``nu_c E_c + rho_c X_c + alpha_i Q_i`` of
      the arc rewards. A cell already full gains nothing and its reward terms are ``>= 0``, and
      ``>= rho_c`` for a cell of the block of ``v`` with ``G`` outside ``B(c)`` (the continuation
      must leave that block); a cell with no bit in ``Rc(v)`` gains nothing either; and ``lam0
      (eps_l - len - len_suffix) >= 0``. The least of the sets' bounds counts; a row whose bound
      is at most the best value ``+ tol`` is dropped.
    - *Same state*. Of the rows at the same node with the same length and the same state, one with
      the highest ``cov`` stays: their continuations, and what those can add, are the same.
    - *Dominance*. A row ``b`` removes a row ``r`` at the same node when ``len_b <= len_r`` and
      ``cov_b - cov_r >= w(S_b \\ S_r)`` (``w`` the bits' weights): any continuation adds to ``r``
      at most what it adds to ``b`` plus ``w(S_b \\ S_r)``. Each group's rows are compared with
      the ``leaders`` best ones before them (a removed row is dominated by a row that stays, by
      transitivity).

    The search stops without a proof (``complete`` False) before a layer would hold more than
    ``4 max_rows`` candidate rows (or candidates whose bitsets would take more than about
    ``max_bytes``), after one that holds more than ``max_rows``, or at the ``deadline`` (before a
    layer whose estimated time would pass it); it does not start when listing the arcs' coverage
    bits would not fit in the time left or in ``max_bytes`` (:data:`SECONDS_PER_BIT`).

    With ``beam``, it is a heuristic (a beam search): each layer keeps only the ``beam`` rows of
    the highest bound, and the result is never ``complete`` once a row was cut (its ``bound`` is
    then ``inf``); the walk it finds is still exact in value.
    """
    deadline = Deadline.of(deadline)
    tg = model.graph
    inst = tg.instance
    t0 = time.perf_counter()
    n = inst.width * inst.height
    k = 4 if inst.moves == 8 else 1
    r = listed_radius(inst.m, inst.width, inst.height)
    listed = tg.n_arcs * ((2 * r + 1) ** 2 * k + (4 if k == 4 else 0))  # coverage_bits' entries
    packed = tg.n_arcs * ((k * n + 63) // 64)  # their words
    if listed * 8 > max_bytes or (listed + packed) * SECONDS_PER_BIT > deadline.remaining():
        return SearchResult(None, None, False, math.inf, [], time.perf_counter() - t0,
                            f"the coverage bits of {tg.n_arcs:,} arcs ({listed:,}) would not be "
                            f"listed in the time or memory left")
    k, arc_bits, start_bits = coverage_bits(inst, tg)
    nw = (k * n + 63) // 64
    W = np.asarray(inst.weights, dtype=np.float64).ravel()
    bitw = np.repeat(W / k, k)
    pat = _to_words(arc_bits, nw)
    _, bcells = block_bits(inst, (n + 63) // 64)
    layers = arc_layers(tg)
    if not multipliers:
        multipliers = [Multipliers.walk_bound(model)]
    terms = [_row_bound_terms(model, m, layers, k, bcells, nw) for m in multipliers]
    eps = inst.eps_length + 1e-9
    # memory: a layer's candidates take about 6 bitsets each (``n_words`` uint64 words)
    max_cand = min(4 * max_rows, max(1, int(max_bytes) // (6 * 8 * nw)))
    # least length from each node to the end node, and Rc[v]: the bits a continuation can set
    glen = np.full(tg.n_nodes, np.inf)
    glen[1] = 0.0
    Rc = np.zeros((tg.n_nodes, nw), dtype=np.uint64)
    for j in reversed(layers):
        if len(j):
            np.minimum.at(glen, tg.tail[j], glen[tg.head[j]] + tg.length[j])
            np.bitwise_or.at(Rc, tg.tail[j], Rc[tg.head[j]] | pat[j])
    wsum = _ByteSum.per_bit(bitw, nw)
    diag = (tg.dirn % 2 == 1).astype(np.int64)
    order = np.argsort(tg.tail, kind="stable")
    starts = np.searchsorted(tg.tail[order], np.arange(tg.n_nodes + 1))
    node = np.array([0])
    cov = np.array([float(bitw[start_bits].sum())])
    lenv = np.zeros(1)
    ndg = np.zeros(1, dtype=np.int64)
    words = (_to_words(start_bits[None, :], nw)[0] & Rc[0])[None, :].copy()
    parents = []
    best_val, best_ref = float(L), None
    sizes = []
    per_row = 0.0
    layer_bound = math.inf  # the best row bound of the current layer (the root: unknown)
    trimmed = False  # a beam cut some row: no proof, no bound

    def _path():
        if best_ref is None:
            return None
        t, r, a = best_ref
        arcs = [a]
        for tt in range(t - 1, -1, -1):
            rep_, arc_ = parents[tt]
            arcs.append(int(arc_[r]))
            r = int(rep_[r])
        arcs.reverse()
        return trail_path(inst, tg.frm, tg.to, arcs)

    def stop(reason):
        return SearchResult(None if best_ref is None else best_val, _path(), False,
                            math.inf if trimmed else max(best_val, layer_bound), sizes,
                            time.perf_counter() - t0, reason)

    for t in range(tg.T + 1):
        if len(node) == 0:
            break
        deg = starts[node + 1] - starts[node]
        rep = np.repeat(np.arange(len(node)), deg)
        if len(rep) == 0:
            break
        now = time.perf_counter()
        if len(rep) > max_cand:
            return stop(f"layer {t + 1} would hold {len(rep):,} candidate rows")
        if deadline.expired() or len(rep) * per_row > deadline.remaining():
            return stop("time limit")
        pos = np.arange(len(rep)) - np.repeat(np.cumsum(deg) - deg, deg)
        arc = order[starts[node][rep] + pos]
        hd = tg.head[arc]
        is_end = hd == 1
        if is_end.any():  # complete walks: their coverage is exact
            vals = cov[rep[is_end]]
            kk = int(np.argmax(vals))
            if vals[kk] > best_val + tol:
                best_val = float(vals[kk])
                best_ref = (t, int(rep[is_end][kk]), int(arc[is_end][kk]))
        nlen = lenv[rep] + tg.length[arc]
        mv = ~is_end & (nlen + glen[hd] <= eps)
        rep, arc, hd, nlen = rep[mv], arc[mv], hd[mv], nlen[mv]
        nd = ndg[rep] + diag[arc]
        ab = arc_bits[arc]
        valid = ab >= 0
        abs_ = np.where(valid, ab, 0)
        old = words[rep]
        wsel = np.take_along_axis(old, abs_ >> 6, axis=1)
        have = ((wsel >> (abs_ & 63).astype(np.uint64)) & np.uint64(1)).astype(bool)
        # the arc's bits lie in Rc(tail), where the state is exact: 'have' is exact
        ncov = cov[rep] + (bitw[abs_] * (valid & ~have)).sum(axis=1)
        R = Rc[hd]
        nwords = (old | pat[arc]) & R
        free = R & ~nwords
        bound = np.full(len(rep), np.inf)
        for ksum, node_term, lam0 in terms:
            bound = np.minimum(bound, ncov + ksum(free) + node_term[hd] + lam0 * (eps - nlen))
        ok = bound > best_val + tol
        n_cand = len(ok)
        keep = np.flatnonzero(ok)
        rep, arc, hd, ncov, nwords, bound, nlen, nd = (x[keep] for x in (
            rep, arc, hd, ncov, nwords, bound, nlen, nd))
        if len(rep) > 1:  # same node, same length, same state: one with the best coverage
            o = np.argsort(-ncov, kind="stable")
            key = np.concatenate([hd[o, None].astype(np.uint64), nd[o, None].astype(np.uint64),
                                  nwords[o]], axis=1)
            _, first = np.unique(key, axis=0, return_index=True)
            keep = o[np.sort(first)]
            rep, arc, hd, ncov, nwords, bound, nlen, nd = (x[keep] for x in (
                rep, arc, hd, ncov, nwords, bound, nlen, nd))
        if leaders and len(rep) > 1:  # weighted dominance against the group's best rows
            o = np.lexsort((np.arange(len(rep)), -ncov, hd))
            hs_, cs_, ls_ = hd[o], ncov[o], nlen[o]
            gstart = np.r_[0, np.flatnonzero(np.diff(hs_)) + 1]
            glen_ = np.diff(np.r_[gstart, len(o)])
            rank = np.arange(len(o)) - np.repeat(gstart, glen_)
            dead = np.zeros(len(o), dtype=bool)
            for kk in range(1, leaders + 1):
                cand = np.flatnonzero(rank >= kk)
                if len(cand) == 0:
                    break
                b = cand - (rank[cand] - (kk - 1))  # the group's row of rank kk - 1
                d = wsum(nwords[o[b]] & ~nwords[o[cand]])
                dom = (cs_[b] - cs_[cand] >= d - 1e-12) & (ls_[b] <= ls_[cand] + 1e-12)
                dead[cand[dom]] = True
            keep = np.sort(o[~dead])
            rep, arc, hd, ncov, nwords, bound, nlen, nd = (x[keep] for x in (
                rep, arc, hd, ncov, nwords, bound, nlen, nd))
        if beam is not None and len(rep) > beam:
            keep = np.sort(np.lexsort((-ncov, -bound))[:beam])
            rep, arc, hd, ncov, nwords, bound, nlen, nd = (x[keep] for x in (
                rep, arc, hd, ncov, nwords, bound, nlen, nd))
            trimmed = True
        parents.append((rep, arc))
        if n_cand >= 5000:  # small layers are all overhead: they say nothing of the rate
            per_row = max(per_row, (time.perf_counter() - now) / n_cand)
        node, cov, words, lenv, ndg = hd, ncov, nwords, nlen, nd
        layer_bound = float(bound.max()) if len(bound) else -math.inf
        sizes.append(len(node))
        if len(node) > max_rows:
            return stop(f"layer {t + 1} holds {len(node):,} rows")
        if deadline.expired():
            return stop("time limit")
    if trimmed:
        return SearchResult(None if best_ref is None else best_val, _path(), False, math.inf,
                            sizes, time.perf_counter() - t0, "beam search")
    return SearchResult(None if best_ref is None else best_val, _path(), True,
                        best_val, sizes, time.perf_counter() - t0)


def block_bits(instance, n_words: int):
    """``bits[p]`` (``n_words`` uint64 words) and ``cells[p]``: the block ``B(p)`` of each position
    ``p`` (the cells its field of view covers in full, :func:`cbpp_opt.geometry.block_cells`), as a
    bitset of cells and as a list padded with -1."""
    w, h, m = instance.width, instance.height, instance.m
    p = np.arange(w * h)
    cx, cy = block_cells(p % w, p // w, listed_radius(m, w, h))
    inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    cells = np.where(inside, cy * w + cx, -1)
    return _to_words(cells, n_words), cells
