"""``anyangle``: the any-angle planner: lattice search, NBE, continuous refinement and exact polish
in one time limit.

The problem is [contract, section 3][contract-3]'s any-angle problem (paper eq. 11 with real
vertices): maximise ``f_c`` over paths S -> G inside the area with ``f_l <= eps_l`` and
``f_s <= eps_s``. Every lattice walk is such a path, so the planner may start from the best lattice
walk. In rounds, each with new seeds (``seed``, ``seed + 1``, ...):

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

A new round starts while at least ``round_min`` of the limit is left and the last round (from the
second on) improved the best path (``rounds`` caps their number; 0: no cap). The rest of the time
goes to an iterated local search on the best path: its interior vertices are kicked by Gaussian
noise (``kick`` cells), the result is pulled back towards the best path until it is feasible, then
polished, and it is kept if it covers more; it ends after ``kick_patience`` kicks in a row that
fail, or at the time limit. Everything stops early once the best path is worth the mass bound (or,
with ``eps_s = 0``, the straight bound: the segment S-G is then the only path) of
:mod:`cbpp_opt.engines.anyangle_relaxations` (then it is optimal, and the message says so).

The result is the best feasible path met, scored by the evaluator on the instance as given; it is
never worse than the best of 1.-2. Status ``time_limit`` when the time limit ended the search (it
cut a stage short, or the iterated local search was still improving), ``feasible`` when a stopping
rule of its own did (rounds, patience, the mass bound). Stages 1 and 2 are skipped when their share
of the limit is below :data:`STAGE_SECONDS_PER_CELL` times the cells (their uninterruptible set-up
would overrun it), so that the planner keeps its limit on grids up to the size cap. ``not_found`` is
possible only if no stage found a feasible path, and without zones the segment S-G always is one.
The message names the source of the path (e.g. ``kicked polished refined lns (8-move copy)``) and
the figures of every stage; ``history`` holds one record per stage and per IPOPT stage.

No-fly zones ([contract, section 8][contract-8]): every stage is given them, the 8-move copy too
(``with_`` keeps ``no_fly``): lns and nbe search around them, the refinement keeps its paths in
corridors of free cells (:mod:`cbpp_opt.methods.refine`), and the polish, the kicks' pull-back and
the choice of the best path score with the evaluator, whose feasibility includes the zones; only
feasible paths are kept, so the result never touches a zone. The segment S-G is then no longer
always feasible: where the zones leave no path the stages find, the status is ``not_found``, without
a path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..evaluate import as_path, evaluate
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, NOT_FOUND, TIME_LIMIT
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
    starts: int = param(2, Interval(1))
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

    def relations(self):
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
    from ..evaluate import evaluate_batch

    rng = rng if rng is not None else np.random.default_rng(0)
    stop = deadline.elapsed() + (deadline.remaining() if seconds is None else min(seconds, deadline.remaining()))
    P = refine.simplify(as_path(path))
    t0 = time.perf_counter()
    m = evaluate(instance, P)
    per = time.perf_counter() - t0  # seconds per candidate, updated by every chunk
    if not m.feasible:
        raise ValueError("polish needs a feasible path")

    def score(cands):
        """(feasible, coverage, length) of the candidates scored before the stop (a prefix)."""
        nonlocal per
        out, k = [], 0
        while k < len(cands):
            left = stop - deadline.elapsed()
            n = min(len(cands) - k, max(int(CHUNK_SECONDS / per), 1))
            if n * per > left:
                n = int(left / per)
                if n < 1:
                    break
            t = time.perf_counter()
            bm = evaluate_batch(instance, cands[k:k + n])
            per = max((time.perf_counter() - t) / n, 1e-7)
            out.append(bm)
            k += n
        if not out:
            return None
        return tuple(np.concatenate([getattr(b, f) for b in out]) for f in ("feasible", "coverage", "length"))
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


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    from ..registry import solve

    seed = refine._seed(rng)
    total = deadline.remaining() if deadline.seconds is not None else None
    rparams = params.stage_params("refine")
    found: dict[tuple, tuple[float, list, str]] = {}  # feasible paths: key -> (coverage, path, source)
    refined: set[tuple] = set()
    notes, history, limited, skipped = [], [], False, set()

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
    # optimal: stop there
    from ..engines.anyangle_relaxations import upper_bound

    ceiling = (upper_bound(instance, checkpoint=False, slices=False).value - 1e-9
               if instance.width * instance.height <= CEILING_CELLS else math.inf)

    def done():
        return deadline.expired() or (found and best()[0] >= ceiling)

    consider([list(instance.start), list(instance.goal)], "segment S-G")
    target8 = instance if instance.moves == 8 else None  # the 8-move copy, made when lns first runs
    cells = instance.width * instance.height
    r = 0
    while not done() and (params.rounds == 0 or r < params.rounds):
        before = best()[0] if found else -math.inf
        tag = "" if r == 0 else f" #{r + 1}"
        rseed = None if seed is None else seed + r
        for name, share in (("lns", params.lns_share), ("nbe", params.nbe_share)):
            if share <= 0 or name in skipped:
                continue
            if deadline.expired():
                limited = True
                break
            limit = (max(min(share * total, deadline.remaining()), 1e-3) if total is not None else None)
            if limit is not None and limit < STAGE_SECONDS_PER_CELL * cells:
                # its set-up alone (uninterruptible, linear in the cells) would overrun the limit
                skipped.add(name)
                notes.append(f"{name} skipped: {limit:.3g} s is too little for {cells:,} cells")
                continue
            target = instance
            if name == "lns" and instance.moves != 8:
                if target8 is None:
                    try:
                        target8 = instance.with_(moves=8)
                    except InputError as exc:  # no 8-move copy (cannot happen for the contract's budgets)
                        skipped.add(name)
                        notes.append(f"lns skipped: 8-move copy invalid ({exc.field}: {exc.message})")
                        continue
                target = target8
            try:
                res = solve(target, name, seed=rseed, time_limit=limit,
                            params=params.stage_params(name))
            except InputError as exc:
                if exc.field == "min_leg":  # lns refuses min_leg > 1 (a lattice method): no stage
                    skipped.add(name)
                    notes.append(f"{name} skipped: it refuses min_leg {instance.min_leg:.6g}")
                    continue
                raise InputError(f"param.{name}_params", f"{exc.field}: {exc.message}") from None
            limited |= res.status == TIME_LIMIT and deadline.expired()
            history.append({"stage": name + tag, "status": res.status, "coverage": res.coverage,
                            "runtime_s": res.runtime_s, "elapsed_s": deadline.elapsed()})
            if res.path is not None:
                consider(res.path, name + (" (8-move copy)" if target is not instance else "") + tag)
        # refine the best distinct paths not refined yet, best first
        todo = [t for k, t in sorted(found.items(), key=lambda kv: -kv[1][0]) if k not in refined]
        todo = todo[: params.candidates]
        for i, (cov, path, source) in enumerate(todo):
            if done():
                limited |= deadline.expired()
                break
            refined.add(key(path))
            left = deadline.remaining()
            seconds = min(left / (len(todo) - i), params.refine_share * total) if total is not None else None
            p, c, hist, lim = refine_path(instance, path, rparams, rng, deadline, params.starts, seconds)
            limited |= lim and deadline.expired()
            history += [{**h, "stage": f"refine {source}", "ipopt_stage": h["stage"]} for h in hist]
            start, where = (p, f"refined {source}") if p is not None and c > cov else (path, source)
            c0 = max(c, cov)
            if params.polish_share > 0 and not deadline.expired():
                pp, pc, passes = polish(instance, start, deadline, params.polish_share * total
                                        if total is not None else None, rng)
                history.append({"stage": f"polish {where}", "coverage": pc, "passes": passes,
                                "elapsed_s": deadline.elapsed()})
                if pc > c0 + 1e-9:
                    start, where, c0 = pp, f"polished {where}", pc
            notes.append(f"refined {source}: {cov:.6g} -> {c0:.6g}")
            consider(start, where, note=False)
            refined.add(key(start))
        r += 1
        if total is None or deadline.remaining() < params.round_min * total:
            break
        # a round with new seeds found nothing better (or, with zones, nothing at all)
        if r > 1 and (best()[0] if found else -math.inf) <= before + 1e-9:
            break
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
        notes.append(f"the path is worth an upper bound ({ceiling + 1e-9:.6g}): optimal")
    elif deadline.expired():  # the time limit, not a stopping rule of its own, ended the search
        limited = True
    if b is None:
        return MethodOutput(TIME_LIMIT if limited else NOT_FOUND, None, history=history,
                            message="no feasible path found: " + "; ".join(notes))
    return MethodOutput(TIME_LIMIT if limited else FEASIBLE, b[1], rise=1.0, history=history,
                        message=f"best: {b[2]} ({b[0]:.6g}) after {r} round(s); " + "; ".join(notes))
