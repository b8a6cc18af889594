"""Study configuration: what a comparison runs (``cbpp compare --config STUDY.toml``).

A :class:`Study` names instances (files or folders), methods, seeds, a time limit and sweeps:
instance sweeps (``n_l`` sets ``eps_l = (1 + N_l) d_min``, paper eq. 25; ``eps_s``) and per-method
parameter sweeps (APF's ``C``, GA ``pop`` and ``g_max``, ...). A TOML file holds the same keys;
paths in it are relative to the file.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import InputError, brief, one_line, warn
from ..registry import get, methods as registered_methods, resolve_params
from ..runtime import is_real

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib


@dataclass(frozen=True)
class Study:
    """Everything a comparison needs; a TOML file holds the same keys (see :func:`load_study`).

    Made by :func:`make_study` or :func:`load_study`, which check every field (docs/studies.md
    has the whole story).

    Attributes
    ----------
    instances : tuple of str
        Instance files or folders.
    methods : tuple of str
        Method names; empty: the default methods (those with ``MethodSpec.in_default_study``).
    seeds : int
        Runs per stochastic method (seeds ``0..seeds-1``); deterministic ones run once.
    time_limit : float or None
        Seconds per run; None: each method's default.
    n_l : tuple of float
        A sweep of the budget, ``eps_l = (1 + N_l) d_min`` per variant; empty: each instance's own
        ``eps_length``.
    eps_s : tuple of float
        A sweep of ``eps_smoothness``; empty: each instance's own.
    params : dict
        ``{method: {param: value or list of values}}``; a list is a sweep.
    exact : str or None
        The method that proves optima: ``"auto"`` (``exact``, else ``milp``), a name, or None
        for none.
    exact_max_cells : int or None
        An optional size rule: larger variants get no exact run (a ``bound`` run instead, with
        ``bounds``); None: the exact solver's time limit is the only rule.
    exact_time_limit : float
        Seconds of each exact run.
    bounds : bool
        Give the variants beyond ``exact_max_cells`` a ``bound`` run, so every row has a gap.
    out : str
        The results folder.
    protocol : str
        ``"plain"`` (every method on every variant) or ``"paper"`` (the paper's section 7
        stages).
    paper : dict
        Options of the paper protocol (the ``[paper]`` table of a study file).
    """

    instances: tuple[str, ...] = ("data/paper",)
    # empty: the default study methods, every registered method whose
    # MethodSpec.in_default_study is true; the exact solver and the bounds run in phase 0 whatever
    # the list (``exact``, ``bounds``)
    methods: tuple[str, ...] = ()
    seeds: int = 3  # runs per stochastic method (seeds 0..seeds-1); deterministic ones run once
    time_limit: float | None = None  # per run; None: each method's default
    n_l: tuple[float, ...] = ()  # instance sweep; empty: the instance's own eps_length
    eps_s: tuple[float, ...] = ()  # instance sweep; empty: the instance's own eps_smoothness
    params: dict[str, dict[str, Any]] = field(default_factory=dict)  # method -> {param: value|list}
    exact: str | None = "auto"  # method that proves optima; "auto": exact (else milp), None: off
    # the rule for which variants the exact solver runs on is its time limit: it runs on every
    # variant and, where it cannot prove the optimum in exact_time_limit, reports its bound.
    # exact_max_cells (None: no size rule) adds a size rule for users who want one.
    exact_max_cells: int | None = None
    exact_time_limit: float = 120.0
    bounds: bool = True  # variants beyond exact_max_cells get a `bound` run, so every row has a gap
    out: str = "reports/latest"
    protocol: str = "plain"  # "plain": every method on every variant; "paper": section 7's stages
    paper: dict[str, Any] = field(default_factory=dict)  # options of the paper protocol


def load_study(path: str | os.PathLike, **overrides: Any) -> Study:
    """Read a study from TOML; unknown keys are an error naming the key.

    Parameters
    ----------
    path : str or os.PathLike
        The study file; paths in it are relative to its folder.
    **overrides
        Fields that win over the file's (the command line's options); a None value is ignored.

    Returns
    -------
    Study

    Raises
    ------
    InputError
        ``config`` when the file cannot be read or is not TOML, ``config.KEY`` for a bad key or
        value.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError("config", f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError("config", f"{str(p)!r} is not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("config", f"{str(p)!r} is not valid TOML: "
                                   f"{one_line(exc)}") from None
    study = _fields(data, base=p.parent)
    given = {k: v for k, v in overrides.items() if v is not None}
    study = _override(study, given)
    if "methods" in given and study.protocol != "paper":
        # --methods narrows the file's study: the tables of the methods it leaves out go unused
        keep = planners_of(study) | phase0_methods(study)
        unused = sorted(set(study.params) - keep)
        if unused:
            warn(f"--methods leaves out {', '.join(unused)}: the study file's "
                 f"{', '.join(f'[params.{m}]' for m in unused)} not used")
            study = dataclasses.replace(study, params={m: t for m, t in study.params.items()
                                                       if m in keep})
    return check_study(study)


def _override(study: Study, given: dict) -> Study:
    """Command-line values win over the file's (they are relative to the working directory)."""
    if not given:
        return study
    merged = _fields(given, prefix="")  # named as the options are
    return dataclasses.replace(study, **{k: getattr(merged, k) for k in given})


def make_study(data: dict, base: Path | None = None, prefix: str = "config.") -> Study:
    """A :class:`Study` from a mapping of its fields (a TOML file's table, or the command line's
    values); every value's type and range is checked, a bad one is an :class:`InputError` naming
    the field; paths are relative to ``base`` (the study file's folder) when given.

    Parameters
    ----------
    data : dict
        Fields of :class:`Study` (``instances``, ``methods``, ``seeds``, ``n_l``, ``params``, ...);
        the others keep their defaults.
    base : pathlib.Path, optional
        The folder that ``instances`` and ``out`` are relative to.
    prefix : str, default "config."
        What a bad field's name starts with (``""`` for the command line's options).

    Returns
    -------
    Study

    Raises
    ------
    InputError
        ``config.KEY`` for an unknown key or a bad value, ``method`` for an unknown method,
        ``config.params.METHOD.PARAM`` for a parameter the method's ``Params`` refuses (each
        point of a sweep is checked) or a table of a method the study does not run
        (:func:`check_study` has the rules that hold between keys).
    """
    return check_study(_fields(data, base, prefix))


def _fields(data: Any, base: Path | None = None, prefix: str = "config.") -> Study:
    """The :class:`Study` of ``data``, each field checked on its own; a bad one is named
    ``prefix + key``."""
    if not isinstance(data, Mapping):
        raise InputError("config", f"must be a table of study keys, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(Study)}
    bad = [k for k in data if not isinstance(k, str)]
    if bad:
        raise InputError("config", f"keys must be strings, got {bad[0]!r}")
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(f"config.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(names))})")
    d = {k: _CHECKS[k](prefix + k, v) for k, v in data.items()}
    if base is not None:  # paths in a study file are relative to the file
        if "instances" in data:
            d["instances"] = tuple(os.path.normpath(base / x) for x in d["instances"])
        if "out" in data:
            d["out"] = os.path.normpath(base / d["out"])
    study = Study(**d)
    for i, m in enumerate(study.methods):
        _known(f"{prefix}methods[{i}]", m)
    if study.exact not in (None, "none", "auto"):
        _known(f"{prefix}exact", study.exact)
    return study


def _known(field_: str, method: str) -> None:
    """``method`` is registered, else the registry's refusal named ``field_``."""
    try:
        get(method)
    except InputError as exc:
        raise InputError(field_, exc.message) from None


#: the paper protocol's on-line methods (stage 1) and its GAs (stages 2-4): its planners; the
#: exact solver and the any-angle bound run in phase 0 as in a plain study
PAPER_ONLINE = ("apf", "dijkstra", "shortest")
PAPER_GAS = ("abe", "nbe")
PAPER_METHODS = PAPER_ONLINE + PAPER_GAS
#: the any-angle bound's method name (phase 0 runs it beside the any-angle planners)
ANYANGLE_BOUND = "anyangle-bound"


def study_methods(study: Study) -> tuple[str, ...]:
    """The planners a plain study runs: its ``methods``, or every registered method whose
    ``MethodSpec.in_default_study`` is true (the exact solver and the bounds run in phase 0
    whatever the list)."""
    return study.methods or tuple(m.name for m in registered_methods() if m.in_default_study)


def exact_method(study: Study) -> str | None:
    """The method that proves the study's optima: ``exact`` (or ``milp`` where ``exact`` is not
    registered) for ``"auto"``, None for none, else the method named, which must be exact."""
    if study.exact is None or study.exact == "none":
        return None
    names = {m.name for m in registered_methods()}
    if study.exact == "auto":
        return next((m for m in ("exact", "milp") if m in names), None)
    if not get(study.exact).exact:  # a heuristic there ran once, unseeded, without its params
        raise InputError("config.exact", f"{study.exact!r} does not prove optima; give a method "
                                         "that does ("
                                         f"{', '.join(m.name for m in registered_methods() if m.exact)}), "
                                         "'auto' or 'none'")
    return study.exact


def phase0_only(study: Study) -> set[str]:
    """The methods a study runs in phase 0 only (once per variant, before the planners), whatever
    its ``methods`` says: its exact solver, ``bound`` and ``anyangle-bound``."""
    return {m for m in (exact_method(study), "bound", ANYANGLE_BOUND) if m}


def planners_of(study: Study) -> set[str]:
    """The planners a study runs (phase 1): the paper protocol's, or :func:`study_methods` but
    the phase-0 ones."""
    if study.protocol == "paper":
        return set(PAPER_METHODS)
    return set(study_methods(study)) - phase0_only(study)


def phase0_methods(study: Study) -> set[str]:
    """The methods that run in phase 0 on some variant: the exact solver; ``bound`` on the
    variants beyond ``exact_max_cells`` (a plain study with ``bounds`` and a size rule);
    ``anyangle-bound`` when named, or beside an exact solver with ``bounds`` on when an any-angle
    planner runs (:func:`anyangle_reference`)."""
    exact = exact_method(study)
    out = {exact} if exact else set()
    if (exact and study.bounds and study.exact_max_cells is not None
            and study.protocol != "paper"):
        out.add("bound")
    if anyangle_reference(study, [*study.methods, *planners_of(study)]):
        out.add(ANYANGLE_BOUND)
    return out


def anyangle_reference(study: Study, names: Iterable[str],
                       runs: Callable[[Any], bool] | None = None) -> bool:
    """Whether phase 0 runs ``anyangle-bound`` beside the methods ``names`` (of the study, or of
    one variant): it is named, or (as ``bound``, beside an exact solver) ``bounds`` is on, the
    study has an exact solver and some any-angle method of ``names`` runs (``runs(spec)``, for a
    variant: whether the method runs on it; default: it is named). The one statement of the rule,
    for the study's checks and for the runner's phase 0."""
    names = list(names)
    known = {m.name for m in registered_methods()}
    if ANYANGLE_BOUND not in known:
        return False
    if ANYANGLE_BOUND in names:
        return True
    if not study.bounds or exact_method(study) is None:
        return False
    return any(get(n).problem == "any-angle" and (runs is None or runs(get(n)))
               for n in names if n in known and n != ANYANGLE_BOUND)


def param_grid(sweeps: Mapping[str, Any]) -> list[tuple[dict, dict]]:
    """(all params, swept params) for every point of a method's parameter grid: a list is a sweep,
    the grid their product."""
    fixed = {k: v for k, v in sweeps.items() if not isinstance(v, list)}
    swept = {k: v for k, v in sweeps.items() if isinstance(v, list)}
    out = []
    for combo in itertools.product(*swept.values()):
        s = dict(zip(swept, combo))
        out.append(({**fixed, **s}, s))
    return out or [(fixed, {})]


def _check_method_params(where: str, method: str, table: Mapping[str, Any]) -> None:
    """Every point of ``method``'s parameter grid is one its ``Params`` accepts; a refusal names
    ``where.PARAM`` (the study file's key)."""
    cls = get(method).load().Params
    for point, _ in param_grid(table):
        try:
            resolve_params(cls, point)
        except InputError as exc:
            name = exc.field.removeprefix("param.")
            field_ = f"{where}.{name}" if name != "params" else where
            raise InputError(field_, exc.message) from None


def check_study(study: Study) -> Study:
    """The rules between a study's keys, checked before anything runs (bad input, exit 2).

    - Every parameter table belongs to a method the study runs (a planner, or a phase-0 method:
      the exact solver, the bounds), and every point of its grid is one the method's ``Params``
      accepts. A phase-0 method runs once per variant: its values are single values, not lists.
    - Under ``protocol = "paper"`` the stages choose the methods and sweep the budgets:
      ``methods``, ``n_l`` and ``eps_s`` belong in the ``[paper]`` table or nowhere, the planners'
      parameters are single values (one configuration per method; APF's ``C`` is ``[paper]
      apf_C``), and the ``[paper]`` options are checked with them
      (:func:`protocol_options`).

    Returns
    -------
    Study
        ``study``, unchanged.
    """
    paper = study.protocol == "paper"
    if study.paper and not paper:
        raise InputError("config.paper", "options of the paper protocol: give protocol = "
                                         "\"paper\" too, or remove the table")
    phase0 = phase0_methods(study)
    if paper:
        for key, why in (("methods", "the paper protocol runs its own methods ("
                          f"{', '.join(PAPER_METHODS)}, and the exact solver and bounds in phase "
                          "0); leave methods (and --methods) out"),
                         ("n_l", "the paper protocol sweeps the budgets of its [paper] table: "
                          "write n_l there"),
                         ("eps_s", "the paper protocol sweeps the budgets of its [paper] table: "
                          "write eps_s there")):
            if getattr(study, key):
                raise InputError(f"config.{key}", why)
        protocol_options(study.paper)
    planners = planners_of(study)
    for m, table in study.params.items():
        where = f"config.params.{m}"
        if m not in planners | phase0:
            runs = ", ".join(sorted(planners)) + (f"; phase 0: {', '.join(sorted(phase0))}"
                                                  if phase0 else "")
            raise InputError(where, f"the study does not run {m!r} (its methods: {runs}); "
                                    f"{_how_to_run(m, study)}")
        single = "the paper protocol runs one configuration of each method" if paper else (
            f"{m!r} runs once per variant, in phase 0")
        if paper or m not in planners:
            for k, v in table.items():
                if isinstance(v, list):
                    raise InputError(f"{where}.{k}", f"{single}: give one value, not a list")
        if paper and m == "apf" and "C" in table:
            raise InputError(f"{where}.C", "the paper protocol sweeps C by [paper] apf_C")
        _check_method_params(where, m, table)
    return study


def _how_to_run(method: str, study: Study) -> str:
    """What would make ``study`` run ``method`` (the end of the refusal of its table)."""
    if study.protocol == "paper" and method != ANYANGLE_BOUND:
        return "the paper protocol runs no other"
    if method == "bound":
        return ("bound runs in phase 0 only, on the variants beyond exact_max_cells (set it, with "
                "an exact solver and bounds = true)")
    if method == ANYANGLE_BOUND:
        return ("anyangle-bound runs in phase 0 only, beside an any-angle planner (with an exact "
                "solver and bounds = true) or when named in methods")
    if method == study.exact or (study.exact == "auto" and method in ("exact", "milp")):
        return f"the study's exact solver is {exact_method(study)!r}"
    return "add it to methods (or --methods) or remove the table"


@dataclass(frozen=True)
class PaperProtocol:
    """Options of the paper protocol (keys of the ``[paper]`` table of the study file)."""

    apf_C: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 0.95)
    n_l: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    eps_s: tuple[float, ...] = (math.pi / 4, math.pi / 2, math.pi)
    ga_params: dict[str, dict[str, Any]] = field(default_factory=dict)


def protocol_options(data: Any) -> PaperProtocol:
    """The paper protocol's options from the ``[paper]`` table, each checked: ``apf_C`` values
    APF's ``Params`` accepts for ``C``, ``n_l`` and ``eps_s`` as the study keys of those names,
    ``ga_params`` tables of ``abe`` and ``nbe`` parameters (single values).

    Raises
    ------
    InputError
        ``config.paper.KEY`` (``config.paper.ga_params.METHOD.PARAM``) naming the bad value.
    """
    if not isinstance(data, Mapping):
        raise InputError("config.paper", f"must be a table of protocol options, got {brief(data)}")
    allowed = {"apf_C", "n_l", "eps_s", "ga_params"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise InputError(f"config.paper.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    d: dict[str, Any] = {}
    if "apf_C" in data:
        d["apf_C"] = _reals("config.paper.apf_C", data["apf_C"], -math.inf, math.inf, "a number")
        for i, c in enumerate(d["apf_C"]):  # APF's Params owns C's range
            try:
                _check_method_params("config.paper", "apf", {"C": c})
            except InputError as exc:
                raise InputError(f"config.paper.apf_C[{i}]", exc.message) from None
    for key in ("n_l", "eps_s"):
        if key in data:
            d[key] = _CHECKS[key](f"config.paper.{key}", data[key])
    if "ga_params" in data:
        gp = _params("config.paper.ga_params", data["ga_params"])
        for m, table in gp.items():
            where = f"config.paper.ga_params.{m}"
            if m not in PAPER_GAS:
                raise InputError(where, "ga_params are the parameters of the GAs: "
                                        f"{' and '.join(PAPER_GAS)}")
            for k, v in table.items():
                if isinstance(v, list):
                    raise InputError(f"{where}.{k}", "the paper protocol runs one configuration "
                                                     "of each method: give one value, not a list")
            _check_method_params(where, m, table)
        d["ga_params"] = gp
    return PaperProtocol(**d)


# --- checks of the Study fields: each returns the value as the Study holds it ---------------------

def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


def _int(name: str, v: Any, low: int) -> int:
    if not _is_int(v):
        raise InputError(name, f"must be an integer, got {brief(v)}")
    if int(v) < low:
        raise InputError(name, f"must be at least {low}, got {int(v)}")
    return int(v)


def _seconds(name: str, v: Any) -> float:
    if not is_real(v) or not (math.isfinite(float(v)) and float(v) > 0):
        raise InputError(name, f"must be a positive number of seconds, got {brief(v)}")
    return float(v)


def _text(name: str, v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise InputError(name, f"must be a non-empty string, got {brief(v)}")
    return v


def _strings(name: str, v: Any, allow_empty: bool) -> tuple[str, ...]:
    items = tuple(v) if isinstance(v, (list, tuple)) else (v,)
    for i, x in enumerate(items):
        if not isinstance(x, str) or not x.strip():
            raise InputError(f"{name}[{i}]" if isinstance(v, (list, tuple)) else name,
                             f"must be a non-empty string, got {brief(x)}")
    if not items and not allow_empty:
        raise InputError(name, "must name at least one")
    return tuple(x.strip() for x in items) if name.endswith("methods") else items


def _reals(name: str, v: Any, low: float, high: float, what: str) -> tuple[float, ...]:
    items = tuple(v) if isinstance(v, (list, tuple, np.ndarray)) else (v,)
    for i, x in enumerate(items):
        if not is_real(x) or not (math.isfinite(float(x)) and low <= float(x) <= high):
            where = f"{name}[{i}]" if isinstance(v, (list, tuple, np.ndarray)) else name
            raise InputError(where, f"must be {what}, got {brief(x)}")
    return tuple(float(x) for x in items)


def _time_limit(name: str, v: Any) -> float | None:
    return None if v is None else _seconds(name, v)


def _params(name: str, v: Any) -> dict:
    if not isinstance(v, Mapping):
        raise InputError(name, "must be a table of method -> {param = value or [values]}")
    for m, table in v.items():
        if not isinstance(m, str) or not isinstance(table, Mapping):
            raise InputError(name, "must be a table of method -> {param = value or "
                                   f"[values]}}, got {brief(m)} = {brief(table)}")
        _known(f"{name}.{m}", m)
        for k, val in table.items():
            if not isinstance(k, str):
                raise InputError(f"{name}.{m}", f"parameter names must be strings, got {k!r}")
            if isinstance(val, list) and not val:  # a sweep over nothing ran the default
                raise InputError(f"{name}.{m}.{k}", "an empty list sweeps no value; give "
                                                    "a value or a list of values")
    return {m: dict(t) for m, t in v.items()}


def _exact(name: str, v: Any) -> str | None:
    if v is None:
        return None
    if not isinstance(v, str) or not v.strip():
        raise InputError(name, f"must be a method name, 'auto' or 'none', got {brief(v)}")
    return v


def _bool(name: str, v: Any) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise InputError(name, f"must be true or false, got {brief(v)}")
    return bool(v)


def _protocol(name: str, v: Any) -> str:
    if v not in ("plain", "paper"):
        raise InputError(name, f"must be 'plain' or 'paper', got {brief(v)}")
    return v


def _paper(name: str, v: Any) -> dict:
    if not isinstance(v, Mapping):
        raise InputError(name, f"must be a table of protocol options, got {brief(v)}")
    return dict(v)


_CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "instances": lambda n, v: _strings(n, v, allow_empty=False),
    "methods": lambda n, v: _strings(n, v, allow_empty=True),
    "seeds": lambda n, v: _int(n, v, 1),
    "time_limit": _time_limit,
    "n_l": lambda n, v: _reals(n, v, 0.0, math.inf, "a finite number >= 0"),
    "eps_s": lambda n, v: _reals(n, v, 0.0, math.pi, "a number in [0, pi]"),
    "params": _params,
    "exact": _exact,
    "exact_max_cells": lambda n, v: None if v is None else _int(n, v, 0),
    "exact_time_limit": _seconds,
    "bounds": _bool,
    "out": _text,
    "protocol": _protocol,
    "paper": _paper,
}
