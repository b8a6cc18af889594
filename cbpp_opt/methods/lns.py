"""``lns``: large-neighbourhood search on the lattice problem ([contract, section 3][contract-3], 4
and 8 moves).

The problem is paper eq. 11 on the lattice: maximise ``f_c`` (eq. 3) of a walk S -> G subject to
``f_l <= eps_l`` (eq. 4-5) and ``f_s <= eps_s`` (eq. 7).

1. *Start*: the best feasible walk (evaluator coverage) of the fast methods in ``start_methods``
   (``dijkstra``, ``shortest``, ``abe``). On an 8-move instance the 4-move-only methods (``abe``,
   ``dijkstra``) run on its 4-move copy ``instance.with_(moves=4)`` (same weights, S, G, ``eps_l``,
   ``eps_s``; skipped if ``eps_l`` is below the 4-move S-G distance): a 4-move walk is an 8-move
   lattice walk, and its coverage and feasibility are the evaluator's on the 8-move instance. (A
   start method that solves neither is skipped.) ``abe`` runs only on instances of at least
   ``abe_min_cells`` cells, with at most ``start_share`` of the time limit: on small ones it costs
   more than the whole search. On a small instance whose first descent (3.) ends *unproven* (some
   window too large to solve), ``abe`` runs after all, and the descent starts again from its walk
   if it is better (on the paper's 11x11 Squarel scenario the dijkstra walk's windows are all too
   large: 42.0 without this, the optimum 60.95 with it).
2. *Destroy and repair*: free a window of the walk ``p_i .. p_j`` (``j - i`` steps) and re-optimise
   it exactly. The window's problem: walks ``p_i -> p_j`` that stand only on the cells of the
   window's bounding box widened by ``margin``, whose first step is an allowed turn from the
   heading into ``p_i`` and whose last step turns allowably into the heading out of ``p_j`` (the
   smoothness limit at both junctions), within the length ``eps_l`` minus the kept parts' length
   (capped at the window's current length plus ``slack_max``). The objective is the *marginal*
   coverage: a cell already covered in full by the kept parts weighs 0; on 8 moves a cell the kept
   parts cover by some quarter triangles weighs ``W (1 - kept/4)`` when covered in full and ``W/4``
   for each quarter not yet kept, so the window's objective equals the gain of the whole walk
   exactly, on both lattices; ties go to the shorter sub-walk (``LAMBDA`` per unit length). Two
   exact solvers, the same problem:

   - windows of at most ``enum_steps`` steps: the branch and bound of
     :mod:`cbpp_opt.engines.lns_window`, which enumerates, breadth first in numpy, every smooth
     sub-walk that can still reach ``p_j`` in the budget and could still beat the current one (a
     bound by dynamic programming on step gains), dropping dominated partial walks; it gives up
     beyond ``enum_states`` partial walks in one layer;
   - longer windows, and those it gave up: a MILP (HiGHS, through highspy) on the time-expanded
     model of ``formulations/milp.md`` restricted to the window
     (:func:`lattice_model.build_time_graph`'s ``start_heading``, ``end_headings`` and ``mask``),
     at most ``sub_time_limit`` seconds (set-up included) and ``max_arcs`` arcs, with the current
     sub-walk's value as objective bound so that a window that cannot be improved is proven so
     quickly. A window whose model would not get through its build and HiGHS's presolve (which
     keeps to the time limit only loosely) in those seconds
     (:func:`lattice_model.guarded_time_graph`, ``SECONDS_PER_ARC``) is left unsolved.

   A new walk is accepted only if the evaluator finds it feasible and its coverage higher, or its
   coverage as high and its length shorter (that frees budget for other windows).
3. *Descent*: passes over the window lengths ``window_min``, grown by ``window_grow`` up to
   ``window_max`` and to half the walk (on 8 moves ``window_min_8``, ``window_max_8``: shorter,
   since a step has up to 5 smooth successors at eps_s = pi/2 and the enumeration of 12+ steps
   overflows ``enum_states``) (a whole-walk window is the full problem); at each length
   every window start, in a random order from the solve's rng (starts past the end of a walk that
   got shorter are skipped); an accepted window does not end the pass. A walk that has not left S
   (S = G, a round trip, whose start walks stay at S) has the one window ``p_0 .. p_0``: the
   problem within that window's budget, from which the walk grows. Passes repeat until one
   accepts nothing: then the walk is a *proven* local optimum for all windows of up to the longest
   length (a shorter window lies in a longest one, whose problem contains its problem), provided
   every window of that pass was solved to the end (none given up or stopped by a limit).
   *Growth*: once a level is proven and time is left, the longest length grows by one step, up to
   ``window_top`` (``window_top_8``) and now up to the whole walk rather than half of it (on 4
   moves the default ``window_top = window_max`` means no growth), and the descent goes on, its
   first pass over the new length only (the walk is proven for the others). This stops at the
   first level not proven (the message gives the longest proven level, or "not proven" if that
   level changed the walk).
4. *Kicks* (iterated local search, off by default: measured no gain on the benchmark, see
   ``benchmarks/lns.py``): from the best walk, re-route a random window of ``kick_steps`` steps by
   the enumeration under its marginal weights scaled by independent uniform factors in ``[0, 1)``
   (accepted whatever its coverage, if feasible), then descend again; the best walk is kept. At
   most ``kick_rounds`` rounds, and the search ends after ``kick_patience`` rounds in a row that
   do not improve the best walk.

The search ends at the proven local optimum (when ``kick_patience`` is 0), after ``max_iters``
windows, or at the time limit. Exactness: each accepted move is optimal for its window (region,
junction headings, budget), unless a sub-MILP's limit stopped it (then it is just better); the whole
is a heuristic. Status ``feasible``, or ``time_limit`` if the time limit stopped the search;
``bound`` None; the message says whether the local optimum was proven. Deterministic for a seed as
long as no time limit (the solve's, ABE's share, a sub-MILP's) cuts a run short.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..evaluate import as_path, drop_repeats, evaluate, lattice_points, lattice_swept
from ..instance import TOL, Instance
from ..geometry import DIRECTIONS, allowed_turns, headings, sweep_reach
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, INFEASIBLE, NOT_FOUND, TIME_LIMIT
from ..engines.lattice_model import MAX_STATES, TrailError, guarded_time_graph, quarter_matrix
from ..engines.walk_model import build_walk_model, solve_highs, walk_of
from ..engines.lns_window import TOO_BIG, enumerate_window

#: tie-break per unit length in the sub-MILP objective: of two sub-walks with the same coverage the
#: shorter one wins, which frees budget for other windows; at most ``LAMBDA * eps_l`` of coverage
#: can be traded for it (acceptance still asks the evaluator for no loss)
LAMBDA = 1e-6
_HEADING = {(int(dx), int(dy)): a for a, (dx, dy) in enumerate(DIRECTIONS)}


def _start_methods(text) -> str | None:
    """What is wrong with ``text`` as ``start_methods``: comma-separated registered lattice
    methods other than ``lns`` (an any-angle path is no start walk; lns would start itself)."""
    from ..registry import methods

    names = [s.strip() for s in str(text).split(",") if s.strip()]
    known = {m.name: m for m in methods()}
    lattice = ", ".join(n for n, m in known.items() if m.problem == "lattice" and n != "lns")
    if not names:
        return f"must name at least one lattice method (of {lattice})"
    for n in names:
        if n not in known or known[n].problem != "lattice" or n == "lns":
            why = ("unknown method" if n not in known else "lns cannot start itself" if n == "lns"
                   else "an any-angle method's path is no lattice walk")
            return f"{n!r}: {why}; give lattice methods (of {lattice})"
    return None


@dataclass(frozen=True)
class Params(CheckedParams):
    """LNS parameters (not from the paper: the paper has no LNS).

    ``start_methods``: comma-separated fast methods whose best feasible walk is the start.
    ``start_share``: share of the time limit that ``abe`` may use (the others take milliseconds).
    ``abe_min_cells``: ``abe`` joins the start only on instances with at least this many cells.
    ``window_min``, ``window_max``: window lengths in steps; ``window_grow``: growth factor.
    ``window_top``: after a proven local optimum the longest length grows by one step, up to this,
    while each level is proven (``window_top = window_max``: no growth).
    ``margin``: cells added around the window's bounding box for its region.
    ``slack_max``: extra length a window may use beyond its current length.
    ``window_min_8``, ``window_max_8``, ``window_top_8``, ``slack_max_8``: the same on 8 moves
    (shorter: an 8-move window of 12 steps has up to 5^12 smooth sub-walks at eps_s = pi/2, which
    overflows the enumeration and the sub-MILP's second; see ``benchmarks/lns.py`` part (c)).
    ``enum_steps``: windows of at most this many steps go to the enumeration first.
    ``enum_states``: the enumeration gives up when a layer holds more partial walks.
    ``sub_time_limit``: seconds per sub-MILP, its set-up included (about 20,000 arcs fit in 1 s).
    ``max_arcs``: sub-MILPs on more arcs are not built.
    ``max_iters``: windows in all.
    ``kick_steps``, ``kick_rounds``, ``kick_patience``: the kicks (0 patience: none).
    """

    start_methods: str = param("abe,dijkstra,shortest", _start_methods)
    start_share: float = param(0.2, Interval(0, 1))
    abe_min_cells: int = param(400, Interval(0))
    window_min: int = param(12, Interval(1))
    window_max: int = 24
    window_grow: float = param(1.5, Interval(1, closed="neither"))
    margin: int = param(2, Interval(0))
    slack_max: float = param(12.0, Interval(0, closed="neither"))
    window_top: int = 24
    window_min_8: int = param(6, Interval(1))
    window_max_8: int = 9
    window_top_8: int = 24
    slack_max_8: float = param(3.0, Interval(0, closed="neither"))
    enum_steps: int = param(24, Interval(0))
    enum_states: int = param(200000, Interval(1))
    sub_time_limit: float = param(1.0, Interval(0, closed="neither"))
    max_arcs: int = param(40000, Interval(1))
    max_iters: int = param(1000000, Interval(1))
    kick_steps: int = param(10, Interval(1))
    kick_rounds: int = param(1000, Interval(0))
    kick_patience: int = param(0, Interval(0))

    def relations(self):
        for sfx in ("", "_8"):  # 1 <= window_min <= window_max <= window_top (on 4 and 8 moves)
            lo, hi, top = (getattr(self, f"window_{k}{sfx}") for k in ("min", "max", "top"))
            for name, bad in ((f"window_max{sfx}", hi < lo), (f"window_top{sfx}", top < hi)):
                if bad:
                    yield name, (f"need 1 <= window_min{sfx} <= window_max{sfx} <= "
                                 f"window_top{sfx}, got {lo}, {hi}, {top}")

    def windows(self, moves: int) -> tuple[int, int, int, float]:
        """``(window_min, window_max, window_top, slack_max)`` for a lattice of ``moves`` moves."""
        if moves == 8:
            return self.window_min_8, self.window_max_8, self.window_top_8, self.slack_max_8
        return self.window_min, self.window_max, self.window_top, self.slack_max


# --- the start ----------------------------------------------------------------------------------------

def unit_walk(path) -> np.ndarray | None:
    """The unit-step integer points of a lattice path, or None."""
    if path is None:
        return None
    return lattice_points(drop_repeats(as_path(path)))


def start_walk(instance: Instance, params: Params, rng, deadline: Deadline):
    """The best feasible start walk of ``params.start_methods``.

    Returns
    -------
    points : numpy.ndarray or None
        The best feasible start walk, or None when no start method found one.
    coverage : float or None
        Its coverage (None with no walk).
    proof : str or None
        ``shortest``'s message when it proved the instance infeasible, else None.
    notes : list of str
        One note per start method that improved the walk (name and coverage).
    """
    from ..registry import get, instance_for

    best, best_cov, notes, proof = None, -math.inf, [], None
    for name in [s.strip() for s in params.start_methods.split(",") if s.strip()]:
        spec = get(name)
        # a 4-move method on 8 moves solves the 4-move restriction (its walk is an 8-move walk;
        # the evaluator below checks it on the instance itself); one that cannot run is skipped
        target, _ = instance_for(spec, instance)
        if target is None:
            continue
        if name == "abe" and instance.width * instance.height < params.abe_min_cells:
            continue
        module = spec.load()
        # only the GA needs a share of the limit; the other start methods take milliseconds
        rem = max(deadline.remaining(), 0.0)  # every start method keeps to the solve's limit
        sub = Deadline(params.start_share * rem if name == "abe" else rem)
        out = module.run(target, module.Params(), rng, sub)
        if out.status == INFEASIBLE and spec.name == "shortest":
            proof = out.message
        pts = unit_walk(out.path)
        if pts is None:
            continue
        m = evaluate(instance, pts)
        if m.feasible and m.coverage > best_cov + TOL:
            best, best_cov = pts, m.coverage
            notes.append(f"{name}{'' if target is instance else ' (4 moves)'} {m.coverage:.6g}")
    return best, (best_cov if best is not None else None), proof, notes


# --- one window -----------------------------------------------------------------------------------------

def heading_of(p, q) -> int:
    return _HEADING[(int(q[0] - p[0]), int(q[1] - p[1]))]


def kept_weights(instance: Instance, walk: np.ndarray, i: int, j: int):
    """Marginal weights of the window ``i..j``: ``(wy, wq)``, flattened over the whole grid.

    ``wy[c]``: weight of covering cell ``c`` in full given what the kept parts ``p_0..p_i`` and
    ``p_j..p_n`` sweep; ``wq[4c + k]``: weight of sweeping quarter ``k`` of cell ``c`` (8 moves).
    """
    W = np.asarray(instance.weights, dtype=np.float64).ravel()
    parts = [walk[: i + 1], walk[j:]]
    n = max(len(p) for p in parts)
    pad = np.stack([np.concatenate([p, np.repeat(p[-1:], n - len(p), axis=0)]) for p in parts])
    H = lattice_swept(pad, instance.width, instance.height, instance.fov)
    full = (H >= 1.0 - 1e-12).any(axis=0).ravel()
    if instance.moves == 4:
        return np.where(full, 0.0, W), None
    w = instance.width
    frm = np.concatenate([p[:-1, 1] * w + p[:-1, 0] for p in parts])
    to = np.concatenate([p[1:, 1] * w + p[1:, 0] for p in parts])
    kept_q = np.zeros(4 * len(W), dtype=bool)
    if len(frm):
        kept_q[quarter_matrix(instance, frm, to).getnnz(axis=1) > 0] = True
    n_kept = kept_q.reshape(-1, 4).sum(axis=1)
    full |= n_kept == 4
    wy = np.where(full, 0.0, W * (1.0 - n_kept / 4.0))
    wq = np.where(np.repeat(full, 4) | kept_q, 0.0, np.repeat(W, 4) / 4.0)
    return wy, wq


@dataclass
class Window:
    """The sub-problem of one window, cropped to its region (plus the field of view's reach)."""

    sub: Instance  # cropped instance: start p_i, goal p_j, eps_length the window's budget
    offset: tuple[int, int]
    start_heading: int | None
    end_headings: list[int] | None
    mask: np.ndarray
    wy: np.ndarray  # cropped, flattened
    wq: np.ndarray | None
    wy_full: np.ndarray  # the whole grid's marginal weights: sum W - sum wy_full = kept coverage
    length_now: float  # length of the current sub-walk p_i .. p_j


def make_window(instance: Instance, walk: np.ndarray, i: int, j: int, params: Params,
                length_now: float) -> Window:
    seg = walk[i: j + 1]
    lo, hi = seg.min(axis=0) - params.margin, seg.max(axis=0) + params.margin
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [instance.width - 1, instance.height - 1])
    reach = sweep_reach(instance.m, instance.moves)  # every cell a step sweeps lies within it
    clo = np.maximum(lo - reach, 0)
    chi = np.minimum(hi + reach, [instance.width - 1, instance.height - 1])
    cw, ch = int(chi[0] - clo[0] + 1), int(chi[1] - clo[1] + 1)
    wy, wq = kept_weights(instance, walk, i, j)
    ys, xs = slice(int(clo[1]), int(chi[1]) + 1), slice(int(clo[0]), int(chi[0]) + 1)
    wy_c = wy.reshape(instance.height, instance.width)[ys, xs]
    wq_c = None if wq is None else wq.reshape(instance.height, instance.width, 4)[ys, xs].reshape(-1)
    mask = np.zeros((ch, cw), dtype=bool)
    mask[int(lo[1] - clo[1]): int(hi[1] - clo[1]) + 1, int(lo[0] - clo[0]): int(hi[0] - clo[0]) + 1] = True
    steps = np.diff(walk, axis=0)
    kept_len = float(np.hypot(*steps[:i].T).sum() + np.hypot(*steps[j:].T).sum())
    win_len = length_now - kept_len
    budget = min(instance.eps_length - kept_len, win_len + params.windows(instance.moves)[3])
    turns = allowed_turns(instance.moves, instance.eps_smoothness)
    a_in = heading_of(walk[i - 1], walk[i]) if i > 0 else None
    ends = None
    if j < len(walk) - 1:
        a_out = heading_of(walk[j], walk[j + 1])
        ends = [b for b in headings(instance.moves) if a_out in turns[b]]
    off = (int(clo[0]), int(clo[1]))
    # the zones of the crop (every cell a step between region cells touches lies in the crop)
    no_fly = tuple((x - off[0], y - off[1]) for x, y in instance.no_fly
                   if clo[0] <= x <= chi[0] and clo[1] <= y <= chi[1])
    sub = Instance(name=f"{instance.name}[{i}:{j}]", weights=wy_c, start=(int(walk[i][0] - off[0]),
                   int(walk[i][1] - off[1])), goal=(int(walk[j][0] - off[0]), int(walk[j][1] - off[1])),
                   fov=instance.fov, eps_length=float(budget), eps_smoothness=instance.eps_smoothness,
                   moves=instance.moves, no_fly=no_fly)
    return Window(sub, off, a_in, ends, mask, wy_c.ravel(), wq_c, wy, win_len)


def solve_window(win: Window, seconds: float, max_arcs: int, beat: float, proven: list | None = None):
    """Best sub-walk ``p_i -> p_j`` of the window (points in the full grid), or None.

    The model is :func:`cbpp_opt.engines.walk_model.build_walk_model`'s, the one of ``milp`` (flow
    on the restricted time graph, entry links, exit links on 4 moves, quarter cells on 8 moves), with
    the marginal weights ``wy``, ``wq`` and the tie-break ``LAMBDA`` per unit length. Only sub-walks
    whose marginal coverage exceeds ``beat`` (the current window's) are of interest, so
    :func:`~cbpp_opt.engines.walk_model.solve_highs` gets it as its objective bound and HiGHS prunes
    every node that cannot beat it: a window that cannot be improved is proven so quickly. Appends
    True to ``proven`` when the window was solved to the end (the result is then its optimum, or
    None: nothing beats ``beat``).
    """
    sub = win.sub
    # the window's seconds cover its set-up too: the graph, the model, and HiGHS's presolve, which
    # keeps to the time limit only loosely (a graph it would not get through in time is left
    # unsolved; measured: windows of 24,000 to 75,000 arcs overran 1 s by up to 0.8 s before)
    deadline = Deadline(seconds)
    tg, _ = guarded_time_graph(sub, deadline, max_states=MAX_STATES, max_arcs=None,
                               start_heading=win.start_heading, end_headings=win.end_headings,
                               mask=win.mask)
    if tg is None:
        return None
    if not tg.feasible:
        if proven is not None:
            proven.append(True)
        return None
    if tg.n_arcs > max_arcs:
        return None
    model = build_walk_model(sub, tg, weights=win.wy, quarter_weights=win.wq, length_penalty=LAMBDA)
    out = solve_highs(model, time_limit=deadline.remaining(), objective_bound=beat + 1e-7,
                      mip_abs_gap=1e-8)
    if out.x is not None:
        try:
            pts = np.asarray(walk_of(model, out.x), dtype=np.int64)
        except TrailError:
            return None  # (cannot happen: the time graph is acyclic) left unsolved
    if out.finished and proven is not None:
        proven.append(True)  # solved to the end: optimal, or proven unable to beat the bound
    return None if out.x is None else pts + np.asarray(win.offset)


# --- the search -------------------------------------------------------------------------------------------

class _Search:
    """The state of one solve: the current walk, the best walk and the counters."""

    def __init__(self, instance: Instance, params: Params, rng, deadline: Deadline, walk, cov):
        self.instance, self.params, self.rng, self.deadline = instance, params, rng, deadline
        self.W_total = float(np.sum(instance.weights))
        self.walk, self.cov = walk, cov
        self.length = evaluate(instance, walk).length
        self.counts = dict(windows=0, improved=0, shortened=0, enumerated=0, milps=0, unsolved=0,
                           kicks=0)
        self.stopped = False
        self.w_min, self.top, self.w_top, _ = params.windows(instance.moves)
        self.top0 = self.top

    def lengths(self) -> list[int]:
        """Window lengths of one pass: ``window_min`` grown by ``window_grow`` up to the longest,
        ``self.top`` (``window_max`` at first) or half the walk if more than ``window_min`` (the
        whole walk once ``self.top`` has grown past ``window_max``); a walk of at most
        ``window_min`` steps is one window (the full problem on its region), a walk of none the
        window of length 0."""
        p = self.params
        n = len(self.walk) - 1
        if n == 0:  # the walk has not left S (S = G): one window, p_0 .. p_0, the problem within its
            return [0]  # budget (length 0 plus slack_max), from which the walk can grow
        w_min = self.w_min
        # the first passes stop at half the walk; growth past a proven local optimum may reach the
        # whole walk (on small instances, the full problem on the walk's region)
        cap = n if self.top > self.top0 else max(w_min, math.ceil(n / 2))
        top = max(1, n if n <= w_min else min(self.top, cap))
        out, L = [], min(w_min, top)
        while True:
            out.append(L)
            if L >= top:
                return out
            L = min(top, max(L + 1, int(math.ceil(L * p.window_grow))))

    def window(self, i: int, j: int, noise=None):
        """The best sub-walk of window ``i..j`` beating the current one (None if none), or
        TOO_BIG when it was left unsolved (too many states and too many arcs, or out of time).
        ``noise``: factors of the cells' and quarters' marginal weights over the whole grid; then
        any sub-walk will do (a kick), the best under the scaled weights, by enumeration only."""
        p = self.params
        win = make_window(self.instance, self.walk, i, j, p, self.length)
        beat = self.cov - (self.W_total - float(win.wy_full.sum())) - LAMBDA * win.length_now
        if noise is not None:
            ox, oy = win.offset
            yy, xx = np.mgrid[0:win.sub.height, 0:win.sub.width]
            cells = ((yy + oy) * self.instance.width + xx + ox).ravel()
            win = dataclasses.replace(
                win, wy=win.wy * noise[0][cells],
                wq=None if win.wq is None else win.wq * noise[1].reshape(-1, 4)[cells].ravel())
            beat = -math.inf
        piece = TOO_BIG
        if j - i <= p.enum_steps:
            piece = enumerate_window(win, p.enum_states, beat, LAMBDA)
            self.counts["enumerated"] += piece is not TOO_BIG
        # a window of more than half the walk is nearly the full problem: no sub-MILP for it
        if piece is TOO_BIG and noise is None and 2 * (j - i) <= len(self.walk) - 1:
            seconds = min(p.sub_time_limit, self.deadline.remaining())
            if seconds > 0:
                self.counts["milps"] += 1
                proven: list = []
                piece = solve_window(win, seconds, p.max_arcs, beat, proven)
                if piece is None and not proven:
                    piece = TOO_BIG
        return piece

    def splice(self, i: int, j: int, piece) -> bool:
        """Put ``piece`` in place of ``p_i .. p_j`` if the evaluator finds the walk feasible and
        better, or as good and shorter."""
        new = np.concatenate([self.walk[:i], piece, self.walk[j + 1:]])
        m = evaluate(self.instance, new)
        better = m.coverage > self.cov + 1e-9
        shorter = m.coverage >= self.cov - 1e-9 and m.length < self.length - 1e-9
        if m.feasible and (better or shorter):
            self.walk, self.cov, self.length = new, m.coverage, m.length
            self.counts["improved" if better else "shortened"] += 1
            return True
        return False

    def descend(self, first: list[int] | None = None) -> bool:
        """Improve the current walk window by window until no window improves it.

        A pass takes the lengths of :meth:`lengths` in increasing order and, at each length, every
        window start in a random order (starts beyond the end of a walk that got shorter are
        skipped); an accepted window does not end the pass. Passes repeat until one accepts
        nothing. Returns True if that pass solved every window (a proven local optimum: every
        window of length at most the longest is contained in a longest one), False if the time or
        the window count ran out or some window was left unsolved. ``first``: the lengths of the
        first pass only (the walk is a proven local optimum for the others already)."""
        p = self.params
        while True:
            solved_all, moved = True, False
            for L in (self.lengths() if first is None or len(self.walk) == 1 else first):
                for i in self.rng.permutation(max(len(self.walk) - L, 1)):
                    i = int(i)
                    if i + L > len(self.walk) - 1:
                        continue
                    if self.deadline.expired() or self.counts["windows"] >= p.max_iters:
                        self.stopped = self.deadline.expired()
                        return False
                    self.counts["windows"] += 1
                    piece = self.window(i, i + L)
                    if piece is TOO_BIG:
                        self.counts["unsolved"] += 1
                        solved_all = False
                    elif piece is not None and self.splice(i, i + L, piece):
                        moved = True
            first = None
            if not moved:
                return solved_all

    def kick(self) -> bool:
        """Re-route a random window of ``kick_steps`` steps by the best sub-walk under marginal
        weights scaled by independent uniform factors in ``[0, 1)``; accepted whatever its coverage
        (if feasible). Returns whether the walk changed."""
        n = len(self.walk) - 1
        L = min(self.params.kick_steps, n)
        if L < 1:
            return False
        i = int(self.rng.integers(0, n - L + 1))
        j = i + L
        size = self.instance.width * self.instance.height
        noise = self.rng.random(size), self.rng.random(4 * size)
        self.counts["kicks"] += 1
        piece = self.window(i, j, noise)
        if piece is None or piece is TOO_BIG:
            return False
        new = np.concatenate([self.walk[:i], piece, self.walk[j + 1:]])
        m = evaluate(self.instance, new)
        if not m.feasible:
            return False
        self.walk, self.cov, self.length = new, m.coverage, m.length
        return True


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    walk, cov, proof, notes = start_walk(instance, params, rng, deadline)
    if walk is None:
        if proof is not None:
            return MethodOutput(INFEASIBLE, None, message=proof)
        return MethodOutput(TIME_LIMIT if deadline.expired() else NOT_FOUND, None,
                            message="no feasible start walk found")
    s = _Search(instance, params, rng, deadline, walk, cov)
    proven = s.descend()
    names = [n.strip() for n in params.start_methods.split(",")]
    if (not proven and not s.stopped and "abe" in names
            and instance.width * instance.height < params.abe_min_cells):
        # the cheap starts did not reach a proven local optimum: start from abe after all
        late, late_cov, _, late_notes = start_walk(
            instance, dataclasses.replace(params, start_methods="abe", abe_min_cells=0), rng, deadline)
        if late is not None and late_cov > s.cov + 1e-9:
            s.walk, s.cov, s.length = late, late_cov, evaluate(instance, late).length
            notes.append(late_notes[-1] + " (after an unproven descent)")
            proven = s.descend()
    # grow the longest window while each level is a proven local optimum and time is left
    while (proven and s.top < s.w_top and not s.stopped and not deadline.expired()
           and s.counts["windows"] < params.max_iters):
        before = s.lengths()
        s.top += 1
        if s.lengths() == before:  # half the walk caps it already
            break
        walk_before = s.walk
        if not s.descend([L for L in s.lengths() if L not in before]):
            s.top = int(before[-1])
            proven = s.walk is walk_before  # unchanged: still proven for the level before
            break
    best, best_cov, best_proven, best_top = s.walk, s.cov, proven, s.lengths()[-1]
    fails = rounds = 0
    while (rounds < params.kick_rounds and fails < params.kick_patience and not s.stopped
           and s.counts["windows"] < params.max_iters):
        rounds += 1
        s.walk, s.cov, s.length = best, best_cov, evaluate(instance, best).length
        if not s.kick():
            fails += 1
            continue
        proven = s.descend()
        if s.cov > best_cov + 1e-9:
            best, best_cov, best_proven, best_top, fails = s.walk, s.cov, proven, s.lengths()[-1], 0
        else:
            fails += 1
    c = s.counts
    status = TIME_LIMIT if s.stopped else FEASIBLE
    msg = (f"start {notes[-1]}; {c['windows']} windows ({c['enumerated']} enumerated, {c['milps']} "
           f"sub-MILPs, {c['unsolved']} unsolved): {c['improved']} improved, {c['shortened']} "
           f"shortened; {rounds} kick rounds; local optimum "
           f"{f'proven (windows of up to {best_top} steps)' if best_proven else 'not proven'}; "
           f"coverage {cov:.6g} -> {best_cov:.6g}")
    return MethodOutput(status, best.tolist(), message=msg)
