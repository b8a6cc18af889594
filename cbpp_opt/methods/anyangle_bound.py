"""``anyangle-bound``: a proven upper bound on the any-angle optimum
([contract, section 3][contract-3]).

The bound is :func:`cbpp_opt.engines.anyangle_relaxations.upper_bound`: the smallest of the mass bound,
the slice bound (one LP), the Lagrangian checkpoint relaxation (the smallest bound its
cutting-plane search meets) and, when ``eps_s = 0``, the coverage of the segment S-G
(formulations/anyangle_bound.md). It holds for every path of the contract: real vertices anywhere
in the area, the instance's ``eps_l`` and ``eps_s``; so it also bounds every lattice optimum and
NBE's class. ``cbpp compare`` measures the rows of any-angle methods against it
(``gap_kind = anyangle-bound``).

The mass bound comes first (one pass over the cells), so a valid bound exists whatever stops the
rest. The incumbent is the segment S-G (always a feasible any-angle path), or the ``shortest``
baseline walk (given at most ``shortest_share`` of the time left) when it covers more, so the
result's ``gap`` is the room the bound leaves above it. The checkpoint relaxation ends after
``iterations`` relaxations, after ``stall`` in a row that do not lower the bound, or at the time
limit (the registry's default limit for it is 10 s, which is what ``cbpp compare`` gives it in
phase 0; on the paper's scenarios it stalls after 7 relaxations, in about 2 s). Status
``feasible``, or ``time_limit`` when the time limit stopped a phase (the bound given is valid, only
weaker: formulations/anyangle_bound.md, 2.8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..engines.anyangle_relaxations import mass_bound, upper_bound
from ..evaluate import evaluate
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import FEASIBLE, TIME_LIMIT
from . import shortest


@dataclass(frozen=True)
class Params(CheckedParams):
    """The checkpoint relaxation's resolution and effort (formulations/anyangle_bound.md, 2)."""

    checkpoint: bool = True  #: run the checkpoint relaxation
    slices: bool = True  #: run the slice bound (one LP)
    sub: int = param(4, Interval(1))  #: 1 / h: checkpoints are rounded to a lattice of spacing h
    #: g / h: consecutive checkpoints are g apart in Chebyshev distance
    steps: int = param(2, Interval(1))
    iterations: int = param(60, Interval(1))  #: most relaxations solved by the cutting-plane search
    #: the search ends after this many relaxations in a row that do not lower it
    stall: int = param(6, Interval(1))
    #: most share of the time left for the shortest walk (incumbent)
    shortest_share: float = param(0.2, Interval(0, 1))


def run(instance: Instance, params: Params, rng, deadline: Deadline) -> MethodOutput:
    mass = mass_bound(instance)  # first: a valid bound whatever stops the rest
    seg = [list(instance.start), list(instance.goal)]
    path, cov = seg, evaluate(instance, seg).coverage
    limited = False
    if params.shortest_share > 0 and not deadline.expired():
        sub = Deadline(min(deadline.remaining(), params.shortest_share * deadline.remaining()))
        base = shortest.run(instance, shortest.Params(), rng, sub)
        limited |= base.status == TIME_LIMIT and sub.expired() and deadline.expired()
        if base.path is not None:
            m = evaluate(instance, base.path)
            if m.feasible and m.coverage >= cov:
                path, cov = base.path, m.coverage
    b = upper_bound(instance, checkpoint=params.checkpoint, incumbent=cov, deadline=deadline,
                    mass=mass, slices=params.slices, sub=params.sub, steps=params.steps,
                    iterations=params.iterations,
                    stall=params.stall)
    limited |= deadline.expired()
    fmt = lambda v: "not run" if v == math.inf else f"{v:.6g}"  # noqa: E731
    return MethodOutput(TIME_LIMIT if limited else FEASIBLE, path, bound=b.value,
                        message=f"mass {fmt(b.mass)}, slice {fmt(b.slice)}, checkpoint {fmt(b.checkpoint)}, "
                                f"straight {fmt(b.straight)}, relaxations {b.iterations}"
                                + ("; stopped by the time limit (the bound is valid, maybe weaker)"
                                   if limited else ""))
