"""The one result type ([contract, section 5][contract-5]), as JSON and as a CSV row.

A :class:`Result` is only ever built by :func:`make_result`, which re-scores the path with the
evaluator: ``coverage``, ``length``, ``smoothness`` and ``feasible`` never come from a method.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import status as _status
from .evaluate import drop_repeats, evaluate
from .instance import Instance

#: every status ([contract, section 5][contract-5]), in order; the closed set is
#: :data:`cbpp_opt.status.ALL`
STATUSES = _status.ORDER

#: column order of the CSV row ([contract, section 5][contract-5] fields, then ``message``)
CSV_FIELDS = ("instance", "method", "status", "path", "coverage", "length", "smoothness",
              "feasible", "bound", "gap", "runtime_s", "seed", "rise", "params", "message")


@dataclass(frozen=True)
class Result:
    """The result of one solve: the fields of [contract, section 5][contract-5].

    Made by :func:`make_result` (through :func:`cbpp_opt.solve`), which re-scores the path, so
    ``coverage``, ``length``, ``smoothness`` and ``feasible`` are always the evaluator's.

    Attributes
    ----------
    instance, method : str
        The instance's name and the method's.
    status : str
        One of the six statuses of :mod:`cbpp_opt.status`.
    path : list of [x, y] or None
        The path, repeated consecutive points dropped.
    coverage, length, smoothness : float or None
        The evaluator's figures of ``path`` (None without a path).
    feasible : bool
        The evaluator's feasibility of ``path``.
    bound : float or None
        A proven upper bound on the optimum of the problem solved.
    gap : float or None
        ``(bound - coverage) / bound`` where there is a bound.
    runtime_s : float
        Wall-clock seconds of the solve.
    seed : int or None
        The seed of the solve's random generator.
    rise : float or None
        The paper's ``f_R`` (eq. 13) for generational methods, 1 for the others.
    params : dict
        Every parameter used, defaults filled in, and the time limit.
    message : str or None
        What the method has to say (an error's traceback, a proof's summary), else None.
    history : list of dict or None
        Per-generation records of generational methods; not part of the CSV row.
    """

    instance: str
    method: str
    status: str
    path: list[list[float]] | None
    coverage: float | None
    length: float | None
    smoothness: float | None
    feasible: bool
    bound: float | None
    gap: float | None
    runtime_s: float
    seed: int | None
    rise: float | None
    params: dict
    message: str | None = None
    history: list[dict] | None = field(default=None, compare=False)

    def __post_init__(self):
        _status.check(self.status)  # the closed set of [contract, section 5][contract-5]

    def to_dict(self, with_history: bool = True) -> dict:
        d = {k: getattr(self, k) for k in CSV_FIELDS}
        if with_history and self.history is not None:
            d["history"] = self.history
        return d

    def to_json(self, with_history: bool = True) -> str:
        return json.dumps(_jsonable(self.to_dict(with_history)), allow_nan=False)

    def csv_row(self) -> dict[str, Any]:
        """One CSV row: ``path`` and ``params`` as compact JSON, ``None`` as an empty cell."""
        row = {}
        for k in CSV_FIELDS:
            v = getattr(self, k)
            if k in ("path", "params"):
                v = None if v is None else json.dumps(_jsonable(v), separators=(",", ":"))
            row[k] = "" if v is None else v
        return row

    def to_csv(self, header: bool = True) -> str:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
        if header:
            writer.writeheader()
        writer.writerow(self.csv_row())
        return buf.getvalue()


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _plain_point(p) -> list:
    return [int(c) if float(c).is_integer() else float(c) for c in p]


#: relative gaps this close to 0 are rounding, not a gap (:func:`gap`)
GAP_ROUNDING = 1e-12


def gap(bound: float | None, coverage: float | None, feasible: bool = True) -> float | None:
    """The relative gap ``(bound - coverage) / bound`` of a coverage below a bound or an optimum
    ([contract, section 5][contract-5]): the one rule of a result's ``gap`` and of a study's gap
    columns.

    None when either is missing, and when the path is not ``feasible``: an infeasible path (a
    heuristic's ``not_found`` path, given so that users see it) solves nothing, and its coverage
    may exceed every bound. A bound that is not positive leaves no room to measure: a
    coverage that reaches it (a bound of 0 and a coverage of 0: the path is optimal) has gap 0.0;
    a coverage above it has no relative gap (None). The gap is never clipped: a coverage above a
    positive bound (an any-angle path against the lattice optimum) gives a negative gap. Only a
    gap within :data:`GAP_ROUNDING` of 0 is 0: a bound equal to a path's coverage, summed from the
    same weights in another order, differs from it in its last bits (7.916999999999998 against
    7.917 gave a gap of -2.2e-16), and the evaluator itself is exact to about 1e-12 a cell.

    Examples
    --------
    >>> gap(40.0, 30.0)
    0.25
    >>> gap(0.0, 0.0), gap(0.0, 1.0), gap(None, 3.0)
    (0.0, None, None)
    >>> gap(7.916999999999998, 7.917), gap(40.0, 30.0, feasible=False)
    (0.0, None)
    """
    if bound is None or coverage is None or not feasible:
        return None
    if bound > 0:
        g = (bound - coverage) / bound
        return 0.0 if abs(g) <= GAP_ROUNDING else g
    return 0.0 if coverage <= bound else None


def make_result(instance: Instance, method: str, status: str, path: Any, *,
                bound: float | None = None, runtime_s: float = 0.0, seed: int | None = None,
                rise: float | None = None, params: dict | None = None, message: str | None = None,
                history: list[dict] | None = None) -> Result:
    """Build a :class:`Result`, re-scoring ``path`` with the evaluator
    ([contract, section 5][contract-5]).

    ``status`` must be one of :data:`cbpp_opt.status.ALL`, else :class:`ValueError`."""
    _status.check(status)
    if path is not None and len(path) > 0:
        pts = drop_repeats(np.asarray(path, dtype=np.float64))
        metrics = evaluate(instance, pts)
        plain = [_plain_point(p) for p in pts]
        coverage, length, smooth, feasible = (metrics.coverage, metrics.length,
                                              metrics.smoothness, metrics.feasible)
    else:
        plain, coverage, length, smooth, feasible = None, None, None, None, False
    return Result(instance=instance.name, method=method, status=status, path=plain,
                  coverage=coverage, length=length, smoothness=smooth, feasible=feasible,
                  bound=bound, gap=gap(bound, coverage, feasible), runtime_s=float(runtime_s), seed=seed,
                  rise=rise, params=dict(params or {}), message=message, history=history)
