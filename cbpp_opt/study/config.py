"""Study configuration: what a comparison runs (``cbpp compare --config STUDY.toml``).

A :class:`Study` names instances (files or folders), methods, seeds, a time limit and sweeps:
instance sweeps (``n_l`` sets ``eps_l = (1 + N_l) d_min``, paper eq. 25; ``eps_s``) and per-method
parameter sweeps (APF's ``C``, GA ``pop`` and ``g_max``, ...). A TOML file holds the same keys;
paths in it are relative to the file.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..registry import get

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib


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

