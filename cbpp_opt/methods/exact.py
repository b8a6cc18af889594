"""``exact``: the lattice optimum (paper eq. 11, [contract, section 3][contract-3]) proven fast
(issue 11).

The same problem and the same time-expanded model as ``milp`` (``formulations/milp.md``), closed
by an incumbent, Lagrangian bounds and a branch and bound instead of a MILP solver alone
(``formulations/exact.md`` section 1, where every rule has its validity argument):

1. the pruned time graph (:func:`~cbpp_opt.engines.lattice_model.build_time_graph`): no end arc
   means no feasible walk, status ``infeasible``;
2. the incumbent ``L``: a beam search (:func:`~cbpp_opt.engines.closure.branch_and_bound` with a
   width) priced with the walk-bound multipliers; when it cut nothing it was a complete branch and
   bound (a proof). An incumbent that reaches the distinct-cell bound is optimal at once;
3. free Lagrangian fixing (:mod:`cbpp_opt.engines.closure`): the walk model of the graph
   (:func:`~cbpp_opt.engines.walk_model.build_walk_model`) priced with the walk-bound multipliers;
   every arc whose best walk cannot beat ``L + tol`` is dropped; no arc left: ``L`` is optimal;
4. ``lns`` (a share of the time left, the solve's own rng) when no walk is known or the reduced
   graph is large (its LP costly), then the ``bound`` method's bounds
   (:func:`cbpp_opt.engines.lattice_relaxations.upper_bound`, a share ``bounds_share`` of the time left; on
   large grids often tighter than the walk bound on the time graph, and a proof when ``L`` reaches
   them), then free fixing again;
5. LP rounds: the row duals of the LP relaxation of the reduced model (HiGHS interior point, no
   crossover; any multipliers ``>= 0`` are valid) price the fixing, and a beam search with them
   improves the incumbent; repeated while a round removes at least ``fixing_min_gain`` of the arcs;
6. a large reduced graph (more than ``hard_arcs`` arcs): a short branch and bound (at most
   ``bnb_probe_rows`` rows a layer), then the incumbent searched harder, by a wide beam on the last
   LP's multipliers and by the same steps on the reversed instance
   (:func:`reversed_instance`: S and G swapped, the same optimum; its fixing may end the proof);
7. the layered branch and bound on the reduced graph (4 and 8 moves; a proof when it ends);
8. if it stopped at its row limit: HiGHS on the walk model of the reduced graph
   (:func:`~cbpp_opt.engines.walk_model.solve_highs`) with the incumbent as a start and the
   objective bound ``L + tol``.

Statuses: ``optimal`` only with a proof (a bound equal to the incumbent, fixing, the branch and
bound, HiGHS); ``time_limit`` when the limit stops it, with the best walk, the best bound and so
the gap; ``infeasible`` when the time graph has no walk. Every phase honours the deadline: the time
graph checks it at every layer (a graph done as the limit runs out starts no phase: ``lns`` is
skipped and the shortest walk is the incumbent), ``lns`` and the LPs get shares of what is left, the fixing and the
searches check it between layers, HiGHS gets the rest. The time graph comes from the one guarded
build of the exact models (:func:`cbpp_opt.engines.lattice_model.guarded_time_graph`): one beyond
``MILP_MAX_STATES`` dense states or ``max_arcs`` arcs is not built, and then ``lns`` and the bounds of
:func:`cbpp_opt.engines.lattice_relaxations.upper_bound` give the answer (``optimal`` only if they meet).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..evaluate import evaluate
from ..instance import TOL as LENGTH_TOL, Instance
from ..runtime import CheckedParams, Deadline, DeadlineExpired, Interval, MethodOutput, param
from ..status import FEASIBLE, INFEASIBLE, OPTIMAL, TIME_LIMIT, no_walk
from ..engines.closure import (TOL, Multipliers, arc_layers, branch_and_bound, fixing_keep,
                               lagrangian, restrict, through_bounds)
from ..engines.lattice_model import TrailError, guarded_time_graph
from ..engines.walk_model import (WalkModel, arcs_of, build_walk_model, solve_highs, solve_lp,
                                  walk_of)


@dataclass(frozen=True)
class Params(CheckedParams):
    """Parameters of ``exact`` (none changes the answer, only how fast it is proven).

    ``incumbent_share``: share of the time left that ``lns`` may use (it ends earlier at its proven
    local optimum); ``incumbent_max_s``: and at most this many seconds. ``lns_min_arcs``: ``lns``
    runs (before any LP) when the graph after the free fixing still has more arcs, or when no walk
    is known. ``lp``: price the fixing with the LP relaxation's row duals (else the walk-bound
    multipliers only). ``fixing_rounds``: most LP rounds; ``fixing_min_gain``: another round only
    if the last one removed at least this share of the arcs; ``lp_share``: share of the time left
    one LP may take. ``bnb``: run the branch and bound and the beam searches; ``beam``: their width
    (0: no beam search); ``bnb_max_rows``: the branch and bound gives up after a layer of more
    rows (memory: about 100-200 bytes a row at 20x20), then HiGHS takes over; ``bnb_leaders``: the
    rows each row is compared with for dominance. ``threads``: HiGHS threads. ``exit_links``: the
    model's exit rows (None: 4 moves only, as ``milp``). ``max_arcs``: a larger time graph is not
    built. ``hard_arcs``: when the LP rounds leave more arcs than this, a branch and bound of at most
    ``bnb_probe_rows`` rows a layer runs first, and if it does not end, the incumbent is searched
    harder before the full branch and bound (``formulations/exact.md`` section 1, step 6): a beam
    search of width ``wide_beam`` priced with the last LP's multipliers and, with ``reverse``, the
    same pipeline on the reversed instance (S and G swapped, the same optimum). ``bounds_share``:
    on a graph that still has more than ``lns_min_arcs`` arcs after the free fixing, the bounds of
    ``bounds.py`` (:func:`cbpp_opt.engines.lattice_relaxations.upper_bound`, the ``bound`` method's; on large
    grids often tighter than the time graph's walk bound) may take this share of the time left
    (0: not run).
    """

    incumbent_share: float = param(0.25, Interval(0, 1))
    incumbent_max_s: float = param(20.0, Interval(0))
    lp: bool = True
    fixing_rounds: int = param(4, Interval(0))
    fixing_min_gain: float = param(0.03, Interval(0, 1))
    lp_share: float = param(0.5, Interval(0, 1))
    bnb: bool = True
    beam: int = param(1000, Interval(0))
    lns_min_arcs: int = param(20_000, Interval(1))
    bnb_max_rows: int = param(2_000_000, Interval(1))
    bnb_leaders: int = param(16, Interval(0))
    threads: int = param(1, Interval(1))
    exit_links: bool | None = None
    max_arcs: int = param(400_000, Interval(1))
    hard_arcs: int = param(5_000, Interval(1))
    bnb_probe_rows: int = param(100_000, Interval(1))
    wide_beam: int = param(4_000, Interval(0))
    reverse: bool = True
    bounds_share: float = param(0.1, Interval(0, 1))


# --- the pieces ---------------------------------------------------------------------------------------

def incumbent(instance: Instance, params: Params, rng, deadline: Deadline):
    """``(points, L)``: the best walk of ``lns`` run for ``incumbent_share`` of the time left (at
    most ``incumbent_max_s``), with the solve's rng (with no-fly zones, and further runs in that
    time: :func:`_restarts`); the shortest walk if ``lns`` found none; ``(None, -inf)`` if neither
    found a feasible walk."""
    from . import lns, shortest

    seconds = min(params.incumbent_share * max(deadline.remaining(), 0.0), params.incumbent_max_s)
    best, L = None, -math.inf
    try:
        if deadline.expired():  # no time for lns: the shortest walk
            raise DeadlineExpired("time limit reached before lns")
        share = Deadline(max(seconds, 0.01))
        out = lns.run(instance, lns.Params(), rng, share)
        cands = [out.path]
        if instance.no_fly:
            cands += _restarts(instance, rng, share, out)
    except DeadlineExpired:
        cands = []
    except Exception:  # noqa: BLE001  an incumbent is only a help: the shortest walk will do
        cands = []
    if not cands or cands[0] is None:
        out = shortest.run(instance, shortest.Params(), rng,
                           Deadline(max(deadline.remaining(), 0.0) + 0.5))
        cands = [out.path]
    for p in cands:
        if p is None:
            continue
        m = evaluate(instance, p)
        if m.feasible and m.coverage > L:
            best, L = [[round(x), round(y)] for x, y in p], float(m.coverage)
    return best, L


#: most further ``lns`` runs of the incumbent on an instance with no-fly zones (:func:`_restarts`)
ZONE_RESTARTS = 4


def _restarts(instance: Instance, rng, share: Deadline, out: MethodOutput) -> list:
    """The paths of further ``lns`` runs (the same rng, so deterministic) while ``share`` lasts,
    at most :data:`ZONE_RESTARTS`, each after one that ended at its proven local optimum and
    improved on the runs before. Around no-fly zones lns's local optimum depends more on its start
    (on data/maps/lost-person-nofly.json six runs gave 132.9 to 135.6, each in about 5 s)."""
    from . import lns

    paths, best = [], _score(instance, out.path) if out.path is not None else -math.inf
    for _ in range(ZONE_RESTARTS):
        if out.status != FEASIBLE or share.expired():  # stopped by its limit, or no walk
            break
        out = lns.run(instance, lns.Params(), rng, Deadline(share.remaining()))
        value = _score(instance, out.path) if out.path is not None else -math.inf
        paths.append(out.path)
        if value <= best + TOL:
            break
        best = value
    return paths


def lp_multipliers(model: WalkModel, time_limit: float, threads: int = 1):
    """``(Multipliers, value)`` from the row duals of the LP relaxation of ``model``
    (:func:`~cbpp_opt.engines.walk_model.solve_lp`: HiGHS interior point without crossover,
    maximising), or ``(None, None)`` when HiGHS gave none.

    An LP stopped by its time limit still gives duals: any multipliers ``>= 0`` give a valid
    Lagrangian bound (:func:`cbpp_opt.engines.closure.lagrangian`), only a weaker one."""
    if time_limit < 0.05:
        return None, None
    out = solve_lp(model, time_limit=time_limit, threads=threads)
    if not out.usable:
        return None, None
    # duals of an unfinished or failed solve may be huge: valid in exact arithmetic, but their
    # Lagrangian sums would cancel in floating point, so only moderate ones are used
    # (the flow rows' duals are not used: the walks satisfy those rows exactly)
    scale = 1e4 * max(1.0, float(np.abs(model.c).max(initial=0.0)))
    used = out.row_dual[model.rows["flow"].stop:]
    if not np.isfinite(used).all() or np.abs(used).max(initial=0.0) > scale:
        return None, None
    return Multipliers.from_rows(model, out.row_dual), out.value


def walk_bound_multipliers(model: WalkModel) -> Multipliers:
    """The walk-bound multipliers (:meth:`Multipliers.walk_bound`) with the best length
    multiplier: 0 on 4 moves (every path of the time graph has at most ``T`` unit steps, so pricing
    the length only adds ``lam (eps_l - len) >= 0``); on 8 moves the least Lagrangian bound over
    ``lam`` in ``{0, 1/4, 1/2, 3/4, 1, 3/2, 2} fov``, refined by golden-section steps (the bound is
    convex in ``lam``). Any ``lam >= 0`` is valid; this only picks a good one, with no LP."""
    if model.graph.instance.moves == 4:
        return Multipliers.walk_bound(model)
    layers = arc_layers(model.graph)

    def value(lam):
        return through_bounds(model.graph, *lagrangian(model, Multipliers.walk_bound(model, lam)),
                              layers=layers).value

    fov = model.graph.instance.fov
    grid = [f * fov for f in (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)]
    vals = [value(x) for x in grid]
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = value(c), value(d)
    for _ in range(8):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = value(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = value(d)
    best = min([(vals[i], grid[i]), (fc, c), (fd, d)])
    return Multipliers.walk_bound(model, best[1])


def reversed_instance(instance: Instance) -> Instance:
    """The instance with S and G swapped. Reversing a walk's points maps the walks of one onto the
    walks of the other with the same coverage (the swept area of a segment does not depend on its
    direction), length and smoothness (the same interior angles), so both have the same optimum and
    every bound or fixing proof of one holds for the other."""
    return dataclasses.replace(instance, start=instance.goal, goal=instance.start)


@dataclass
class _State:
    """The best walk and bound so far, and what the message reports."""

    path: list | None
    L: float
    U: float = math.inf
    notes: list = None

    def bound(self, value: float) -> None:
        """A proven upper bound on every walk better than ``L`` (so ``max(L, value)`` bounds all)."""
        self.U = min(self.U, max(self.L, value))

    def better(self, points, value: float) -> bool:
        if points is not None and value > self.L + TOL:
            self.path, self.L = points, value
            self.U = max(self.U, value)
            return True
        return False

    @property
    def proven(self) -> bool:
        return self.path is not None and self.U <= self.L + TOL

    def output(self, status: str, proof: str | None = None) -> MethodOutput:
        bound = self.L if status == OPTIMAL else (self.U if math.isfinite(self.U) else None)
        if bound is not None and self.path is not None:
            bound = max(bound, self.L)
        msg = "; ".join(self.notes + ([f"proof: {proof}"] if proof else []))
        return MethodOutput(status, self.path, bound=bound, message=msg)


def _score(instance: Instance, points) -> float:
    m = evaluate(instance, points)
    return float(m.coverage) if m.feasible else -math.inf


def _no_walk_around_zones(instance: Instance, deadline: Deadline) -> str | None:
    """Why no walk fits around the no-fly zones ([contract, section 8][contract-8]), or None if that
    is not proven: ``d_min`` (the shortest walk around them, smoothness aside) beyond ``eps_l``, or
    the shortest smooth walk (``shortest``, exact when it ends) beyond it or missing."""
    from . import shortest

    if instance.d_min > instance.eps_length + LENGTH_TOL:
        return (f"the shortest walk around the no-fly zones has length {instance.d_min:.6g} > "
                f"eps_length" if math.isfinite(instance.d_min) else no_walk(instance))
    out = shortest.run(instance, shortest.Params(), None, Deadline(max(deadline.remaining(), 0.0)))
    return out.message if out.status == INFEASIBLE else None


def _without_graph(instance: Instance, params: Params, rng, deadline: Deadline, why: str):
    """No time graph (too large, or the deadline): ``lns`` and the bounds of ``bounds.py``."""
    from ..engines.lattice_relaxations import cell_bound, upper_bound

    path, L = incumbent(instance, params, rng, deadline)
    if path is None and instance.no_fly:
        proof = _no_walk_around_zones(instance, deadline)
        if proof is not None:
            return MethodOutput(INFEASIBLE, None, message=f"{why}; {proof}")
    st = _State(path, L, notes=[why, f"incumbent {L:.6g}" if path else "no incumbent"])
    st.bound(cell_bound(instance))  # cheap: prefix sums
    if not st.proven and not deadline.expired():
        b = upper_bound(instance, incumbent=L if path else 0.0, deadline=deadline)
        st.bound(b.value)
        st.notes.append(f"lattice_relaxations.upper_bound {b.value:.6g}")
    if st.proven:
        return st.output(OPTIMAL, "the incumbent reaches the walk bound")
    return st.output(TIME_LIMIT)


# --- the method ---------------------------------------------------------------------------------------

class _Closure:
    """The reduced graph, its model and multipliers, and the phases that work on them."""

    def __init__(self, instance, graph, params, deadline, st):
        self.instance, self.params, self.deadline, self.st = instance, params, deadline, st
        self.graph = graph
        self.model = build_walk_model(instance, graph, exit_links=params.exit_links)
        self.mults = [walk_bound_multipliers(self.model)]
        self.sizes = [graph.n_arcs]
        self.lp_vals, self.lp_rounds, self.empty = [], 0, False
        self.fix_s = 0.0
        self.beam_gain = []
        self.hard_note = None

    def fix(self, lp: bool = True) -> bool:
        """Fixing rounds (module docstring, step 3) at the current incumbent, with LP rounds
        unless ``lp`` is False; True if that proves it optimal (no arc left, or the bound
        reached)."""
        t0 = time.perf_counter()
        p, st = self.params, self.st
        lp_now = self.lp_rounds == 0  # the first pass always tries an LP
        try:
            while not self.deadline.expired():
                keep, u = fixing_keep(self.graph, [lagrangian(self.model, m) for m in self.mults],
                                      st.L, TOL)
                st.bound(u)
                n_before = self.graph.n_arcs
                if keep.any():
                    self.graph, _ = restrict(self.graph, keep)
                if not keep.any() or not self.graph.feasible:
                    self.sizes.append(0)
                    self.empty = True
                    st.U = st.L
                    return True
                if st.proven:
                    return True
                gain = 1.0 - self.graph.n_arcs / n_before
                if self.graph.n_arcs < n_before:
                    self.model = build_walk_model(self.instance, self.graph,
                                                  exit_links=p.exit_links)
                    self.sizes.append(self.graph.n_arcs)
                if (not (p.lp and lp) or self.lp_rounds >= p.fixing_rounds
                        or (not lp_now and gain < p.fixing_min_gain)):
                    return False
                lp_now = False
                m, v = lp_multipliers(self.model, p.lp_share * self.deadline.remaining(), p.threads)
                if m is None:
                    return False
                self.mults.append(m)
                self.lp_vals.append(v)
                self.lp_rounds += 1
                if p.bnb and p.beam > 0:
                    # the LP's multipliers guide a beam search well: a better incumbent, cheaply
                    res = branch_and_bound(self.model, [m], st.L, tol=TOL, max_rows=p.bnb_max_rows,
                                           leaders=p.bnb_leaders, beam=p.beam,
                                           deadline=self.deadline)
                    if res.path is not None and st.better(res.path, _score(self.instance, res.path)):
                        self.beam_gain.append(st.L)
            return False
        finally:
            self.fix_s += time.perf_counter() - t0

    def note(self) -> str:
        return ((f"{self.hard_note}; " if self.hard_note else "")
                + f"arcs {' -> '.join(map(str, self.sizes))} ({self.lp_rounds} LP rounds"
                + (f", LP {self.lp_vals[0]:.6g}" if self.lp_vals else "")
                + (f", beam searches on the LP's multipliers: {', '.join(f'{v:.6g}' for v in self.beam_gain)}"
                   if self.beam_gain else "")
                + f", bound {self.st.U:.6g}, {self.fix_s:.2f}s)")

    def harder(self) -> bool:
        """Search the incumbent harder (step 6 of ``formulations/exact.md`` section 1): a wide beam
        priced with the last LP's multipliers, and with ``params.reverse`` the pipeline's own
        steps on the reversed instance (free fixing, one LP, the same wide beam). True if that
        proves the incumbent optimal (no arc of the reversed graph can be in a better walk)."""
        p, st, dl = self.params, self.st, self.deadline
        t0 = time.perf_counter()
        found = []
        if p.bnb and p.wide_beam > 0 and len(self.mults) > 1:
            res = branch_and_bound(self.model, [self.mults[-1]], st.L, tol=TOL,
                                   max_rows=p.bnb_max_rows, leaders=p.bnb_leaders,
                                   beam=p.wide_beam, deadline=dl)
            if res.path is not None and st.better(res.path, _score(self.instance, res.path)):
                found.append(f"wide beam {st.L:.6g}")
        proof = False
        if p.reverse and not dl.expired():
            proof = self._reversed(found)
        self.hard_note = (f"harder incumbent search ({', '.join(found) or 'no better walk'}, "
                          f"{time.perf_counter() - t0:.2f}s)")
        return proof

    def _reversed(self, found: list) -> bool:
        """The reversed instance: its time graph, free fixing and one LP at the incumbent, a wide
        beam priced by that LP; a walk it finds is reversed back. Its fixing and bounds are valid
        for this instance too (reversal maps the walks of one onto the other's, coverage, length
        and smoothness kept)."""
        p, st, dl = self.params, self.st, self.deadline
        rev = reversed_instance(self.instance)
        graph, _ = guarded_time_graph(rev, dl, max_arcs=p.max_arcs, seconds_per_arc=0.0)
        if graph is None or not graph.feasible:
            return False
        model = build_walk_model(rev, graph, exit_links=p.exit_links)
        mults = [walk_bound_multipliers(model)]
        for lp in (False, True):  # free fixing, then one LP-priced round
            if lp:
                if not p.lp:
                    return False
                m, _ = lp_multipliers(model, p.lp_share * dl.remaining(), p.threads)
                if m is None:
                    return False
                mults.append(m)
            keep, u = fixing_keep(graph, [lagrangian(model, m) for m in mults], st.L, TOL)
            st.bound(u)
            if not keep.any():
                st.U = st.L
                found.append("reversed graph: no arc left")
                return True
            graph, _ = restrict(graph, keep)
            if not graph.feasible:
                st.U = st.L
                found.append("reversed graph: no arc left")
                return True
            model = build_walk_model(rev, graph, exit_links=p.exit_links)
            if dl.expired():
                return False
        if p.bnb and p.wide_beam > 0:
            res = branch_and_bound(model, [mults[-1]], st.L, tol=TOL, max_rows=p.bnb_max_rows,
                                   leaders=p.bnb_leaders, beam=p.wide_beam, deadline=dl)
            if res.path is not None:
                back = res.path[::-1]
                if st.better(back, _score(self.instance, back)):
                    found.append(f"reversed wide beam {st.L:.6g}")
        return st.proven

    def search(self, max_rows: int, beam: int | None = None):
        """The branch and bound (or, with ``beam``, the beam search) on the reduced graph."""
        st = self.st
        res = branch_and_bound(self.model, self.mults, st.L, tol=TOL, max_rows=max_rows,
                               leaders=self.params.bnb_leaders, beam=beam, deadline=self.deadline)
        if res.path is not None:
            st.better(res.path, _score(self.instance, res.path))
        if res.complete:
            st.U = st.L
        else:
            st.bound(res.bound)
        return res


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    from ..engines.lattice_relaxations import cell_bound, upper_bound

    t0 = time.perf_counter()
    # exact's phases keep the deadline themselves: no set-up prediction (seconds_per_arc 0)
    tg, why = guarded_time_graph(instance, deadline, max_arcs=params.max_arcs, seconds_per_arc=0.0)
    if tg is None:
        return _without_graph(instance, params, rng, deadline, why)
    if not tg.feasible:
        return MethodOutput(INFEASIBLE, None,
                            message=no_walk(instance))
    if deadline.expired():  # the graph took the whole limit: no phase on it can start
        return _without_graph(instance, params, rng, deadline,
                              "time limit reached just after building the time graph")
    st = _State(None, -math.inf, notes=[])
    st.bound(cell_bound(instance))
    cl = _Closure(instance, tg, params, deadline, st)
    search = params.bnb  # the branch and bound and the beam search (4 and 8 moves)

    def done(status, proof=None):
        st.notes.append(cl.note())
        st.notes.append(f"total {time.perf_counter() - t0:.2f}s")
        if status == OPTIMAL and st.path is None:  # a complete search found no walk at all
            return MethodOutput(INFEASIBLE, None, message="; ".join(st.notes))
        return st.output(status, proof)

    # 2. incumbent: the beam search
    if search and params.beam > 0 and not deadline.expired():
        res = cl.search(params.bnb_max_rows, beam=params.beam)
        st.notes.append(f"beam search {st.L:.6g} ({res.seconds:.2f}s)" if st.path is not None
                        else f"beam search: no walk ({res.reason}, {res.seconds:.2f}s)")
        if res.complete:
            return done(OPTIMAL, "the beam search cut nothing (a complete branch and bound)")
    if st.proven:
        return done(OPTIMAL, "the incumbent reaches a bound (distinct-cell or the search's)")
    if deadline.expired():  # the model set-up or the beam took the rest of the limit
        if st.path is None:
            return _without_graph(instance, params, rng, deadline,
                                  "time limit reached before a walk was found on the time graph")
        return done(TIME_LIMIT)
    # 3. the free fixing round (walk-bound multipliers): often a proof already
    if st.path is not None and cl.fix(lp=False):
        return done(OPTIMAL, "fixing (no arc can be in a better walk)" if cl.empty
                    else "the incumbent reaches the walk bound")
    if st.path is None or cl.graph.n_arcs > params.lns_min_arcs:
        # 4. no walk yet, or a graph whose LP is costly: lns first (on large grids it often reaches
        # the walk bound, a proof without any LP)
        t1 = time.perf_counter()
        path, L = incumbent(instance, params, rng, deadline)
        better = st.better(path, L)
        st.notes.append(f"lns {L:.6g} ({time.perf_counter() - t1:.2f}s)")
        if st.proven:
            return done(OPTIMAL, "the incumbent reaches a bound")
        if params.bounds_share > 0:  # the bound method's bounds, on the grid (no time graph)
            t1 = time.perf_counter()
            b = upper_bound(instance, incumbent=st.L if st.path is not None else 0.0,
                            deadline=Deadline(params.bounds_share * max(deadline.remaining(), 0)))
            st.bound(b.value)
            st.notes.append(f"lattice_relaxations.upper_bound {b.value:.6g} ({time.perf_counter() - t1:.2f}s)")
            if st.proven:
                return done(OPTIMAL, "the incumbent reaches the bound of bounds.py")
        if better and cl.fix(lp=False):
            return done(OPTIMAL, "fixing (no arc can be in a better walk)" if cl.empty
                        else "the incumbent reaches the walk bound")
    if deadline.expired():
        return done(TIME_LIMIT)

    # 5. LP rounds: Lagrangian fixing with the LP duals (and beam searches priced by them)
    if cl.fix():
        return done(OPTIMAL, "fixing (no arc can be in a better walk)" if cl.empty
                    else "the incumbent reaches the Lagrangian bound")
    if deadline.expired():
        return done(TIME_LIMIT)

    # 6. a large reduced graph: a short branch and bound first (often the proof), else search the
    # incumbent harder (a wide beam, the reversed instance)
    if cl.graph.n_arcs > params.hard_arcs:
        if search:
            res = cl.search(min(params.bnb_probe_rows, params.bnb_max_rows))
            if res.complete or st.proven:
                st.notes.append(f"branch and bound: complete, largest layer "
                                f"{max(res.layers, default=0):,} rows, {res.seconds:.2f}s")
                return done(OPTIMAL, "branch and bound")
            st.notes.append(f"short branch and bound: {res.reason}, {res.seconds:.2f}s")
            if deadline.expired():
                return done(TIME_LIMIT)
        L0 = st.L
        if cl.harder():
            return done(OPTIMAL, "fixing on the reversed instance (no arc can be in a better walk)")
        if st.proven:
            return done(OPTIMAL, "the incumbent reaches a bound")
        if st.L > L0 and cl.fix(lp=False):
            return done(OPTIMAL, "fixing (no arc can be in a better walk)" if cl.empty
                        else "the incumbent reaches the Lagrangian bound")
        if deadline.expired():
            return done(TIME_LIMIT)

    # 7. the branch and bound
    if search:
        res = cl.search(params.bnb_max_rows)
        st.notes.append(f"branch and bound: {'complete' if res.complete else res.reason}, "
                        f"largest layer {max(res.layers, default=0):,} rows, {res.seconds:.2f}s")
        if res.complete or st.proven:
            return done(OPTIMAL, "branch and bound")
        if deadline.expired():
            return done(TIME_LIMIT)

    # 8. HiGHS on the reduced graph
    model = cl.model
    start = arcs_of(model, st.path) if st.path is not None else None
    out = solve_highs(model, time_limit=deadline.remaining(),
                      objective_bound=st.L + TOL if st.path is not None else None,
                      start=start, threads=params.threads)
    if out.x is not None:
        try:
            pts = walk_of(model, out.x)
            st.better(pts, _score(instance, pts))
        except TrailError:
            pass
    st.notes.append(f"HiGHS on the reduced graph: {out.status}, {out.runtime_s:.2f}s")
    if out.finished and st.path is not None:
        st.U = st.L
        return done(OPTIMAL, "HiGHS on the reduced graph")
    if out.finished and out.x is None:  # no walk at all (cannot happen: the graph has one)
        return MethodOutput(INFEASIBLE, None, message="; ".join(st.notes))
    st.bound(out.dual_bound)
    if st.proven:
        return done(OPTIMAL, "the incumbent reaches HiGHS's bound")
    return done(TIME_LIMIT)
