"""``abe``: the action-based-encoding genetic algorithm (paper section 3, Table I), 4-lattice.

A chromosome is a string of actions R, U, L, D (stored as ``int8`` codes 0, 1, 2, 3, so that the
opposite of ``a`` is ``(a + 2) % 4``). It is an *organised path* (section 3.1): ``#R - #L = x_g - x_s``
and ``#U - #D = y_g - y_s``, so the walk from S always ends at G; besides, every cell it visits lies in
the area and, on an instance with no-fly zones, no step touches a zone
([contract, section 8][contract-8]; the steps of :func:`cbpp_opt.zones.instance_steps`):
:func:`inside` is that one check. Every operator returns organised paths that pass it: a candidate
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

The seven operators (section 3.2, Fig. 5), each a pure function ``op(ctx, parents, rng)``:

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

from cbpp_opt.evaluate import lattice_batch
from cbpp_opt.instance import Instance
from cbpp_opt.runtime import Deadline, Interval, MethodOutput, param
from cbpp_opt.status import FEASIBLE, NOT_FOUND
from . import ga
from cbpp_opt.zones import instance_steps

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


def inside(ctx: Context, chrom: np.ndarray) -> bool:
    """The walk stays inside the area and, with no-fly zones, no step touches one: the one check
    every operator's retry and rejection applies (module docstring)."""
    if len(chrom) == 0:
        return True
    if ctx.next_cell is not None:
        # step by step through the table: a few microseconds on the short walks of a retry loop,
        # where numpy's per-call overhead would dominate
        table, n = memoryview(ctx.next_cell), ctx.width * ctx.height
        c = int(ctx.start[1]) * ctx.width + int(ctx.start[0])
        for a in chrom.tolist():
            c = table[a * n + c]
            if c < 0:
                return False
        return True
    z = np.cumsum(CSTEPS[chrom])  # complex x + iy: one cumulative sum for both coordinates
    x, y = z.real, z.imag
    sx, sy = int(ctx.start[0]), int(ctx.start[1])
    return bool(x.min() >= -sx and x.max() < ctx.width - sx
                and y.min() >= -sy and y.max() < ctx.height - sy)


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


def _retry(ctx: Context, parent: np.ndarray, make) -> np.ndarray:
    """``make()`` until it gives a chromosome that passes :func:`inside`, at most ``max_tries``
    times."""
    for _ in range(ctx.max_tries):
        child = make()
        if child is not None and inside(ctx, child):
            return child
    return parent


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
        c = _insert_pair(ctx, a, R if rng.random() < 0.5 else U, rng)
        a = a if c is None else c
    return a


# --- the seven operators (section 3.2) ---------------------------------------------------------------

def reversion(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 2:
        return [[a]]

    def make():
        i, j = sorted(rng.choice(len(a), size=2, replace=False))
        c = a.copy()
        c[i: j + 1] = a[i: j + 1][::-1]
        return c
    return [[_retry(ctx, a, make)]]


def inversion(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 2 or np.all(a == a[0]):
        return [[a]]

    def make():
        i, j = rng.choice(len(a), size=2, replace=False)
        if a[i] == a[j]:
            return None
        c = a.copy()
        c[i], c[j] = a[j], a[i]
        return c
    return [[_retry(ctx, a, make)]]


def crossover(ctx: Context, parents, rng):
    a, b = parents
    pa, pb = positions(ctx, a), positions(ctx, b)
    ca = pa[:, 0] + ctx.width * pa[:, 1]
    cb = pb[:, 0] + ctx.width * pb[:, 1]
    i, j = np.nonzero(ca[:, None] == cb[None, :])
    ok = ~(((i == 0) & (j == 0)) | ((i == len(a)) & (j == len(b))))
    i, j = i[ok], j[ok]
    if i.size == 0:
        return [[a], [b]]
    k = int(rng.integers(i.size))
    i, j = int(i[k]), int(j[k])
    return [[np.concatenate([a[:i], b[j:]])], [np.concatenate([b[:j], a[i:]])]]


def _insert_pair(ctx: Context, a: np.ndarray, first: int, rng) -> np.ndarray | None:
    def make():
        i, j = sorted(rng.integers(0, len(a) + 1, size=2).tolist())
        x, y = (first, first + 2) if rng.random() < 0.5 else (first + 2, first)
        return np.concatenate((a[:i], [x], a[i:j], [y], a[j:])).astype(np.int8)
    c = _retry(ctx, None, make)
    return c


def add_ud(ctx: Context, parents, rng):
    (a,) = parents
    c = _insert_pair(ctx, a, U, rng)
    return [[a if c is None else c]]


def add_rl(ctx: Context, parents, rng):
    (a,) = parents
    c = _insert_pair(ctx, a, R, rng)
    return [[a if c is None else c]]


def improvement(ctx: Context, parents, rng):
    (a,) = parents
    cands = []
    for _ in range(ctx.tries):
        c = _insert_pair(ctx, a, R if rng.random() < 0.5 else U, rng)
        if c is not None:
            cands.append(c)
    return [cands + [a]]


def deletion(ctx: Context, parents, rng):
    (a,) = parents
    cnt = np.bincount(a.astype(np.int64), minlength=4)
    axes = [x for x in (R, U) if cnt[x] and cnt[x + 2]]
    if not axes:
        return [[a]]
    where = [np.flatnonzero(a == x) for x in range(4)]
    cands = []
    for _ in range(ctx.tries):
        def make():
            x = axes[int(rng.integers(len(axes)))]
            # arr[rng.integers(len(arr))] is the draw of rng.choice(arr), without its overhead
            i = where[x][rng.integers(len(where[x]))]
            j = where[x + 2][rng.integers(len(where[x + 2]))]
            lo, hi = (i, j) if i < j else (j, i)
            return np.concatenate((a[:lo], a[lo + 1:hi], a[hi + 1:]))
        c = _retry(ctx, None, make)
        if c is not None:
            cands.append(c)
    return [cands + [a]]


OPERATORS = ga.registry(
    ga.Operator("reversion", reversion),
    ga.Operator("inversion", inversion),
    ga.Operator("crossover", crossover, arity=2),
    ga.Operator("add_ud", add_ud),
    ga.Operator("add_rl", add_rl),
    ga.Operator("improvement", improvement),
    ga.Operator("deletion", deletion),
)


# --- the problem as the GA sees it -------------------------------------------------------------------

class ABEProblem:
    def __init__(self, instance: Instance, ctx: Context, params: Params):
        self.instance, self.ctx, self.params = instance, ctx, params

    def key(self, chrom) -> bytes:
        return np.asarray(chrom, dtype=np.int8).tobytes()

    def score(self, chroms):
        n = max(len(c) for c in chroms)
        codes = np.full((len(chroms), n + 1), PAD, dtype=np.int64)
        for i, c in enumerate(chroms):
            codes[i, 1: len(c) + 1] = c
        pts = self.ctx.start + np.cumsum(STEPS_PAD[codes], axis=1)  # padded by the last point
        bm = lattice_batch(self.instance, pts)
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
