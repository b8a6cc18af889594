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

The paper only names its seven operators (Fig. 8, refs. 20, 25, 41); here each is defined exactly.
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

from cbpp_opt.evaluate import evaluate_batch, pad_paths
from cbpp_opt.instance import Instance
from cbpp_opt.runtime import Deadline, Interval, MethodOutput, param
from cbpp_opt.status import NOT_FOUND
from . import ga
from cbpp_opt.zones import paths_blocked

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


def _clip(ctx: Context, p: np.ndarray) -> np.ndarray:
    return np.array([min(max(int(p[0]), 0), ctx.width - 1), min(max(int(p[1]), 0), ctx.height - 1)])


def _round(p: np.ndarray) -> np.ndarray:
    return np.floor(np.asarray(p, dtype=np.float64) + 0.5).astype(np.int64)


def _offset(ctx: Context, rng) -> np.ndarray:
    """A uniform non-zero offset in ``[-radius, radius]^2`` (one draw, no rejection loop)."""
    side = 2 * ctx.radius + 1
    i = int(rng.integers(side * side - 1))
    i += i >= (side * side) // 2  # skip the centre
    return np.array([i % side - ctx.radius, i // side - ctx.radius], dtype=np.int64)


def turn_angles(c: np.ndarray) -> np.ndarray:
    """Turning angle (pi - theta) at each interior node, (n - 2,)."""
    d = np.diff(c.astype(np.float64), axis=0)
    a, b = d[:-1], d[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return np.arctan2(np.abs(cross), np.sum(a * b, axis=1))


def _sharpest(c: np.ndarray) -> int:
    return 1 + int(np.argmax(turn_angles(c)))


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
    if seed is not None:
        bad = np.flatnonzero(touches_zone(instance, pop))
        for _ in range(INIT_TRIES):
            if not bad.size or deadline.expired():
                break
            for i in bad:
                pop[i] = draw()
            bad = bad[touches_zone(instance, [pop[i] for i in bad])]
        for i in bad:
            pop[i] = seed
    return pop


# --- the seven operators (section 4, Fig. 8) ---------------------------------------------------------

def crossover(ctx: Context, parents, rng):
    a, b = parents
    i = int(rng.integers(1, len(a)))
    j = int(rng.integers(1, len(b)))
    return [[clean(np.vstack([a[:i], b[j:]]))], [clean(np.vstack([b[:j], a[i:]]))]]


def mutation(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 3:
        return [[a]]
    c = a.copy()
    k = int(rng.integers(1, len(a) - 1))
    c[k] = _clip(ctx, c[k] + _offset(ctx, rng))
    return [[clean(c)]]


def deletion(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 3:
        return [[a]]
    return [[clean(np.delete(a, int(rng.integers(1, len(a) - 1)), axis=0))]]


def repair_line(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 3:
        return [[a]]
    k = _sharpest(a)
    c = a.copy()
    c[k] = _round((a[k - 1] + a[k + 1]) / 2.0)
    return [[clean(c)]]


def improvement(ctx: Context, parents, rng):
    (a,) = parents
    cands = []
    for _ in range(ctx.tries):
        k = int(rng.integers(0, len(a) - 1))
        p = _clip(ctx, _round((a[k] + a[k + 1]) / 2.0) + _offset(ctx, rng))
        cands.append(clean(np.concatenate([a[: k + 1], p[None], a[k + 1:]])))
    return [cands + [a]]


def smooth(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 3:
        return [[a]]
    k = _sharpest(a)
    p = _round((a[k - 1] + a[k]) / 2.0)
    q = _round((a[k] + a[k + 1]) / 2.0)
    return [[clean(np.vstack([a[:k], p, q, a[k + 1:]]))]]


def swap(ctx: Context, parents, rng):
    (a,) = parents
    if len(a) < 4:
        return [[a]]
    i, j = rng.choice(np.arange(1, len(a) - 1), size=2, replace=False)
    c = a.copy()
    c[[i, j]] = a[[j, i]]
    return [[clean(c)]]


OPERATORS = ga.registry(
    ga.Operator("crossover", crossover, arity=2),
    ga.Operator("mutation", mutation),
    ga.Operator("deletion", deletion),
    ga.Operator("repair_line", repair_line),
    ga.Operator("improvement", improvement),
    ga.Operator("smooth", smooth),
    ga.Operator("swap", swap),
)


class NBEProblem:
    def __init__(self, instance: Instance, params: Params):
        self.instance, self.params = instance, params
        #: the candidates :func:`ga.evolve` rejects: those touching a zone (nothing without zones)
        self.reject = (lambda chroms: touches_zone(instance, chroms)) if instance.no_fly else None

    def key(self, chrom) -> bytes:
        return np.asarray(chrom, dtype=np.int64).tobytes()

    def cost(self, chrom) -> int:
        """The scoring work of a chromosome (:func:`ga.evolve` batches by it), at most: its nodes
        times the longest a segment can be in cells (the sweep's pieces grow with the length)."""
        return len(chrom) * (1 + max(self.instance.width, self.instance.height))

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
