"""Studies: many runs of many methods on many instances, resumable, in parallel (``cbpp compare``).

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
  ``exact_max_cells`` and the ``bound`` method gave one (:mod:`cbpp_opt.bounds`),
  ``gap = (bound - coverage) / bound`` (for a lattice method an upper bound on its true gap) and
  ``gap_kind = "bound"``; else both are empty.
- ``method_gap`` keeps SPEC section 5's ``gap`` of the row itself (exact solvers: bound vs incumbent).
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import itertools
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from .errors import InputError
from .instance import Instance, instance_from_dict, load_instance
from .registry import get, methods as registered_methods, solve
from .result import CSV_FIELDS

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: columns of results.csv: SPEC section 5 fields, then the study's own
STUDY_FIELDS = ("key", "phase", "n_l", "eps_s_sweep", "width", "height", "cells", "moves", "fov",
                "eps_length", "eps_smoothness", "d_min", "optimum", "gap_kind", "method_gap",
                "sweep")
RESULT_FIELDS = CSV_FIELDS + STUDY_FIELDS


@dataclass(frozen=True)
class Study:
    """Everything a comparison needs; a TOML file holds the same keys (see ``load_study``)."""

    instances: tuple[str, ...] = ("data/paper",)
    methods: tuple[str, ...] = ()  # empty: every registered method
    seeds: int = 3  # runs per stochastic method (seeds 0..seeds-1); deterministic ones run once
    time_limit: float | None = None  # per run; None: each method's default
    n_l: tuple[float, ...] = ()  # instance sweep; empty: the instance's own eps_length
    eps_s: tuple[float, ...] = ()  # instance sweep; empty: the instance's own eps_smoothness
    params: dict[str, dict[str, Any]] = field(default_factory=dict)  # method -> {param: value|list}
    exact: str | None = "auto"  # method that proves optima; "auto": milp if registered, None: off
    exact_max_cells: int = 144  # instance variants larger than this get no exact run
    exact_time_limit: float = 120.0
    bounds: bool = True  # variants beyond exact_max_cells get a `bound` run, so every row has a gap
    out: str = "reports/latest"
    protocol: str = "plain"  # "plain": every method on every variant; "paper": section 7's stages
    paper: dict[str, Any] = field(default_factory=dict)  # options of the paper protocol


def load_study(path: str | os.PathLike, **overrides: Any) -> Study:
    """Read a study from TOML; unknown keys are an error naming the key."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError("config", f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("config", f"{str(p)!r} is not valid TOML: {exc}") from None
    study = make_study(data, base=p.parent)
    given = {k: v for k, v in overrides.items() if v is not None}
    return _override(study, given)


def _override(study: Study, given: dict) -> Study:
    """Command-line values win over the file's (they are relative to the working directory)."""
    if not given:
        return study
    merged = make_study(given)
    return dataclasses.replace(study, **{k: getattr(merged, k) for k in given})


def make_study(data: dict, base: Path | None = None) -> Study:
    names = {f.name for f in dataclasses.fields(Study)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(f"config.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(names))})")
    d = dict(data)
    for key in ("instances", "methods", "n_l", "eps_s"):
        if key in d:
            v = d[key]
            d[key] = tuple(v) if isinstance(v, (list, tuple)) else (v,)
    if base is not None:  # paths in a study file are relative to the file
        if "instances" in data:
            d["instances"] = tuple(os.path.normpath(base / x) for x in d["instances"])
        if "out" in data:
            d["out"] = os.path.normpath(base / d["out"])
    if "params" in d and not isinstance(d["params"], dict):
        raise InputError("config.params", "must be a table of method -> {param = value or [values]}")
    study = Study(**d)
    if study.protocol not in ("plain", "paper"):
        raise InputError("config.protocol", f"must be 'plain' or 'paper', got {study.protocol!r}")
    if study.seeds < 1:
        raise InputError("seeds", f"must be at least 1, got {study.seeds}")
    for m in study.methods:
        get(m)
    for m in study.params:
        get(m)
    return study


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


def _run_key(variant: str, method: str, seed, params: dict, time_limit) -> str:
    return json.dumps([json.loads(variant), method, seed, params, time_limit], sort_keys=True)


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
                key = _run_key(vkey, prover, None, {}, study.exact_time_limit)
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
                        key = _run_key(vkey, name, seed, params, study.time_limit)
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


class ResultsFile:
    """results.csv, appended one flushed row at a time, plus histories.jsonl.gz for the GAs."""

    def __init__(self, out: Path):
        self.path = out / "results.csv"
        self.hist_path = out / "histories.jsonl.gz"  # appended gzip members: one per run
        out.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = []
        if self.path.exists():
            with self.path.open(newline="", encoding="utf-8") as fh:
                reader = csv.DictReader(fh)
                if reader.fieldnames and tuple(reader.fieldnames) != RESULT_FIELDS:
                    raise InputError("out", f"{self.path} was written with other columns; "
                                            "use another --out")
                self.rows = [r for r in reader if r.get("key")]
        self.done = {r["key"] for r in self.rows}

    def append(self, row: dict) -> None:
        history = row.pop("_history", None)
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=RESULT_FIELDS, extrasaction="ignore",
                               lineterminator="\n")
            if new:
                w.writeheader()
            w.writerow({k: ("" if row.get(k) is None else row.get(k, "")) for k in RESULT_FIELDS})
            fh.flush()
            os.fsync(fh.fileno())
        if history:
            with gzip.open(self.hist_path, "at", encoding="utf-8") as fh:
                fh.write(json.dumps({"key": row["key"], "history": history}) + "\n")
        self.rows.append({k: str(row.get(k, "")) for k in RESULT_FIELDS})
        self.done.add(row["key"])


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
    _save_instances(out, runs)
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


def _save_instances(out: Path, runs: list[Run]) -> None:
    """instances.json: every instance variant of the study (the plots draw their weights)."""
    p = out / "instances.json"
    known = json.loads(p.read_text(encoding="utf-8")) if p.exists() else {}
    known.update({r.variant: r.instance for r in runs})
    tmp = p.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(known), encoding="utf-8")
    os.replace(tmp, p)


def read_instances(out: str | os.PathLike) -> dict[str, Instance]:
    p = Path(out) / "instances.json"
    if not p.exists():
        return {}
    return {k: instance_from_dict(v) for k, v in json.loads(p.read_text(encoding="utf-8")).items()}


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


def read_results(path: str | os.PathLike):
    """results.csv as a pandas DataFrame with numeric columns typed."""
    import pandas as pd

    df = pd.read_csv(path, dtype={"key": str, "seed": "Int64"})
    for col in ("coverage", "length", "smoothness", "bound", "gap", "runtime_s", "rise",
                "optimum", "method_gap", "n_l", "eps_s_sweep", "eps_length", "eps_smoothness"):
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    df["feasible"] = df["feasible"].astype(str).str.lower() == "true"
    return df


def read_histories(out: str | os.PathLike) -> dict[str, list[dict]]:
    p = Path(out) / "histories.jsonl.gz"
    if not p.exists():
        return {}
    hist = {}
    with gzip.open(p, "rt", encoding="utf-8") as fh:
        text = fh.read()
    for line in text.splitlines():
        if line.strip():
            d = json.loads(line)
            hist[d["key"]] = d["history"]
    return hist


__all__ = ["Study", "Run", "load_study", "make_study", "expand", "execute", "run_study",
           "read_results", "read_histories", "read_instances", "instance_files"]
