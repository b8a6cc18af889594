"""The one MILP builder of the time-expanded walk model (``formulations/milp.md`` sections 1-5).

:func:`build_walk_model` writes the model once, as sparse matrices with named column and row
blocks, on the pruned time graph of :mod:`cbpp_opt.engines.lattice_model`; every user takes it from
here instead of writing the coverage links again:

- ``milp`` (:mod:`cbpp_opt.methods.milp`) turns the blocks into cvxpy constraints;
- ``lns`` (:func:`cbpp_opt.methods.lns.solve_window`) builds it with the window's marginal weights
  and a length tie-break, and solves it with :func:`solve_highs` (highspy) under an objective cutoff;
- an exact solver can hand it to :func:`solve_highs` with a start (:func:`arcs_of` a heuristic's
  walk), a cutoff and fixed columns (:meth:`WalkModel.with_bounds`), and take the row duals of
  its LP relaxation from :func:`solve_lp` (``exact``'s Lagrangian multipliers).

The HiGHS set-up (the model as a ``HighsLp``) has one owner, :func:`_pass_model`, used by both.

Columns, in this order (``WalkModel.cols``):

- ``x`` (``n_arcs``, binary): the walk takes arc ``j`` of the time graph;
- ``y`` (``[0, 1]``): cell ``cells[i]`` is covered in full, for the cells with positive weight;
- ``r`` (``[0, 1]``, 8 moves): quarter ``quarters[i]`` (row ``4 c + k`` of
  :func:`lattice_model.quarter_matrix`) is swept by a diagonal move and its cell is not full, for
  the quarters some arc sweeps that have positive weight.

Rows, in this order (``WalkModel.rows``), ``row_lo <= A v <= row_hi`` with ``v = (x, y, r)``:

- ``flow``: ``N x = b`` (``b = -1`` at the start node, ``+1`` at the end node, 0 elsewhere);
- ``length``: ``sum_j len_j x_j <= eps_l`` (+1e-9);
- ``entry``: ``y_c - sum_j entry[c, j] x_j <= s0_c``;
- ``exit`` (``exit_links``; default on 4 moves only): ``y_c - sum_j exit[c, j] x_j <= g0_c``;
- ``quarter``: ``r_i - sum_j quarter[i, j] x_j <= 0``;
- ``pair``: ``r_i + y_{c(i)} <= 1`` (just ``r_i <= 1`` when ``c(i)`` has no ``y`` column).

Objective, to *maximise*: ``c v = sum_c w_c y_c + sum_i q_i r_i - length_penalty * sum_j len_j x_j``
(``w`` the cell weights, ``q`` the quarter weights, ``W / 4`` by default: the evaluator's coverage).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..instance import Instance
from .lattice_model import (TimeGraph, build_time_graph, entry_matrix, euler_trail, exit_matrix,
                            quarter_matrix, start_cover, trail_path)

ROW_BLOCKS = ("flow", "length", "entry", "exit", "quarter", "pair")
COL_BLOCKS = ("x", "y", "r")
LENGTH_TOL = 1e-9  # the length row's slack (the evaluator's feasibility tolerance)


@dataclass(frozen=True, eq=False)
class WalkModel:
    """The walk MILP as matrices: ``max c v`` s.t. ``row_lo <= A v <= row_hi``,
    ``col_lo <= v <= col_hi``, ``v[integrality]`` integer (see the module docstring).

    ``cols[name]`` and ``rows[name]`` are the slices of the blocks (empty slices for absent ones);
    ``cells[i]`` is the cell of ``y`` column ``i``, ``quarters[i]`` the quarter row ``4 c + k`` of
    ``r`` column ``i`` and ``q_cell[i] = quarters[i] // 4`` its cell.
    """

    graph: TimeGraph
    cells: np.ndarray
    quarters: np.ndarray
    q_cell: np.ndarray
    A: sp.csc_matrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    integrality: np.ndarray  # bool per column: True = integer
    c: np.ndarray  # objective, to maximise
    cols: dict
    rows: dict
    exit_links: bool
    length_penalty: float

    @property
    def n_cols(self) -> int:
        return self.A.shape[1]

    @property
    def n_rows(self) -> int:
        return self.A.shape[0]

    @property
    def n_x(self) -> int:
        return self.graph.n_arcs

    @property
    def n_y(self) -> int:
        return len(self.cells)

    @property
    def n_r(self) -> int:
        return len(self.quarters)

    def block(self, row: str, col: str) -> sp.csr_matrix:
        """The submatrix of row block ``row`` and column block ``col``."""
        return self.A[self.rows[row], self.cols[col]].tocsr()

    def objective(self, v) -> float:
        """``c v`` of a full column vector ``v``."""
        return float(np.dot(self.c, np.asarray(v, dtype=np.float64)))

    @property
    def size(self) -> dict:
        tg = self.graph
        return {"T": tg.T, "nodes": tg.n_nodes, "arcs": tg.n_arcs, "binaries": self.n_x,
                "continuous": self.n_y + self.n_r, "rows": self.n_rows}

    def with_bounds(self, col_lo=None, col_hi=None) -> "WalkModel":
        """The same model with other column bounds (e.g. ``x_j`` fixed to 0 or 1)."""
        return dataclasses.replace(
            self, col_lo=self.col_lo if col_lo is None else np.asarray(col_lo, dtype=np.float64),
            col_hi=self.col_hi if col_hi is None else np.asarray(col_hi, dtype=np.float64))

    def complete(self, x) -> np.ndarray:
        """The full column vector of arc values ``x`` (0/1) with the best ``y`` and ``r`` for them
        (a start for :func:`solve_highs`): every ``y`` and ``r`` at the largest value its rows allow,
        ``y`` first (a full cell outweighs its quarters)."""
        x = np.rint(np.asarray(x, dtype=np.float64)[: self.n_x])
        y = np.ones(self.n_y)
        for name in ("entry", "exit"):
            sl = self.rows[name]
            if sl.stop > sl.start:  # y <= hi - A_x x  (the y coefficient is 1)
                y = np.minimum(y, self.row_hi[sl] - self.block(name, "x") @ x)
        y = np.clip(y, 0.0, 1.0)
        r = np.zeros(self.n_r)
        if self.n_r:
            r = np.minimum(1.0, -(self.block("quarter", "x") @ x))
            r = np.minimum(r, 1.0 - self.block("pair", "y") @ y)
            r = np.clip(r, 0.0, 1.0)
        return np.concatenate([x, y, r])


def _on_arcs(M: sp.spmatrix, move: np.ndarray, n_arcs: int) -> sp.csr_matrix:
    """A matrix over the move arcs ``move`` as one over all ``n_arcs`` arcs (zero end-arc columns)."""
    M = M.tocoo()
    return sp.csr_matrix((M.data, (M.row, move[M.col])), shape=(M.shape[0], n_arcs))


def build_walk_model(instance: Instance, graph: TimeGraph | None = None, *, weights=None,
                     quarter_weights=None, exit_links: bool | None = None,
                     length_penalty: float = 0.0) -> WalkModel:
    """The walk MILP of ``instance`` on ``graph`` (default: ``build_time_graph(instance)``).

    ``weights``: the weight of covering each cell in full (flattened ``y * width + x``; default the
    instance's ``W``); cells with weight 0 get no ``y`` column. ``quarter_weights``: the weight of
    each quarter ``4 c + k`` (8 moves; default ``W_c / 4``); quarters with weight 0 get no ``r``
    column. ``exit_links``: add the exit rows (None: on 4 moves only). ``length_penalty``: the
    objective loses this much per unit length (a tie-break towards shorter walks).
    """
    tg = graph if graph is not None else build_time_graph(instance)
    n_cells = instance.width * instance.height
    w = (np.asarray(instance.weights, dtype=np.float64).ravel() if weights is None
         else np.asarray(weights, dtype=np.float64).ravel())
    if len(w) != n_cells:
        raise ValueError(f"weights: need {n_cells} values, got {len(w)}")
    n = tg.n_arcs
    move = np.flatnonzero(tg.to >= 0)
    cells = np.flatnonzero(w > 0)
    ny = len(cells)
    exit_links = instance.moves == 4 if exit_links is None else bool(exit_links)

    quarters = np.zeros(0, dtype=np.int64)
    Q = None
    qw = (np.repeat(w, 4) / 4.0 if quarter_weights is None
          else np.asarray(quarter_weights, dtype=np.float64).ravel())
    if instance.moves == 8:
        if len(qw) != 4 * n_cells:
            raise ValueError(f"quarter_weights: need {4 * n_cells} values, got {len(qw)}")
        Q = _on_arcs(quarter_matrix(instance, tg.frm[move], tg.to[move]), move, n)
        quarters = np.flatnonzero((Q.getnnz(axis=1) > 0) & (qw > 0))
    nr = len(quarters)
    q_cell = quarters // 4

    Z = lambda r, c: sp.csr_matrix((r, c))  # noqa: E731
    Iy, Ir = sp.identity(ny, format="csr"), sp.identity(nr, format="csr")
    blocks, lo, hi, sizes = [], [], [], {}

    def add(name, bx, by, br, row_lo, row_hi):
        blocks.append([bx, by, br])
        lo.append(np.asarray(row_lo, dtype=np.float64))
        hi.append(np.asarray(row_hi, dtype=np.float64))
        sizes[name] = bx.shape[0]

    b = np.zeros(tg.n_nodes)
    b[0], b[1] = -1.0, 1.0  # one unit leaves the start node, one reaches the end node
    add("flow", tg.incidence(), Z(tg.n_nodes, ny), Z(tg.n_nodes, nr), b, b)
    add("length", sp.csr_matrix(tg.length[None, :]), Z(1, ny), Z(1, nr),
        [-np.inf], [instance.eps_length + LENGTH_TOL])
    E = _on_arcs(entry_matrix(instance, tg.frm[move], tg.to[move], tg.prev[move]), move, n)
    add("entry", -E[cells], Iy, Z(ny, nr), np.full(ny, -np.inf), start_cover(instance)[cells])
    if exit_links:
        X, g0 = exit_matrix(instance, tg.frm, tg.to)
        add("exit", -X[cells], Iy, Z(ny, nr), np.full(ny, -np.inf), g0[cells])
    else:
        add("exit", Z(0, n), Z(0, ny), Z(0, nr), [], [])
    has_y = np.isin(q_cell, cells)  # always, unless a quarter weighs more than 0 and its cell not
    pos = np.searchsorted(cells, q_cell)
    Y = sp.csr_matrix((np.ones(int(has_y.sum())), (np.flatnonzero(has_y), pos[has_y])), shape=(nr, ny))
    add("quarter", -Q[quarters] if nr else Z(0, n), Z(nr, ny), Ir, np.full(nr, -np.inf), np.zeros(nr))
    add("pair", Z(nr, n), Y, Ir, np.full(nr, -np.inf), np.ones(nr))

    # sp.bmat drops blocks with no rows or columns badly: stack the non-empty ones by hand
    rows_nonempty = [r for r, name in zip(blocks, ROW_BLOCKS) if sizes[name] > 0]
    A = sp.vstack([sp.hstack(r, format="csr") for r in rows_nonempty], format="csc")
    A.eliminate_zeros()
    A.sort_indices()
    rows, at = {}, 0
    for name in ROW_BLOCKS:
        rows[name] = slice(at, at + sizes[name])
        at += sizes[name]
    cols = {"x": slice(0, n), "y": slice(n, n + ny), "r": slice(n + ny, n + ny + nr)}
    c = np.concatenate([-float(length_penalty) * tg.length, w[cells], qw[quarters]])
    n_cols = n + ny + nr
    integ = np.zeros(n_cols, dtype=bool)
    integ[:n] = True
    return WalkModel(graph=tg, cells=cells, quarters=quarters, q_cell=q_cell, A=A,
                     row_lo=np.concatenate(lo), row_hi=np.concatenate(hi),
                     col_lo=np.zeros(n_cols), col_hi=np.ones(n_cols), integrality=integ, c=c,
                     cols=cols, rows=rows, exit_links=exit_links,
                     length_penalty=float(length_penalty))


# --- solving with highspy ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class HighsOutcome:
    """What :func:`solve_highs` found.

    ``finished``: solved to the end (HiGHS status optimal, infeasible, or objective bound reached);
    with a cutoff and no ``x``, that proves nothing beats ``objective_bound``. ``x``: the incumbent
    (all columns) or None (none found, or none beating ``objective_bound``); ``objective`` its
    ``c x``. ``dual_bound``: a proven upper bound on ``max c v`` (at least ``objective_bound`` when
    one was given; ``-inf``: proven infeasible, ``inf``: nothing known). ``status``: HiGHS's model
    status as ``optimal``, ``infeasible``, ``time_limit``, ... and ``objective_bound`` whenever the
    solve finished with nothing beating the cutoff (``model_status``: HiGHS's own enum).
    """

    status: str
    finished: bool
    x: np.ndarray | None
    objective: float | None
    dual_bound: float
    runtime_s: float
    model_status: object = None


def _status_name(status) -> str:
    name = getattr(status, "name", str(status))
    name = name[1:] if name.startswith("k") else name
    return "".join("_" + ch.lower() if ch.isupper() else ch for ch in name).lstrip("_")


def _pass_model(h, model: WalkModel, highspy, *, integer: bool, maximise: bool = False) -> None:
    """Hand ``model`` to the HiGHS instance ``h`` (the one place that builds a ``HighsLp``):
    ``integer`` keeps the integrality of the arc columns (else the LP relaxation); HiGHS minimises
    ``-c v`` unless ``maximise``, when it maximises ``c v`` (then the duals of the ``<=`` rows are
    ``>= 0``)."""
    A = model.A if model.A.format == "csc" else sp.csc_matrix(model.A)
    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = A.shape[1], A.shape[0]
    lp.col_cost_ = np.asarray(model.c if maximise else -model.c, dtype=np.float64)
    lp.col_lower_ = np.where(np.isfinite(model.col_lo), model.col_lo, -inf)
    lp.col_upper_ = np.where(np.isfinite(model.col_hi), model.col_hi, inf)
    lp.row_lower_ = np.where(np.isfinite(model.row_lo), model.row_lo, -inf)
    lp.row_upper_ = np.where(np.isfinite(model.row_hi), model.row_hi, inf)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = A.indptr
    lp.a_matrix_.index_ = A.indices
    lp.a_matrix_.value_ = A.data
    if maximise:
        lp.sense_ = highspy.ObjSense.kMaximize
    if integer:
        lp.integrality_ = [highspy.HighsVarType.kInteger if i else highspy.HighsVarType.kContinuous
                           for i in model.integrality]
    h.passModel(lp)


def solve_highs(model: WalkModel, *, time_limit: float, objective_bound: float | None = None,
                start=None, threads: int = 1, mip_rel_gap: float = 0.0,
                mip_abs_gap: float | None = None, verbose: bool = False) -> HighsOutcome:
    """Solve ``model`` with HiGHS (highspy's own API; HiGHS minimises ``-c v``).

    ``objective_bound``: only solutions with ``c v > objective_bound`` count (HiGHS's cutoff
    ``objective_bound = -objective_bound``; nodes that cannot beat it are pruned). ``start``: a
    start solution for ``setSolution``, all columns or the arc values only (completed by
    :meth:`WalkModel.complete`). ``mip_abs_gap``: None = HiGHS's default. Whatever HiGHS prints
    (its banner, the log with ``verbose``) goes to stderr, never to stdout.
    """
    import highspy

    from ..console import stdout_to_stderr

    t0 = time.perf_counter()
    cost = -model.c
    cutoff = None if objective_bound is None else -float(objective_bound)
    with stdout_to_stderr():
        h = highspy.Highs()
        opts = [("output_flag", bool(verbose)), ("time_limit", max(float(time_limit), 0.01)),
                ("threads", int(threads)), ("random_seed", 0), ("mip_rel_gap", float(mip_rel_gap))]
        if mip_abs_gap is not None:
            opts.append(("mip_abs_gap", float(mip_abs_gap)))
        if cutoff is not None:
            opts.append(("objective_bound", cutoff))
        for key, value in opts:
            h.setOptionValue(key, value)
        _pass_model(h, model, highspy, integer=True)
        if start is not None:
            v = np.asarray(start, dtype=np.float64)
            if len(v) != model.n_cols:
                v = model.complete(v)
            sol = highspy.HighsSolution()
            sol.col_value = v.tolist()
            h.setSolution(sol)
        h.run()
        status = h.getModelStatus()
        info = h.getInfo()
        x = None
        if info.primal_solution_status == 2:  # a feasible (integer) solution
            x = np.asarray(h.getSolution().col_value, dtype=np.float64)
            if cutoff is not None and not float(np.dot(cost, x)) < cutoff + 1e-9:
                x = None  # HiGHS's own start or a point that does not beat the bound
    MS = highspy.HighsModelStatus
    finished = status in (MS.kOptimal, MS.kInfeasible, MS.kObjectiveBound)
    name = _status_name(status)
    dual = -float(info.mip_dual_bound)  # HiGHS: -inf (min) when nothing is known, +inf if infeasible
    if status == MS.kInfeasible:
        dual = -math.inf
    if objective_bound is not None:
        # HiGHS prunes against the cutoff: its dual bound covers only what beats it (with a cutoff
        # above the optimum it says "optimal" for an incumbent that does not beat the cutoff, with
        # that incumbent's value as its dual bound)
        dual = max(dual, float(objective_bound))
        if finished and x is None:
            name = "objective_bound"  # solved to the end: nothing beats objective_bound
    if x is not None:
        dual = max(dual, model.objective(x))
    return HighsOutcome(status=name, finished=finished, x=x,
                        objective=None if x is None else model.objective(x), dual_bound=dual,
                        runtime_s=time.perf_counter() - t0, model_status=status)


@dataclass(frozen=True, eq=False)
class LpOutcome:
    """What :func:`solve_lp` found.

    ``status``: HiGHS's model status as ``optimal``, ``time_limit``, ... (``model_status``: its own
    enum); ``usable``: the solve ended optimal or at its time or iteration limit, so ``x`` and
    ``row_dual`` are a point and a dual vector of the right sizes (an interior point stopped early
    is not optimal, but its duals are still multipliers: any ``>= 0`` give a valid Lagrangian
    bound). ``value``: ``c x`` as HiGHS reports it; ``row_dual``: one dual per row, ``>= 0`` (up
    to solver precision) on the ``<=`` rows because the LP is solved maximising.
    """

    status: str
    usable: bool
    value: float | None
    x: np.ndarray | None
    row_dual: np.ndarray | None
    runtime_s: float
    model_status: object = None


def solve_lp(model: WalkModel, *, time_limit: float, threads: int = 1, ipm: bool = True,
             crossover: bool = False) -> LpOutcome:
    """The LP relaxation of ``model`` (all columns continuous), maximising ``c v`` with HiGHS:
    by default its interior point method without crossover (on the walk model of a 20x20 grid 5-10
    times faster than the simplex, and the duals are as good multipliers). Whatever HiGHS prints
    goes to stderr."""
    import highspy

    from ..console import stdout_to_stderr

    t0 = time.perf_counter()
    with stdout_to_stderr():
        h = highspy.Highs()
        opts = [("output_flag", False), ("threads", int(threads)), ("random_seed", 0),
                ("time_limit", max(float(time_limit), 0.01))]
        if ipm:
            opts += [("solver", "ipm"), ("run_crossover", "on" if crossover else "off")]
        for key, value in opts:
            h.setOptionValue(key, value)
        _pass_model(h, model, highspy, integer=False, maximise=True)
        h.run()
        status = h.getModelStatus()
        sol = h.getSolution()
        x = np.asarray(sol.col_value, dtype=np.float64)
        duals = np.asarray(sol.row_dual, dtype=np.float64)
        value = float(h.getInfo().objective_function_value)
    MS = highspy.HighsModelStatus
    usable = (status in (MS.kOptimal, MS.kTimeLimit, MS.kIterationLimit)
              and len(duals) == model.n_rows and len(x) == model.n_cols)
    return LpOutcome(status=_status_name(status), usable=usable, value=value if usable else None,
                     x=x if usable else None, row_dual=duals if usable else None,
                     runtime_s=time.perf_counter() - t0, model_status=status)


def walk_of(model: WalkModel | TimeGraph, x) -> list[list[int]]:
    """The walk of an integer solution (its arc columns ``x[:n_arcs]``; ``model`` a
    :class:`WalkModel` or its :class:`TimeGraph`): the Euler trail of the chosen arcs, as
    cell-centre points. Raises :class:`lattice_model.TrailError` if they are no walk."""
    tg = model.graph if isinstance(model, WalkModel) else model
    trail = euler_trail(tg.tail, tg.head, np.rint(np.asarray(x, dtype=np.float64)[: tg.n_arcs]).clip(0))
    return trail_path(tg.instance, tg.frm, tg.to, trail)


def arcs_of(model: WalkModel | TimeGraph, points) -> np.ndarray | None:
    """The arc values ``x`` (0/1, ``n_arcs``) of a walk given as its lattice points from S to G (unit
    steps), e.g. a heuristic's walk as a start for :func:`solve_highs` (with
    :meth:`WalkModel.complete`); None if the walk is not one of the graph's (too long, not
    smooth, off the mask, or not from S to G)."""
    tg = model.graph if isinstance(model, WalkModel) else model
    w = tg.instance.width
    pts = np.asarray(points, dtype=np.int64).reshape(-1, 2)
    if len(pts) == 0 or tuple(pts[0]) != tuple(tg.instance.start):
        return None
    cells = pts[:, 1] * w + pts[:, 0]
    move = np.flatnonzero(~tg.is_end)
    step = {(int(tg.tail[j]), int(tg.to[j])): int(j) for j in move}
    end = {int(tg.tail[j]): int(j) for j in np.flatnonzero(tg.is_end)}
    x = np.zeros(tg.n_arcs)
    v = 0
    for c in cells[1:]:
        j = step.get((v, int(c)))
        if j is None:
            return None
        x[j] += 1
        v = int(tg.head[j])
    j = end.get(v)
    if j is None:
        return None
    x[j] = 1
    return x
