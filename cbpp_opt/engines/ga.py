"""The genetic-algorithm machinery shared by ``abe`` and ``nbe`` (paper sections 3.3-3.4, 4).

What is here, and the equations it implements:

- :func:`penalised_fitness`, eq. 12: ``F = f_c`` for a feasible path, else
  ``F = f_c - C_l (f_l - eps_l) - C_s (f_s - eps_s)``. Each penalty term is clipped at zero
  (``max(0, f - eps)``): read literally, eq. 12 would *reward* the slack of the constraint that an
  infeasible path does meet, so a path violating only one constraint could outscore feasible ones.
- :class:`AdaptivePursuit`, eq. 14-15 (Thierens' Adaptive Pursuit): reward estimates
  ``q_i <- (1 - alpha) q_i + alpha r_i`` and pursuit of the winner
  ``s_i* <- s_i* + beta (1 - (K-1) p_min - s_i*)``, ``s_i <- s_i + beta (p_min - s_i)``. The update is
  once per generation (paper 3.4); ``r_i`` is the mean credit of operator ``i``'s applications in
  that generation, and operators not applied in a generation keep their estimate. The credit of one
  application is "offspring fitness minus parent fitness" (paper 3.4); with two parents the parent
  fitness is the better of the two.
- :func:`rise`, eq. 13: ``f_R = (1/g_max) sum_g F(g) / F(g_max)`` with ``F(g)`` the best penalised
  fitness of generation ``g`` (elitist, so non-decreasing) over the generations actually run
  (``g = 1 ..`` the last; the initial population, generation 0, is logged but not counted). When
  ``F(g_max) <= 0`` the ratio means nothing and ``f_R`` is NaN (``null`` in the result JSON).
- :func:`zone_free_walk`, a shortest lattice walk around the no-fly zones
  ([contract, section 8][contract-8]), from which ABE and NBE seed their initial populations on an
  instance with zones.
- :func:`evolve`, the generation loop. The paper says only that fitter individuals reproduce more
  often, so this module decides: each generation makes ``n_offspring`` (default ``pop``) operator
  applications; each picks its operator by Adaptive Pursuit and its parent(s) by tournament of size
  ``tournament``; survivors are the best ``pop`` *distinct* chromosomes of parents plus offspring
  (a (mu + lambda) elitist truncation; duplicates are dropped first, and only reused if fewer than
  ``pop`` distinct ones exist). Every loop is bounded by ``g_max`` and the deadline.

Operators are registered by name in a dict (DEAP-like); ``ctx`` is the method's read-only problem
context. One *application* of an operator to its parent(s) gives a list of *groups*; a group is a
non-empty list of candidate chromosomes of which the fittest becomes the offspring: a plain
operator gives ``[[child]]`` (or ``[[c1], [c2]]``), an "improvement"-type operator gives its trial
candidates together with the parent, so that its offspring is better than the parent or the parent
itself. An operator is written for a whole generation at once (``Operator.batch``: all the
applications of that operator in the generation, as numpy arrays, so that the Python work of a
generation does not grow with its candidates); ``Operator.fn`` is one application, the form the
tests and a reader use. A generation draws all its operator choices (from the probabilities of
Adaptive Pursuit, which change only between generations, so one draw for all of them is the same
rule) and all its tournaments first, then applies each operator once to its share of the parents
(operators that are generators have their requests served together, :func:`run_all`). The
whole generation's candidates are scored in one batch (``problem.score``), except those that are
members of the population (a parent returned unchanged) or were scored before (by
``problem.key``). A problem may
reject candidates before that (``problem.reject``, one call on the whole generation: NBE's
polylines that touch a no-fly zone); a rejected one is replaced by its parent, so the population
holds only admissible chromosomes if the initial one does.

Status rule shared by every heuristic of the project ([contract, section 5][contract-5],
:mod:`cbpp_opt.status`; written also in each method's docstring): the best *feasible* path ever
evaluated is returned with status ``feasible`` (``time_limit`` when the time limit stopped the run
before ``g_max``). When no feasible path was found, the best path is still returned so users see it,
with status ``time_limit`` if the limit stopped the run, else ``not_found``, with a message that
starts "no feasible path found" and says that the path given is infeasible (the evaluator then shows
``feasible: false``). ``infeasible`` is never used, because a heuristic proves nothing, and
``error`` is kept for a crash (turned into a result by :func:`cbpp_opt.registry.solve`) or a
solver failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Generator, Protocol, Sequence

import numpy as np

from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, NO_FEASIBLE, NOT_FOUND, TIME_LIMIT
from .shortest_walk import shortest_walk


#: the number K of operators Adaptive Pursuit chooses among (ABE's and NBE's seven), which bounds
#: ``p_min < 1 / K``
N_OPERATORS = 7


@dataclass(frozen=True)
class GAParams(CheckedParams):
    """The parameters ABE and NBE share; defaults are the paper's fixed parameters (Table I).

    Every range stands beside its field and is checked when the parameters are made (``solve``,
    ``--param``, a study file, ``abe.Params(...)``), so that a bad value is bad input (exit 2),
    never an ``error`` result."""

    pop: int = param(50, Interval(1))  #: n_pop
    g_max: int = param(100, Interval(1))  #: g_max
    #: p_min of Adaptive Pursuit
    p_min: float = param(0.05, Interval(0, 1.0 / N_OPERATORS, closed="left",
                                        text=f"must lie in [0, 1/K) = [0, {1.0 / N_OPERATORS:.4g}) "
                                             f"with K = {N_OPERATORS} operators"))
    alpha: float = param(0.9, Interval(0, 1, closed="right"))  #: adaptation rate alpha (eq. 14)
    beta: float = param(0.9, Interval(0, 1, closed="right"))  #: learning rate beta (eq. 15)
    C_l: float = param(1000.0, Interval(0))  #: length penalty factor (eq. 12)
    C_s: float = param(1000.0, Interval(0))  #: smoothness penalty factor (eq. 12)
    #: operator applications per generation; 0 means ``pop``
    n_offspring: int = param(0, Interval(0))
    tournament: int = param(2, Interval(1))  #: tournament size of parent selection
    #: candidates tried by improvement (ABE: and deletion)
    improvement_tries: int = param(4, Interval(1))


@dataclass(frozen=True)
class GAContext:
    """The read-only problem data every operator needs (a method's Context adds its own)."""

    start: np.ndarray
    goal: np.ndarray
    width: int
    height: int
    tries: int  #: candidates tried by improvement (ABE: and deletion)

    @staticmethod
    def fields_of(instance, params) -> dict:
        return {"start": np.array(instance.start, dtype=np.int64),
                "goal": np.array(instance.goal, dtype=np.int64),
                "width": instance.width, "height": instance.height,
                "tries": params.improvement_tries}


# --- eq. 12 and 13 ---------------------------------------------------------------------------------

def penalised_fitness(coverage, length, smoothness, eps_l: float, eps_s: float,
                      C_l: float, C_s: float) -> np.ndarray:
    """Eq. 12: coverage minus ``C_l``/``C_s`` times each constraint's violation (clipped at 0)."""
    coverage = np.asarray(coverage, dtype=np.float64)
    over_l = np.maximum(np.asarray(length, dtype=np.float64) - eps_l, 0.0)
    over_s = np.maximum(np.asarray(smoothness, dtype=np.float64) - eps_s, 0.0)
    # the evaluator's 1e-9 tolerance: a path it calls feasible must score its coverage exactly
    over_l = np.where(over_l <= 1e-9, 0.0, over_l)
    over_s = np.where(over_s <= 1e-9, 0.0, over_s)
    return coverage - C_l * over_l - C_s * over_s


def rise(best_per_generation: Sequence[float]) -> float:
    """Eq. 13 over the generations run; NaN when there is none or the last best is not positive."""
    f = np.asarray(best_per_generation, dtype=np.float64)
    if f.size == 0 or not f[-1] > 0:
        return math.nan
    return float(np.mean(f / f[-1]))


# --- eq. 14-15 ---------------------------------------------------------------------------------------

class AdaptivePursuit:
    """Adaptive Pursuit operator selection (eq. 14-15) over ``K`` named operators."""

    def __init__(self, names: Sequence[str], p_min: float, alpha: float, beta: float):
        k = len(names)
        if k < 1:
            raise ValueError("Adaptive Pursuit needs at least one operator")
        if not (0 <= p_min and (k == 1 or p_min < 1.0 / k)):
            raise ValueError(f"p_min must lie in [0, 1/K) = [0, {1.0 / k:.4g}), got {p_min}")
        if not (0 < alpha <= 1 and 0 < beta <= 1):
            raise ValueError(f"alpha and beta must lie in (0, 1], got {alpha}, {beta}")
        self.names = list(names)
        self.p_min, self.alpha, self.beta = float(p_min), float(alpha), float(beta)
        self.q = np.zeros(k)  # reward estimates q_i
        self.s = np.full(k, 1.0 / k)  # selection probabilities s_i

    def select(self, rng: np.random.Generator, size: int | None = None):
        """One operator index drawn with the probabilities ``s_i`` (an int), or ``size`` of them
        (an array): the probabilities are those of the current generation for every draw."""
        u = rng.random(size) * self.s.sum()
        i = np.minimum(np.searchsorted(np.cumsum(self.s), u, side="right"), len(self.s) - 1)
        return int(i) if size is None else i

    def update(self, rewards: dict[int, float]) -> None:
        """One step: ``rewards`` maps the operators applied this generation to their reward r_i."""
        for i, r in rewards.items():
            self.q[i] = (1.0 - self.alpha) * self.q[i] + self.alpha * float(r)  # eq. 14
        k = len(self.s)
        winner = int(np.argmax(self.q))  # first maximum on ties: deterministic
        p_max = 1.0 - (k - 1) * self.p_min
        target = np.full(k, self.p_min)
        target[winner] = p_max
        self.s = self.s + self.beta * (target - self.s)  # eq. 15
        self.s = self.s / self.s.sum()  # rounding only: eq. 15 preserves the sum exactly

    def probabilities(self) -> dict[str, float]:
        return {n: float(p) for n, p in zip(self.names, self.s)}


# --- a walk around the zones -------------------------------------------------------------------

def zone_free_walk(instance, moves: int, deadline: Deadline | None = None) -> list | None:
    """A shortest S-G lattice walk of ``moves`` that touches no no-fly zone, as its cells
    ``[(x, y), ...]``: the seed of a feasible initial population (ABE, NBE) on an instance with
    zones.

    The shortest ``eps_s``-smooth one (:func:`cbpp_opt.engines.shortest_walk.shortest_walk`, the
    search ``shortest`` runs; deterministic). So it is feasible whenever any ``moves`` walk is
    (it is then at most as long). When the smoothness limit leaves none, the shortest walk with
    any turns (touching no zone, but not smooth); None when the zones leave no walk at all. Then no
    path of any kind avoids them: a path passes from one free cell to another only across their
    shared edge or through a corner of four free cells (every other point lies in a closed no-fly
    cell), so it follows a 4-move walk of free cells.

    Parameters
    ----------
    instance : Instance
        Its area, S, G, ``eps_smoothness`` and zones.
    moves : {4, 8}
        The lattice of the walk (ABE: 4; NBE: 8, whose walks include the 4-move ones).
    deadline : Deadline, optional

    Returns
    -------
    list of (int, int) or None
        The cells from S to G (``[S]`` when S is G).

    Raises
    ------
    DeadlineExpired
        When the deadline passes (checked every 4096 states): the method then has no path to give
        (a ``time_limit`` result).

    Examples
    --------
    >>> from cbpp_opt.instance import instance_from_dict
    >>> inst = instance_from_dict({"name": "wall", "weights": [[1.0] * 3] * 3, "start": [0, 1],
    ...                            "goal": [2, 1], "fov": 1, "eps_length": 10, "moves": 4,
    ...                            "eps_smoothness": 3.14159, "no_fly": [[1, 0], [1, 1]]})
    >>> zone_free_walk(inst, 4)
    [(0, 1), (0, 2), (1, 2), (2, 2), (2, 1)]
    """
    for eps_s in dict.fromkeys((instance.eps_smoothness, math.pi)):  # smooth first, then any turns
        _, walk = shortest_walk(instance, moves, eps_s, deadline,
                                "seeding the population with a walk around the no-fly zones")
        if walk is not None:
            return [tuple(p) for p in walk]
    return None


# --- the generation loop -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Operator:
    """A genetic operator registered by name, given for one application or for a generation.

    ``fn(ctx, parents, rng) -> list of groups``: one application to ``parents`` (``arity``
    chromosomes). ``batch(ctx, parents, rng) -> list of (list of groups)``: every application of
    a generation at once, ``parents`` being ``arity`` lists of equal length (the first, second,
    ... parent of each application), one list of groups per application. Give either; with only
    ``batch``, ``fn`` is derived from it (the same code, one application).

    ``batch`` may be a generator that yields *requests* and returns its list of groups: each
    request is answered by ``serve(ctx, requests) -> answers``, a method's own function that
    answers many requests in one pass (ABE: the retried draws of its operators,
    :func:`cbpp_opt.methods.abe.retry_all`). :func:`evolve` serves the requests of all the
    operators of a generation that share a ``serve`` together (:func:`run_all`), so that their
    numpy work is one batch."""

    name: str
    fn: Callable[[Any, list, np.random.Generator], list[list]] | None = None
    arity: int = 1
    batch: Callable[[Any, list, np.random.Generator], Any] | None = None
    serve: Callable[[Any, list], list] | None = None

    def __post_init__(self):
        if self.fn is None and self.batch is None:
            raise ValueError(f"operator {self.name!r} needs fn or batch")
        if self.fn is None:
            apply = self.apply
            object.__setattr__(self, "fn", lambda ctx, parents, rng:
                               apply(ctx, [[p] for p in parents], rng)[0])

    def start(self, ctx, parents: list, rng: np.random.Generator):
        """Every application at once: the list of applications, or a generator of requests
        (``batch`` as a generator) that returns it."""
        if self.batch is not None:
            return self.batch(ctx, parents, rng)
        return [self.fn(ctx, list(ps), rng) for ps in zip(*parents)]

    def apply(self, ctx, parents: list, rng: np.random.Generator) -> list[list[list]]:
        """Every application at once (``batch`` form), its requests served on their own."""
        return run_all(ctx, [(self, self.start(ctx, parents, rng))])[0]


def run_all(ctx, started: list, deadline: Deadline | None = None) -> list | None:
    """The applications of operators started together (``(operator, what Operator.start
    gave)``), in order: the pending requests of all the generators that share a ``serve`` are
    answered by one call of it, round after round, until every generator has returned. None when
    ``deadline`` has passed between two rounds."""
    out: list = [None] * len(started)
    waiting: dict[int, Any] = {}
    for n, (op, res) in enumerate(started):
        if not isinstance(res, Generator):
            out[n] = res
            continue
        try:
            waiting[n] = res.send(None)
        except StopIteration as done:
            out[n] = done.value
    while waiting:
        if deadline is not None and deadline.expired():
            return None
        by_serve: dict = {}
        for n in waiting:
            by_serve.setdefault(started[n][0].serve, []).append(n)
        for serve, ns in by_serve.items():
            answers = serve(ctx, [waiting[n] for n in ns])
            for n, answer in zip(ns, answers):
                try:
                    waiting[n] = started[n][1].send(answer)
                except StopIteration as done:
                    out[n] = done.value
                    del waiting[n]
    return out


def registry(*ops: Operator) -> dict[str, Operator]:
    return {op.name: op for op in ops}


class Problem(Protocol):
    """What :func:`evolve` needs to know about an encoding."""

    def key(self, chrom) -> bytes: ...
    def score(self, chroms: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def path(self, chrom) -> list: ...
    # optional: ``cost(chrom) -> int``, the scoring work of a chromosome; ``reject``, None or a
    # function ``reject(chroms) -> bool array``: the candidates an operator may not return (they
    # are replaced by their parent before scoring; NBE: polylines touching a no-fly zone)


@dataclass
class Outcome:
    best: Any  # the best chromosome by penalised fitness
    best_fitness: float
    best_feasible: Any | None  # the best feasible chromosome ever evaluated
    history: list[dict] = field(default_factory=list)
    rise: float = math.nan
    stopped_by_limit: bool = False
    generations: int = 0


#: most work units (:func:`evolve`'s ``problem.cost``: path points by default) scored in one batch;
#: the deadline is checked between batches, so a generation on a large grid stops in time
SCORE_BATCH = 50_000


class _Stopped(Exception):
    """The deadline passed between two scoring batches of :func:`evolve`; ``scored`` holds the
    figures (fitness, coverage, feasibility) of the chromosomes scored before it, in order."""

    def __init__(self, *scored):
        super().__init__("deadline")
        self.scored = scored


def _tournaments(fit: np.ndarray, shape: tuple, size: int, rng: np.random.Generator) -> np.ndarray:
    """Winners of tournaments of ``size`` uniform picks (the first fittest on ties), ``shape`` of
    them."""
    picks = rng.integers(0, len(fit), size=(*shape, size))
    return np.take_along_axis(picks, np.argmax(fit[picks], axis=-1)[..., None], axis=-1)[..., 0]


def evolve(problem: Problem, ctx: Any, init: list, operators: dict[str, Operator], params: Any,
           rng: np.random.Generator, deadline: Deadline) -> Outcome:
    """Run the GA. ``params`` needs ``pop, g_max, p_min, alpha, beta, tournament, n_offspring``.

    The deadline is checked before every generation and between the scoring batches of one
    (``SCORE_BATCH``; ``problem.cost(chrom)``, if the problem has it, is a chromosome's work, else
    its length) and before each operator's applications: a generation the deadline interrupts is
    dropped, the initial population is cut to what was scored. The offspring of one generation
    are made before its scoring, which is cheap (operators are linear in the chromosome)."""
    ops = list(operators.values())
    ap = AdaptivePursuit([o.name for o in ops], params.p_min, params.alpha, params.beta)
    best_feas: list = [None, -math.inf]  # chromosome, fitness (= coverage)
    nevals = [0]
    #: fitness, coverage and feasibility of the offspring candidates scored, by key (at most
    #: g_max * n_offspring * the candidates of an application)
    cache: dict[Any, tuple[float, float, bool]] = {}

    cost = getattr(problem, "cost", None) or (lambda c: len(c) + 1)
    reject = getattr(problem, "reject", None)

    def score(chroms: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fitness, coverage and feasibility of ``chroms``, scored in batches of at most
        ``SCORE_BATCH`` work units (one batch on small instances); raises :class:`_Stopped`
        between batches once the deadline has passed, with what was scored."""
        costs = list(map(cost, chroms))
        bounds, work = [0], 0
        for n, w in enumerate(costs):
            if n > bounds[-1] and work + w > SCORE_BATCH:
                bounds.append(n)
                work = 0
            work += w
        bounds.append(len(chroms))
        parts = []
        for n, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:])):
            if n and deadline.expired():
                raise _Stopped(*(np.concatenate(x) for x in zip(*parts)))
            batch = chroms[lo:hi]
            f, cov, feas = problem.score(batch)
            f, cov = np.asarray(f, dtype=np.float64), np.asarray(cov, dtype=np.float64)
            feas = np.asarray(feas, dtype=bool)
            nevals[0] += len(batch)
            parts.append((f, cov, feas))
            ok = np.flatnonzero(feas)
            if ok.size:
                b = int(ok[np.argmax(f[ok])])
                if f[b] > best_feas[1]:
                    best_feas[0], best_feas[1] = batch[b], float(f[b])
        if not parts:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        return tuple(np.concatenate(x) for x in zip(*parts))

    stopped = False
    # the initial population, each distinct chromosome scored once
    pop = list(init)
    keys = [problem.key(c) for c in pop]
    slot: dict = {}
    for k in keys:
        slot.setdefault(k, len(slot))
    which = np.fromiter((slot[k] for k in keys), dtype=np.int64, count=len(keys))
    distinct = [pop[j] for j in np.unique(which, return_index=True)[1].tolist()]
    try:
        fit, cov, feas = score(distinct)
    except _Stopped as cut:  # the initial population was too large to score in time: keep what was
        stopped = True
        fit, cov, feas = cut.scored
        pop = [c for c, w in zip(pop, which.tolist()) if w < len(fit)]
        keys = [k for k, w in zip(keys, which.tolist()) if w < len(fit)]
        which = which[which < len(fit)]
    fit, cov, feas = fit[which], cov[which], feas[which]
    history: list[dict] = []
    best_curve: list[float] = []

    def record(gen: int) -> None:
        b = int(np.argmax(fit))
        history.append({"gen": gen, "nevals": nevals[0], "best_fitness": float(fit[b]),
                        "best_coverage": float(cov[b]),
                        "best_feasible_coverage": (None if best_feas[0] is None else best_feas[1]),
                        "feasible_share": float(np.mean(feas)),
                        "probabilities": ap.probabilities()})

    record(0)
    n_off = params.n_offspring if params.n_offspring else params.pop
    gen = 0
    for gen in range(1, params.g_max + 1):
        if stopped or deadline.expired():
            stopped, gen = True, gen - 1
            break
        groups, op_of, parent_of, fallback = [], [], [], []
        chosen = ap.select(rng, n_off)
        winners = _tournaments(fit, (n_off, max(o.arity for o in ops)), params.tournament, rng)
        started, made = [], []
        for i in np.unique(chosen).tolist():  # operator by operator, each on all its parents
            if deadline.expired():
                stopped = True
                break
            op = ops[i]
            idx = winners[chosen == i, : op.arity]
            cols = [[pop[j] for j in col] for col in idx.T.tolist()]
            best_parent = idx[np.arange(len(idx)), np.argmax(fit[idx], axis=1)].tolist()
            started.append((op, op.start(ctx, cols, rng)))
            made.append((i, op.arity, cols, best_parent))
        applied = None if stopped else run_all(ctx, started, deadline)
        stopped = applied is None
        if not stopped:
            for (i, arity, cols, best_parent), apps in zip(made, applied):
                for n, app in enumerate(apps):
                    groups.extend(app)
                    op_of.extend([i] * len(app))
                    parent_of.extend([best_parent[n]] * len(app))
                    if reject is not None:  # the k-th group's parent, for _reject
                        fallback.extend(cols[min(k, arity - 1)][n] for k in range(len(app)))
        if stopped:  # the deadline passed while the offspring were made: drop the generation
            gen -= 1
            break
        flat = [c for grp in groups for c in grp]
        if reject is not None:
            groups, flat = _reject(groups, flat, fallback, reject)
        # a candidate that is a member of the population (an operator's parent returned as it
        # was, or an improvement group's parent) has its figures already, and so has one scored
        # before (by its key): only the others are scored, each once
        member = {id(c): j for j, c in enumerate(pop)}
        known = np.fromiter((member.get(id(c), -1) for c in flat), dtype=np.int64, count=len(flat))
        other = np.flatnonzero(known < 0).tolist()
        flat_k = [None] * len(flat)
        todo: dict = {}
        for j in other:
            k = flat_k[j] = problem.key(flat[j])
            if k not in cache:
                todo.setdefault(k, flat[j])
        try:
            new_f, new_cov, new_feas = score(list(todo.values()))
        except _Stopped:  # the generation is dropped; its scored candidates may still be the
            stopped, gen = True, gen - 1  # best feasible ones
            break
        cache.update(zip(todo, zip(new_f.tolist(), new_cov.tolist(), new_feas.tolist())))
        src = np.maximum(known, 0)
        flat_f, flat_cov, flat_feas = fit[src], cov[src], feas[src]
        if other:
            f_o, c_o, s_o = zip(*(cache[flat_k[j]] for j in other))
            flat_f[other], flat_cov[other], flat_feas[other] = f_o, c_o, s_o
        best = _group_best(flat_f, np.fromiter(map(len, groups), dtype=np.int64, count=len(groups)))
        op_i = np.array(op_of, dtype=np.int64)
        credit = flat_f[best] - fit[np.array(parent_of, dtype=np.int64)]  # paper 3.4: offspring
        used = np.unique(op_i)                                            # minus parent fitness
        mean = np.bincount(op_i, credit)[used] / np.bincount(op_i)[used]
        ap.update(dict(zip(used.tolist(), mean.tolist())))  # once per generation
        kids = [flat[j] for j in best.tolist()]
        kid_keys = [keys[k] if k >= 0 else flat_k[j] for j, k in zip(best.tolist(), known[best].tolist())]
        every, every_keys = pop + kids, keys + kid_keys
        keep = _survivors(every_keys, np.concatenate([fit, flat_f[best]]), params.pop)
        pop = [every[j] for j in keep]
        keys = [every_keys[j] for j in keep]
        fit = np.concatenate([fit, flat_f[best]])[keep]
        cov = np.concatenate([cov, flat_cov[best]])[keep]
        feas = np.concatenate([feas, flat_feas[best]])[keep]
        best_curve.append(float(fit.max()))
        record(gen)
    b = int(np.argmax(fit))
    return Outcome(best=pop[b], best_fitness=float(fit[b]), best_feasible=best_feas[0],
                   history=history, rise=rise(best_curve), stopped_by_limit=stopped,
                   generations=gen)


def _reject(groups: list, flat: list, fallback: list, reject: Callable) -> tuple[list, list]:
    """The groups with every candidate that ``reject`` flags (one call on the whole generation)
    replaced by its group's parent (the k-th parent for the k-th group of a two-parent operator):
    the operator's offspring is then that parent, as when an operator cannot apply."""
    bad = reject(flat)
    if not np.any(bad):
        return groups, flat
    out, pos = [], 0
    for grp, parent in zip(groups, fallback):
        out.append([parent if bad[pos + n] else c for n, c in enumerate(grp)])
        pos += len(grp)
    return out, [c for grp in out for c in grp]


def _group_best(f: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Index in ``f`` of the first fittest candidate of each group (consecutive runs of
    ``sizes``)."""
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    group = np.repeat(np.arange(len(sizes)), sizes)
    top = np.flatnonzero(f == np.maximum.reduceat(f, starts)[group])
    g = group[top]
    return top[np.concatenate(([True], g[1:] != g[:-1]))]  # the first of each group


def _survivors(keys: list, fit: np.ndarray, n: int) -> list:
    """The indices of the ``n`` fittest distinct chromosomes (by key), fittest first, duplicates
    only to fill up."""
    order = np.argsort(-fit, kind="stable").tolist()
    seen, first, rest = set(), [], []
    for j in order:
        k = keys[j]
        (rest if k in seen else first).append(j)
        seen.add(k)
    return (first + rest)[:n]


def to_output(problem: Problem, out: Outcome) -> MethodOutput:
    """The shared status rule (module docstring) applied to a GA outcome."""
    if out.best_feasible is not None:
        return MethodOutput(TIME_LIMIT if out.stopped_by_limit else FEASIBLE,
                            problem.path(out.best_feasible), rise=out.rise, history=out.history,
                            message=None if not out.stopped_by_limit else
                            f"stopped by the time limit after {out.generations} generations")
    given = "the path given is the infeasible one of best penalised fitness (eq. 12)"
    if out.stopped_by_limit:
        return MethodOutput(TIME_LIMIT, problem.path(out.best), rise=out.rise, history=out.history,
                            message=f"{NO_FEASIBLE} before the time limit "
                                    f"({out.generations} generations); {given}")
    return MethodOutput(NOT_FOUND, problem.path(out.best), rise=out.rise, history=out.history,
                        message=f"{NO_FEASIBLE} in {out.generations} generations; {given}")
