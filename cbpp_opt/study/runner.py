"""The study runner: many runs of many methods on many instances, resumable, in parallel (``cbpp compare``).

A :class:`Study` names instances (files or folders), methods, seeds, a time limit and sweeps:
instance sweeps (``n_l`` sets ``eps_l = (1 + N_l) d_min``, paper eq. 25; ``eps_s``) and per-method
parameter sweeps (APF's ``C``, GA ``pop`` and ``g_max``, ...). :func:`expand` turns it into
:class:`Run` records, each with a key from content (:func:`key_for`): the instance variant (name,
budgets and content hashes, :func:`variant_key`), method, seed, the parameters and time limit as
given and as resolved (the method's ``Params`` with defaults), and the package version. An edited
instance, or a second file of the same name, is another variant and runs; its rows carry the
instance's short hash (column ``instance_hash``).

:func:`run_study` executes them in two phases: first the exact solver (``exact = "auto"``: the
``exact`` method) on every instance variant, with ``exact_time_limit`` as the rule of how far it
goes (its optimum, or where the limit stops it its bound, is what every other row's ``gap`` refers
to; the optional ``exact_max_cells`` adds a size rule, with a ``bound`` run beyond it), then the rest.
Each finished run is committed to the folder's results store at once
(:class:`~cbpp_opt.study.store.ResultsStore`: SQLite, exported as ``results.csv``), so an
interrupted study loses nothing, and a re-run skips every key already stored; the store locks the
folder, so a second study on it is refused. A method that fails gives an ``error`` row and the
study goes on. Runs go serially, over local worker processes (``jobs``, :class:`~.pool.LocalPool`: a
worker that dies takes only its run, retried once, then an ``error`` row; workers die with the
study's process), or over a Dask distributed cluster (``scheduler``).

A 4-move lattice method on an 8-move instance variant solves its 4-move restriction
(``inst.with_(moves=4)``: same weights, S, G, ``eps_l`` and ``eps_s``; every 4-move walk is an 8-move
walk), and the one evaluator scores the walk on the variant as given: the row's instance, ``moves``,
coverage and gap are the 8-move variant's, and its ``solved_as`` column says
``"4-move restriction"`` (empty for every other row). A status that is a proof about the
restriction (``optimal``, ``infeasible``) proves nothing about the variant: it becomes ``feasible``
or ``not_found``, and a bound on the restriction is dropped; the message says so. When a method
cannot run on a variant at all (the restriction does not exist because ``eps_l`` is below the
4-move S-G distance, or the method solves no such problem), :func:`plan` records a :class:`Skip`
with the reason, ``run_study`` keeps it in ``skipped.json`` and the report lists it.

Gap columns ([contract, section 3][contract-3]: an any-angle method can beat the lattice optimum, so
a gap may be negative; it is never clipped, only a gap within 1e-12 of 0 is 0, rounding:
:func:`cbpp_opt.result.gap`, the one rule of every gap column):

- ``optimum``: the proven optimum of the instance variant's lattice problem, when the exact solver
  proved it; ``gap = (optimum - coverage) / optimum`` and ``gap_kind = "proven"``.
- Otherwise, where the exact solver stopped at its limit with a bound, or the variant is larger
  than a study's ``exact_max_cells`` and the ``bound`` method gave one (:mod:`cbpp_opt.engines.lattice_relaxations`),
  ``gap = (bound - coverage) / bound`` (for a lattice method an upper bound on its true gap) and
  ``gap_kind = "bound"``; else both are empty.
- Rows of **any-angle** methods (``MethodSpec.problem == "any-angle"``: ``nbe``, ``apf``,
  ``refine``, ``anyangle``, ...) solve a larger problem than the lattice one, so the lattice optimum
  is no reference for them. Phase 0 also runs ``anyangle-bound`` (:mod:`cbpp_opt.engines.anyangle_relaxations`,
  a proven upper bound on the any-angle optimum) on every variant that any-angle methods of the
  study run on (when ``bounds`` is on beside an exact solver, or when ``anyangle-bound`` is
  named), and their rows get ``gap = (bound - coverage) / bound`` with
  ``gap_kind = "anyangle-bound"``: never negative for a feasible path. A lattice row without a lattice optimum or bound falls back to it as well (every
  lattice walk is an any-angle path).
- ``method_gap`` keeps [contract, section 5][contract-5]'s ``gap`` of the row itself (exact solvers:
  bound vs incumbent).
- A row whose path is infeasible (a heuristic's ``not_found`` or ``time_limit`` path, shown so
  that users see it) has no ``gap``: its coverage is not that of a solution, and can exceed every
  bound. ``gap_kind`` still names the variant's reference for the method.
"""


from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from .. import __version__, status
from ..errors import InputError, crash_text, warn
from ..instance import Instance, instance_from_dict, load_instance
from ..registry import MethodSpec, four_move_restriction, get, instance_for, resolve_params, solve
from ..result import Result, gap, make_result
from . import config
from .config import (ANYANGLE_BOUND, Study, check_study, exact_method, param_grid, phase0_only,
                     study_methods)
from .pool import DaskPool, make_pool
from .store import SHORT_HASH, ResultsStore, RunRecord, content_hash, run_key, variant_of

#: ``solved_as`` of a run of a 4-move method on an 8-move instance (column of results.csv)
RESTRICTION_4 = "4-move restriction"
#: the skipped (method, instance variant) pairs of a study, beside results.csv
SKIPPED_FILE = "skipped.json"


# --- expansion ----------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Run:
    """One run of a study (a method on an instance variant, with a seed and parameters); made by
    :func:`make_run`, which gives it its key."""

    key: str
    phase: int  # 0: exact solve that provides the optimum; 1: everything else
    variant: str  # key of the instance variant (name, eps_length, eps_smoothness)
    instance: dict  # validated instance JSON, as instance_from_dict takes it
    method: str
    seed: int | None
    params: dict
    time_limit: float | None
    n_l: float | None
    eps_s: float | None
    sweep: dict  # the swept method parameters of this run
    solved_as: str = ""  # RESTRICTION_4: the method solves the instance's 4-move restriction
    instance_hash: str = ""  # short content hash of the study's instance (empty: of ``instance``)


def make_run(variant: str, instance: dict, method: str, *, phase: int = 1, seed: int | None = None,
             params: dict | None = None, time_limit: float | None = None, n_l: float | None = None,
             eps_s: float | None = None, sweep: dict | None = None, solved_as: str = "",
             instance_hash: str = "") -> Run:
    """The :class:`Run` of ``method`` on the instance variant ``variant`` (:func:`variant_key`;
    ``instance`` its JSON), keyed by :func:`key_for`: the one way a study makes its runs."""
    params = dict(params or {})
    return Run(key=key_for(variant, method, seed, params, time_limit), phase=phase, variant=variant,
               instance=instance, method=method, seed=seed, params=params, time_limit=time_limit,
               n_l=n_l, eps_s=eps_s, sweep=dict(sweep or {}), solved_as=solved_as,
               instance_hash=instance_hash)


@dataclass(frozen=True)
class Skip:
    """A method that cannot run on an instance variant, and why (a line of report.md)."""

    variant: str  # key of the instance variant
    instance: str
    method: str
    reason: str
    n_l: float | None = None
    eps_s: float | None = None

    def to_dict(self) -> dict:
        return {"variant": self.variant, "instance": self.instance, "method": self.method,
                "reason": self.reason, "n_l": self.n_l, "eps_s": self.eps_s}


def instance_files(specs: Iterable[str]) -> list[Path]:
    files: list[Path] = []
    for s in specs:
        p = Path(s)
        if p.is_dir():
            found = sorted(p.rglob("*.json"))
            if not found:
                raise InputError("instances", f"no *.json instance files under {s!r}")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise InputError("instances", f"{s!r} is neither an instance file nor a folder")
    return files


@contextlib.contextmanager
def naming_file(path: Path) -> Iterator[None]:
    """Errors of the instance file ``path`` (reading it, its ``n_l`` budgets) named by the file:
    a folder of instances may hold many, and a field alone does not say which one is at fault."""
    try:
        yield
    except InputError as exc:
        if str(path) in exc.message or str(path) in exc.field:  # quoted already
            raise
        raise InputError(f"{path}: {exc.field}", exc.message) from None


def load_study_instance(path: Path) -> Instance:
    """One instance file of a study (:func:`load_instance`), its errors naming the file
    (:func:`naming_file`)."""
    with naming_file(path):
        return load_instance(path)


def instance_hash(inst: Instance) -> str:
    """The short content hash of an instance (column ``instance_hash``)."""
    return content_hash(inst)[:SHORT_HASH]


def variant_key(inst: Instance, base_hash: str | None = None) -> str:
    """The identity of an instance variant: its name and budgets (for the eye), the short hash of
    the study's instance it derives from (``base_hash``; default its own) and the hash of its own
    content, so that an edited file or two files of one name are different variants."""
    own = content_hash(inst)
    return json.dumps([inst.name, round(inst.eps_length, 9), round(inst.eps_smoothness, 9),
                       base_hash or own[:SHORT_HASH], own[:20]])


def resolve(method: str, params: dict, time_limit: float | None) -> dict:
    """What a run's parameters resolve to, as part of its key: the method's ``Params`` with its
    defaults filled in (None when they do not resolve: the run gives an ``error`` row), the time
    limit (the method's default when None) and the package version."""
    spec = get(method)
    try:
        values = dataclasses.asdict(resolve_params(spec.load().Params, params))
    except InputError:
        values = None
    limit = spec.default_time_limit if time_limit is None else float(time_limit)
    return {"params": values, "time_limit": limit, "version": __version__}


def key_for(variant: str, method: str, seed: int | None, params: dict,
            time_limit: float | None) -> str:
    """The key of a run (:func:`cbpp_opt.study.store.run_key` with :func:`resolve`)."""
    return run_key(variant, method, seed, params, time_limit, resolve(method, params, time_limit))


def _variants(inst: Instance, study: Study) -> Iterator[tuple[Instance, float | None, float | None]]:
    for n_l in study.n_l or (None,):
        for eps_s in study.eps_s or (None,):
            changes: dict[str, Any] = {}
            if n_l is not None:
                changes["eps_length"] = inst.eps_length_at(n_l)
            if eps_s is not None:
                changes["eps_smoothness"] = eps_s
            yield (inst.with_(**changes) if changes else inst), n_l, eps_s


def within_exact_size(inst: Instance, study: Study) -> bool:
    """Whether the study's exact solver runs on ``inst``: always, unless the study sets the
    optional size rule ``exact_max_cells`` and ``inst`` has more cells (the default rule is the
    exact solver's time limit: beyond it, its bound gives the gap)."""
    return study.exact_max_cells is None or inst.width * inst.height <= study.exact_max_cells


def how_to_run(spec: MethodSpec, inst: Instance) -> tuple[str | None, str]:
    """How ``spec`` runs on ``inst``: ``("", "")`` as given, ``(RESTRICTION_4, "")`` on its 4-move
    restriction (a 4-move method on an 8-move instance), ``(None, reason)`` not at all; the rule is
    :func:`cbpp_opt.registry.instance_for`'s."""
    target, why = instance_for(spec, inst)
    if target is None:
        return None, why
    return ("" if target is inst else RESTRICTION_4), ""


def plan(study: Study) -> tuple[list[Run], list[Skip]]:
    """Every run of the study, exact solves first, and every (method, variant) that cannot run."""
    exact = exact_method(study)
    # default: every method meant for studies (the exact one runs in phase 0 anyway)
    names = list(study_methods(study))
    phase0 = phase0_only(study)
    runs: list[Run] = []
    skips: list[Skip] = []
    seen: set[str] = set()

    def add(run: Run) -> None:
        if run.key not in seen:
            seen.add(run.key)
            runs.append(run)

    for path in instance_files(study.instances):
        base = load_study_instance(path)
        bhash = instance_hash(base)
        with naming_file(path):  # an n_l the instance refuses
            variants = list(_variants(base, study))
        for inst, n_l, eps_s in variants:
            vkey = variant_key(inst, bhash)
            idict = inst.to_dict()

            def skip(method: str, reason: str) -> None:
                skips.append(Skip(vkey, inst.name, method, reason, n_l, eps_s))

            prover = None
            if exact and within_exact_size(inst, study):
                prover = exact
            elif study.bounds and exact:
                prover = "bound"
            if prover:
                mode, why = how_to_run(get(prover), inst)
                if mode == "":  # a bound on a restriction is no bound on the instance
                    add(make_run(vkey, idict, prover, phase=0, time_limit=study.exact_time_limit,
                                 params=study.params.get(prover), n_l=n_l, eps_s=eps_s,
                                 instance_hash=bhash))
                else:
                    skip(prover, f"{why or 'only on the 4-move restriction'}: no proven optimum "
                                 "or bound for this variant, so no gap")
            if anyangle_reference(study, names, inst):
                add(make_run(vkey, idict, ANYANGLE_BOUND, phase=0,
                             params=study.params.get(ANYANGLE_BOUND), n_l=n_l, eps_s=eps_s,
                             instance_hash=bhash))
            for name in names:
                spec = get(name)
                if name in phase0:  # phase 0 runs them (above), on the variants they suit
                    if name not in (prover, ANYANGLE_BOUND):
                        skip(name, _not_prover(name, exact, inst, study))
                    continue
                mode, why = how_to_run(spec, inst)
                if mode is None:
                    skip(name, why)
                    continue
                seeds = list(range(study.seeds)) if spec.stochastic else [None]
                for params, swept in param_grid(study.params.get(name, {})):
                    for seed in seeds:
                        add(make_run(vkey, idict, name, seed=seed, params=params,
                                     time_limit=study.time_limit, n_l=n_l, eps_s=eps_s,
                                     sweep=swept, solved_as=mode, instance_hash=bhash))
    return runs, skips


def anyangle_reference(study: Study, names: list[str], inst: Instance) -> bool:
    """Whether phase 0 runs ``anyangle-bound`` on this variant (the rule of
    :func:`cbpp_opt.study.config.anyangle_reference`, with the methods that run on it)."""
    return config.anyangle_reference(study, names, lambda spec: how_to_run(spec, inst)[0] is not None)


def _not_prover(name: str, exact: str | None, inst: Instance, study: Study) -> str:
    cells = inst.width * inst.height
    if name == exact:
        return (f"the exact solver runs on variants of at most exact_max_cells = "
                f"{study.exact_max_cells} cells, this one has {cells}"
                + ("; bound runs instead" if study.bounds else ""))
    if exact is None:
        return "bound runs only beside an exact solver (the study's exact is none)"
    if within_exact_size(inst, study):
        if study.exact_max_cells is None:
            return (f"{exact} runs on every variant (its bound gives the gap where it stops at "
                    "exact_time_limit); bound runs only beyond exact_max_cells, which is not set")
        return (f"{exact} proves this variant ({cells} cells, at most exact_max_cells = "
                f"{study.exact_max_cells}); bound runs only on larger ones")
    return "bounds = false in the study"


def expand(study: Study) -> list[Run]:
    """Every run of the study, exact solves first (:func:`plan` without the skipped pairs)."""
    return plan(study)[0]


def save_skipped(store: ResultsStore, skips: Iterable[Skip]) -> None:
    """skipped.json: every (method, instance variant) pair a study could not run, merged with the
    pairs of earlier runs of the same ``out`` (as results.csv keeps their rows). Written through
    the ``store``, whose lock makes its process the folder's one writer."""
    known = {(d["variant"], d["method"]): d for d in read_skipped(store.out)}
    known.update({(k.variant, k.method): k.to_dict() for k in skips})
    if known:
        store.write_text(SKIPPED_FILE, json.dumps(list(known.values()), indent=1))


def read_skipped(out: str | os.PathLike) -> list[dict]:
    """The skipped pairs of a study folder; a damaged file counts as none (with a warning)."""
    p = Path(out) / SKIPPED_FILE
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return []
    except (OSError, ValueError, UnicodeDecodeError):
        warn(f"{p} is damaged; its pairs are left out")
        return []
    ok = {"variant", "instance", "method", "reason"}
    return [d for d in data if isinstance(d, dict) and ok <= set(d)] if isinstance(data, list) else []


# --- execution ----------------------------------------------------------------------------------

def execute(run: Run) -> RunRecord:
    """Solve one run; picklable, so that it can go to another process or a Dask worker. The
    record has no reference yet (:func:`run_study` sets it)."""
    inst = instance_from_dict(run.instance)
    try:
        if run.solved_as == RESTRICTION_4:
            result = solve_restricted(inst, run.method, seed=run.seed, time_limit=run.time_limit,
                                      params=run.params)
        elif run.solved_as:
            raise ValueError(f"unknown solved_as {run.solved_as!r}")
        else:
            result = solve(inst, run.method, seed=run.seed, time_limit=run.time_limit,
                           params=run.params)
    except InputError as exc:  # e.g. a parameter the method rejects: an error row, not a stop
        return failed_record(run, str(exc), inst)
    return record_of(run, inst, result)


def failed_record(run: Run, message: str, inst: Instance | None = None) -> RunRecord:
    """The ``error`` record of a run that gave no result (bad input, a worker process that died)."""
    inst = inst if inst is not None else instance_from_dict(run.instance)
    try:  # recorded as a result records them (every value, the time limit), where they resolve
        resolved = resolve(run.method, run.params, run.time_limit)
        params = {**(run.params if resolved["params"] is None else resolved["params"]),
                  "time_limit": resolved["time_limit"]}
    except InputError:  # a method no longer registered
        params = run.params
    return record_of(run, inst, make_result(inst, run.method, status.ERROR, None, seed=run.seed,
                                            params=params, message=message))


def record_of(run: Run, inst: Instance, result: Result) -> RunRecord:
    """The record of ``run``, whose instance variant is ``inst``, with its ``result``."""
    return RunRecord(result=result, key=run.key,
                     instance_hash=run.instance_hash or instance_hash(inst), phase=run.phase,
                     n_l=run.n_l, eps_s_sweep=run.eps_s, width=inst.width, height=inst.height,
                     moves=inst.moves, solved_as=run.solved_as, fov=inst.fov,
                     eps_length=inst.eps_length, eps_smoothness=inst.eps_smoothness,
                     d_min=inst.d_min, sweep=run.sweep)


def _execute_safely(run: Run) -> RunRecord:
    """:func:`execute`, with an unexpected exception (a bug, MemoryError) as an ``error`` row."""
    try:
        return execute(run)
    except Exception as exc:  # noqa: BLE001 - the study goes on
        return failed_record(run, crash_text(exc))


def solve_restricted(inst: Instance, method: str, **kw: Any) -> Result:
    """Solve the 4-move restriction of the 8-move ``inst`` with ``method`` and re-score the walk with
    the one evaluator on ``inst`` as given (the result's figures are the 8-move instance's).

    A proof about the restriction is none about ``inst``: ``optimal`` becomes ``feasible``,
    ``infeasible`` becomes ``not_found``, and a bound is dropped; the message says so. The
    restriction is :func:`cbpp_opt.registry.four_move_restriction`'s (an InputError where there
    is none); which methods the study runs on it is :func:`how_to_run`'s rule."""
    target, why = four_move_restriction(inst)
    if target is None:
        raise InputError("moves", why)
    res = solve(target, method, **kw)
    st = res.status
    notes = [f"solved on the {RESTRICTION_4} (moves = 4) of this 8-move instance"]
    if st in status.PROVEN:
        st = status.FEASIBLE if st == status.OPTIMAL else status.NOT_FOUND
        notes.append(f"status there {res.status}, which proves nothing about the 8-move problem")
    if res.bound is not None:
        notes.append(f"its bound {res.bound:.6g} on the restriction is no bound here")
    message = "; ".join(notes + ([res.message] if res.message else []))
    return make_result(inst, res.method, st, res.path, runtime_s=res.runtime_s, seed=res.seed,
                       rise=res.rise, params=res.params, message=message, history=res.history)


def _optimum_of(rec: RunRecord) -> tuple[float | None, str | None]:
    res = rec.result
    if res.status == status.OPTIMAL and res.coverage is not None:
        return res.coverage, "proven"
    if res.bound is not None:
        return res.bound, "bound"
    return None, None


def _anyangle_of(rec: RunRecord) -> tuple[float | None, str | None]:
    """The any-angle bound of an ``anyangle-bound`` record."""
    if rec.result.bound is not None:
        return rec.result.bound, "anyangle-bound"
    return None, None


def _reference(method: str, variant: str, optimum: dict,
               anyangle: dict) -> tuple[float | None, str | None]:
    """What a phase-1 row's gap refers to: the any-angle bound for an any-angle method (the lattice
    optimum is no bound on its problem), else the lattice optimum or bound, or the any-angle bound
    when the variant has neither."""
    try:
        problem = get(method).problem
    except InputError:  # a method no longer registered: an error row anyway
        problem = "lattice"
    if problem == "any-angle":
        return anyangle.get(variant, (None, None))
    opt, kind = optimum.get(variant, (None, None))
    if opt is None:
        return anyangle.get(variant, (None, None))
    return opt, kind


References = dict[str, tuple[float | None, str | None]]


def _better(new: tuple[float | None, str | None], old: tuple[float | None, str | None] | None) -> bool:
    """Whether reference ``new`` beats ``old`` for one variant: every stored phase-0 record of a
    variant (its content, budgets included, is in the key) proves its reference, so the best one
    counts: a proven optimum over any bound, the smallest bound among bounds; of two optima (equal
    but for rounding) the larger, a feasible path's coverage; none never replaces one."""
    if new[0] is None:
        return False
    if old is None or old[0] is None:
        return True
    if (new[1] == "proven") != (old[1] == "proven"):
        return new[1] == "proven"
    return new[0] > old[0] if new[1] == "proven" else new[0] < old[0]


def _references(records: Iterable[RunRecord]) -> tuple[References, References]:
    """The best reference of each instance variant (:func:`_better`) over its stored phase-0
    records, whatever their order or configuration (an exact run of another time limit, a
    ``bound`` run of another size rule): the lattice optimum or bound, and the any-angle bound."""
    optimum: References = {}  # of the lattice problem
    anyangle: References = {}  # of the any-angle problem
    for stored in records:
        if stored.phase == 0:
            vkey = variant_of(stored.key)
            if vkey is None:
                continue
            refs, ref = ((anyangle, _anyangle_of(stored)) if stored.result.method == ANYANGLE_BOUND
                         else (optimum, _optimum_of(stored)))
            if _better(ref, refs.get(vkey)):
                refs[vkey] = ref
    return optimum, anyangle


def with_gap(rec: RunRecord, variant: str, optimum: References, anyangle: References) -> RunRecord:
    """``rec`` with its study columns ``optimum``, ``gap_kind`` and ``gap`` by the rules of today:
    a phase-0 record against its own optimum or bound, a phase-1 record against its variant's
    reference (:func:`_reference`); the gap is :func:`cbpp_opt.result.gap`'s."""
    if rec.phase == 0:
        opt, kind = _anyangle_of(rec) if rec.result.method == ANYANGLE_BOUND else _optimum_of(rec)
    else:
        opt, kind = _reference(rec.result.method, variant, optimum, anyangle)
    return dataclasses.replace(rec, optimum=opt if kind == "proven" else None, gap_kind=kind or "",
                               gap=gap(opt, rec.result.coverage, rec.result.feasible))


def refresh_gaps(store: ResultsStore) -> int:
    """Give every stored record the gap of today's rules and references (:func:`with_gap`): a
    record stored before a rule changed, or before its variant's phase-0 run was made again
    (another time limit), kept the gap it was stored with. Returns how many rows changed."""
    records = store.records
    optimum, anyangle = _references(records)
    fresh = [with_gap(r, v, optimum, anyangle) for r in records
             if (v := variant_of(r.key)) is not None]
    return store.update_rows(fresh)


def run_study(study: Study, jobs: int | None = None, scheduler: str | None = None,
              progress: bool = True, runs: list[Run] | None = None) -> Path:
    """Run (or resume) a study; returns the path of its results.csv. Without ``runs``, the study's
    :func:`plan`, whose skipped pairs go to skipped.json.

    The folder ``study.out`` is locked for the study's duration (:class:`ResultsStore`): a second
    study on it is refused with an :class:`InputError`; the lock is released at the end, on an
    error and on an interrupt, and by the kernel if the process is killed.

    Parameters
    ----------
    study : Study
        What to run (:func:`make_study`, :func:`load_study`); results go to ``study.out``.
    jobs : int, optional
        Local worker processes; default all cores (1: everything in this process).
    scheduler : str, optional
        A Dask distributed scheduler's address, instead of local processes.
    progress : bool
        Show a progress bar on stderr.
    runs : list of Run, optional
        The runs to make instead of the study's own plan.

    Returns
    -------
    pathlib.Path
        The study's ``results.csv`` (beside it ``report.md``, ``results.sqlite``, ...).

    Raises
    ------
    InputError
        When another study holds the folder's lock, an instance of the study is bad, or an
        argument is of the wrong kind (``jobs`` not a positive integer, ...).
    """
    if not isinstance(study, Study):
        raise InputError("study", f"must be a Study (make_study or load_study), got "
                                  f"{type(study).__name__}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer))
                             or jobs < 1):
        raise InputError("jobs", f"must be a positive integer or None (all cores), got {jobs!r}")
    if scheduler is not None and not (isinstance(scheduler, str) and scheduler.strip()):
        raise InputError("scheduler", f"must be an address such as tcp://HOST:8786, got {scheduler!r}")
    check_study(study)  # a Study made in Python, not by make_study, meets the same rules
    if runs is None:
        runs, skips = plan(study)
    else:
        if not (isinstance(runs, (list, tuple)) and all(isinstance(r, Run) for r in runs)):
            raise InputError("runs", "must be a list of Run (make_run)")
        runs, skips = list({r.key: r for r in runs}.values()), []
    jobs = jobs or os.cpu_count() or 1
    with contextlib.ExitStack() as stack:
        dask = (stack.enter_context(DaskPool(scheduler, _execute_safely, failed_record))
                if scheduler else None)
        store = stack.enter_context(ResultsStore(study.out))
        store.save_instances({r.variant: r.instance for r in runs})
        save_skipped(store, skips)
        todo = [r for r in runs if r.key not in store.done]
        pool = dask or stack.enter_context(make_pool(jobs, len(todo), _execute_safely, failed_record,
                                                     (store.lock_fd,)))
        bar = stack.enter_context(contextlib.closing(_progress(len(runs), len(runs) - len(todo),
                                                               progress)))
        for phase in (0, 1):
            batch = [r for r in todo if r.phase == phase]
            if not batch:
                continue
            # phase 1: the references of the phase-0 records stored (this run's and earlier ones)
            optimum, anyangle = _references(store.records) if phase == 1 else ({}, {})
            by_key = {r.key: r for r in batch}
            records = stack.enter_context(contextlib.closing(pool.map(batch)))
            for rec in records:
                store.append(with_gap(rec, by_key[rec.key].variant, optimum, anyangle))
                bar.update(rec)
        refresh_gaps(store)  # the rows stored by an earlier run, by today's rules and references
        return store.path


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool):
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, unit="run", file=sys.stderr,
                             dynamic_ncols=True, disable=None)

    def update(self, rec: RunRecord) -> None:
        if self._bar is not None:
            res = rec.result
            self._bar.set_postfix_str(f"{res.method} {res.instance} {res.status}", refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _progress(total: int, done: int, enabled: bool) -> _Progress:
    return _Progress(total, done, enabled)
