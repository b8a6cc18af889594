"""``milp-casadi``: a second, independent exact MILP of the lattice problem (paper eq. 11), in casadi.

It cross-checks ``milp`` (cvxpy) with a *different* formulation on the same pruned sets
(:mod:`cbpp_opt.engines.lattice_model`), see ``formulations/milp.md`` section 6:

- ``x[j]`` integer multiplicities on the arcs of the *state* graph ``(cell, heading)`` (time
  projected out), ``0 <= x[j] <= floor(eps_l / length[j])``: a walk may take the same move again;
- flow balance: one unit out of S, one into the end node E; length ``sum length x <= eps_l``
  (eq. 4-5); smoothness in the arcs (eq. 7);
- coverage links as in ``milp`` (entries into each cell's block, quarter cells for diagonals, eq. 3);
- connectivity by cuts on integer solutions: for a component ``K`` of the chosen arcs that does not
  hold S, every arc ``f`` leaving a node of ``K`` gets ``x[f] <= U[f] * sum_{j into K} x[j]``, and the
  model is solved again. A balanced, connected multiset of arcs is one walk (its Euler trail).

Solved with casadi's ``Opti('conic')``, integer domain, and the MILP plugin casadi ships
(``highs`` by default, ``cbc`` also works). Meant for small instances (tests): every round is a
full MILP solve. The set-up honours the deadline as ``milp``'s does, by the same
:func:`cbpp_opt.methods.milp.time_graph_or_output` (on
:func:`cbpp_opt.engines.lattice_model.guarded_time_graph`: the time graph checks it at every layer;
beyond its size caps it is not built): status ``time_limit``, the shortest walk as incumbent.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..instance import TOL, Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, keep_interrupts, param
from ..status import ERROR, INFEASIBLE, OPTIMAL, TIME_LIMIT
from ..engines.lattice_model import (StateGraph, coverage, euler_trail, project_states,
                                     trail_path)
from .milp import setup_stopped, time_graph_or_output


def _milp_plugin(name) -> str | None:
    """What is wrong with ``name`` as the ``plugin`` parameter (a MILP plugin casadi has)."""
    import casadi as ca

    if not (isinstance(name, str) and name.strip() and ca.has_conic(name)):
        return f"must be a MILP plugin casadi has (highs, cbc), got {name!r}"
    return None


@dataclass(frozen=True)
class Params(CheckedParams):
    """``plugin``: casadi MILP plugin (``highs`` or ``cbc``); ``max_rounds``: cut rounds (each a MILP
    solve of paper eq. 11 with the subtours found so far cut off)."""

    plugin: str = param("highs", _milp_plugin)
    max_rounds: int = param(200, Interval(1))


def _dm(a):
    import casadi as ca

    if sp.issparse(a):
        a = sp.csc_matrix(a)
        return ca.DM(ca.Sparsity(a.shape[0], a.shape[1], a.indptr.tolist(), a.indices.tolist()),
                     a.data.tolist())
    return ca.DM(np.asarray(a, dtype=float))


def components_without_start(sg: StateGraph, mult: np.ndarray) -> list[np.ndarray]:
    """Node sets of the weakly connected components of the chosen arcs that miss the start node 0."""
    parent = {}

    def find(v):
        while parent.setdefault(v, v) != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    used = np.flatnonzero(mult > 0)
    for j in used:
        a, b = find(int(sg.tail[j])), find(int(sg.head[j]))
        if a != b:
            parent[a] = b
    groups = defaultdict(list)
    for v in list(parent):
        groups[find(v)].append(v)
    root = find(0)
    return [np.array(sorted(vs)) for r, vs in groups.items() if r != root]


def start_component(sg: StateGraph, mult: np.ndarray) -> np.ndarray:
    """``mult`` with the arcs of every component that misses S set to zero (still S -> E balanced)."""
    out = mult.copy()
    for K in components_without_start(sg, mult):
        out[np.isin(sg.tail, K)] = 0
    return out


def _cbc_interrupted(opti, params: Params) -> None:
    """KeyboardInterrupt when CBC stopped on a Ctrl-C: CBC sets its own SIGINT handler for the
    solve, so Python's never runs, and CBC ends "stopped by event handler" (its only event is the
    signal), which was an ``error`` result and the study went on."""
    if params.plugin == "cbc" and "event handler" in str(opti.stats().get("return_status", "")):
        raise KeyboardInterrupt


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    import casadi as ca

    tg, out = time_graph_or_output(instance, deadline)
    if out is not None:
        return out
    sg = project_states(tg)
    cov = coverage(instance, sg.frm, sg.to, sg.prev)
    if deadline.expired():
        return setup_stopped(instance, "time limit reached while building the model", deadline)
    n = sg.n_arcs
    upper = np.where(sg.length > 0, np.floor((instance.eps_length + TOL) / np.maximum(sg.length, 1e-12)), 1.0)
    upper = np.maximum(upper, 1.0)

    opti = ca.Opti("conic")
    x = opti.variable(n)
    opti.set_domain(x, "integer")
    b = np.zeros(sg.n_nodes)
    b[0], b[1] = -1.0, 1.0
    opti.subject_to(_dm(sg.incidence()) @ x == _dm(b))
    opti.subject_to(opti.bounded(0, x, _dm(upper)))
    # casadi refuses a constant or empty constraint, so rows that would be one are left out: the
    # length row when every arc has length 0 (S = G and no move kept: 0 <= eps_l holds), the
    # coverage rows when no cell weighs anything (every walk covers 0)
    if sg.length.any():
        opti.subject_to(_dm(sg.length[None, :]) @ x <= instance.eps_length + 1e-9)
    cells = np.flatnonzero(cov.weight > 0)
    obj = ca.DM(0.0)
    if len(cells):
        y = opti.variable(len(cells))
        opti.subject_to(opti.bounded(0, y, 1))
        opti.subject_to(y <= _dm(cov.s0[cells]) + _dm(cov.entry[cells]) @ x)
        obj = _dm(cov.weight[cells][None, :]) @ y
    keep_q = np.isin(cov.q_cell, cells)
    if keep_q.any():
        q_cell = cov.q_cell[keep_q]
        pos = np.searchsorted(cells, q_cell)
        Y = sp.csr_matrix((np.ones(len(q_cell)), (np.arange(len(q_cell)), pos)),
                          shape=(len(q_cell), len(cells)))
        r = opti.variable(len(q_cell))
        opti.subject_to(r >= 0)
        opti.subject_to(r <= _dm(cov.quarter[np.flatnonzero(keep_q)]) @ x)
        opti.subject_to(r + _dm(Y) @ y <= 1)
        obj = obj + _dm((cov.weight[q_cell] / 4.0)[None, :]) @ r
    opti.minimize(-obj)

    bound, best = None, None
    for rounds in range(1, params.max_rounds + 1):
        seconds = deadline.remaining()
        if seconds <= 0:
            break
        opts = {"error_on_fail": False, "verbose": False}
        if params.plugin == "highs":
            opts["highs"] = {"time_limit": float(seconds), "mip_rel_gap": 0.0, "threads": 1,
                             "log_to_console": False, "output_flag": False}
        else:  # cbc: its "seconds" (it had no limit: lost-person.json ran on past 70 s of 30)
            opts["cbc"] = {"seconds": float(seconds)}
        opti.solver(params.plugin, opts)
        with keep_interrupts():  # casadi turns a Ctrl-C into a warning
            try:
                sol = opti.solve_limited()
            except RuntimeError:
                _cbc_interrupted(opti, params)
                raise
        _cbc_interrupted(opti, params)
        stats = opti.stats()
        status = str(stats.get("return_status", ""))
        if "nfeasible" in status:
            if rounds == 1:
                return MethodOutput(INFEASIBLE, None, message="casadi model infeasible")
            break  # cuts only remove non-walks; the incumbent found before is then optimal
        if not stats.get("success", False):
            if "mip_dual_bound" in stats and math.isfinite(stats["mip_dual_bound"]):
                bound = -float(stats["mip_dual_bound"])
            if not deadline.expired():  # the solver failed before the time limit: not a limit
                return MethodOutput(ERROR, best, bound=bound, message=f"solver failed: {status}")
            break
        xv = np.rint(np.asarray(sol.value(x)).ravel()).clip(0)
        value = 0.0 - float(sol.value(opti.f))  # not -0.0 when nothing is covered
        bound = value if "mip_dual_bound" not in stats else max(value, -float(stats["mip_dual_bound"]))
        Ks = components_without_start(sg, xv)
        main = start_component(sg, xv)
        path = trail_path(instance, sg.frm, sg.to, euler_trail(sg.tail, sg.head, main))
        best = path
        if not Ks:
            return MethodOutput(OPTIMAL, path, bound=bound, message=f"{rounds} rounds")
        for K in Ks:
            inside = np.isin(sg.head, K)
            into = np.flatnonzero(inside & ~np.isin(sg.tail, K))
            enter = ca.sum1(x[into.tolist()]) if len(into) else 0
            for f in np.flatnonzero(np.isin(sg.tail, K)):
                opti.subject_to(x[int(f)] <= upper[f] * enter)
    if not deadline.expired():
        return MethodOutput(ERROR, best, bound=bound,
                            message=f"max_rounds = {params.max_rounds} subtour rounds did not close")
    if best is None:
        out = setup_stopped(instance, "stopped before the first solve ended", deadline)
        return MethodOutput(TIME_LIMIT, out.path, bound=bound, message=out.message)
    return MethodOutput(TIME_LIMIT, best, bound=bound, message="stopped before the cuts closed")
