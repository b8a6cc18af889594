"""``anyangle``: the any-angle planner: lattice search, NBE, continuous refinement and exact polish
in one time limit.

The problem is [contract, section 3][contract-3]'s any-angle problem (paper eq. 11 with real
vertices): maximise ``f_c`` over paths S -> G inside the area with ``f_l <= eps_l`` and
``f_s <= eps_s``. Every lattice walk is such a path, so the planner may start from the best lattice
walk.

0. *The refine line*, first, on the whole limit: ``refine``'s own run, as ``refine`` (base
   ``nbe``) does it: ``nbe`` with the solve's seed for ``refine_line`` of the limit (refine's
   ``base_share``), then its path refined (3. below) for all the time left, with no
   ``refine_share`` cap, and polished (4.). Like ``refine``, the line refines nbe's path even when
   it is infeasible (the NLP's constraints can make it feasible; with zones, where even S-G may be
   infeasible, it can be the only feasible path found). With the same seed and limit the line's path is
   refine's (nbe stops at its ``g_max`` generations, and the IPOPT stages stop at their iteration
   caps unless the time cuts them), and the planner keeps its best path, so it is not below
   ``refine`` but for the timing of the IPOPT stages. It is round 1's nbe stage and one of its
   ``candidates``. It matters on larger grids: on the 30x30 instances of
   ``benchmarks/anyangle_primal.py`` (``--grids``) nbe reaches ``g_max`` in 1.4-1.6 s (seed 0:
   the same path at 2 s, 10 s, no limit), but its three IPOPT stages take 10-13 s (each ends at
   ``max_iter``), where a refinement in the rounds may take ``refine_share`` of them (2.5 s at a
   20 s limit), after lns, and the second candidate got none: the planner was below refine there
   (301.36 against 305.54, bf-30x30-nl0.5 seed 0). On 11x11 the line (0.7 s of nbe, about 2 s of
   IPOPT, which converges) does the work round 1's nbe and its refinement did, first. The line
   goes first because its IPOPT stages decide: run after lns (3 s), they were cut short on a
   loaded machine, and the planner fell 3-15 below refine on 4 of 5 runs on 30x30
   (docs/figures.md, "The refine line").

Then, in rounds, each with new seeds (``seed``, ``seed + 1``, ...):

1. *Lattice search*: ``lns`` on the instance's 8-move copy ``instance.with_(moves=8)`` (same
   weights, S, G, ``eps_l``, ``eps_s``; skipped if that copy is not valid), for ``lns_share`` of the
   time limit. Its walk is scored by the evaluator on the instance as given: a 4-move instance
   accepts any-angle paths, so an 8-move walk is one of its paths.
2. *NBE*: ``nbe`` on the instance, for ``nbe_share`` of the time limit (the paper's any-angle GA).
3. *Refinement*: the ``candidates`` best distinct feasible paths not refined yet are refined, best
   first, with ``refine``'s machinery (:func:`refine_path`: ``refine``'s simplify and midpoints,
   then :func:`cbpp_opt.methods.refine.refine_starts`, the same start loop as ``refine`` itself:
   IPOPT stages on the smooth surrogate with continuation, the exact evaluator and pull-back after
   each stage). The candidates include the segment S-G, which is always
   feasible: no junction, and length ``|S G| <= d_min <= eps_l``. Each refinement uses the path
   and ``starts - 1`` jittered copies, for at most ``refine_share`` of the limit.
4. *Polish*: the refined path, or the candidate if refinement did not beat it, goes through an
   exact local search on its vertices, scored by the evaluator itself (:func:`polish`), for at
   most ``polish_share`` of the limit. The surrogate misses what exact coverage rewards, and the
   polish finds it: on the paper's 11x11 Back and Forth scenario the 8-move ``lns`` walk (74.4) is
   a local optimum of the surrogate, and the polish takes it to 75.3.

The rounds run on ``1 - dense_share`` of the limit, counted from the start (the refine line's time
comes out of theirs first, and out of the dense search's only when the line runs past their end,
as on 30x30), and their shares above are shares of that. A new round starts while at least
``round_min`` of it is left and the last round (from the second on) improved the best path
(``rounds`` caps their number; 0: no cap).

5. *Dense search* (:func:`dense`), for the time left: a simulated annealing over polylines of up
   to ``dense_vertices`` points from the best path of each of the ``dense_starts`` best stage
   lines (lns, nbe), each for ``dense_probe`` of that time; the best result goes on alone for the
   rest, from the middle of the schedule. The lines matter: on the paper's 11x11 Back and Forth
   scenario the dense search reaches 75.4 in 10 s from lns's polished walk (74.9) and 75.9 from
   refine's path of nbe (73.9). The square field of view sweeps about 1.4 times as
   much on a diagonal leg as on an axis-aligned one, and more on slight zig-zags; paths of many
   short legs express that, the few-vertex paths of the stages above do not. Its moves (a vertex
   moved, or slid along the ellipse that keeps its two legs' summed length; a leg shifted; a
   vertex inserted or deleted; a leg turned into a zig-zag) are scored in batches by the
   evaluator, whose feasibility alone decides what is kept (docs/figures.md, "Dense any-angle
   search").

Without a time limit the dense search runs only with ``dense_iterations`` set. The time it leaves,
if any (``dense_share = 0``, or an iteration cap), goes to an iterated local search on the best
path: its interior vertices are kicked by Gaussian noise (``kick`` cells), the result is pulled
back towards the best path until it is feasible, then polished, and it is kept if it covers more;
it ends after ``kick_patience`` kicks in a row that fail, or at the time limit. Everything stops early once the best path is worth the mass bound (or,
with ``eps_s = 0``, the straight bound: the segment S-G is then the only path) of
:mod:`cbpp_opt.engines.anyangle_relaxations` (then it is optimal, and the message says so).

The result is the best feasible path met, scored by the evaluator on the instance as given; it is
never worse than the best of 1.-2. Status ``time_limit`` when the time limit ended the search (it
cut a stage short, or the iterated local search was still improving), ``feasible`` when a stopping
rule of its own did (rounds, patience, the mass bound). Stages 1 and 2 are skipped when their share
of the limit is below :data:`STAGE_SECONDS_PER_CELL` times the cells (their uninterruptible set-up
would overrun it), so that the planner keeps its limit on grids up to the size cap. ``not_found`` is
possible only if no stage found a feasible path; without zones and without ``min_leg`` (or with
``min_leg`` at most ``|SG|``) the segment S-G always is one. With ``min_leg`` every stage's paths
are scored by the evaluator, whose feasibility holds the shortest leg too, and lns is skipped where
it refuses the instance (``min_leg > 1``).
The message names the source of the path (e.g. ``dense polished refined lns (8-move copy)``) and
the figures of every stage; ``history`` holds one record per stage and per IPOPT stage.

No-fly zones ([contract, section 8][contract-8]): every stage is given them, the 8-move copy too
(``with_`` keeps ``no_fly``): lns and nbe search around them, the refinement keeps its paths in
corridors of free cells (:mod:`cbpp_opt.methods.refine`), and the polish, the kicks' pull-back,
the dense search and the choice of the best path score with the evaluator, whose feasibility
includes the zones; only feasible paths are kept, so the result never touches a zone. The segment S-G is then no longer
always feasible: where the zones leave no path the stages find, the status is ``not_found``, without
a path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..evaluate import as_path, drop_repeats, evaluate
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, NO_FEASIBLE, NOT_FOUND, TIME_LIMIT
# the stages, imported with the planner: checking their parameters when the planner's are made
# (Params.relations) then costs no solve time
from . import lns, nbe, refine  # noqa: F401


@dataclass(frozen=True)
class Params(CheckedParams):
    """Planner parameters (none are the paper's)."""

    #: share of the time limit for lns on the 8-move copy
    lns_share: float = param(0.3, Interval(0, 1, closed="left"))
    nbe_share: float = param(0.2, Interval(0, 1, closed="left"))  #: share of the time limit for nbe
    #: lns parameters, "KEY=VALUE,KEY=VALUE": on the 8-move copy, windows of up to 12 steps (lns's
    #: own default is 9); measured on benchmarks/anyangle.py, seeds 0-2: better on 5 of its 6
    #: instances, mean ratio to refine 1.026 against 1.023
    lns_params: str = "window_max_8=12"
    nbe_params: str = ""  #: nbe parameters, likewise
    refine_params: str = ""  #: refine parameters for the refinement stage (its base ones unused)
    candidates: int = param(2, Interval(1))  #: distinct paths refined per round, best first
    #: refinement starts per candidate: the path, then jittered copies
    starts: int = param(1, Interval(1))
    #: most of the time limit one candidate's refinement may take
    refine_share: float = param(0.25, Interval(0, 1, closed="right"))
    #: most of the time limit one exact polish may take (0: none)
    polish_share: float = param(0.15, Interval(0, 1))
    #: std dev (cells) of the kicks of the final iterated local search (0: none)
    kick: float = param(0.3, Interval(0))
    #: the iterated local search ends after this many kicks in a row that fail
    kick_patience: int = param(20, Interval(1))
    #: rounds of (lns, nbe, refinement) with new seeds; 0: while time is left
    rounds: int = param(0, Interval(0))
    #: a new round starts only with at least this share of the limit left
    round_min: float = param(0.3, Interval(0, 1, closed="left"))
    #: share of the limit kept for the dense search after the rounds (0: none; the rounds then
    #: have the whole limit, and their shares above are shares of what they are given). 0.7 since
    #: the sweep scores dense batches 3 times faster (2026-12-25): on the paper scenarios, 20 s,
    #: seeds 0-5 in pairs, better than 0.5 in 18 of 23 runs, medians +0.07 to +0.11 on three
    #: scenarios and -0.004 on paper-sq-11x11 (docs/figures.md, "Dense any-angle search")
    dense_share: float = param(0.7, Interval(0, 1, closed="left"))
    #: most points of a dense path, S and G included
    dense_vertices: int = param(60, Interval(2))
    dense_batch: int = param(16, Interval(1))  #: neighbours the dense search scores per iteration
    #: make the batch's other passing moves that commute with the one taken (:func:`dense`)
    dense_merge: bool = True
    #: first temperature of the dense search (coverage units, of the weights as solved: scaled to
    #: order 1, :meth:`~cbpp_opt.instance.Instance.unit_scaled`); it falls to 1/50 of it
    dense_temperature: float = param(0.05, Interval(0, closed="neither"))
    #: first move size of the dense search (cells); it falls to 1/15 of it
    dense_step: float = param(0.3, Interval(0, closed="neither"))
    #: dense searches, each from the best path of another stage's line (lns, nbe), best first;
    #: they share the time left equally
    dense_starts: int = param(2, Interval(1))
    #: with several dense starts, the share of the dense search's time each is annealed for before
    #: the best goes on alone
    dense_probe: float = param(0.25, Interval(0, 1, closed="right"))
    #: most iterations of the dense search (0: no cap); without a time limit, the search runs only
    #: with a cap
    dense_iterations: int = param(0, Interval(0))
    #: the refine line first: nbe for this share of the limit (refine's base_share), its path then
    #: refined for all the time left, as refine does, so that the planner is not below refine (0:
    #: none; nbe then runs in the rounds alone). On 30x30 (N_l 0.5) refine's IPOPT stages take
    #: 10-13 s, the rounds' refinement of nbe's path had 0-2.5 s at a 20 s limit
    refine_line: float = param(0.5, Interval(0, 1, closed="left"))

    def relations(self):
        if self.dense_starts * self.dense_probe > 1:
            yield "dense_probe", "dense_starts * dense_probe must be at most 1"
        if self.lns_share + self.nbe_share >= 1:
            yield "nbe_share", "lns_share + nbe_share must be below 1 (refinement needs time)"
        for stage in ("lns", "nbe", "refine"):  # checked here, so that a bad one is bad input
            self.stage_params(stage)

    def stage_params(self, stage: str):
        """The ``Params`` of ``stage`` (lns, nbe or refine) from ``<stage>_params``; refine's base
        ones are not used (the planner gives it its paths)."""
        from ..registry import nested_params

        ignore = ("base", "base_params", "base_share") if stage == "refine" else ()
        return nested_params(f"{stage}_params", stage, getattr(self, f"{stage}_params"), ignore)


def refine_path(instance: Instance, path, params: refine.Params, rng: np.random.Generator,
                deadline: Deadline, starts: int | None = None, seconds: float | None = None):
    """Refine one feasible any-angle path with ``refine``'s machinery: the simplified path with
    midpoints (:func:`cbpp_opt.methods.refine.simplify`, :func:`~cbpp_opt.methods.refine.add_waypoints`)
    through :func:`cbpp_opt.methods.refine.refine_starts` (the path and ``starts - 1`` jittered
    copies, each through the continuation stages; every stage's point scored by the evaluator and
    pulled back towards the last feasible point if it breaks a constraint), within ``seconds``.

    Returns ``(best path or None, best coverage, history, limited)``: the best feasible refined
    point (None if none beat ``-inf``), its coverage, one record per IPOPT stage, and whether the
    time (``seconds`` or the deadline) cut a stage short.
    """
    x_start = refine.add_waypoints(refine.simplify(as_path(path)), params.extra_waypoints,
                                   params.split_length)
    best, best_cov, history, limited, _ = refine.refine_starts(instance, x_start, params, rng, deadline,
                                                               starts, seconds)
    return best, best_cov, history, limited


#: lns and nbe are not started with less than this many seconds per cell of the grid: their set-up
#: (lns's start walk, a Dijkstra and beam search; nbe's initial population) is uninterruptible and
#: takes about 0.4 (lns) and 0.5 (nbe) microseconds a cell, measured at the size cap
STAGE_SECONDS_PER_CELL = 5e-7
#: grids of more cells than this skip the mass-bound ceiling (0.6 s at the size cap, and a path
#: worth it is found only on small grids)
CEILING_CELLS = 250_000
_DIRS = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]], float)
_DIRS = _DIRS / np.hypot(*_DIRS.T)[:, None]
POLISH_STEPS = (1.0, 0.5, 0.25, 0.1, 0.05)  #: vertex moves of the polish (cells)
POLISH_INSERT = (0.25, 0.5, 1.0)  #: offsets of inserted vertices from a segment's midpoint (cells)
CHUNK_SECONDS = 0.1  #: the polish scores its candidates in chunks of about this time



class ChunkScorer:
    """Scores candidate paths with the evaluator (:func:`cbpp_opt.evaluate.evaluate_batch`) in
    chunks sized from the measured time per path, starting none that would end after ``stop``.

    The exact evaluation of one path costs from microseconds (11 x 11) to about 20 ms (2000 x
    2000), so a fixed batch size either wastes calls or overruns a short limit; the chunks take
    about :data:`CHUNK_SECONDS` each, and the last one is cut to what the time left allows.

    Parameters
    ----------
    instance : Instance
        The problem the paths are scored on.
    deadline : Deadline
        The solve's deadline; ``stop`` is measured on its clock.
    stop : float
        ``deadline.elapsed()`` at which scoring must have ended.
    per : float
        A first estimate of the seconds per path (updated by every chunk).

    Examples
    --------
    >>> from cbpp_opt.datasets import paper_instances
    >>> inst = paper_instances()[0]
    >>> score = ChunkScorer(inst, Deadline(None), math.inf, 1e-3)
    >>> ok, cov, length = score([[list(inst.start), list(inst.goal)]])
    >>> bool(ok[0])
    True
    """

    def __init__(self, instance: Instance, deadline: Deadline, stop: float, per: float):
        self.instance, self.deadline, self.stop, self.per = instance, deadline, stop, per

    def __call__(self, cands):
        """``(feasible, coverage, length)`` arrays of the candidates scored before the stop (a
        prefix of ``cands``), or None if there was no time for one."""
        from ..evaluate import evaluate_batch

        out, k = [], 0
        while k < len(cands):
            left = self.stop - self.deadline.elapsed()
            n = min(len(cands) - k, max(int(CHUNK_SECONDS / self.per), 1))
            if n * self.per > left:
                n = int(left / self.per)
                if n < 1:
                    break
            t = time.perf_counter()
            bm = evaluate_batch(self.instance, cands[k:k + n])
            self.per = max((time.perf_counter() - t) / n, 1e-7)
            out.append(bm)
            k += n
        if not out:
            return None
        return tuple(np.concatenate([getattr(b, f) for b in out]) for f in ("feasible", "coverage", "length"))

def polish(instance: Instance, path, deadline: Deadline, seconds: float | None = None,
           rng: np.random.Generator | None = None):
    """Exact local search on a feasible path's vertices, scored by the evaluator itself (the
    surrogate of ``refine`` can miss what the exact coverage rewards).

    For each interior vertex in turn (a random order per pass): every move by ``POLISH_STEPS`` in
    the 8 compass directions (clipped to the area), every insertion of a vertex near the midpoint of
    its two segments (``POLISH_INSERT`` in 8 directions) and its deletion, scored in one batch
    (:func:`cbpp_opt.evaluate.evaluate_batch`); the best feasible candidate is taken if it covers
    more, or else one that covers as much and is shorter (it frees budget). Passes repeat until one
    changes nothing (a local optimum of these moves) or the time is up.

    The batch is scored in chunks sized from the measured time per candidate, so that the time
    limit is kept on large grids too (a batch of 89 paths of a 2000 x 2000 area takes about 2 s):
    a chunk that would not finish before the stop is not started.

    Returns ``(path, coverage, passes)``; the path returned is feasible, never worse than the input.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    stop = deadline.elapsed() + (deadline.remaining() if seconds is None else min(seconds, deadline.remaining()))
    P = refine.simplify(as_path(path))
    t0 = time.perf_counter()
    m = evaluate(instance, P)
    per = time.perf_counter() - t0  # seconds per candidate, updated by every chunk
    if not m.feasible:
        raise ValueError("polish needs a feasible path")

    score = ChunkScorer(instance, deadline, stop, per)
    cov, length = m.coverage, m.length
    lo, hi = np.zeros(2), np.array([instance.width - 1.0, instance.height - 1.0])
    passes = 0
    while deadline.elapsed() < stop:
        passes += 1
        changed = False
        for i in rng.permutation(np.arange(1, len(P) - 1)) if len(P) > 2 else [1]:
            if deadline.elapsed() >= stop:
                break
            if i >= len(P):
                continue
            cands = []
            if 0 < i < len(P) - 1:
                for st in POLISH_STEPS:
                    for d in _DIRS:
                        Q = P.copy()
                        Q[i] = np.clip(Q[i] + st * d, lo, hi)
                        cands.append(Q)
                cands.append(np.delete(P, i, axis=0))
            for j in (i - 1, i):  # the segments before and after vertex i
                if 0 <= j < len(P) - 1:
                    mid = (P[j] + P[j + 1]) / 2
                    for st in POLISH_INSERT:
                        for d in _DIRS:
                            cands.append(np.insert(P, j + 1, np.clip(mid + st * d, lo, hi), axis=0))
            if not cands:
                continue
            scored = score(cands)
            if scored is None:
                break
            ok, bcov, blen = scored
            if not ok.any():
                continue
            c = np.where(ok, bcov, -np.inf)
            k = int(np.argmax(c))
            if c[k] > cov + 1e-9:
                P, cov, length, changed = cands[k], float(c[k]), float(blen[k]), True
                continue
            same = ok & (bcov >= cov - 1e-12) & (blen < length - 1e-6)
            if same.any():
                k = int(np.argmin(np.where(same, blen, np.inf)))
                P, length, changed = cands[k], float(blen[k]), True
        if not changed:
            break
    return P.tolist(), cov, passes



#: the moves of :func:`dense` and how often each is drawn: a vertex moved anywhere, a vertex slid
#: along the ellipse through it whose foci are its neighbours (its two legs keep their summed
#: length: most paths worth having use the whole budget, and 60% of the free moves break it), two
#: neighbouring vertices together (a leg shifted sideways), an inserted vertex, a deleted one, a
#: zig-zag (a leg split into 2-4 pieces with alternating sideways offsets)
DENSE_MOVES = {"vertex": 0.25, "slide": 0.2, "leg": 0.1, "insert": 0.15, "delete": 0.1, "zigzag": 0.2}


def _slide(P: np.ndarray, i: int, shift: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``P`` with vertex ``i`` moved about ``shift`` cells along the ellipse through it whose foci
    are its neighbours (the sum of its two legs is kept, up to the clip to the area)."""
    a, v, b = P[i - 1], P[i], P[i + 1]
    c, half = (a + b) / 2, (b - a) / 2
    f = math.hypot(*half)
    major = (math.hypot(*(v - a)) + math.hypot(*(v - b))) / 2
    if major < 1e-9:
        return P.copy()
    u = half / f if f > 1e-12 else np.array([1.0, 0.0])  # the major axis
    minor = math.sqrt(max(major ** 2 - f ** 2, 0.0))
    x, y = (v - c) @ u, (v - c) @ np.array([-u[1], u[0]])
    t = math.atan2(y / minor if minor > 1e-12 else 0.0, x / major) + shift / major
    Q = P.copy()
    Q[i] = np.clip(c + major * math.cos(t) * u + minor * math.sin(t) * np.array([-u[1], u[0]]), lo, hi)
    return Q


def _propose(P: np.ndarray, rng: np.random.Generator, sigma: float, max_vertices: int,
             lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """One random neighbour of the polyline ``P`` (its ends fixed, every point clipped to the area,
    at most ``max_vertices`` points) by a move of :data:`DENSE_MOVES` of size about ``sigma`` cells."""
    n = len(P)
    names = list(DENSE_MOVES)
    w = np.array([DENSE_MOVES[k] for k in names])
    if n <= 2:  # no interior vertex to move or delete
        w[[names.index(k) for k in ("vertex", "slide", "leg", "delete")]] = 0
    if n >= max_vertices:
        w[names.index("insert")] = 0
    if n + 1 >= max_vertices:
        w[names.index("zigzag")] = 0
    if n <= 3:
        w[names.index("leg")] = 0
    if w.sum() == 0 or n < 2:  # n = 1: S = G, a path of one point
        return P.copy()
    move = names[rng.choice(len(names), p=w / w.sum())]
    if move == "vertex":
        Q = P.copy()
        i = rng.integers(1, n - 1)
        Q[i] = np.clip(Q[i] + rng.normal(0.0, sigma, 2), lo, hi)
        return Q
    if move == "slide":
        i = rng.integers(1, n - 1)
        return _slide(P, i, rng.normal(0.0, sigma), lo, hi)
    if move == "leg":
        Q = P.copy()
        i = rng.integers(1, n - 2)
        Q[i:i + 2] = np.clip(Q[i:i + 2] + rng.normal(0.0, sigma, 2), lo, hi)
        return Q
    if move == "delete":
        return np.delete(P, rng.integers(1, n - 1), axis=0)
    j = rng.integers(0, n - 1)  # the leg P[j] -> P[j + 1]
    a, b = P[j], P[j + 1]
    if move == "insert":
        p = a + rng.uniform(0.2, 0.8) * (b - a) + rng.normal(0.0, sigma, 2)
        return np.insert(P, j + 1, np.clip(p, lo, hi), axis=0)
    k = int(rng.integers(2, min(4, max_vertices - n + 1) + 1))  # pieces; k - 1 new vertices
    d = b - a
    normal = np.array([-d[1], d[0]]) / max(math.hypot(*d), 1e-12)
    off = abs(rng.normal(0.0, sigma)) * (1 if rng.random() < 0.5 else -1)
    pts = [a + t * d + off * (-1) ** m * normal for m, t in enumerate(np.arange(1, k) / k)]
    return np.insert(P, j + 1, np.clip(pts, lo, hi), axis=0)


def _change(P: np.ndarray, Q: np.ndarray, half: float):
    """Where the neighbour ``Q`` of the path ``P`` differs from it, or None if it does not:
    ``(s, e, new, lo, hi)``, ``P[s:e]`` replaced by the points ``new`` (``s = e``: an insertion),
    and the cells (``[lo, hi]``, inclusive, per axis) that the legs it changes can sweep, old and
    new: the box of their end points widened by the half field of view ``half``, the cells it
    meets (whole cells, so the box may hold more cells than the legs reach, never fewer)."""
    n, m = len(P), len(Q)
    k = min(n, m)
    same = (P[:k] == Q[:k]).all(axis=1)
    a = k if same.all() else int(np.argmin(same))
    same = (P[::-1][:k] == Q[::-1][:k]).all(axis=1)
    b = min(k if same.all() else int(np.argmin(same)), k - a)
    if a == n == m:
        return None
    pts = np.concatenate([P[max(a - 1, 0): min(n - b + 1, n)], Q[max(a - 1, 0): min(m - b + 1, m)]])
    lo = np.floor(pts.min(axis=0) - half + 0.5).astype(np.int64)
    hi = np.floor(pts.max(axis=0) + half + 0.5).astype(np.int64)
    return a, n - b, Q[a: m - b], lo, hi


def _commute(u, v) -> bool:
    """Whether two changes of one path (:func:`_change`) commute exactly: their points are at
    least two apart (no vertex's turn and no leg depends on both), and the cells their legs can
    sweep are disjoint. A cell's ``H`` depends only on the hexagons of the legs that reach it
    ([contract, section 2][contract-2]), so the coverage of the path with both changes is the
    path's plus both gains, its length the path's plus both differences, and every condition of
    feasibility but the length (and ``min_leg``, whose legs may join runs of both) holds for it
    where it holds for each."""
    _, _, _, lo1, hi1 = u
    _, _, _, lo2, hi2 = v
    # (disjoint cells imply points apart: each box holds the unchanged points next to its change,
    # so changes closer on the path share a point, and the cell it lies in)
    return bool((hi1 < lo2).any() or (hi2 < lo1).any())


def _apply(P: np.ndarray, changes) -> np.ndarray:
    """``P`` with every change of ``changes`` (pairwise commuting, :func:`_commute`) made."""
    for s, e, new, _, _ in sorted(changes, key=lambda c: -c[0]):  # from the end: indices hold
        P = np.concatenate([P[:s], new, P[e:]])
    return P


def dense(instance: Instance, path, deadline: Deadline, seconds: float | None = None,
          rng: np.random.Generator | None = None, max_vertices: int = 60, batch: int = 16,
          temperature: tuple[float, float] = (0.05, 0.001), step: tuple[float, float] = (0.3, 0.02),
          iterations: int | None = None, first: bool = False, merge: bool = True,
          stats: dict | None = None):
    """Simulated annealing over dense polylines, scored by the evaluator itself.

    The square field of view sweeps more per unit of length on a diagonal leg (about 1.4 times an
    axis-aligned one) and on slight zig-zags; polylines with many short legs express that, and the
    few-vertex paths of the other stages do not. Each iteration draws ``batch`` random neighbours
    of the current path (:func:`_propose`: vertex and leg moves, insertion, deletion, zig-zags),
    scores them in one call (:class:`ChunkScorer`), and takes the best feasible one (more coverage,
    then less length) by the Metropolis rule: always if it covers at least as much, else with
    probability ``exp(delta / T)``. Feasibility (the area, the budget, the smoothness limit, the
    zones) is the evaluator's alone.

    With ``merge``, the other candidates that pass are not all lost: each that commutes with the
    one taken and with every other kept (:func:`_commute`: apart on the path, and no cell swept by
    both) is made too, as long as the summed length stays within the budget, as a sequential
    annealing would have taken them one after the other (their gains add exactly). The merged path
    is scored with the next batch; it is kept only if the evaluator finds it feasible and worth
    the predicted coverage (else the search goes on from the candidate taken alone). Measured on
    the paper scenarios (8 s from ``refine``'s path, 32 paired runs): a merge in 68-90% of the
    iterations, of 2.3-2.7 moves on average, none of 22,902 merges rejected by the evaluator,
    coverage +0.08 on average, ahead in 26 of 32 (p = 0.0001): docs/figures.md ("Merging the
    batch's moves").

    The temperature ``T`` and the move size fall geometrically
    from the first to the second value of ``temperature`` and ``step`` over the run: over
    ``iterations`` if given, else over ``seconds``.

    Parameters
    ----------
    instance : Instance
        The problem.
    path : sequence of [x, y]
        A feasible start path (the best one known).
    deadline : Deadline
        The solve's deadline; the search never runs past it.
    seconds : float, optional
        Most time the search may take (default: all the deadline leaves).
    rng : numpy.random.Generator, optional
        The random stream (default: seed 0).
    max_vertices : int
        Most points of a path, S and G included (the vertex cap).
    batch : int
        Neighbours scored per iteration.
    temperature, step : (float, float)
        First and last temperature (coverage units) and move size (cells).
    iterations : int, optional
        Most iterations; with it the schedule, and so the result, depends on the seed alone
        (given time enough), not on the machine's speed.
    first : bool
        Take the first candidate that passes, not the best.
    merge : bool
        Make the other passing candidates that commute with it too (above).
    stats : dict, optional
        Filled with the merges' counts: ``merges`` (merged paths made), ``moves`` (the moves
        they made), ``confirmed`` and ``rejected`` (by the evaluator; a merge the time limit
        left unscored is neither).

    Returns
    -------
    path : list of [x, y]
        The best path met: feasible, never worse than ``path``, at most ``max(max_vertices,
        len(path))`` points.
    coverage : float
        Its coverage (the evaluator's).
    iterations : int
        The iterations run.

    Raises
    ------
    ValueError
        If ``path`` is not feasible.

    Examples
    --------
    >>> from cbpp_opt.datasets import paper_instances
    >>> inst = paper_instances()[0]
    >>> p, c, it = dense(inst, [list(inst.start), list(inst.goal)], Deadline(None), iterations=20)
    >>> it, evaluate(inst, p).feasible, c >= evaluate(inst, [inst.start, inst.goal]).coverage
    (20, True, True)
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    began = deadline.elapsed()
    span = deadline.remaining() if seconds is None else min(seconds, deadline.remaining())
    stop = began + span
    cur = drop_repeats(as_path(path)).astype(np.float64)
    t = time.perf_counter()
    m = evaluate(instance, cur)
    if not m.feasible:
        raise ValueError("dense needs a feasible path")
    score = ChunkScorer(instance, deadline, stop, time.perf_counter() - t)
    cur_cov = best_cov = m.coverage
    cur_len = m.length
    best = cur
    half = instance.fov / 2.0
    lo, hi = np.zeros(2), np.array([instance.width - 1.0, instance.height - 1.0])
    it = 0
    pending = None  # a merged path not scored yet: (its predicted coverage, the state to go back to)
    counts = {"merges": 0, "moves": 0, "confirmed": 0, "rejected": 0}

    def confirmed(ok0, cov0, pred):  # the evaluator's figures of a merged path match the prediction
        return bool(ok0) and abs(cov0 - pred) <= 1e-9 * max(1.0, abs(pred))

    while deadline.elapsed() < stop and (iterations is None or it < iterations):
        if iterations is not None:
            frac = it / iterations
        else:
            frac = min((deadline.elapsed() - began) / span, 1.0) if span < math.inf else 0.0
        T = temperature[0] * (temperature[1] / temperature[0]) ** frac
        sigma = step[0] * (step[1] / step[0]) ** frac
        cands = [_propose(cur, rng, sigma, max_vertices, lo, hi) for _ in range(batch)]
        scored = score(([cur] if pending is not None else []) + cands)
        if scored is None:
            break
        it += 1
        ok, cov, length = scored
        if pending is not None:  # the merged path first: kept if the evaluator confirms it
            pred, back = pending
            pending = None
            if not confirmed(ok[0], cov[0], pred):
                counts["rejected"] += 1
                cur, cur_cov, cur_len = back  # (this batch was of its neighbours: dropped)
                continue
            counts["confirmed"] += 1
            cur_cov, cur_len = float(cov[0]), float(length[0])
            if cur_cov > best_cov + 1e-12:
                best, best_cov = cur, cur_cov
            ok, cov, length = ok[1:], cov[1:], length[1:]
        # each candidate gets its own Metropolis draw; of those that pass, the best is taken
        # (``first``: the first one, as if they were scored one at a time); with ``merge`` those
        # that commute with it are made too, the rest of the batch is dropped (they were
        # neighbours of the path it replaces)
        delta = np.where(ok, cov, -np.inf) - cur_cov
        draws = rng.random(len(delta))
        passed = ok & ((delta >= 0) | (draws < np.exp(np.minimum(delta, 0) / T)))
        if not passed.any():
            continue
        order = np.flatnonzero(passed)
        if not first:
            order = order[np.argsort(-cov[order], kind="stable")]
        k = int(order[0])
        taken = [_change(cur, cands[k], half)] if merge and len(order) > 1 else [None]
        if taken[0] is not None:
            gain, total, points = float(cov[k]) - cur_cov, float(length[k]), len(cands[k])
            for j in order[1:].tolist():
                c = _change(cur, cands[j], half)
                extra, more = float(length[j]) - cur_len, len(cands[j]) - len(cur)
                if (c is not None and total + extra <= instance.eps_length
                        and points + more <= max(max_vertices, len(cur))
                        and all(_commute(c, d) for d in taken)):
                    taken.append(c)
                    gain += float(cov[j]) - cur_cov
                    total += extra
                    points += more
        if len(taken) > 1:
            counts["merges"] += 1
            counts["moves"] += len(taken)
            pending = (cur_cov + gain, (cands[k], float(cov[k]), float(length[k])))
            if float(cov[k]) > best_cov + 1e-12:
                best, best_cov = cands[k], float(cov[k])
            cur, cur_cov, cur_len = _apply(cur, taken), cur_cov + gain, total
        else:
            cur, cur_cov, cur_len = cands[k], float(cov[k]), float(length[k])
            if cur_cov > best_cov + 1e-12:
                best, best_cov = cur, cur_cov
    scored = score([cur]) if pending is not None else None  # the last merged path, if time is left
    if scored is not None:
        good = confirmed(scored[0][0], scored[1][0], pending[0])
        counts["confirmed" if good else "rejected"] += 1
        if good and scored[1][0] > best_cov + 1e-12:
            best, best_cov = cur, float(scored[1][0])
    if stats is not None:
        stats.update(counts)
    return best.tolist(), best_cov, it


def _figure(coverage: float) -> str:
    """A coverage in a note; ``-inf`` (no feasible path) as "infeasible"."""
    return "infeasible" if coverage == -math.inf else f"{coverage:.6g}"


def _line(source: str) -> str:
    """The stage a path's source goes back to (``polished refined nbe #2`` -> ``nbe``)."""
    words = source.split(" #")[0].split()
    return next((w for w in words if w in ("lns", "nbe")), source)


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    from ..registry import get, min_leg_refusal, solve

    seed = refine._seed(rng)
    # the rounds run on a deadline of their own (shares below), which leaves dense_share of the
    # limit to the dense search; their shares are shares of what they are given
    full = deadline
    rparams = params.stage_params("refine")
    found: dict[tuple, tuple[float, list, str]] = {}  # feasible paths: key -> (coverage, path, source)
    refined: set[tuple] = set()
    notes, history, limited = [], [], False

    def key(path):
        return tuple(map(tuple, np.round(np.asarray(path, dtype=np.float64), 9)))

    def consider(path, source, note=True):
        m = evaluate(instance, path)
        if note:
            notes.append(f"{source} {m.coverage:.6g}" + ("" if m.feasible else " (infeasible)"))
        if m.feasible:
            pts = [list(map(float, p)) for p in as_path(path)]
            k = key(pts)
            if k not in found or found[k][0] < m.coverage:
                found[k] = (m.coverage, pts, source)
        return m

    def best():
        return max(found.values(), key=lambda t: t[0]) if found else None

    # a path worth the mass bound or the straight bound (formulations/anyangle_bound.md, 1) is
    # optimal: stop there. With zones the bound's distances around them take at most a quarter of
    # the time left (ZONE_SHARE; without the deadline they ignored the limit)
    from ..engines.anyangle_relaxations import upper_bound

    top = (upper_bound(instance, checkpoint=False, slices=False, deadline=deadline).value
           if instance.width * instance.height <= CEILING_CELLS else math.inf)
    ceiling = top * (1 - 1e-9)  # relative: weights of 1e-8 are as valid as weights of 1

    def done():
        return deadline.expired() or (found and best()[0] >= ceiling)

    consider([list(instance.start), list(instance.goal)], "segment S-G")
    target8 = instance if instance.moves == 8 else None  # the 8-move copy, made when lns first runs
    cells = instance.width * instance.height

    def stage(name, limit, rseed, tag):
        """Run stage ``name`` (lns on the 8-move copy, or nbe) for ``limit`` seconds (None: no
        limit) and consider its path; returns its result, or None if it is skipped for good (too
        little time for its set-up, no 8-move copy, min_leg refused)."""
        nonlocal target8, limited
        if limit is not None and limit < STAGE_SECONDS_PER_CELL * cells:
            # its set-up alone (uninterruptible, linear in the cells) would overrun the limit
            notes.append(f"{name} skipped: {limit:.3g} s is too little for {cells:,} cells")
            return None
        target = instance
        if name == "lns" and instance.moves != 8:
            if target8 is None:
                try:
                    target8 = instance.with_(moves=8)
                except InputError as exc:  # no 8-move copy (cannot happen for the contract's budgets)
                    notes.append(f"lns skipped: 8-move copy invalid ({exc.field}: {exc.message})")
                    return None
            target = target8
        if min_leg_refusal(get(name), target):  # lns refuses min_leg > 1 (a lattice method)
            notes.append(f"{name} skipped: it refuses min_leg {instance.min_leg:.6g}")
            return None
        try:
            res = solve(target, name, seed=rseed, time_limit=limit, params=params.stage_params(name))
        except InputError as exc:
            raise InputError(f"param.{name}_params", f"{exc.field}: {exc.message}") from None
        limited |= res.status == TIME_LIMIT and full.expired()
        history.append({"stage": name + tag, "status": res.status, "coverage": res.coverage,
                        "runtime_s": res.runtime_s, "elapsed_s": full.elapsed()})
        if res.path is not None:
            consider(res.path, name + (" (8-move copy)" if target is not instance else "") + tag)
        return res

    def improve(cov, path, source, dl, seconds, polish_seconds):
        """Refine a candidate (for ``seconds``, on the deadline ``dl``), polish the result (or the
        candidate, if refinement did not beat it) and consider it."""
        nonlocal limited
        refined.add(key(path))
        p, c, hist, lim = refine_path(instance, path, rparams, rng, dl, params.starts, seconds)
        limited |= lim and full.expired()
        history.extend({**h, "stage": f"refine {source}", "ipopt_stage": h["stage"]} for h in hist)
        start, where = (p, f"refined {source}") if p is not None and c > cov else (path, source)
        c0 = max(c, cov)
        if params.polish_share > 0 and not dl.expired() and math.isfinite(c0):  # a feasible start
            pp, pc, passes = polish(instance, start, dl, polish_seconds, rng)
            history.append({"stage": f"polish {where}", "coverage": pc, "passes": passes,
                            "elapsed_s": full.elapsed()})
            if pc > c0 + 1e-9:
                start, where, c0 = pp, f"polished {where}", pc
        notes.append(f"refined {source}: {_figure(cov)} -> {_figure(c0)}")
        consider(start, where, note=False)
        refined.add(key(start))

    def shares(dl):
        """The rounds' deadline (``1 - dense_share`` of what ``dl`` leaves) and its seconds."""
        if dl.seconds is not None and params.dense_share > 0:
            dl = Deadline(dl.remaining() * (1 - params.dense_share))
        return dl, (dl.remaining() if dl.seconds is not None else None)

    # the refine line: nbe and its refinement as refine runs them (nbe for refine_line of the
    # limit, then the refinement for all the time left), before everything else, so that the
    # result is never below refine's with the same seed and limit; the rounds keep their deadline,
    # which runs from the start, so the line takes its time from theirs first
    deadline, total = shares(full)
    skipped, lined = set(), False
    if params.refine_line > 0 and not done():
        limit = max(params.refine_line * full.remaining(), 1e-3) if full.seconds is not None else None
        res = stage("nbe", limit, seed, "")
        if res is None:
            skipped.add("nbe")
        elif res.path is not None and not full.expired():
            # as refine does, an infeasible nbe path (too long, too sharp) is refined too: the
            # NLP's constraints can make it feasible (with zones it may be the only way there)
            lined = True
            line = found.get(key(res.path), (-math.inf, as_path(res.path).tolist(), "nbe"))
            improve(*line, full, None, params.polish_share * total if total is not None else None)
    r = 0
    while not done() and (params.rounds == 0 or r < params.rounds):
        before = best()[0] if found else -math.inf
        tag = "" if r == 0 else f" #{r + 1}"
        rseed = None if seed is None else seed + r
        for name, share in (("lns", params.lns_share), ("nbe", params.nbe_share)):
            if share <= 0 or name in skipped or (name == "nbe" and r == 0 and params.refine_line > 0):
                continue  # the refine line was round 1's nbe
            if deadline.expired():
                limited = True
                break
            limit = (max(min(share * total, deadline.remaining()), 1e-3) if total is not None else None)
            if stage(name, limit, rseed, tag) is None:
                skipped.add(name)
        # refine the best distinct paths not refined yet, best first
        todo = [t for k, t in sorted(found.items(), key=lambda kv: -kv[1][0]) if k not in refined]
        todo = todo[: params.candidates - (r == 0 and lined)]  # the line's was one of round 1's
        for i, (cov, path, source) in enumerate(todo):
            if done():
                limited |= deadline.expired()
                break
            seconds = (min(deadline.remaining() / (len(todo) - i), params.refine_share * total)
                       if total is not None else None)
            improve(cov, path, source, deadline, seconds,
                    params.polish_share * total if total is not None else None)
        r += 1
        if total is None or deadline.remaining() < params.round_min * total:
            break
        # a round with new seeds found nothing better (or, with zones, nothing at all)
        if r > 1 and (best()[0] if found else -math.inf) <= before + 1e-9:
            break
    deadline = full  # done() and the stages below run to the solve's own limit
    total = deadline.remaining() if deadline.seconds is not None else None
    # the dense search from the best path of each stage's line (lns, nbe, ...): the best path of
    # one line can sit in a basin the dense moves do not leave (on paper-bf-11x11 lns's polished
    # walk, 74.9, reached 75.5 in 10 s where refined nbe's path, 73.9, reached 75.8)
    if (params.dense_share > 0 and found and not done()
            and (deadline.seconds is not None or params.dense_iterations > 0)):
        lines: dict[str, tuple] = {}
        for cov, path, source in sorted(found.values(), key=lambda t: -t[0]):
            lines.setdefault(_line(source), (cov, path, source))
        starts = list(lines.values())[: params.dense_starts]
        span = deadline.remaining()
        t_first, s_first = params.dense_temperature, params.dense_step
        schedule = dict(temperature=(t_first, t_first / 50), step=(s_first, s_first / 15))
        # with several starts, each is annealed for dense_probe of the time, and the best of
        # them goes on, from the middle of the schedule, for the rest
        probes = []
        for cov, path, source in starts:
            if done():
                break
            seconds = span * params.dense_probe if len(starts) > 1 and deadline.seconds is not None else None
            dp, dc, its = dense(instance, path, deadline, seconds, rng, params.dense_vertices,
                                params.dense_batch, iterations=params.dense_iterations or None,
                                merge=params.dense_merge, **schedule)
            probes.append((dc, dp, f"dense {source}", cov, its))
        if len(probes) > 1 and not done():
            dc, dp, source, cov, its0 = max(probes, key=lambda t: t[0])
            mid = dict(temperature=(t_first / math.sqrt(50), t_first / 50),
                       step=(s_first / math.sqrt(15), s_first / 15))
            dp, dc, its = dense(instance, dp, deadline, None, rng, params.dense_vertices,
                                params.dense_batch, iterations=params.dense_iterations or None,
                                merge=params.dense_merge, **mid)
            probes.append((dc, dp, source, cov, its0 + its))
        for dc, dp, source, cov, its in probes:
            history.append({"stage": source, "coverage": dc, "iterations": its, "vertices": len(dp),
                            "elapsed_s": deadline.elapsed()})
            notes.append(f"{source}: {cov:.6g} -> {dc:.6g} ({its} iterations, {len(dp)} points)")
            if dc > cov + 1e-9:
                consider(dp, source, note=False)
    # iterated local search on the best path: perturb its interior vertices, polish, keep if better
    kicks = stale = 0
    while (params.kick > 0 and total is not None and not done() and found
           and stale < params.kick_patience):
        cov, path, source = best()
        P = np.asarray(path, dtype=np.float64)
        if len(P) <= 2:
            break
        Q = P.copy()
        Q[1:-1] += rng.normal(0.0, params.kick, size=(len(P) - 2, 2))
        Q[1:-1, 0] = np.clip(Q[1:-1, 0], 0, instance.width - 1)
        Q[1:-1, 1] = np.clip(Q[1:-1, 1], 0, instance.height - 1)
        Q = refine.pull_back(instance, P, Q)  # back towards the best path until feasible
        kicks += 1
        qp, qc, _ = polish(instance, Q, deadline, None, rng)
        stale += 1
        if qc > cov + 1e-9:
            consider(qp, source if source.startswith("kicked") else f"kicked {source}", note=False)
            stale = 0
    if kicks:
        notes.append(f"{kicks} kicks")
    b = best()
    if b is not None and b[0] >= ceiling:
        notes.append(f"the path is worth an upper bound ({top:.6g}): optimal")
    elif deadline.expired():  # the time limit, not a stopping rule of its own, ended the search
        limited = True
    if b is None:
        return MethodOutput(TIME_LIMIT if limited else NOT_FOUND, None, history=history,
                            message=f"{NO_FEASIBLE}: " + "; ".join(notes))
    return MethodOutput(TIME_LIMIT if limited else FEASIBLE, b[1], rise=1.0, history=history,
                        message=f"best: {b[2]} ({b[0]:.6g}) after {r} round(s); " + "; ".join(notes))
