"""``milp``: the exact epsilon-constraint MILP of the lattice problem (paper eq. 11), in cvxpy.

Maximise the coverage ``f_c`` (eq. 3) of a walk S -> G on the 4- or 8-lattice subject to
``f_l <= eps_l`` (eq. 4-5) and ``f_s <= eps_s`` (eq. 7). The model is the time-expanded one of
``formulations/milp.md``, built on :mod:`cbpp_opt.engines.lattice_model`:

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
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..instance import Instance
from ..registry import Deadline, MethodOutput
from ..engines.lattice_model import (TimeGraph, TrailError, build_time_graph, coverage, euler_trail,
                            exit_matrix, trail_path)


@dataclass(frozen=True)
class Params:
    """Parameters of the exact MILP (paper eq. 11 in epsilon-constraint form).

    ``solver``: a cvxpy MILP solver name (HIGHS by default; SCIP, GUROBI, CBC, ... if installed).
    ``mip_gap``: relative optimality gap at which the solver stops (0 = prove the optimum).
    ``threads``: solver threads (0 = the solver's choice).
    ``exit_links``: add ``y_c <= [G in B(c)] + exits`` beside the entry links (a tighter LP);
    None = on 4 moves only (measured faster there, slower on 8 moves).
    ``verbose``: print the solver log.
    """

    solver: str = "HIGHS"
    mip_gap: float = 0.0
    threads: int = 1
    exit_links: bool | None = None
    verbose: bool = False


@dataclass
class Model:
    """The cvxpy problem with its variables and the graph it was built on."""

    graph: TimeGraph
    problem: object
    x: object
    size: dict


def build_model(instance: Instance, params: Params = Params(), graph: TimeGraph | None = None) -> Model:
    import cvxpy as cp

    tg = graph if graph is not None else build_time_graph(instance)
    cov = coverage(instance, tg.frm, tg.to, tg.prev)
    n = tg.n_arcs
    x = cp.Variable(n, boolean=True, name="x")
    b = np.zeros(tg.n_nodes)
    b[0], b[1] = -1.0, 1.0  # one unit leaves the start node, one reaches the end node
    # only cells with weight matter for the objective; zero-weight cells need no variable
    cells = np.flatnonzero(cov.weight > 0)
    y = cp.Variable(len(cells), name="y")
    cons = [tg.incidence() @ x == b, tg.length @ x <= instance.eps_length + 1e-9, y >= 0, y <= 1,
            y <= cov.s0[cells] + cov.entry[cells] @ x]
    exit_links = instance.moves == 4 if params.exit_links is None else params.exit_links
    if exit_links:
        ex, g0 = exit_matrix(instance, tg.frm, tg.to)
        cons.append(y <= g0[cells] + ex[cells] @ x)
    obj = cov.weight[cells] @ y
    n_q = 0
    keep_q = np.isin(cov.q_cell, cells)
    if keep_q.any():
        Q, q_cell = cov.quarter[np.flatnonzero(keep_q)], cov.q_cell[keep_q]
        n_q = len(q_cell)
        pos = np.searchsorted(cells, q_cell)  # row of y for each quarter's cell
        Y = sp.csr_matrix((np.ones(n_q), (np.arange(n_q), pos)), shape=(n_q, len(cells)))
        r = cp.Variable(n_q, name="r")
        cons += [r >= 0, r <= Q @ x, r + Y @ y <= 1]
        obj = obj + (cov.weight[q_cell] / 4.0) @ r
    prob = cp.Problem(cp.Maximize(obj), cons)
    size = {"T": tg.T, "nodes": tg.n_nodes, "arcs": n, "binaries": n, "continuous": len(cells) + n_q,
            "rows": tg.n_nodes + 1 + len(cells) * (2 if exit_links else 1) + 2 * n_q}
    return Model(graph=tg, problem=prob, x=x, size=size)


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


def walk_from_solution(graph: TimeGraph, xval) -> list[list[int]]:
    """The walk of an integer solution: the Euler trail of its chosen arcs, as points."""
    trail = euler_trail(graph.tail, graph.head, np.rint(np.asarray(xval)).clip(0))
    return trail_path(graph.instance, graph.frm, graph.to, trail)


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    import cvxpy as cp

    tg = build_time_graph(instance)
    if not tg.feasible:
        return MethodOutput("infeasible", None,
                            message="no eps_s-smooth walk from S to G within eps_length")
    model = build_model(instance, params, tg)
    seconds = deadline.remaining()
    if seconds <= 0:
        return MethodOutput("time_limit", shortest_walk(instance),
                            message="time limit reached while building the model")
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # a stop by the time limit is a status here, not a warning
            warnings.simplefilter("ignore", UserWarning)
            model.problem.solve(solver=params.solver.upper(), verbose=params.verbose,
                                **_solver_options(params, seconds))
    except cp.error.SolverError as exc:
        if deadline.expired():
            return MethodOutput("time_limit", shortest_walk(instance), message=f"solver stopped: {exc}")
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
        return MethodOutput("infeasible", None, message=msg)
    path, obj = None, model.problem.value
    # HiGHS hands back the last LP point when the limit stops it before any integer solution
    has_incumbent = (info.primal_solution_status == 2) if highs else status == cp.OPTIMAL
    if has_incumbent and model.x.value is not None and obj is not None and math.isfinite(obj):
        try:
            path = walk_from_solution(tg, model.x.value)
        except TrailError:
            path = None
    if status == cp.OPTIMAL and path is not None:
        bound = float(obj) if bound is None else max(bound, float(obj))
        return MethodOutput("optimal" if params.mip_gap == 0.0 else "feasible", path, bound=bound,
                            message=msg)
    if path is None:
        path = shortest_walk(instance)  # a feasible incumbent even when the solver found none
        msg += "; incumbent: the shortest walk"
    elif bound is not None:
        bound = max(bound, float(obj))
    return MethodOutput("time_limit", path, bound=bound, message=msg)


def shortest_walk(instance: Instance):
    """A shortest feasible walk (the ``shortest`` baseline), or None."""
    from . import shortest

    out = shortest.run(instance, shortest.Params(), None, Deadline(None))
    return out.path
