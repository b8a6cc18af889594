"""``abe``: the action-based-encoding genetic algorithm (paper section 3, Table I), 4-lattice.

A chromosome is a string of actions R, U, L, D (stored as ``int8`` codes 0, 1, 2, 3, so that the
opposite of ``a`` is ``(a + 2) % 4``). It is an *organised path* (section 3.1): ``#R - #L = x_g - x_s``
and ``#U - #D = y_g - y_s``, so the walk from S always ends at G; besides, every cell it visits lies in
the area and, on an instance with no-fly zones, no step touches a zone
([contract, section 8][contract-8]; the steps of :func:`cbpp_opt.zones.instance_steps`):
:func:`inside_all` is that one check, on a whole batch (:func:`inside` on one chromosome). Every operator returns organised paths that pass it: a candidate
that fails it is rejected and the operator tries again, at most ``max_tries`` times, then returns
the parent unchanged. (Crossover needs no check: its children are made of the steps of its
parents.) Fitness is eq. 12 on the evaluator's figures (:func:`lattice_batch`, one batch per
generation); selection, Adaptive Pursuit (eq. 14-15) and the rise ``f_R`` (eq. 13) are in
:mod:`cbpp_opt.engines.ga`.

Initial population (section 3.1, "random organised paths"): the net moves to G plus ``k`` random
opposite pairs, ``k`` uniform in ``0 .. floor((eps_l - d_min) / 2)`` (the pairs the length budget
allows, at most the number of cells, see :func:`initial_population`; ``init_pairs_max`` caps it),
each pair U/D or R/L with probability 1/2. The paper does not say how the actions are ordered; here
they are drawn one by one from the multiset, avoiding an immediate reversal (which breaks any
``eps_s < pi``) whenever another action remains. A draw that fails :func:`inside` is retried
``max_tries`` times, then replaced by a random shortest walk (a shuffle of the net moves, which
never leaves the S-G bounding box).

With no-fly zones ``d_min`` is the shortest walk around them (:attr:`Instance.d_min`), which
needs ``(d_min - |G - S|_1) / 2`` opposite pairs besides the net moves: a draw has those and ``k``
more. Its first chromosome is the shortest smooth walk around the zones
(:func:`cbpp_opt.engines.ga.zone_free_walk`: feasible whenever a feasible walk exists), and a draw
that still touches a zone after ``max_tries`` is replaced by that walk with ``k`` random pairs
inserted (each as ``add_ud`` / ``add_rl`` would, with their rejection), not by a shuffle of the net
moves. When the zones leave no walk from S to G the result is ``not_found`` without a path.

The seven operators (section 3.2, Fig. 5) each work on all their applications of a generation at
once (``OPERATORS[name].apply(ctx, parents, rng)``, ``parents`` the list of first parents, and of
second ones for crossover; ``OPERATORS[name].fn`` is one application): the chromosomes are packed
into one padded array of action codes (:func:`pack`), positions are drawn for every row together,
the candidates are built by index arithmetic, and :func:`inside_all` checks them all in one pass.
The six that retry are generators that yield their draws, which :func:`retry_all` answers for all
of them at once (the engine serves a generation's operators together: every task's first two
tries, then the remaining tries of the tasks still open; the first passing try of a task is the
one the one-at-a-time rule would take). Each operator's meaning is the paper's:

- ``reversion``: reverse the actions between two random positions (inclusive).
- ``inversion``: exchange two random, different actions.
- ``crossover``: two parents that visit a common cell (other than both at S or both at G) exchange
  the parts after it, at a random such intersection; two children. Parents with no intersection are
  returned unchanged.
- ``add_ud`` / ``add_rl``: insert a U and a D (an R and an L) at two random positions.
- ``improvement``: ``improvement_tries`` random pair insertions (U/D or R/L at random); the offspring
  is the best of them if it beats the parent, else the parent.
- ``deletion``: ``improvement_tries`` random removals of one U and one D (or R and L); the offspring
  is the best of them if it beats the parent, else the parent ("deletes a pair ... to increase the
  fitness").

Status rule (shared by every heuristic, see :mod:`cbpp_opt.engines.ga`): the best feasible path
ever evaluated, status ``feasible`` (``time_limit`` if the limit stopped the run); without one, the
best (infeasible) path with status ``time_limit`` if the limit stopped the run, else
``not_found`` and a message starting "no feasible path found"; ``error`` only for a crash.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..evaluate import lattice_batch
from ..instance import Instance
from ..runtime import Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, NOT_FOUND
from ..engines import ga
from ..zones import instance_steps

R, U, L, D = 0, 1, 2, 3
STEPS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)
CSTEPS = np.array([1, 1j, -1, -1j])
PAD = 4  #: padding code of a batch: the zero step
STEPS_PAD = np.vstack([STEPS, [[0, 0]]])
LETTERS = "RULD"
_ACTION = {(1, 0): R, (0, 1): U, (-1, 0): L, (0, -1): D}


@dataclass(frozen=True)
class Params(ga.GAParams):
    """ABE parameters: the shared GA ones (paper Table I defaults) and ABE's own."""

    #: retries of an operator whose candidate leaves the area (or touches a no-fly zone)
    max_tries: int = param(20, Interval(1))
    #: cap on initial opposite pairs; -1 means what eps_l allows
    init_pairs_max: int = param(-1, Interval(-1, text="must be -1 (what eps_l allows) or >= 0"))


@dataclass(frozen=True)
class Context(ga.GAContext):
    """The read-only problem data the operators need."""

    max_tries: int = 20
    #: with no-fly zones, ``next_cell[a * width * height + c]``: the cell (``y * width + x``)
    #: action ``a`` leads to from cell ``c``, -1 where the step is closed (it leaves the area or
    #: touches a zone: :func:`cbpp_opt.zones.instance_steps`); None without zones
    next_cell: np.ndarray | None = None

    @classmethod
    def of(cls, instance: Instance, params: Params) -> "Context":
        return cls(**cls.fields_of(instance, params), max_tries=params.max_tries,
                   next_cell=next_cells(instance) if instance.no_fly else None)


def next_cells(instance: Instance) -> np.ndarray:
    """:attr:`Context.next_cell` of an instance (the open steps of headings 0, 2, 4, 6: R, U, L,
    D)."""
    w, n = instance.width, instance.width * instance.height
    ok = instance_steps(instance)[::2].reshape(4, n)
    offset = np.array([1, w, -1, -w])[:, None]
    return np.where(ok, np.arange(n) + offset, -1).ravel()


# --- chromosome helpers ------------------------------------------------------------------------------

def positions(ctx: Context, chrom: np.ndarray) -> np.ndarray:
    """The visited cells, S first, (len + 1, 2)."""
    pts = np.empty((len(chrom) + 1, 2), dtype=np.int64)
    pts[0] = ctx.start
    if len(chrom):
        pts[1:] = ctx.start + np.cumsum(STEPS[chrom], axis=0)
    return pts


def pack(chroms) -> tuple[np.ndarray, np.ndarray]:
    """A batch of chromosomes as one ``(m, L + 1)`` array of codes padded by :data:`PAD` (at least
    one pad each, so that every row can be read one place past its end) and their lengths."""
    lens = np.fromiter(map(len, chroms), dtype=np.int64, count=len(chroms))
    width = (int(lens.max()) if len(chroms) else 0) + 1
    codes = np.full((len(chroms), width), PAD, dtype=np.int8)
    if lens.any():
        codes[np.arange(width) < lens[:, None]] = np.concatenate(chroms)
    return codes, lens


def unpack(codes: np.ndarray, lens: np.ndarray) -> list[np.ndarray]:
    return [row[:n].copy() for row, n in zip(codes, lens.tolist())]


#: an action's step as one integer, ``dx + dy * 2**32`` (:func:`_walk`; PAD is the zero step)
_STEP_CODE = np.array([1, 1 << 32, -1, -(1 << 32), 0], dtype=np.int64)


def _walk(ctx: Context, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cell ``(x, y)`` after each step of every row of a padded batch, two (m, L) arrays.
    One cumulative sum over the whole batch, of both coordinates at once (numpy's cumulative
    sum along short rows costs a call per row), each row then set back to start at S."""
    m, n = codes.shape
    run = np.take(_STEP_CODE, codes).ravel().cumsum().reshape(m, n)
    run[1:] -= run[:-1, -1:].copy()
    dy = (run + (1 << 31)) >> 32
    return run - (dy << 32) + int(ctx.start[0]), dy + int(ctx.start[1])


def inside_all(ctx: Context, codes: np.ndarray) -> np.ndarray:
    """:func:`inside` of every row of a padded batch (:func:`pack`) at once, (m,) bool."""
    if codes.shape[1] == 0:
        return np.ones(len(codes), dtype=bool)
    x, y = _walk(ctx, codes)
    if ctx.next_cell is None:  # as unsigned, a negative coordinate is out of range too
        return ((x.view(np.uint64) < ctx.width) & (y.view(np.uint64) < ctx.height)).all(axis=1)
    # with zones, the step table says it all (a step out of the area is closed too); the cell
    # before each step is clipped only where an earlier closed step has already failed the row
    n = ctx.width * ctx.height
    before = np.empty_like(x)
    before[:, 0] = int(ctx.start[1]) * ctx.width + int(ctx.start[0])
    np.clip(y[:, :-1] * ctx.width + x[:, :-1], 0, n - 1, out=before[:, 1:])
    real = codes != PAD
    nxt = ctx.next_cell[np.where(real, codes.astype(np.int64) * n + before, 0)]
    return ((nxt >= 0) | ~real).all(axis=1)


def inside(ctx: Context, chrom: np.ndarray) -> bool:
    """The walk stays inside the area and, with no-fly zones, no step touches one: the one check
    every operator's retry and rejection applies (module docstring; :func:`inside_all` on a
    batch of one)."""
    return bool(inside_all(ctx, pack([chrom])[0])[0])


def is_organised(ctx: Context, chrom: np.ndarray) -> bool:
    """Net moves reach G (the paper's organised path) and the walk passes :func:`inside` (the
    area, and no zone)."""
    c = np.bincount(np.asarray(chrom, dtype=np.int64), minlength=4)
    net = np.array([c[R] - c[L], c[U] - c[D]])
    return bool(np.array_equal(net, ctx.goal - ctx.start)) and inside(ctx, chrom)


def from_letters(text: str) -> np.ndarray:
    return np.array([LETTERS.index(ch) for ch in text], dtype=np.int8)


def to_letters(chrom: np.ndarray) -> str:
    return "".join(LETTERS[a] for a in chrom)


#: most actions drawn in one round of :func:`_retry` (tasks x tries x chromosome length)
_DRAW_CELLS = 1 << 18


def _retry(ctx: Context, m: int, width: int, make) -> list:
    """For each of ``m`` tasks, the first of up to ``max_tries`` independent draws that passes
    :func:`inside`, else None (the retry rule of the module docstring). ``make(todo)`` draws one
    candidate for each entry of the index array ``todo`` (tasks repeat, once per try):
    ``(codes, lens, made)``, a padded batch and whether each draw made a candidate at all;
    ``width`` is about the length of a candidate. :func:`retry_all` with one request."""
    return retry_all(ctx, [(m, width, make)])[0]


def retry_all(ctx: Context, requests: list) -> list[list]:
    """:func:`_retry` of several requests ``(m, width, make)`` at once (the operators of a
    generation: :func:`cbpp_opt.engines.ga.evolve` serves them together), one :func:`inside_all`
    pass a round for all of them. The first two tries of every task are drawn together, then the
    remaining tries of the tasks still open, in rounds of at most :data:`_DRAW_CELLS` actions: the
    first passing draw of a task is the same whether its later draws are made or not, so this is
    the one-task-at-a-time rule, with the Python work per round, not per task."""
    out = [[None] * m for m, _, _ in requests]
    todo = [np.arange(m) for m, _, _ in requests]
    left = ctx.max_tries
    first = True  # most tasks pass at their first or second try: those two first, the rest later
    while left:
        live = [n for n, t in enumerate(todo) if t.size]
        if not live:
            break
        cells = sum(todo[n].size * max(requests[n][1], 1) for n in live)
        tries = int(min(left, 2 if first else max(1, _DRAW_CELLS // cells)))
        first = False
        left -= tries
        made = [requests[n][2](np.repeat(todo[n], tries)) for n in live]
        if len(made) == 1:
            ok = inside_all(ctx, made[0][0])
        else:  # one padded batch of every request's draws
            codes = np.full((sum(len(c) for c, _, _ in made), max(c.shape[1] for c, _, _ in made)),
                            PAD, dtype=np.int8)
            at = 0
            for c, _, _ in made:
                codes[at: at + len(c), : c.shape[1]] = c
                at += len(c)
            ok = inside_all(ctx, codes)
        at = 0
        for n, (codes, lens, fine) in zip(live, made):
            good = (fine & ok[at: at + len(codes)]).reshape(todo[n].size, tries)
            at += len(codes)
            hit = good.any(axis=1)
            pick = np.flatnonzero(hit) * tries + np.argmax(good[hit], axis=1)
            got = out[n]
            for task, row, k in zip(todo[n][hit].tolist(), codes[pick], lens[pick].tolist()):
                got[task] = row[:k]  # a view of the round's array: chromosomes are never written to
            todo[n] = todo[n][~hit]
    return out


# --- initial population ------------------------------------------------------------------------------

def net_moves(ctx: Context) -> list[int]:
    dx, dy = (ctx.goal - ctx.start).tolist()
    return [R if dx > 0 else L] * abs(dx) + [U if dy > 0 else D] * abs(dy)


def random_organised(ctx: Context, n_pairs: int, rng: np.random.Generator) -> np.ndarray:
    """Net moves plus ``n_pairs`` random opposite pairs, ordered avoiding immediate reversals.

    Each action is drawn as ``rng.choice(4, p=allowed / allowed.sum())`` would draw it (one
    ``rng.random()`` against the normalised cumulative sums, the same floating-point steps), in
    plain Python: the same walks for a seed, ten times faster on long chromosomes."""
    counts = [int(c) for c in np.bincount(np.array(net_moves(ctx), dtype=np.int64), minlength=4)]
    for _ in range(n_pairs):
        a = R if rng.random() < 0.5 else U
        counts[a] += 1
        counts[a + 2] += 1
    out, last = [], -1
    for _ in range(sum(counts)):
        allowed = list(counts)
        total = sum(allowed)
        if last >= 0 and total > allowed[(last + 2) % 4]:
            total -= allowed[(last + 2) % 4]
            allowed[(last + 2) % 4] = 0
        cdf, acc = [], 0.0
        for c in allowed:
            acc += c / total
            cdf.append(acc)
        u = rng.random()
        a = sum(1 for c in cdf if c / acc <= u)
        counts[a] -= 1
        out.append(a)
        last = a
    return np.array(out, dtype=np.int8)


def initial_population(ctx: Context, instance: Instance, params: Params,
                       rng: np.random.Generator, deadline: Deadline | None = None) -> list[np.ndarray]:
    """The initial population (module docstring). The pairs are at most the number of cells: a
    walk of ``d_min + 2 cells`` steps can visit every cell (a depth-first tour of a spanning tree
    and back, then to G), so a longer initial walk cannot cover more, and an absurd budget
    (``eps_l = 1e6`` on 5x5) costs nothing. Stops early at the deadline (at least one chromosome).
    Empty when the no-fly zones leave no walk from S to G."""
    deadline = Deadline.of(deadline)
    pop, base, seed = [], 0, None
    if ctx.next_cell is not None:
        walk = ga.zone_free_walk(instance, 4, deadline)
        if walk is None:
            return []
        seed = actions_of(walk)
        pop.append(seed)
        # the pairs the way around the zones takes (d_min of the 4-move instance abe solves)
        base = (int(round(instance.d_min)) - len(net_moves(ctx))) // 2
    spare = instance.eps_length - instance.d_min
    cells = instance.width * instance.height
    # spare < 0 when the zones leave no walk within the budget: no pairs beyond the shortest
    k_max = (instance.width + instance.height if not math.isfinite(spare)
             else int(min(max(spare // 2, 0), cells)))
    if params.init_pairs_max >= 0:
        k_max = min(k_max, params.init_pairs_max)
    for _ in range(params.pop - len(pop)):
        if pop and deadline.expired():
            break
        k = int(rng.integers(0, k_max + 1))
        chrom = None
        for _ in range(params.max_tries):
            c = random_organised(ctx, base + k, rng)
            if inside(ctx, c):
                chrom = c
                break
            if deadline.expired():
                break
        if chrom is None:
            chrom = (rng.permutation(np.array(net_moves(ctx), dtype=np.int8)) if seed is None
                     else with_pairs(ctx, seed, k, rng, deadline))
        pop.append(chrom)
    return pop


def actions_of(cells) -> np.ndarray:
    """The actions of a 4-move walk given by its cells."""
    d = np.diff(np.asarray(cells, dtype=np.int64).reshape(-1, 2), axis=0)
    return np.array([_ACTION[int(dx), int(dy)] for dx, dy in d], dtype=np.int8)


def with_pairs(ctx: Context, a: np.ndarray, k: int, rng, deadline: Deadline) -> np.ndarray:
    """``a`` with ``k`` opposite pairs inserted one by one, each as ``add_ud`` / ``add_rl`` (U/D or
    R/L with probability 1/2) with their rejection: a pair that cannot be placed is skipped."""
    for _ in range(k):
        if deadline.expired():
            break
        c = _retry(ctx, *_insert_pairs(ctx, [a], np.array([R if rng.random() < 0.5 else U]), rng))[0]
        a = a if c is None else c
    return a


# --- the seven operators (section 3.2), each on all its applications of a generation ------------------

def _singles(chroms) -> list:
    return [[[c]] for c in chroms]


def _take(codes: np.ndarray, src: np.ndarray) -> np.ndarray:
    """Row-wise gather ``codes[r, src[r, t]]`` (``src`` within the rows)."""
    w = codes.shape[1]
    return codes.ravel()[src + w * np.arange(len(codes))[:, None]]


def _below(rng, high: np.ndarray) -> np.ndarray:
    """One uniform integer in ``0 .. high - 1`` per entry of ``high`` (all >= 1)."""
    return np.minimum((rng.random(len(high)) * high).astype(np.int64), high - 1)


def _two(rng, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two different uniform positions in ``0 .. n - 1`` per entry (all n >= 2), in order."""
    i = _below(rng, n)
    j = _below(rng, n - 1)
    j += j >= i
    return np.minimum(i, j), np.maximum(i, j)


def reversion(ctx: Context, parents, rng):
    (ps,) = parents
    codes, lens = pack(ps)
    rows = np.flatnonzero(lens >= 2)
    t = np.arange(codes.shape[1])

    def make(todo):
        r = rows[todo]
        lo, hi = (x[:, None] for x in _two(rng, lens[r]))
        src = np.where((t >= lo) & (t <= hi), lo + hi - t, t)  # the slice lo..hi reversed
        return _take(codes[r], src), lens[r], np.ones(len(r), dtype=bool)
    out = list(ps)
    for k, c in zip(rows.tolist(), (yield len(rows), codes.shape[1], make)):
        out[k] = ps[k] if c is None else c
    return _singles(out)


def inversion(ctx: Context, parents, rng):
    (ps,) = parents
    codes, lens = pack(ps)
    mixed = np.any((codes != codes[:, :1]) & (codes != PAD), axis=1)  # two different actions
    rows = np.flatnonzero((lens >= 2) & mixed)

    def make(todo):
        r = rows[todo]
        i, j = _two(rng, lens[r])
        c = codes[r]
        k = np.arange(len(r))
        ci, cj = c[k, i], c[k, j]
        c[k, i], c[k, j] = cj, ci
        return c, lens[r], ci != cj  # equal actions: a failed try, as one at a time
    out = list(ps)
    for k, c in zip(rows.tolist(), (yield len(rows), codes.shape[1], make)):
        out[k] = ps[k] if c is None else c
    return _singles(out)


#: most booleans of one chunk of crossover's "same cell" tables
_CROSS_CELLS = 1 << 22


def crossover(ctx: Context, parents, rng):
    """Each pair's common cells found at once (a table of "same cell" per pair of positions),
    in chunks of pairs of at most :data:`_CROSS_CELLS` entries."""
    a_s, b_s = parents
    ca, la = _cells(ctx, a_s, -1)
    cb, lb = _cells(ctx, b_s, -2)  # past the ends: no cell, and not each other's
    per = ca.shape[1] * cb.shape[1]
    step = max(1, _CROSS_CELLS // max(per, 1))
    out = []
    for lo in range(0, len(a_s), step):
        sl = slice(lo, lo + step)
        same = ca[sl, :, None] == cb[sl, None, :]
        r = np.arange(len(same))
        same[:, 0, 0] = False  # both at S
        same[r, la[sl], lb[sl]] = False  # both at G
        flat = same.reshape(len(same), -1)
        count = flat.sum(axis=1)
        pick = rng.integers(0, np.maximum(count, 1))  # the k-th common pair, in (i, j) order
        where = np.argmax(np.cumsum(flat, axis=1) > pick[:, None], axis=1)
        for n, (c, w) in enumerate(zip(count.tolist(), where.tolist())):
            a, b = a_s[lo + n], b_s[lo + n]
            if not c:
                out.append([[a], [b]])
                continue
            i, j = divmod(w, cb.shape[1])
            out.append([[np.concatenate([a[:i], b[j:]])], [np.concatenate([b[:j], a[i:]])]])
    return out


def _cells(ctx: Context, chroms, past: int) -> tuple[np.ndarray, np.ndarray]:
    """The visited cells (``y * width + x``) of a batch, (m, L + 1), ``past`` (negative: no
    cell) past each one's end, and the lengths. The two sides of a crossover take different
    ``past``: the padding of two walks shorter than the batch's longest is no common cell."""
    codes, lens = pack(chroms)
    x, y = _walk(ctx, codes[:, :-1])
    cells = np.empty(codes.shape, dtype=np.int64)
    cells[:, 0] = int(ctx.start[1]) * ctx.width + int(ctx.start[0])
    cells[:, 1:] = y * ctx.width + x
    cells[np.arange(codes.shape[1]) > lens[:, None]] = past
    return cells, lens


def _insert_pairs(ctx: Context, ps: list, first: np.ndarray, rng, copies: int = 1) -> tuple:
    """The retry request (:func:`retry_all`) of: for each parent ``ps[k]``, repeated ``copies``
    times (task ``k * copies + c``), an opposite pair (``first[task]`` = R or U and its opposite,
    in random order) inserted at two random places; its answer is None where every try
    failed."""
    codes, lens = pack(ps)
    if copies > 1:
        codes, lens = np.repeat(codes, copies, axis=0), np.repeat(lens, copies)

    def make(todo):
        n, f = lens[todo], first[todo]
        i = _below(rng, n + 1)
        j = _below(rng, n + 1)
        lo, hi = np.minimum(i, j), np.maximum(i, j) + 1  # a[:lo] + [x] + a[lo:hi-1] + [y] + ...
        flip = rng.random(len(todo)) < 0.5
        k = np.arange(len(todo))
        c = np.empty((len(todo), codes.shape[1] + 2), dtype=np.int8)
        keep = np.ones(c.shape, dtype=bool)
        keep[k, lo] = keep[k, hi] = False
        c[keep] = codes[todo].ravel()  # the parent's actions, in order, around the two places
        c[k, lo] = np.where(flip, f, f + 2)
        c[k, hi] = np.where(flip, f + 2, f)
        return c, n + 2, np.ones(len(todo), dtype=bool)
    return len(codes), codes.shape[1], make


def _add(ctx: Context, ps: list, first: int, rng):
    kids = yield _insert_pairs(ctx, ps, np.full(len(ps), first, dtype=np.int64), rng)
    return _singles([a if c is None else c for a, c in zip(ps, kids)])


def add_ud(ctx: Context, parents, rng):
    return (yield from _add(ctx, parents[0], U, rng))


def add_rl(ctx: Context, parents, rng):
    return (yield from _add(ctx, parents[0], R, rng))


def _groups(ps: list, cands: list, tries: int) -> list:
    """Per parent, its ``tries`` candidates that exist, then the parent (one group)."""
    return [[[c for c in cands[k * tries: (k + 1) * tries] if c is not None] + [a]]
            for k, a in enumerate(ps)]


def improvement(ctx: Context, parents, rng):
    (ps,) = parents
    first = np.where(rng.random(len(ps) * ctx.tries) < 0.5, R, U)
    return _groups(ps, (yield _insert_pairs(ctx, ps, first, rng, ctx.tries)), ctx.tries)


def deletion(ctx: Context, parents, rng):
    (ps,) = parents
    codes, lens = pack(ps)
    codes, lens = np.repeat(codes, ctx.tries, axis=0), np.repeat(lens, ctx.tries)  # task k*tries+c
    cnt = np.stack([np.sum(codes == x, axis=1) for x in range(4)], axis=1)
    axes = np.stack([(cnt[:, R] > 0) & (cnt[:, L] > 0), (cnt[:, U] > 0) & (cnt[:, D] > 0)], axis=1)
    rows = np.flatnonzero(axes.any(axis=1))

    def make(todo):
        r = rows[todo]
        both = axes[r].all(axis=1)  # one of the axes that has a pair, uniform
        x = np.where(both, rng.random(len(r)) < 0.5, axes[r, U]).astype(np.int64)  # R or U
        c = codes[r]
        k = np.arange(len(r))
        keep = np.ones(c.shape, dtype=bool)
        for code in (x, x + 2):  # a uniform occurrence of x and one of its opposite
            nth = _below(rng, cnt[r, code])
            keep[k, np.argmax(np.cumsum(c == code[:, None], axis=1) > nth[:, None], axis=1)] = False
        return c[keep].reshape(len(r), -1), lens[r] - 2, np.ones(len(r), dtype=bool)
    cands = [None] * len(codes)
    for k, c in zip(rows.tolist(), (yield len(rows), codes.shape[1], make)):
        cands[k] = c
    return _groups(ps, cands, ctx.tries)  # a parent without a pair: its group is itself


OPERATORS = ga.registry(
    ga.Operator("reversion", batch=reversion, serve=retry_all),
    ga.Operator("inversion", batch=inversion, serve=retry_all),
    ga.Operator("crossover", batch=crossover, arity=2),
    ga.Operator("add_ud", batch=add_ud, serve=retry_all),
    ga.Operator("add_rl", batch=add_rl, serve=retry_all),
    ga.Operator("improvement", batch=improvement, serve=retry_all),
    ga.Operator("deletion", batch=deletion, serve=retry_all),
)


# --- the problem as the GA sees it -------------------------------------------------------------------

class ABEProblem:
    def __init__(self, instance: Instance, ctx: Context, params: Params):
        self.instance, self.ctx, self.params = instance, ctx, params

    def key(self, chrom) -> bytes:
        return chrom.tobytes()  # chromosomes are int8 arrays

    def score(self, chroms):
        codes, _ = pack(chroms)
        x, y = _walk(self.ctx, codes[:, :-1])  # padded by the last point (G)
        pts = np.empty((len(codes), codes.shape[1], 2), dtype=np.int64)
        pts[:, 0] = self.ctx.start
        pts[:, 1:, 0], pts[:, 1:, 1] = x, y
        bm = lattice_batch(self.instance, pts, check=False)  # unit steps by construction
        inst, p = self.instance, self.params
        f = ga.penalised_fitness(bm.coverage, bm.length, bm.smoothness, inst.eps_length,
                                 inst.eps_smoothness, p.C_l, p.C_s)
        return f, bm.coverage, bm.feasible

    def path(self, chrom) -> list:
        return positions(self.ctx, chrom).tolist()


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    if tuple(instance.start) == tuple(instance.goal) and instance.eps_length < 2:
        return MethodOutput(FEASIBLE, [list(instance.start)], rise=1.0)
    ctx = Context.of(instance, params)
    problem = ABEProblem(instance, ctx, params)
    init = initial_population(ctx, instance, params, rng, deadline)
    if not init:
        return MethodOutput(NOT_FOUND, None, message=f"{ga.NO_FEASIBLE}: the no-fly zones leave no "
                                                     "walk from S to G")
    out = ga.evolve(problem, ctx, init, OPERATORS, params, rng, deadline)
    return ga.to_output(problem, out)
