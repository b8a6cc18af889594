"""The study runner: many runs of many methods on many instances, resumable, in parallel (``cbpp compare``).

A :class:`Study` names instances (files or folders), methods, seeds, a time limit and sweeps:
instance sweeps (``n_l`` sets ``eps_l = (1 + N_l) d_min``, paper eq. 25; ``eps_s``) and per-method
parameter sweeps (APF's ``C``, GA ``pop`` and ``g_max``, ...). :func:`expand` turns it into
:class:`Run` records, each with a key (instance variant, method, seed, parameters, time limit).

:func:`run_study` executes them in two phases: first the exact solver on every instance variant
small enough to prove (its optimum is what every other row's ``gap`` refers to), then the rest.
Each finished run is appended to ``results.csv`` at once and flushed, so an interrupted study
loses nothing, and a re-run skips every key already in the file. A method that fails gives an
``error`` row and the study goes on. Runs go serially, over local processes (``jobs``), or over a
Dask distributed cluster (``scheduler``).

Gap columns (SPEC section 3: an any-angle method can beat the lattice optimum, so a gap may be
negative; it is never clipped):

- ``optimum``: the proven optimum of the instance variant's lattice problem, when the exact solver
  proved it; ``gap = (optimum - coverage) / optimum`` and ``gap_kind = "proven"``.
- Otherwise, where the exact solver stopped with a bound, or the variant is larger than
  ``exact_max_cells`` and the ``bound`` method gave one (:mod:`cbpp_opt.engines.bounds`),
  ``gap = (bound - coverage) / bound`` (for a lattice method an upper bound on its true gap) and
  ``gap_kind = "bound"``; else both are empty.
- ``method_gap`` keeps SPEC section 5's ``gap`` of the row itself (exact solvers: bound vs incumbent).
"""


from __future__ import annotations

import itertools
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from ..errors import InputError
from ..instance import Instance, instance_from_dict, load_instance
from ..registry import get, methods as registered_methods, solve
from ..result import CSV_FIELDS
from .config import Study
from .store import ResultsFile, run_key, save_instances


# --- expansion ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Run:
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


def variant_key(inst: Instance) -> str:
    return json.dumps([inst.name, round(inst.eps_length, 9), round(inst.eps_smoothness, 9)])


def _variants(inst: Instance, study: Study) -> Iterator[tuple[Instance, float | None, float | None]]:
    for n_l in study.n_l or (None,):
        for eps_s in study.eps_s or (None,):
            changes: dict[str, Any] = {}
            if n_l is not None:
                changes["eps_length"] = (1.0 + n_l) * inst.d_min
            if eps_s is not None:
                changes["eps_smoothness"] = eps_s
            yield (inst.with_(**changes) if changes else inst), n_l, eps_s


def _param_grid(sweeps: dict[str, Any]) -> list[tuple[dict, dict]]:
    """(all params, swept params) for every point of a method's parameter grid."""
    fixed = {k: v for k, v in sweeps.items() if not isinstance(v, list)}
    swept = {k: v for k, v in sweeps.items() if isinstance(v, list)}
    out = []
    for combo in itertools.product(*swept.values()):
        s = dict(zip(swept, combo))
        out.append(({**fixed, **s}, s))
    return out or [(fixed, {})]


def exact_method(study: Study) -> str | None:
    if study.exact is None or study.exact == "none":
        return None
    names = {m.name for m in registered_methods()}
    if study.exact == "auto":
        return "milp" if "milp" in names else None
    get(study.exact)
    return study.exact


def expand(study: Study) -> list[Run]:
    """Every run of the study, exact solves first."""
    exact = exact_method(study)
    # default: every method meant for studies (the exact one runs in phase 0 anyway)
    names = list(study.methods) or [m.name for m in registered_methods() if m.in_default_study]
    runs: list[Run] = []
    seen: set[str] = set()
    for path in instance_files(study.instances):
        base = load_instance(path)
        for inst, n_l, eps_s in _variants(base, study):
            vkey = variant_key(inst)
            idict = inst.to_dict()
            prover = None
            if exact and inst.width * inst.height <= study.exact_max_cells:
                prover = exact
            elif study.bounds and exact:
                prover = "bound"
            if prover and inst.moves in get(prover).moves:
                key = run_key(vkey, prover, None, {}, study.exact_time_limit)
                if key not in seen:
                    seen.add(key)
                    runs.append(Run(key, 0, vkey, idict, prover, None, {},
                                    study.exact_time_limit, n_l, eps_s, {}))
            for name in names:
                spec = get(name)
                if name in (exact, "bound") or (spec.problem == "lattice" and inst.moves not in spec.moves):
                    continue
                seeds = list(range(study.seeds)) if spec.stochastic else [None]
                for params, swept in _param_grid(study.params.get(name, {})):
                    for seed in seeds:
                        key = run_key(vkey, name, seed, params, study.time_limit)
                        if key in seen:
                            continue
                        seen.add(key)
                        runs.append(Run(key, 1, vkey, idict, name, seed, params, study.time_limit,
                                        n_l, eps_s, swept))
    return runs


# --- execution ----------------------------------------------------------------------------------

def execute(run: Run) -> dict:
    """Solve one run; picklable, so that it can go to another process or a Dask worker."""
    inst = instance_from_dict(run.instance)
    try:
        result = solve(inst, run.method, seed=run.seed, time_limit=run.time_limit,
                       params=run.params)
        row = result.csv_row()
        history = result.history
    except InputError as exc:  # e.g. a parameter the method rejects: an error row, not a stop
        row = {k: "" for k in CSV_FIELDS}
        row.update(instance=inst.name, method=run.method, status="error", feasible=False,
                   runtime_s=0.0, seed="" if run.seed is None else run.seed,
                   params=json.dumps(run.params), message=str(exc))
        history = None
    row.update(key=run.key, phase=run.phase, n_l="" if run.n_l is None else run.n_l,
               eps_s_sweep="" if run.eps_s is None else run.eps_s, width=inst.width,
               height=inst.height, cells=inst.width * inst.height, moves=inst.moves, fov=inst.fov,
               eps_length=inst.eps_length, eps_smoothness=inst.eps_smoothness, d_min=inst.d_min,
               method_gap=row.get("gap", ""), sweep=json.dumps(run.sweep, sort_keys=True))
    row["_history"] = history
    return row


def _optimum_of(row: dict) -> tuple[float | None, str | None]:
    if row.get("status") == "optimal" and row.get("coverage") not in ("", None):
        return float(row["coverage"]), "proven"
    if row.get("bound") not in ("", None):
        return float(row["bound"]), "bound"
    return None, None

def _map(runs: list[Run], jobs: int, scheduler: str | None) -> Iterator[dict]:
    """Execute runs and yield their rows as they finish."""
    if not runs:
        return
    if scheduler:
        from distributed import Client, as_completed as dask_completed

        with Client(scheduler) as client:
            futures = [client.submit(execute, r, pure=False, key=f"cbpp-{i}-{abs(hash(r.key))}")
                       for i, r in enumerate(runs)]
            for fut in dask_completed(futures):
                yield fut.result()
        return
    if jobs <= 1 or len(runs) == 1:
        for r in runs:
            yield execute(r)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(execute, r) for r in runs]
        for fut in as_completed(futures):
            yield fut.result()


def run_study(study: Study, jobs: int | None = None, scheduler: str | None = None,
              progress: bool = True, runs: list[Run] | None = None) -> Path:
    """Run (or resume) a study; returns the path of its results.csv."""
    out = Path(study.out)
    results = ResultsFile(out)
    runs = expand(study) if runs is None else list({r.key: r for r in runs}.values())
    save_instances(out, runs)
    todo = [r for r in runs if r.key not in results.done]
    jobs = jobs or os.cpu_count() or 1
    bar = _progress(len(runs), len(runs) - len(todo), progress)
    for phase in (0, 1):
        optimum: dict[str, tuple[float | None, str | None]] = {}
        if phase == 1:
            for row in results.rows:
                if row.get("phase") == "0":
                    vkey = json.dumps(json.loads(row["key"])[0])
                    optimum[vkey] = _optimum_of(row)
        batch = [r for r in todo if r.phase == phase]
        by_key = {r.key: r for r in batch}
        for row in _map(batch, jobs, scheduler):
            run = by_key[row["key"]]
            if phase == 0:
                opt, kind = _optimum_of(row)
            else:
                opt, kind = optimum.get(run.variant, (None, None))
            row["optimum"] = opt if kind == "proven" else ""
            row["gap_kind"] = kind or ""
            cov = row.get("coverage")
            if opt is not None and opt > 0 and cov not in ("", None):
                row["gap"] = (opt - float(cov)) / opt
            else:
                row["gap"] = ""
            results.append(row)
            bar(row)
    bar(None)
    return results.path


def _progress(total: int, done: int, enabled: bool) -> Callable[[dict | None], None]:
    if not enabled:
        return lambda row: None
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done, unit="run", file=sys.stderr, dynamic_ncols=True,
               disable=None)

    def update(row: dict | None) -> None:
        if row is None:
            bar.close()
            return
        bar.set_postfix_str(f"{row['method']} {row['instance']} {row['status']}", refresh=False)
        bar.update(1)

    return update
