"""Shared by ``heuristics.py``, ``scaling.py`` and ``ga_quality.py`` (issue 22): one run of ABE or
NBE, today's code or the code before issue 22, and the time the evaluator alone needs for the
candidates that run scored.

"Today's code" is the whole package at :data:`BEFORE` (``main`` before issue 22), read from the
repository's history by :mod:`_baseline`: its GA engine, its operators *and its evaluator*, so that
"how much faster" is the speed-up a user sees, measured in the same run on the same machine. The
instance is rebuilt by that package from the same dictionary.

A run is ``module.run(instance, Params(), default_rng(seed), Deadline(None))``, the call
``registry.solve`` makes, timed around it (the re-scoring of the returned path excluded), the
same for both codes. The evaluator's time: the inputs the new run gave the evaluator
(``lattice_batch`` for ABE, ``evaluate_batch`` for NBE) are recorded, then scored again, batch by
batch, by today's evaluator alone: the floor that no GA code can go below without scoring fewer
candidates.
"""

from __future__ import annotations

import importlib
import math
import statistics
import sys
import time

import numpy as np

import _baseline
from cbpp_opt.methods import abe, nbe
from cbpp_opt.runtime import Deadline

#: ``main`` just before issue 22: the code the speed-up is measured against
BEFORE = "96dfd28"

# the module (the package's ``cbpp_opt.evaluate`` attribute is the function of that name)
evaluate = importlib.import_module("cbpp_opt.evaluate")

#: the evaluator entry point each method's module calls (recorded and re-timed)
ENTRY = {"abe": "lattice_batch", "nbe": "evaluate_batch"}


def code(method: str, which: str):
    """The module of ``method`` (``abe`` or ``nbe``) in today's (``"today"``, the code before
    issue 22) or the new code (``"new"``); with it, the Deadline type its ``run`` expects."""
    if which == "new":
        return {"abe": abe, "nbe": nbe}[method], Deadline
    return (_baseline.module(BEFORE, f"methods.{method}"),
            _baseline.module(BEFORE, "runtime").Deadline)


def _instance_for(which: str, instance):
    if which == "new":
        return instance
    return _baseline.module(BEFORE, "instance").instance_from_dict(instance.to_dict())


def run(method: str, which: str, instance, seed: int, record: bool = False):
    """One run: ``(seconds, coverage of the returned path, evaluator inputs or None)``."""
    module, deadline = code(method, which)
    name = ENTRY[method]
    inputs = []
    real = getattr(module, name)
    if record:
        def spy(inst, batch):
            inputs.append(batch)
            return real(inst, batch)
        setattr(module, name, spy)
    inst = _instance_for(which, instance)
    try:
        t = time.perf_counter()
        out = module.run(inst, module.Params(), np.random.default_rng(seed), deadline(None))
        dt = time.perf_counter() - t
    finally:
        setattr(module, name, real)
    cov = evaluate.evaluate(instance, out.path).coverage if out.path is not None else 0.0
    return dt, cov, (inputs if record else None)


def evaluator_seconds(method: str, instance, inputs) -> float:
    """The evaluator alone on the batches one run gave it."""
    fn = getattr(evaluate, ENTRY[method])
    t = time.perf_counter()
    for batch in inputs:
        fn(instance, batch)
    return time.perf_counter() - t


def n_candidates(inputs) -> int:
    return sum(len(b) for b in inputs)


def compare(method: str, instance, seeds) -> dict:
    """Median seconds a run of today's and the new code (interleaved seed by seed, so that both
    see the same load), the evaluator's for the new code's candidates, and the candidates."""
    old, new, ev, cand = [], [], [], []
    try:
        code(method, "today")
    except _baseline.BaselineUnavailable as exc:  # no history here: the new code alone
        print(f"(the code before issue 22 is not available: {exc})", file=sys.stderr)
        old = None
    for s in seeds:
        if old is not None:
            old.append(run(method, "today", instance, s)[0])
        dt, _, inputs = run(method, "new", instance, s, record=True)
        new.append(dt)
        ev.append(evaluator_seconds(method, instance, inputs))
        cand.append(n_candidates(inputs))
    med = statistics.median
    return {"today": med(old) if old else math.nan, "new": med(new), "evaluator": med(ev),
            "candidates": med(cand)}


HEADER = ("| method | instance | today s | new s | today / new | evaluator s | new / evaluator "
          "| candidates |\n|---|---|---|---|---|---|---|---|")


def row(method: str, name: str, r: dict) -> str:
    return (f"| {method} | {name} | {r['today']:.3f} | {r['new']:.3f} | {r['today'] / r['new']:.1f} "
            f"| {r['evaluator']:.3f} | {r['new'] / r['evaluator']:.1f} | {r['candidates']:.0f} |")
