"""``nbe``: the node-based-encoding genetic algorithm (paper section 4), any-angle.

A chromosome is an ``(n, 2)`` integer array of grid nodes (cell centres) ``S = v_1, ..., v_n = G``
joined by straight segments (Fig. 7); ``v_1`` and ``v_n`` are fixed, the others are variable, and
consecutive nodes differ (repeats are dropped after every operator). Every node lies in the area, so
the whole polyline does (the area is convex). Fitness is eq. 12 on the evaluator's exact figures
(:func:`cbpp_opt.evaluate.evaluate_batch`, one batch per generation, duplicates scored once); the
returned path is re-scored by the evaluator in any case; selection, Adaptive Pursuit (eq. 14-15) and
the rise (eq. 13) are shared with ABE in :mod:`cbpp_opt.engines.ga`.

Initial population (section 4: "a random number of intermediate nodes"): ``k`` uniform in
``1 .. n_nodes_max`` nodes drawn uniformly from the grid nodes ``v`` with ``|S v| + |v G| <= eps_l``
(the ellipse of the length budget; all nodes when it is infinite), visited in the order of their
projection on S->G so that the path is not a random zig-zag.

No-fly zones ([contract, section 8][contract-8]). No chromosome's polyline touches a zone:
:func:`touches_zone` is the one check, made on a whole batch of chromosomes at once
(:func:`cbpp_opt.zones.paths_blocked`). The
operators are unchanged; a candidate they make that touches a zone is rejected and the offspring
is its parent (``NBEProblem.reject``, applied by :func:`cbpp_opt.engines.ga.evolve` to the whole
generation before scoring), as when an operator cannot apply. The initial population draws its
nodes among the free ones; a drawn chromosome that touches a zone is drawn again (all of them at
once, at most :data:`INIT_TRIES` rounds) and is then the *seed*: the polyline through the cell
centres of the shortest smooth 8-move walk around the zones
(:func:`cbpp_opt.engines.ga.zone_free_walk`, its collinear runs merged), which is also the first
chromosome; it is feasible whenever a feasible lattice walk exists. When the zones leave no path
from S to G the result is ``not_found`` without a path. An instance without zones draws exactly
as before.

The shortest leg ``min_leg`` (the paper has none) is handled as the zones are: a candidate with
a leg shorter than it (:func:`inadmissible`) is rejected, and the initial population draws such a
chromosome again (at most :data:`INIT_TRIES` rounds; one still short stays, scored infeasible by
the evaluator). Consecutive nodes are distinct grid nodes, so with ``min_leg <= 1`` no chromosome
is rejected for it.

The paper only names its seven operators (Fig. 8, refs. 20, 25, 41); here each is defined exactly.
Each works on all its applications of a generation at once (``op(ctx, parents, rng)``,
``parents`` the list of first parents, and of second ones for crossover; ``OPERATORS[name].fn`` is
one application): the chromosomes are packed into one ``(m, N, 2)`` array padded by their last node
(:func:`pack`), the positions and offsets are drawn for every row together, the children are built
by index arithmetic, and repeats are dropped by :func:`clean_all` (:func:`clean` row by row).
"Interior" means ``v_2 .. v_{n-1}``; the "sharpest junction" is the interior node with the largest
turning angle (the one that sets ``f_s``, eq. 7). An operator that cannot apply (too few interior
nodes) returns the parent unchanged.

- ``crossover``: one-point crossover with independent cuts: ``i`` uniform in ``1 .. n_a - 1``,
  ``j`` uniform in ``1 .. n_b - 1``; children ``a[:i] + b[j:]`` and ``b[:j] + a[i:]`` (any two nodes
  can be joined by a straight segment, so no common node is needed).
- ``mutation``: one random interior node moves by a random non-zero offset in
  ``[-radius, radius]^2``, clipped to the area.
- ``deletion``: one random interior node is removed.
- ``repair_line``: straighten the sharpest junction: its node moves to the grid node nearest the
  midpoint of its two neighbours (halves rounded up); this shortens and smooths the path there.
- ``improvement``: ``improvement_tries`` candidates, each inserting a node into a random segment
  (its rounded midpoint plus a random offset in ``[-radius, radius]^2``, clipped); the offspring is
  the best of them if it beats the parent, else the parent.
- ``smooth``: corner cutting (Chaikin-like) at the sharpest junction: its node is replaced by the
  grid nodes nearest the midpoints of its two adjacent segments.
- ``swap``: two random interior nodes exchange their places in the sequence.

Status rule (shared by every heuristic, see :mod:`cbpp_opt.engines.ga`): the best feasible path
ever evaluated, status ``feasible`` (``time_limit`` if the limit stopped the run); without one, the
best (infeasible) path with status ``time_limit`` if the limit stopped the run, else
``not_found`` and a message starting "no feasible path found"; ``error`` only for a crash.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..evaluate import evaluate_batch, pad_paths, short_legs
from ..instance import Instance
from ..runtime import Deadline, Interval, MethodOutput, param
from ..status import NOT_FOUND
from ..engines import ga
from ..zones import paths_blocked

#: rounds of redrawing the initial chromosomes that touch a no-fly zone, before the seed walk
INIT_TRIES = 20


@dataclass(frozen=True)
class Params(ga.GAParams):
    """NBE parameters: the shared GA ones (paper Table I defaults) and NBE's own."""

    improvement_tries: int = 3  #: candidates tried by improvement (GAParams' range: >= 1)
    #: largest node offset of mutation and improvement (cells)
    radius: int = param(2, Interval(1))
    #: most intermediate nodes of an initial chromosome
    n_nodes_max: int = param(6, Interval(1))


@dataclass(frozen=True)
class Context(ga.GAContext):
    radius: int = 2

    @classmethod
    def of(cls, instance: Instance, params: Params) -> "Context":
        return cls(**cls.fields_of(instance, params), radius=params.radius)


# --- chromosome helpers ------------------------------------------------------------------------------

def clean(nodes: np.ndarray) -> np.ndarray:
    """Drop repeated consecutive nodes (S and G stay first and last)."""
    nodes = np.asarray(nodes, dtype=np.int64)
    keep = np.ones(len(nodes), dtype=bool)
    keep[1:] = np.any(nodes[1:] != nodes[:-1], axis=1)
    out = nodes[keep]
    if len(out) == 1 and len(nodes) > 1:  # S == G: keep both ends
        out = nodes[[0, -1]]
    return out


def is_valid(ctx: Context, c: np.ndarray) -> bool:
    c = np.asarray(c)
    return bool(c.ndim == 2 and c.shape[1] == 2 and len(c) >= 2
                and np.array_equal(c[0], ctx.start) and np.array_equal(c[-1], ctx.goal)
                and np.all((c[:, 0] >= 0) & (c[:, 0] < ctx.width) & (c[:, 1] >= 0) & (c[:, 1] < ctx.height))
                and (len(c) == 2 or np.all(np.any(c[1:] != c[:-1], axis=1))))


def pack(chroms) -> tuple[np.ndarray, np.ndarray]:
    """A batch of chromosomes as one ``(m, N, 2)`` array, each padded by repeating its last node
    (:func:`cbpp_opt.evaluate.pad_paths`), and their lengths."""
    return (pad_paths(chroms).astype(np.int64, copy=False),
            np.fromiter(map(len, chroms), dtype=np.int64, count=len(chroms)))


def _gather(nodes: np.ndarray, src: np.ndarray) -> np.ndarray:
    """Row-wise ``nodes[r, src[r, t]]``, (m, T, 2), sources clipped to the rows."""
    n = nodes.shape[1]  # one take from the flat rows: faster than nodes[rows, cols]
    return np.take(nodes.reshape(-1, 2), np.clip(src, 0, n - 1) + n * np.arange(len(nodes))[:, None],
                   axis=0)


def clean_all(nodes: np.ndarray, lens: np.ndarray) -> list[np.ndarray]:
    """:func:`clean` of every row of a padded batch (its first ``lens[r]`` nodes) at once; the
    chromosomes are views of one array (never written to: operators make new arrays)."""
    keep = np.ones(nodes.shape[:2], dtype=bool)
    moved = nodes[:, 1:] != nodes[:, :-1]  # by component: a reduction over an axis of 2 costs more
    keep[:, 1:] = moved[..., 0] | moved[..., 1]
    keep &= np.arange(nodes.shape[1]) < lens[:, None]
    count = keep.sum(axis=1)
    ends = (count == 1) & (lens > 1)  # S == G: keep both ends
    keep[ends, lens[ends] - 1] = True
    flat, bounds = nodes[keep], np.cumsum(count + ends).tolist()
    return [flat[a:b] for a, b in zip([0] + bounds[:-1], bounds)]  # slices: no per-row mask


def _below(rng, high: np.ndarray) -> np.ndarray:
    """One uniform integer in ``0 .. high - 1`` per entry of ``high`` (all >= 1)."""
    return np.minimum((rng.random(len(high)) * high).astype(np.int64), high - 1)


def _clip(ctx: Context, p: np.ndarray) -> np.ndarray:
    """Points ``(..., 2)`` clipped to the area."""
    return np.clip(p, 0, [ctx.width - 1, ctx.height - 1])


def _round(p: np.ndarray) -> np.ndarray:
    return np.floor(np.asarray(p, dtype=np.float64) + 0.5).astype(np.int64)


def _offsets(ctx: Context, rng, m: int) -> np.ndarray:
    """``m`` uniform non-zero offsets in ``[-radius, radius]^2`` (one draw each, no rejection
    loop), (m, 2)."""
    side = 2 * ctx.radius + 1
    i = _below(rng, np.full(m, side * side - 1))
    i += i >= (side * side) // 2  # skip the centre
    return np.stack([i % side - ctx.radius, i // side - ctx.radius], axis=1)


def turn_angles(c: np.ndarray) -> np.ndarray:
    """Turning angle (pi - theta) at each interior node, (n - 2,); on a padded batch
    ``(m, N, 2)``, (m, N - 2)."""
    d = np.diff(np.asarray(c, dtype=np.float64), axis=-2)
    a, b = d[..., :-1, :], d[..., 1:, :]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.arctan2(np.abs(cross), a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1])


def _sharpest(nodes: np.ndarray, lens: np.ndarray) -> np.ndarray:
    """The sharpest junction of each row (the first of the largest turning angles), all lens >= 3."""
    if not len(nodes):
        return np.zeros(0, dtype=np.int64)
    ang = turn_angles(nodes)
    ang[np.arange(ang.shape[1]) >= (lens - 2)[:, None]] = -1.0  # past the row's interior
    return 1 + np.argmax(ang, axis=1)


def touches_zone(instance: Instance, chroms) -> np.ndarray:
    """Whether each chromosome's polyline touches a no-fly zone ([contract, section 8][contract-8]),
    the whole batch in one call of :func:`cbpp_opt.zones.paths_blocked`: NBE's one zone check.

    Parameters
    ----------
    instance : Instance
    chroms : sequence of ndarray, shape (n_i, 2)

    Returns
    -------
    ndarray of bool, shape (len(chroms),); all False without zones
    """
    if not instance.no_fly or not len(chroms):
        return np.zeros(len(chroms), dtype=bool)
    return paths_blocked(pad_paths(chroms), instance.blocked, [len(c) for c in chroms])


def inadmissible(instance: Instance, chroms) -> np.ndarray:
    """The chromosomes NBE rejects (``NBEProblem.reject``) and draws again: a polyline that
    touches a no-fly zone (:func:`touches_zone`) or has a leg shorter than ``min_leg``
    (:func:`cbpp_opt.evaluate.short_legs`, the evaluator's rule); a bool array (len(chroms),)."""
    bad = touches_zone(instance, chroms)
    if instance.min_leg and len(chroms):
        bad |= short_legs(instance, pad_paths(chroms))
    return bad


def polyline(cells) -> np.ndarray:
    """The chromosome of a lattice walk given by its cells: its ends and the cells where it turns
    (a node inside a straight run turns by 0, so the polyline and its measures are the walk's)."""
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(c) <= 2:
        return clean(np.vstack([c[0], c[-1]]))
    d = np.diff(c, axis=0)
    turn = np.flatnonzero(np.any(d[1:] != d[:-1], axis=1)) + 1
    return c[np.concatenate(([0], turn, [len(c) - 1]))]


# --- initial population ------------------------------------------------------------------------------

def initial_population(ctx: Context, instance: Instance, params: Params,
                       rng: np.random.Generator, deadline: Deadline | None = None) -> list[np.ndarray]:
    """The initial population (module docstring); stops early at the deadline (at least one)."""
    deadline = Deadline.of(deadline)
    ys, xs = np.mgrid[0: ctx.height, 0: ctx.width]
    nodes = np.stack([xs.ravel(), ys.ravel()], axis=1)
    detour = np.hypot(*(nodes - ctx.start).T) + np.hypot(*(nodes - ctx.goal).T)
    ok = detour <= instance.eps_length + 1e-9
    seed = None
    if instance.no_fly:
        walk = ga.zone_free_walk(instance, 8, deadline)
        if walk is None:
            return []
        seed = polyline(walk)
        ok &= ~instance.blocked.ravel()
        if not ok.any():  # no free node within the budget: the seed alone
            return [seed]
    allowed = nodes[ok]
    axis = (ctx.goal - ctx.start).astype(np.float64)
    del ys, xs, nodes, detour, ok  # a grid's worth each

    def draw():
        k = int(rng.integers(1, params.n_nodes_max + 1))
        mid = allowed[rng.integers(0, len(allowed), size=k)]
        proj = (mid - ctx.start) @ axis
        mid = mid[np.argsort(proj, kind="stable")]
        return clean(np.vstack([ctx.start, mid, ctx.goal]))

    pop = [] if seed is None else [seed]
    for _ in range(params.pop - len(pop)):
        if pop and deadline.expired():
            break
        pop.append(draw())
    if seed is not None or instance.min_leg:
        bad = np.flatnonzero(inadmissible(instance, pop))
        for _ in range(INIT_TRIES):
            if not bad.size or deadline.expired():
                break
            for i in bad:
                pop[i] = draw()
            bad = bad[inadmissible(instance, [pop[i] for i in bad])]
        for i in bad if seed is not None else ():  # (short legs alone: kept, scored infeasible)
            pop[i] = seed
    return pop


# --- the seven operators (section 4, Fig. 8), each on all its applications of a generation -----------

def _apply(ps: list, rows: np.ndarray, kids: list) -> list:
    """One group per parent: its child where ``rows`` made one, else the parent itself."""
    out = list(ps)
    for r, c in zip(rows.tolist(), kids):
        out[r] = c
    return [[[c]] for c in out]


def _splice(nodes: np.ndarray, k: np.ndarray, new: np.ndarray, keep: int) -> np.ndarray:
    """Each row with the ``new`` nodes ``(m, q, 2)`` placed at ``k``: the nodes before ``k``,
    the new ones, then the nodes from ``k + keep`` on (``keep`` = 0 inserts, 1 replaces)."""
    q = new.shape[1]
    t = np.arange(nodes.shape[1] + q)[None, :]
    k = k[:, None]
    out = _gather(nodes, np.where(t < k, t, t - q + keep))
    for n in range(q):
        at = t == k + n
        out = np.where(at[..., None], new[:, n][:, None, :], out)
    return out


def crossover(ctx: Context, parents, rng):
    a_s, b_s = parents
    A, la = pack(a_s)
    B, lb = pack(b_s)
    i = 1 + _below(rng, la - 1)
    j = 1 + _below(rng, lb - 1)
    t = np.arange(A.shape[1] + B.shape[1])[None, :]
    c1 = np.where((t < i[:, None])[..., None], _gather(A, t), _gather(B, j[:, None] + t - i[:, None]))
    c2 = np.where((t < j[:, None])[..., None], _gather(B, t), _gather(A, i[:, None] + t - j[:, None]))
    return [[[x], [y]] for x, y in zip(clean_all(c1, i + lb - j), clean_all(c2, j + la - i))]


def mutation(ctx: Context, parents, rng):
    (ps,) = parents
    P, lens = pack(ps)
    rows = np.flatnonzero(lens >= 3)
    c, n = P[rows], lens[rows]
    k = 1 + _below(rng, n - 2)
    r = np.arange(len(rows))
    c[r, k] = _clip(ctx, c[r, k] + _offsets(ctx, rng, len(rows)))
    return _apply(ps, rows, clean_all(c, n))


def deletion(ctx: Context, parents, rng):
    (ps,) = parents
    P, lens = pack(ps)
    rows = np.flatnonzero(lens >= 3)
    n = lens[rows]
    k = 1 + _below(rng, n - 2)
    t = np.arange(P.shape[1])[None, :]
    c = _gather(P[rows], t + (t >= k[:, None]))
    return _apply(ps, rows, clean_all(c, n - 1))


def repair_line(ctx: Context, parents, rng):
    (ps,) = parents
    P, lens = pack(ps)
    rows = np.flatnonzero(lens >= 3)
    c, n = P[rows], lens[rows]
    k = _sharpest(c, n)
    r = np.arange(len(rows))
    c[r, k] = _round((c[r, k - 1] + c[r, k + 1]) / 2.0)
    return _apply(ps, rows, clean_all(c, n))


def improvement(ctx: Context, parents, rng):
    (ps,) = parents
    P, lens = pack(ps)
    many = np.repeat(np.arange(len(ps)), ctx.tries)
    c, n = P[many], lens[many]
    k = _below(rng, n - 1)  # the segment k, k + 1
    r = np.arange(len(many))
    p = _clip(ctx, _round((c[r, k] + c[r, k + 1]) / 2.0) + _offsets(ctx, rng, len(many)))
    cands = clean_all(_splice(c, k + 1, p[:, None], 0), n + 1)
    return [[cands[q * ctx.tries: (q + 1) * ctx.tries] + [a]] for q, a in enumerate(ps)]


def smooth(ctx: Context, parents, rng):
    (ps,) = parents
    P, lens = pack(ps)
    rows = np.flatnonzero(lens >= 3)
    c, n = P[rows], lens[rows]
    k = _sharpest(c, n)
    r = np.arange(len(rows))
    pq = np.stack([_round((c[r, k - 1] + c[r, k]) / 2.0), _round((c[r, k] + c[r, k + 1]) / 2.0)],
                  axis=1)
    return _apply(ps, rows, clean_all(_splice(c, k, pq, 1), n + 1))


def swap(ctx: Context, parents, rng):
    (ps,) = parents
    P, lens = pack(ps)
    rows = np.flatnonzero(lens >= 4)
    c, n = P[rows], lens[rows]
    i = 1 + _below(rng, n - 2)
    j = 1 + _below(rng, n - 3)
    j += j >= i  # two different interior nodes, uniform
    r = np.arange(len(rows))
    c[r, i], c[r, j] = c[r, j], c[r, i]
    return _apply(ps, rows, clean_all(c, n))


OPERATORS = ga.registry(
    ga.Operator("crossover", batch=crossover, arity=2),
    ga.Operator("mutation", batch=mutation),
    ga.Operator("deletion", batch=deletion),
    ga.Operator("repair_line", batch=repair_line),
    ga.Operator("improvement", batch=improvement),
    ga.Operator("smooth", batch=smooth),
    ga.Operator("swap", batch=swap),
)


class NBEProblem:
    def __init__(self, instance: Instance, params: Params):
        self.instance, self.params = instance, params
        self._per_node = 1 + max(instance.width, instance.height)
        #: the candidates :func:`ga.evolve` rejects: those touching a zone or with a leg shorter
        #: than min_leg (:func:`inadmissible`; nothing without zones and min_leg)
        self.reject = ((lambda chroms: inadmissible(instance, chroms))
                       if instance.no_fly or instance.min_leg else None)

    def key(self, chrom) -> bytes:
        return np.asarray(chrom, dtype=np.int64).tobytes()

    def cost(self, chrom) -> int:
        """The scoring work of a chromosome (:func:`ga.evolve` batches by it), at most: its nodes
        times the longest a segment can be in cells (the sweep's pieces grow with the length)."""
        return len(chrom) * self._per_node

    def score(self, chroms):
        inst, p = self.instance, self.params
        bm = evaluate_batch(inst, chroms)
        f = ga.penalised_fitness(bm.coverage, bm.length, bm.smoothness, inst.eps_length,
                                 inst.eps_smoothness, p.C_l, p.C_s)
        return f, bm.coverage, bm.feasible

    def path(self, chrom) -> list:
        return np.asarray(chrom).tolist()


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    ctx = Context.of(instance, params)
    problem = NBEProblem(instance, params)
    init = initial_population(ctx, instance, params, rng, deadline)
    if not init:
        return MethodOutput(NOT_FOUND, None, message=f"{ga.NO_FEASIBLE}: the no-fly zones leave no "
                                                     "path from S to G")
    out = ga.evolve(problem, ctx, init, OPERATORS, params, rng, deadline)
    return ga.to_output(problem, out)
