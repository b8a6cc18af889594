"""``milp``: the exact epsilon-constraint MILP of the lattice problem (paper eq. 11), in cvxpy.

Maximise the coverage ``f_c`` (eq. 3) of a walk S -> G on the 4- or 8-lattice subject to
``f_l <= eps_l`` (eq. 4-5) and ``f_s <= eps_s`` (eq. 7). The model is the time-expanded one of
``formulations/milp.md``; its matrices come from the one builder,
:func:`cbpp_opt.engines.walk_model.build_walk_model` (on :mod:`cbpp_opt.engines.lattice_model`), and
:func:`build_model` writes each of its row blocks as cvxpy constraints:

- ``x[j]`` binary: the walk takes arc ``j`` of the pruned time graph (``t, cell, heading``) -> ...;
  one unit of flow from the start node to the end node, so every integer solution is one walk
  (revisits and repeated moves at different times included, no subtour possible);
- ``sum_j length[j] x[j] <= eps_l`` (eq. 4-5); the smoothness limit is in the arcs (eq. 7);
- ``y[c] <= s0[c] + sum_j entry[c, j] x[j]`` and ``y[c] <= 1``: cell ``c`` is covered in full only
  if the walk starts in or enters its block; with ``exit_links`` also ``y[c] <= g0[c] + exits``;
- 8 moves: ``r[i] <= sum_j quarter[i, j] x[j]``, ``y[c] + r[i] <= 1`` for the quarter cells a
  diagonal move sweeps; objective ``sum W y + sum W/4 r`` (the evaluator's lattice kernel, exactly).

Solved by HiGHS through cvxpy by default (``solver``): the result carries the incumbent, HiGHS's
dual bound (``mip_dual_bound``) and the status ``optimal`` / ``time_limit`` / ``infeasible``.

The set-up honours the time limit too: the time graph checks the deadline at every layer, the model
is compiled before the solver starts (so HiGHS gets the time that is left), and
:func:`cbpp_opt.engines.lattice_model.guarded_time_graph` builds no graph beyond
``MILP_MAX_STATES`` dense states or ``MILP_MAX_ARCS`` arcs (``eps_l = 1e6`` on 5x5, any large grid)
and keeps none whose model's build and presolve (which does not watch the limit) would not fit in
the time left (``SECONDS_PER_ARC``). In each case the status is ``time_limit``, with the
``shortest`` walk as the incumbent and no bound.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, INFEASIBLE, OPTIMAL, TIME_LIMIT, no_walk
from ..engines.lattice_model import TimeGraph, TrailError, guarded_time_graph
from ..engines.walk_model import COL_BLOCKS, ROW_BLOCKS, WalkModel, build_walk_model, walk_of


def _installed_solver(name) -> str | None:
    """What is wrong with ``name`` as the ``solver`` parameter (an installed cvxpy MILP solver)."""
    if not str(name).strip():
        return "must be a cvxpy solver name such as HIGHS"
    from cvxpy.reductions.solvers.defines import INSTALLED_MI_SOLVERS

    if str(name).upper() not in INSTALLED_MI_SOLVERS:
        return f"{name!r} is no installed cvxpy MILP solver (installed: {', '.join(INSTALLED_MI_SOLVERS)})"
    return None


@dataclass(frozen=True)
class Params(CheckedParams):
    """Parameters of the exact MILP (paper eq. 11 in epsilon-constraint form).

    ``solver``: a cvxpy MILP solver name (HIGHS by default; SCIP, GUROBI, CBC, ... if installed).
    ``mip_gap``: relative optimality gap at which the solver stops (0 = prove the optimum).
    ``threads``: solver threads (0 = the solver's choice).
    ``exit_links``: add ``y_c <= [G in B(c)] + exits`` beside the entry links (a tighter LP);
    None = on 4 moves only (measured faster there, slower on 8 moves).
    ``verbose``: print the solver log.
    """

    solver: str = param("HIGHS", _installed_solver)
    mip_gap: float = param(0.0, Interval(0, 1))
    threads: int = param(1, Interval(0))
    exit_links: bool | None = None
    verbose: bool = False


@dataclass
class Model:
    """The cvxpy problem with its variables, the graph and the matrices it was written from.

    ``variables``: the cvxpy variables of the column blocks ``x``, ``y``, ``r`` of ``walk``;
    ``constraints``: the cvxpy constraints of each row block of ``walk`` (``flow``, ``length``,
    ``entry``, ``exit``, ``quarter``, ``pair``)."""

    graph: TimeGraph
    problem: object
    x: object
    size: dict
    walk: WalkModel | None = None
    variables: dict = field(default_factory=dict)
    constraints: dict = field(default_factory=dict)


def _block_constraints(walk: WalkModel, name: str, variables: dict) -> list:
    """``row_lo <= A v <= row_hi`` on the rows of block ``name``, as cvxpy constraints on
    ``variables`` (``==`` where ``row_lo = row_hi``, one-sided where the other side is infinite)."""
    import cvxpy as cp

    sl = walk.rows[name]
    lo, hi = walk.row_lo[sl], walk.row_hi[sl]
    if len(lo) == 0:
        return []
    parts = [(walk.block(name, k), v) for k, v in variables.items()]
    parts = [(M, v) for M, v in parts if M.nnz]
    if not parts:  # constant rows (a length row with only zero-length arcs): 0 fits or nothing does
        return [] if ((lo <= 0) & (hi >= 0)).all() else [cp.Constant(0) >= 1]

    def lhs(rows):
        return sum(M[rows] @ v for M, v in parts)

    out = []
    eq = lo == hi
    for rows, make in ((np.flatnonzero(eq), lambda e, r: e == hi[r]),
                       (np.flatnonzero(~eq & np.isfinite(hi)), lambda e, r: e <= hi[r]),
                       (np.flatnonzero(~eq & np.isfinite(lo)), lambda e, r: e >= lo[r])):
        if len(rows):
            out.append(make(lhs(rows), rows))
    return out


def build_model(instance: Instance, params: Params = Params(), graph: TimeGraph | None = None) -> Model:
    """The cvxpy model of ``formulations/milp.md``, written from the blocks of
    :func:`cbpp_opt.engines.walk_model.build_walk_model` (no second copy of the links)."""
    import cvxpy as cp

    walk = build_walk_model(instance, graph, exit_links=params.exit_links)
    variables = {}
    for k in COL_BLOCKS:
        sl = walk.cols[k]
        n = sl.stop - sl.start
        if n == 0:
            continue
        integer = bool(walk.integrality[sl].all())
        if integer != bool(walk.integrality[sl].any()):
            raise ValueError(f"column block {k}: mixed integrality")
        if integer and (walk.col_lo[sl] == 0).all() and (walk.col_hi[sl] == 1).all():
            variables[k] = cp.Variable(n, boolean=True, name=k)
        else:
            variables[k] = cp.Variable(n, name=k, integer=integer,
                                       bounds=[walk.col_lo[sl], walk.col_hi[sl]])
    constraints = {name: _block_constraints(walk, name, variables) for name in ROW_BLOCKS}
    obj = sum(walk.c[walk.cols[k]] @ v for k, v in variables.items() if walk.c[walk.cols[k]].any())
    prob = cp.Problem(cp.Maximize(obj), [c for cs in constraints.values() for c in cs])
    return Model(graph=walk.graph, problem=prob, x=variables["x"], size=walk.size, walk=walk,
                 variables=variables, constraints=constraints)


def _solver_options(params: Params, seconds: float) -> dict:
    name = params.solver.upper()
    if name == "HIGHS":
        return {"time_limit": float(seconds), "mip_rel_gap": params.mip_gap,
                "threads": params.threads, "random_seed": 0}
    if name == "SCIP":
        return {"scip_params": {"limits/time": float(seconds), "limits/gap": params.mip_gap}}
    if name == "GUROBI":
        return {"TimeLimit": float(seconds), "MIPGap": params.mip_gap, "Threads": params.threads}
    if name == "CBC":
        return {"maximumSeconds": int(math.ceil(seconds)), "allowableGap": params.mip_gap}
    return {}


def walk_from_solution(graph: TimeGraph | WalkModel, xval) -> list[list[int]]:
    """The walk of an integer solution: the Euler trail of its chosen arcs, as points
    (:func:`cbpp_opt.engines.walk_model.walk_of`)."""
    return walk_of(graph, xval)


def setup_stopped(instance: Instance, why: str, deadline: Deadline) -> MethodOutput:
    """The set-up of an exact MILP could not finish (too large, or the deadline): ``time_limit``
    with the shortest walk as incumbent (a feasible one, or none if none exists) and no bound."""
    path = shortest_walk(instance, Deadline(max(deadline.remaining(), 0.0) + 0.5))
    return MethodOutput(TIME_LIMIT, path, message=f"{why}; incumbent: "
                                                  f"{'the shortest walk' if path else 'none'}")


def time_graph_or_output(instance: Instance,
                         deadline: Deadline) -> tuple[TimeGraph | None, MethodOutput | None]:
    """``(graph, None)``: the time graph of an exact MILP (``milp``, ``milp-casadi``) within its
    limits (:func:`cbpp_opt.engines.lattice_model.guarded_time_graph`); or ``(None, output)``, the
    end of the solve: :func:`setup_stopped` when the set-up does not fit, ``infeasible`` when no
    walk exists."""
    tg, why = guarded_time_graph(instance, deadline)
    if tg is None:
        return None, setup_stopped(instance, why, deadline)
    if not tg.feasible:
        return None, MethodOutput(INFEASIBLE, None,
                                  message=no_walk(instance))
    return tg, None


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    import cvxpy as cp

    tg, out = time_graph_or_output(instance, deadline)
    if out is not None:
        return out
    model = build_model(instance, params, tg)
    if deadline.expired():
        return setup_stopped(instance, "time limit reached while building the model", deadline)
    with warnings.catch_warnings():  # compile once now, so that the solver gets the time left
        warnings.simplefilter("ignore", UserWarning)
        model.problem.get_problem_data(params.solver.upper())
    seconds = deadline.remaining()
    if seconds <= 0:
        return setup_stopped(instance, "time limit reached while building the model", deadline)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # a stop by the time limit is a status here, not a warning
            warnings.simplefilter("ignore", UserWarning)
            model.problem.solve(solver=params.solver.upper(), verbose=params.verbose,
                                **_solver_options(params, seconds))
    except cp.error.SolverError as exc:
        if deadline.expired():
            return setup_stopped(instance, f"solver stopped: {exc}", deadline)
        raise
    status = model.problem.status
    stats = model.problem.solver_stats
    info = getattr(stats, "extra_stats", None)
    highs = params.solver.upper() == "HIGHS" and info is not None
    bound = None
    if highs and math.isfinite(info.mip_dual_bound):
        bound = -float(info.mip_dual_bound)  # cvxpy minimises -f_c
    msg = f"model {model.size}, solve {time.perf_counter() - t0:.3f}s"
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return MethodOutput(INFEASIBLE, None, message=msg)
    path, obj = None, model.problem.value
    # HiGHS hands back the last LP point when the limit stops it before any integer solution
    has_incumbent = (info.primal_solution_status == 2) if highs else status == cp.OPTIMAL
    if has_incumbent and model.x.value is not None and obj is not None and math.isfinite(obj):
        try:
            path = walk_of(model.walk, model.x.value)
        except TrailError:
            path = None
    if status == cp.OPTIMAL and path is not None:
        bound = float(obj) if bound is None else max(bound, float(obj))
        return MethodOutput(OPTIMAL if params.mip_gap == 0.0 else FEASIBLE, path, bound=bound,
                            message=msg)
    if path is None:  # a feasible incumbent even when the solver found none
        path = shortest_walk(instance, Deadline(max(deadline.remaining(), 0.0) + 0.5))
        msg += "; incumbent: the shortest walk"
    elif bound is not None:
        bound = max(bound, float(obj))
    return MethodOutput(TIME_LIMIT, path, bound=bound, message=msg)


def shortest_walk(instance: Instance, deadline: Deadline | None = None):
    """A shortest feasible walk (the ``shortest`` baseline), or None."""
    from . import shortest

    out = shortest.run(instance, shortest.Params(), None, Deadline.of(deadline))
    return out.path
