"""``bound``: a proven upper bound on the lattice optimum for instances too large to solve exactly.

The bound is :func:`cbpp_opt.engines.lattice_relaxations.upper_bound` (the entering-line walk relaxation, the
distinct-cell bound and the Lagrangian walk bound, ``formulations/bounds.md``; the Lagrangian
search stops at the time limit with the best bound it has); the incumbent is the ``shortest`` baseline walk,
so the result's ``gap`` is the room the bound leaves above it. ``cbpp compare`` runs it on every
instance variant larger than its exact-solver limit, and measures every heuristic against it
(``gap_kind = bound``). Status ``feasible`` (a feasible walk, the optimum not proven), or
``infeasible`` when no smooth walk fits the budget (proven by ``shortest``), or ``time_limit`` when
the deadline stopped a bound's dynamic programme (every DP layer checks it): the bound given is
then still valid, only weaker. With no-fly zones the bounds stay valid (zones only remove walks;
the walk DPs take only the moves around them) and the shortest walk goes around them; if the
deadline stops that search there is no walk, only the bound. The shortest leg ``min_leg`` is
ignored by the bounds (it only removes walks: they stay valid); a walk that breaks it is no
incumbent path, and the status is then ``not_found`` (the bound given).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..engines.lattice_relaxations import upper_bound
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, MethodOutput
from ..status import FEASIBLE, INFEASIBLE, NOT_FOUND, TIME_LIMIT
from . import shortest


@dataclass(frozen=True)
class Params(CheckedParams):
    """No parameters: the bound is determined by the instance."""


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    base = shortest.run(instance, shortest.Params(), rng, deadline)
    if base.status == INFEASIBLE:
        return base
    from ..evaluate import evaluate

    # (no path only when the deadline stopped the search around no-fly zones: no incumbent then)
    m = None if base.path is None else evaluate(instance, base.path)
    # the walk is feasible without min_leg, so its coverage is an incumbent of what the bound
    # bounds (min_leg is ignored there: a smaller feasible set, the bound stays valid)
    known = 0.0 if m is None else m.coverage
    b = upper_bound(instance, incumbent=known, deadline=deadline)
    limited = base.status == TIME_LIMIT or deadline.expired()
    # the shortest walk meets every rule but min_leg, which may reject it (only then is it dropped)
    path = base.path if m is not None and m.feasible else None
    status = TIME_LIMIT if limited else (FEASIBLE if path is not None else NOT_FOUND)
    return MethodOutput(status, path, bound=b.value,
                        message=f"walk bound {b.walk:.6g}, distinct-cell bound {b.cells:.6g}, "
                                f"Lagrangian walk bound {b.lagrangian:.6g}"
                                + ("" if path is not None or base.path is None else
                                   "; the shortest walk breaks min_leg: no incumbent path")
                                + ("; stopped by the time limit (the bounds are valid, maybe weaker)"
                                   if limited else ""))
