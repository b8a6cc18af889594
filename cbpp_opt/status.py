"""The statuses of a result ([contract, section 5][contract-5]) as named constants, with named
groups.

As cvxpy's ``settings.py`` does for its solver statuses: every module compares against these
constants and groups, never against a string literal, and :func:`cbpp_opt.result.make_result`
rejects any status outside :data:`ALL`.

[contract, section 5][contract-5] defines the six statuses:

- :data:`OPTIMAL` ``"optimal"``: a feasible path, proven optimal.
- :data:`FEASIBLE` ``"feasible"``: a feasible path, no proof of optimality.
- :data:`TIME_LIMIT` ``"time_limit"``: stopped by the time limit; the best path so far, which may be
  none or infeasible (a heuristic that had no feasible path when the limit stopped it).
- :data:`INFEASIBLE` ``"infeasible"``: proven that no feasible path exists.
- :data:`NOT_FOUND` ``"not_found"``: a heuristic ended (not by the time limit) without a feasible
  path; its best infeasible path may be given, and the message says so. It proves nothing.
- :data:`ERROR` ``"error"``: the method failed, a crash or a solver failure, with a ``message``.

The groups are frozensets, so ``status in PROVEN`` and ``df["status"].isin(PROVEN)`` both work.
"""

from __future__ import annotations

OPTIMAL = "optimal"
FEASIBLE = "feasible"
TIME_LIMIT = "time_limit"
INFEASIBLE = "infeasible"
NOT_FOUND = "not_found"
ERROR = "error"

#: every status, in [contract, section 5][contract-5]'s order (for messages and table columns)
ORDER: tuple[str, ...] = (OPTIMAL, FEASIBLE, TIME_LIMIT, INFEASIBLE, NOT_FOUND, ERROR)
#: the closed set of statuses: a result with any other status is rejected
ALL: frozenset[str] = frozenset(ORDER)

#: the status is a proof: of optimality (``optimal``) or of infeasibility (``infeasible``)
PROVEN: frozenset[str] = frozenset({OPTIMAL, INFEASIBLE})
#: the run ended normally with a feasible path
SOLUTION: frozenset[str] = frozenset({OPTIMAL, FEASIBLE})
#: the result may carry a path (feasible or not; ``time_limit`` possibly none)
WITH_PATH: frozenset[str] = frozenset({OPTIMAL, FEASIBLE, TIME_LIMIT, NOT_FOUND})
#: the result never carries a path
NO_PATH: frozenset[str] = frozenset({INFEASIBLE, ERROR})
#: the method ended without a feasible path and without being stopped by the time limit
NO_SOLUTION: frozenset[str] = frozenset({INFEASIBLE, NOT_FOUND, ERROR})
#: the time limit stopped the method
STOPPED: frozenset[str] = frozenset({TIME_LIMIT})
#: what a heuristic (a GA, APF, a planner) may return: it proves nothing, so never ``optimal`` nor
#: ``infeasible`` (``shortest`` and ``lns``, not exact either, may prove ``infeasible``)
HEURISTIC: frozenset[str] = frozenset({FEASIBLE, TIME_LIMIT, NOT_FOUND, ERROR})
#: how the message of a heuristic's ``not_found`` (or ``time_limit`` without a feasible path)
#: starts: every heuristic words it so ([contract, section 5][contract-5])
NO_FEASIBLE = "no feasible path found"


#: the method failed (a crash or a solver failure), as opposed to finding nothing (``not_found``)
FAILED: frozenset[str] = frozenset({ERROR})
#: an exact solver's run that gives a point of the epsilon-constraint front: proven
#: (``optimal``), or bracketed between its incumbent and its bound (``time_limit``)
EXACT_FRONT: frozenset[str] = frozenset({OPTIMAL, TIME_LIMIT})


def no_walk(instance, budget: bool = True) -> str:
    """How an ``infeasible`` lattice result words the proof that no walk exists, the same in every
    method that gives one (``exact``, ``milp``, ``milp-casadi``, ``shortest``, ``bound``; a
    solver's own verdicts, e.g. HiGHS's status, are worded apart): no eps_s-smooth walk from S to G,
    ``within eps_length`` when the budget is part of the proof, ``around the no-fly zones`` on an
    instance with zones; when the zones leave no walk at all (``instance.d_min`` is infinite),
    that is the reason given.

    Examples
    --------
    >>> from cbpp_opt.instance import instance_from_dict
    >>> inst = instance_from_dict({"weights": [[1.0] * 3] * 3, "start": [0, 1], "goal": [2, 1],
    ...                            "fov": 1, "eps_length": 2, "eps_smoothness": 0, "moves": 4,
    ...                            "no_fly": [[1, 0], [1, 1], [1, 2]]})
    >>> no_walk(inst)
    'no walk from S to G: the no-fly zones separate them'
    """
    if instance.no_fly and instance.d_min == float("inf"):
        return "no walk from S to G: the no-fly zones separate them"
    return ("no eps_s-smooth walk from S to G" + (" within eps_length" if budget else "")
            + (" around the no-fly zones" if instance.no_fly else ""))


def check(status: str) -> str:
    """``status`` itself if it is one of :data:`ALL`, else :class:`ValueError`."""
    if not isinstance(status, str) or status not in ALL:
        raise ValueError(f"status must be one of {', '.join(ORDER)}; got {status!r}")
    return status


__all__ = ["OPTIMAL", "FEASIBLE", "TIME_LIMIT", "INFEASIBLE", "NOT_FOUND", "ERROR", "ORDER", "ALL",
           "PROVEN", "SOLUTION", "WITH_PATH", "NO_PATH", "NO_SOLUTION", "STOPPED", "HEURISTIC",
           "FAILED", "EXACT_FRONT", "check", "no_walk"]
