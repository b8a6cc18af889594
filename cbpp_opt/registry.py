"""The method registry and the one ``solve`` entry point every method goes through.

A method is a module with a frozen ``Params`` dataclass (the paper's defaults) and a function
``run(instance, params, rng, deadline) -> MethodOutput``. :func:`solve` resolves the parameters,
creates the one ``numpy.random.default_rng(seed)`` of the solve, times the run, turns a crash into an
``error`` result and re-scores the returned path with the evaluator (via :func:`make_result`).
Modules are imported lazily, so ``cbpp methods`` does not pay for cvxpy or casadi.
:func:`instance_for` is the one rule of what a method solves when asked for an instance (as
given, its 4-move restriction, or nothing).

The run-time types (:class:`~cbpp_opt.runtime.Deadline`, :class:`~cbpp_opt.runtime.DeadlineExpired`,
:class:`~cbpp_opt.runtime.MethodOutput`) live in :mod:`cbpp_opt.runtime` and are re-exported here.
A ``Params`` whose fields declare their constraints (:class:`~cbpp_opt.runtime.CheckedParams`)
checks them when it is made; :func:`resolve_params` converts the values to the fields' types first.

A method from outside the package is added with :func:`register`: its :class:`MethodSpec` names the
module by its full dotted path (``"mypkg.mymethod"``), like the built-in ones
(``"cbpp_opt.methods.abe"``).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
import typing
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .errors import InputError, brief, crash_text
from .evaluate import as_path, infeasibility
from .instance import Instance, lattice_distance, require_instance
from .result import Result, make_result
from .status import ERROR, NO_PATH, SOLUTION, TIME_LIMIT, check as check_status
# the run-time types, re-exported: a method may import them from here or from .runtime
from .runtime import Deadline, DeadlineExpired, MethodOutput, is_real

__all__ = ["Deadline", "DeadlineExpired", "MethodOutput", "MethodSpec", "RunFn",
           "four_move_restriction", "get", "instance_for", "methods", "min_leg_refusal",
           "nested_params", "register", "resolve_params", "solve"]


@dataclass(frozen=True)
class MethodSpec:
    """What the registry knows of a method before importing it.

    Parameters
    ----------
    name : str
        The method name of ``solve``, ``cbpp solve --method`` and study files.
    module : str
        Full dotted path of the module holding ``Params`` (a frozen dataclass) and ``run``, e.g.
        ``"cbpp_opt.methods.abe"`` or ``"mypkg.mymethod"``; imported on first use.
    problem : str
        ``"lattice"`` or ``"any-angle"`` ([contract, section 3][contract-3]).
    moves : tuple of int
        Lattice moves (4 and/or 8) the method accepts; any-angle methods take both. What it runs
        on for an instance of other moves is :func:`instance_for`'s rule.
    exact : bool
        Whether the method proves optima.
    summary : str
        One line for ``cbpp methods``.
    default_time_limit : float
        Seconds, when ``solve`` is given no ``time_limit``.
    stochastic : bool
        Uses the rng: a study runs it once per seed.
    in_default_study : bool
        False: ``cbpp compare`` runs it only when named.
    is_bound : bool
        The method's answer is an upper bound on the optimum of its problem, its path only an
        incumbent (``bound``, ``anyangle-bound``): a study's report lists it among each instance
        variant's references, not among the planners.
    scale_free : bool
        The method's answer does not depend on the unit of the weights, only its numerical
        thresholds do (improvement margins, temperatures: ``lns``, ``refine``, ``anyangle``): like
        every exact solver and bound, :func:`solve` runs it on the weights scaled to order 1
        (:attr:`unit_weights`). False for the paper's heuristics, whose rules use the weights'
        own scale (eq. 12's penalties against the coverage, eq. 19's pull, eq. 24's cost).
    """

    name: str
    module: str  # full dotted module path, e.g. "cbpp_opt.methods.abe"
    problem: str  # "lattice" or "any-angle"
    moves: tuple[int, ...]  # lattice moves the method accepts (any-angle methods: both)
    exact: bool
    summary: str = ""
    default_time_limit: float = 60.0
    stochastic: bool = False  # uses the rng: a study runs it once per seed
    in_default_study: bool = True  # False: cbpp compare runs it only when named
    is_bound: bool = False  # its answer is a bound (its path only an incumbent): no planner
    scale_free: bool = False  # its answer does not depend on the weights' unit: solved scaled

    @property
    def unit_weights(self) -> bool:
        """Whether :func:`solve` runs the method on the weights scaled by a power of two to order 1
        (:meth:`~cbpp_opt.instance.Instance.unit_scaled`): exact solvers, bounds and scale-free
        methods, whose tolerances and thresholds are absolute, made for weights of order 1."""
        return self.exact or self.is_bound or self.scale_free

    def load(self):
        """Import the method's module and check that it has ``Params`` and ``run``.

        Raises
        ------
        InputError
            (field ``method``) when the module cannot be imported, or lacks a frozen dataclass
            ``Params`` or a callable ``run``.
        """
        where = f"method {self.name!r} (module {self.module!r})"
        try:
            module = importlib.import_module(self.module)
        except (ImportError, SyntaxError) as exc:
            raise InputError("method", f"{where}: cannot import it: {type(exc).__name__}: {exc}") from None
        params = getattr(module, "Params", None)
        if not (isinstance(params, type) and dataclasses.is_dataclass(params)
                and params.__dataclass_params__.frozen):
            raise InputError("method", f"{where}: has no frozen dataclass 'Params' "
                                       "(the method's parameters, with defaults)")
        if not callable(getattr(module, "run", None)):
            raise InputError("method", f"{where}: has no function "
                                       "'run(instance, params, rng, deadline) -> MethodOutput'")
        return module


def _check_time_limit(time_limit: Any) -> float | None:
    """``time_limit``: None or a positive, finite number of seconds (Python or numpy)."""
    if time_limit is None:
        return None
    if (isinstance(time_limit, (bool, np.bool_))
            or not isinstance(time_limit, (int, float, np.integer, np.floating))):
        raise InputError("time_limit", f"must be a positive number of seconds, got {time_limit!r}")
    try:
        v = float(time_limit)
    except OverflowError:
        v = math.inf
    if not (v > 0 and math.isfinite(v)):
        raise InputError("time_limit", f"must be a positive number of seconds, got {time_limit!r}")
    return v


_REGISTRY: dict[str, MethodSpec] = {}
#: what a method name may be: it is written in CSV columns, file names and comma-separated lists
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


def register(spec: MethodSpec, *, replace: bool = False) -> MethodSpec:
    """Add a method to the registry, so that :func:`solve`, ``cbpp`` and studies can run it.

    The module is imported, and checked for ``Params`` and ``run``, when the method is first
    solved (:meth:`MethodSpec.load`), so registering stays cheap. A method module holds a frozen
    dataclass ``Params`` (every field with a default) and
    ``run(instance, params, rng, deadline) -> MethodOutput``; ``rng`` is the solve's
    ``numpy.random.Generator`` and ``deadline`` its :class:`Deadline`. For a method that is exact,
    a bound or ``scale_free`` (:attr:`MethodSpec.unit_weights`), when the instance's largest weight
    is 1/2 or less, ``run`` is given its copy with the weights times ``2**k`` (order 1, and no
    ``pattern``: :meth:`~cbpp_opt.instance.Instance.unit_scaled`): a bound it returns is in those
    units, and is divided by ``2**k``; the path is scored on the instance as given.

    Parameters
    ----------
    spec : MethodSpec
        The method: its name, the full dotted path of its module, the problem it solves.
    replace : bool, default False
        Replace a different method registered under the same name (registering the same spec
        twice, as re-running a notebook cell does, is always fine).

    Returns
    -------
    MethodSpec
        ``spec``.

    Raises
    ------
    InputError
        When the name is taken by another method (and not ``replace``), or the spec is malformed
        (field ``spec.<field>``): a name other than letters, digits and ``_ . + -``, a module
        path that is not dotted identifiers, a problem other than ``"lattice"`` or
        ``"any-angle"``, ``moves`` not a tuple of 4 and/or 8, a flag (``exact``, ``stochastic``,
        ...) that is not a bool, a summary that is not a string, a default time limit that is
        not a positive finite number of seconds.

    Notes
    -----
    The registry lives in the process. A study with ``jobs > 1`` runs in worker processes: they
    see the method when they are forked (Linux's default up to Python 3.13); with ``spawn`` or
    ``forkserver``, or on a Dask cluster, run the study with ``jobs=1``.

    Examples
    --------
    A module ``mypkg/straight.py`` (any importable module)::

        from dataclasses import dataclass
        from cbpp_opt.runtime import CheckedParams, Interval, MethodOutput, param
        from cbpp_opt.status import FEASIBLE

        @dataclass(frozen=True)
        class Params(CheckedParams):  # checks each field's constraint when it is made
            margin: float = param(0.0, Interval(0))  # a bad value: InputError("param.margin")

        def run(instance, params, rng, deadline):
            return MethodOutput(FEASIBLE, [list(instance.start), list(instance.goal)])

    (``from cbpp_opt.registry import MethodOutput`` works too: the registry re-exports the
    run-time types, and a plain frozen dataclass is a ``Params`` as well)

    is registered and solved with

    >>> from cbpp_opt.registry import MethodSpec, register, solve
    >>> register(MethodSpec("straight", "mypkg.straight", "any-angle", (4, 8), exact=False,
    ...                     summary="S to G in one segment"))  # doctest: +SKIP
    >>> solve(inst, "straight").coverage  # doctest: +SKIP
    """
    if not isinstance(spec, MethodSpec):
        raise InputError("spec", f"expected a MethodSpec, got {type(spec).__name__}")
    if not (isinstance(spec.name, str) and _NAME.fullmatch(spec.name)):
        raise InputError("spec.name", "must be letters, digits and _ . + - (it is written in "
                                      "CSV columns, file names and --methods a,b lists), got "
                                      f"{brief(spec.name)}")
    if not (isinstance(spec.module, str) and all(p.isidentifier() for p in spec.module.split("."))):
        raise InputError("spec.module", f"must be a dotted module path such as 'mypkg.mymethod', "
                                        f"got {spec.module!r}")
    if spec.problem not in ("lattice", "any-angle"):
        raise InputError("spec.problem", f"must be 'lattice' or 'any-angle', got {spec.problem!r}")
    if not (isinstance(spec.moves, tuple) and spec.moves and set(spec.moves) <= {4, 8}):
        raise InputError("spec.moves", f"must be a non-empty tuple of 4 and/or 8, got {spec.moves!r}")
    for flag in ("exact", "stochastic", "in_default_study", "is_bound", "scale_free"):
        if not isinstance(getattr(spec, flag), bool):
            raise InputError(f"spec.{flag}", f"must be True or False, got {brief(getattr(spec, flag))}")
    if not isinstance(spec.summary, str):
        raise InputError("spec.summary", f"must be a string, got {brief(spec.summary)}")
    try:
        _check_time_limit(spec.default_time_limit)
    except InputError as exc:
        raise InputError("spec.default_time_limit", exc.message) from None
    if spec.default_time_limit is None:
        raise InputError("spec.default_time_limit", "must be a positive number of seconds, got None")
    old = _REGISTRY.get(spec.name)
    if old is not None and old != spec and not replace:
        raise InputError("spec.name", f"method {spec.name!r} is already registered (module "
                                      f"{old.module!r}); pass replace=True to replace it")
    _REGISTRY[spec.name] = spec
    return spec


def methods() -> list[MethodSpec]:
    """The registered methods, in the order they were registered (``cbpp methods``).

    Returns
    -------
    list of MethodSpec
        One per method, the built-in ones and those added with :func:`register`.
    """
    return list(_REGISTRY.values())


def get(name: str) -> MethodSpec:
    if not isinstance(name, str):
        raise InputError("method", f"must be a method name (a string), got {type(name).__name__}")
    if name not in _REGISTRY:
        raise InputError("method", f"unknown method {name!r} (known: {', '.join(_REGISTRY)})")
    return _REGISTRY[name]


def instance_for(spec: MethodSpec, instance: Instance) -> tuple[Instance | None, str]:
    """What ``spec`` solves when asked for ``instance``: the one rule of the 4-move restriction.

    A method runs on ``instance`` as given when it solves the any-angle problem or the instance's
    lattice (``instance.moves in spec.moves``). A 4-move lattice method on an 8-move instance runs
    on its *4-move restriction* ``instance.with_(moves=4)`` (the same weights, S, G, ``eps_l`` and
    ``eps_s``): every 4-move walk is an 8-move walk, so what it finds is a path of ``instance``,
    but a proof about the restriction (``optimal``, ``infeasible``, a bound) is none about
    ``instance``. Otherwise it cannot run: on a lattice it does not solve, or when the restriction
    does not exist (``eps_l`` below the 4-move S-G distance).

    :func:`solve` takes only the first case (it refuses the rest); a study runs the restriction
    (:func:`cbpp_opt.study.runner.solve_restricted`), as ``lns`` does for its start walks.

    Parameters
    ----------
    spec : MethodSpec
        The method.
    instance : Instance
        The instance it is asked to solve.

    Returns
    -------
    (Instance or None, str)
        ``(instance, "")`` (the same object) as given, ``(restriction, "")`` on the 4-move
        restriction, or ``(None, reason)`` when it cannot run; ``reason`` starts with
        ``"solves ..."`` (the method's name goes before it).
    """
    if spec.problem != "lattice" or instance.moves in spec.moves:
        return instance, ""
    solves = f"solves {'/'.join(map(str, spec.moves))}-move lattice problems"
    if instance.moves != 8 or 4 not in spec.moves:
        return None, (f"{solves} and the instance has moves = {instance.moves}; no "
                      f"{instance.moves}-move walk is such a walk")
    restriction, why = four_move_restriction(instance)
    return restriction, (f"{solves}, the instance has moves = 8 and {why}" if why else "")


def min_leg_refusal(spec: MethodSpec, instance: Instance) -> str:
    """Why ``spec`` refuses ``instance``'s shortest leg, or ``""``: the one rule of which methods
    solve ``min_leg``.

    A lattice walk's legs are at least one cell long (a unit step), so with ``min_leg <= 1`` every
    walk meets it and lattice methods run as before. A larger ``min_leg`` changes the lattice
    problem (the walks of short runs leave it), which no lattice planner or exact solver models:
    they refuse it, rather than return a walk the evaluator rejects or a proof of another problem.
    The bound methods (``is_bound``) and the any-angle ones run: a bound that ignores ``min_leg``
    bounds a smaller feasible set too, and the any-angle methods honour it (their paths are
    scored by the evaluator, whose feasibility includes it).
    """
    if spec.problem != "lattice" or spec.is_bound or instance.min_leg <= 1.0:
        return ""
    return (f"method {spec.name!r} solves the lattice problem, whose walks may turn after any "
            f"unit step (a leg of 1 cell); it does not model min_leg = {instance.min_leg:.6g} > 1 "
            f"(use an any-angle method, or min_leg <= 1)")


def four_move_restriction(instance: Instance) -> tuple[Instance | None, str]:
    """``(instance.with_(moves=4), "")``, the 4-move restriction of an 8-move instance (the same
    weights, S, G, ``eps_l``, ``eps_s``), or ``(None, why it does not exist)``: ``eps_l`` below the
    4-move S-G distance. Which method runs on it is :func:`instance_for`'s rule."""
    try:
        return instance.with_(moves=4), ""
    except InputError as exc:
        d4 = lattice_distance(instance.start, instance.goal, 4)
        why = (f"eps_l = {instance.eps_length:.6g} is below the 4-move S-G distance {d4:.6g}"
               if exc.field == "eps_length" else f"{exc.field}: {exc.message}")
        return None, f"its 4-move restriction does not exist: {why}"


register(MethodSpec("shortest", "cbpp_opt.methods.shortest", "lattice", (4, 8), False,
                    "a shortest eps_s-smooth lattice walk S-G (Dijkstra on cell x heading); the baseline"))
register(MethodSpec("abe", "cbpp_opt.methods.abe", "lattice", (4,), False,
                    "action-based-encoding GA with Adaptive Pursuit (paper section 3)",
                    stochastic=True))
register(MethodSpec("nbe", "cbpp_opt.methods.nbe", "any-angle", (4, 8), False,
                    "node-based-encoding GA with Adaptive Pursuit, straight segments (paper section 4)",
                    stochastic=True))
register(MethodSpec("apf", "cbpp_opt.methods.apf", "any-angle", (4, 8), False,
                    "modified artificial potential field, priority-weight + toward-goal forces (paper section 5)"))
register(MethodSpec("dijkstra", "cbpp_opt.methods.dijkstra", "lattice", (4,), False,
                    "Dijkstra on the grid with coverage edge weights K - W^dir (paper section 6)"))
register(MethodSpec("milp", "cbpp_opt.methods.milp", "lattice", (4, 8), True,
                    "exact time-expanded MILP (cvxpy, HiGHS by default): proven optimum, bound and gap; the plain "
                    "model of formulations/milp.md (studies prove with `exact`)",
                    in_default_study=False))
register(MethodSpec("lns", "cbpp_opt.methods.lns", "lattice", (4, 8), False,
                    "large-neighbourhood search: windows of the walk re-optimised exactly (branch and bound, or a sub-MILP)",
                    default_time_limit=15.0, stochastic=True, scale_free=True))
register(MethodSpec("milp-casadi", "cbpp_opt.methods.milp_casadi", "lattice", (4, 8), True,
                    "exact state-graph MILP with subtour cuts (casadi Opti, highs/cbc); cross-check of milp",
                    in_default_study=False))
register(MethodSpec("bound", "cbpp_opt.methods.bound", "lattice", (4, 8), False,
                    "proven upper bound for any size (entering-line walk relaxations, Lagrangian pricing), shortest walk as incumbent",
                    default_time_limit=10.0, in_default_study=False, is_bound=True))
register(MethodSpec("refine", "cbpp_opt.methods.refine", "any-angle", (4, 8), False,
                    "continuous refinement of a base method's path (param base=nbe): IPOPT on a smooth "
                    "coverage surrogate under the exact length and smoothness constraints",
                    default_time_limit=60.0, stochastic=True, scale_free=True))
register(MethodSpec("exact", "cbpp_opt.methods.exact", "lattice", (4, 8), True,
                    "fast exact solver: beam/lns incumbent, Lagrangian arc fixing, layered branch and bound, "
                    "HiGHS on the reduced graph; proven optimum, bound and gap",
                    default_time_limit=120.0))
register(MethodSpec("anyangle-bound", "cbpp_opt.methods.anyangle_bound", "any-angle", (4, 8), False,
                    "proven upper bound on the any-angle optimum (mass bound, slice LP, Lagrangian checkpoint relaxation), shortest walk as incumbent",
                    default_time_limit=10.0, in_default_study=False, is_bound=True))
register(MethodSpec("anyangle", "cbpp_opt.methods.anyangle", "any-angle", (4, 8), False,
                    "any-angle planner: best of lns on the 8-move copy and nbe, continuous refinement (refine's NLP) and an exact polish of the best paths, then a dense search over polylines (simulated annealing scored by the evaluator)",
                    default_time_limit=60.0, stochastic=True, in_default_study=False, scale_free=True))


# --- parameters ---------------------------------------------------------------------------------

def _to_int(value: Any) -> int:
    """An integral value: ints, integral floats (``2.0``) and strings of either (``"2"``,
    ``"2.0"``, ``"1e3"``); ``2.9``, ``"2.9"``, booleans and non-finite values are rejected."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, str):
        text = value.strip()
        try:
            return int(text)
        except ValueError:
            value = float(text)  # "2.0", "1e3"; a ValueError for anything else
    v = float(value)  # floats, numpy floats; a TypeError for other objects
    if not v.is_integer():  # also rejects inf and nan
        raise ValueError(value)
    return int(v)


def _convert(value: Any, tp: Any, name: str) -> Any:
    args = typing.get_args(tp)
    if type(None) in args:
        if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "null")):
            return None
        tp = next(a for a in args if a is not type(None))
    try:
        if tp is bool:
            if isinstance(value, str):
                if value.strip().lower() in ("1", "true", "yes", "on"):
                    return True
                if value.strip().lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            if isinstance(value, (bool, np.bool_)) or value in (0, 1):
                return bool(value)
            raise ValueError(value)
        if tp is int:
            return _to_int(value)
        if tp is float:
            if isinstance(value, (bool, np.bool_)):
                raise ValueError(value)
            v = float(value.strip() if isinstance(value, str) else value)
            if not math.isfinite(v):
                raise ValueError(value)
            return v
        if tp is str:
            return str(value)
    except (TypeError, ValueError):
        what = "an integer" if tp is int else f"a {getattr(tp, '__name__', tp)}"
        raise InputError(name, f"expected {what}, got {value!r}") from None
    return value


def resolve_params(params_cls: type, overrides: Any = None) -> Any:
    """The method's frozen parameter dataclass, from overrides or from an instance of it.

    ``overrides``: ``None`` (the defaults), a dict ``{name: value}`` whose values are strings (the
    command line's ``KEY=VALUE``) or values (study files), or an instance of ``params_cls``. Every
    value is checked against the field's type: an ``int`` field takes ``2`` or ``"2"``, never
    ``2.9`` or ``"2.9"``.
    """
    if overrides is None:
        overrides = {}
    elif dataclasses.is_dataclass(overrides) and not isinstance(overrides, type):
        if type(overrides) is not params_cls:
            raise InputError("params", f"expected {_qualname(params_cls)} (the method's Params) "
                                       f"or a dict, got {_qualname(type(overrides))}")
        overrides = {f.name: getattr(overrides, f.name)
                     for f in dataclasses.fields(overrides) if f.init}
    elif isinstance(overrides, typing.Mapping):
        overrides = dict(overrides)
    else:
        raise InputError("params", f"expected {_qualname(params_cls)} (the method's Params) "
                                   f"or a dict, got {_qualname(type(overrides))}")
    hints = typing.get_type_hints(params_cls)
    names = [f.name for f in dataclasses.fields(params_cls) if f.init]
    bad = [k for k in overrides if not isinstance(k, str)]
    if bad:
        raise InputError("params", f"parameter names must be strings, got {bad[0]!r}")
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise InputError(f"param.{unknown[0]}", f"unknown parameter (known: {', '.join(names) or 'none'})")
    values = {k: _convert(v, hints[k], f"param.{k}") for k, v in overrides.items()}
    try:
        # the ranges are checked here, by the Params' own __post_init__ (CheckedParams: each
        # field's constraint stands beside it and names param.<field> when it fails)
        return params_cls(**values)
    except InputError:
        raise
    except (TypeError, ValueError) as exc:  # a Params of another convention (a method of elsewhere)
        raise InputError("params", f"{_qualname(params_cls)}: {exc}") from None


def nested_params(field: str, method: str, text: str, ignore: tuple[str, ...] = ()) -> Any:
    """The ``Params`` of ``method`` from ``text``, the ``"KEY=VALUE,KEY=VALUE"`` value of the
    parameter ``field`` of a method that runs ``method`` (refine's ``base_params``, anyangle's
    ``lns_params``); keys in ``ignore`` are left out. Called from the outer ``Params``' checks,
    so that a bad nested value is bad input when the parameters are made.

    Raises
    ------
    InputError
        (field ``param.<field>``) a malformed item, or ``"KEY: what is wrong"`` of ``method``'s
        own check, or an unknown ``method``.
    """
    overrides = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        if "=" not in item:
            raise InputError(f"param.{field}", f"expected KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        if k.strip() not in ignore:
            overrides[k.strip()] = v.strip()
    try:
        return resolve_params(get(method).load().Params, overrides)
    except InputError as exc:
        raise InputError(f"param.{field}", f"{exc.field.removeprefix('param.')}: "
                                           f"{exc.message}") from None


def _check_seed(seed: Any) -> int | None:
    """``seed``: None or a non-negative integer (Python or numpy), as ``default_rng`` takes it."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError("seed", f"must be a non-negative integer or None, got {seed!r}")
    if seed < 0:
        raise InputError("seed", f"must be a non-negative integer or None, got {int(seed)}")
    return int(seed)


def _qualname(tp: type) -> str:
    return f"{tp.__module__}.{tp.__qualname__}"


def solve(instance: Instance, method: str, *, seed: int | None = None,
          time_limit: float | None = None, params: Any = None) -> Result:
    """Solve ``instance`` with ``method``: the one shape every method is called in.

    Creates the solve's one ``numpy.random.default_rng(seed)``, times the run against the time
    limit, turns a crash inside the method into an ``error`` result, and re-scores the returned
    path with the evaluator (coverage, length, smoothness, feasibility never come from the method).

    Parameters
    ----------
    instance : Instance
        The problem, e.g. from :func:`cbpp_opt.load_instance`.
    method : str
        A registered method name (``cbpp methods``, :func:`cbpp_opt.list_methods`, or one added
        with :func:`register`).
    seed : int, optional
        Seed of the solve's random generator; the same seed gives the same result.
    time_limit : float, optional
        Seconds; default the method's own (:attr:`MethodSpec.default_time_limit`).
    params : dict or the method's ``Params``, optional
        Parameter overrides: the method's frozen dataclass itself (``abe.Params(pop=80)``), or a
        dict ``{name: value}`` whose values may be strings (as ``--param KEY=VALUE`` gives them).
        Every value is checked against the field's type. Default: the method's defaults.

    Returns
    -------
    Result
        Status, path and the evaluator's figures ([contract, section 5][contract-5]); ``params``
        records every parameter used and the time limit.

    Raises
    ------
    InputError
        Not an :class:`Instance`, an unknown method, a method that does not solve the instance's
        lattice, a lattice method on an instance with ``min_leg > 1`` (:func:`min_leg_refusal`,
        field ``min_leg``), a bad time limit (not a positive finite number), a bad seed (not None or a
        non-negative integer; numpy integers are accepted), or bad ``params`` (another method's
        ``Params``, an unknown name, a value of the wrong type, a value out of its range).

    Notes
    -----
    The time limit holds in every phase of the method, set-up included; a phase that raises
    :class:`DeadlineExpired` gives a ``time_limit`` result without a path. What a method returns
    is checked before it is scored: anything but a well-formed :class:`MethodOutput` (a status
    of :data:`cbpp_opt.status.ALL`, a path of finite ``[x, y]`` points, a numeric bound, ...) and
    any claim its path does not bear out are an ``error`` result saying what it returned.

    Examples
    --------
    >>> from cbpp_opt import load_instance, solve
    >>> from cbpp_opt.methods import abe
    >>> inst = load_instance("data/paper/paper-bf-11x11.json")  # doctest: +SKIP
    >>> r = solve(inst, "abe", params=abe.Params(pop=80), seed=0)  # doctest: +SKIP
    >>> r = solve(inst, "abe", params={"pop": "80", "g_max": 50}, seed=0)  # doctest: +SKIP
    >>> r.status, r.coverage, r.feasible  # doctest: +SKIP
    ('feasible', 71.5, True)
    """
    require_instance(instance)
    spec = get(method)
    target, why = instance_for(spec, instance)
    if target is None:
        raise InputError("moves", f"method {method!r} {why}")
    if target is not instance:  # solve runs what it is given: the restriction is the caller's call
        raise InputError("moves", f"method {method!r} solves 4-move lattice problems and the "
                                  "instance has moves = 8; solve its 4-move restriction (moves = 4 "
                                  "in the instance file; in Python, instance.with_(moves=4))")
    refusal = min_leg_refusal(spec, instance)
    if refusal:
        raise InputError("min_leg", refusal)
    time_limit = _check_time_limit(time_limit)
    seed = _check_seed(seed)
    module = spec.load()
    p = resolve_params(module.Params, params)
    limit = spec.default_time_limit if time_limit is None else time_limit
    recorded = {**dataclasses.asdict(p), "time_limit": limit}
    rng = np.random.default_rng(seed)
    deadline = Deadline(limit)
    # exact solvers, bounds and scale-free methods work on weights scaled by a power of two to
    # order 1 (their tolerances and thresholds are absolute); the path is scored on the instance
    # as given, the bound scaled back
    solved, k = instance.unit_scaled() if spec.unit_weights else (instance, 0)
    try:
        out: MethodOutput = module.run(solved, p, rng, deadline)
    except InputError:
        raise
    except DeadlineExpired as exc:  # a set-up phase ran out of time with nothing to hand back
        return make_result(instance, method, TIME_LIMIT, None, runtime_s=deadline.elapsed(),
                           seed=seed, params=recorded, message=f"{exc}; no path")
    except Exception as exc:  # a crash inside a method is a result, not a traceback
        return make_result(instance, method, ERROR, None, runtime_s=deadline.elapsed(), seed=seed,
                           params=recorded, message=crash_text(exc))
    runtime = deadline.elapsed()
    malformed = _output_fault(out)
    if malformed:  # a method's bug is an error result, never a traceback
        return make_result(instance, method, ERROR, None, runtime_s=runtime, seed=seed,
                           params=recorded, message=f"method {method!r} returned {malformed}")
    if k:
        out = dataclasses.replace(
            out, bound=None if out.bound is None else math.ldexp(out.bound, -k),
            message=(f"{out.message}; " if out.message else "")
            + f"solved on the weights times 2^{k} (scaled to order 1, exactly): the coverages and "
              "bounds of this message and of the history are in those units")
    rise = out.rise
    if rise is None and out.path is not None:
        rise = 1.0  # non-generational methods: f_R = 1 (paper section 7.1)
    res = make_result(instance, method, out.status, out.path, bound=out.bound, runtime_s=runtime,
                      seed=seed, rise=rise, params=recorded, message=out.message,
                      history=out.history)
    fault = _status_fault(instance, res)
    if fault:  # a method's bug is an error result, never a false claim ([contract, section 5][contract-5])
        return make_result(instance, method, ERROR, None, runtime_s=runtime, seed=seed,
                           params=recorded, message=f"method {method!r} returned {fault}"
                                                    + (f"; its message: {out.message}" if out.message else ""))
    return res


def _no_points(path: Any) -> bool:
    """A method's path of no points (``[]``, ``()`` or an empty array): no path, as None."""
    return (isinstance(path, (list, tuple)) and len(path) == 0) or (
        isinstance(path, np.ndarray) and path.size == 0 and path.ndim == 1)


def _output_fault(out: Any) -> str | None:
    """What makes a method's answer unreadable, or None: not a :class:`MethodOutput`, a status
    that is none of :data:`cbpp_opt.status.ALL`, a path that :func:`~cbpp_opt.evaluate.as_path`
    refuses (not a sequence of finite ``[x, y]`` points within its coordinate limit), a bound that is not a number (a NaN bound claims nothing), a ``rise`` that
    is not a number or infinite (NaN is eq. 13 over no generation), a history that is not a list
    of dicts, a message that is not text."""
    if not isinstance(out, MethodOutput):
        return f"a {type(out).__name__}, not a MethodOutput"
    try:
        check_status(out.status)
    except ValueError as exc:
        return f"a bad status: {exc}"
    if out.path is not None and not _no_points(out.path):  # [] is no path, as None
        try:
            as_path(out.path)  # the one check of a path's points, as for a path given as input
        except InputError as exc:
            return f"a path that is not a list of [x, y] points ({exc.field}: {exc.message})"
    if out.bound is not None and not (is_real(out.bound) and not math.isnan(out.bound)):
        return f"a bound that is not a number ({brief(out.bound)})"
    if out.rise is not None and not (is_real(out.rise) and not math.isinf(out.rise)):
        return f"a rise f_R that is not a number ({brief(out.rise)})"  # NaN: no generation ran
    if out.history is not None and not (isinstance(out.history, list)
                                        and all(isinstance(h, dict) for h in out.history)):
        return f"a history that is not a list of dicts ({brief(out.history)})"
    if out.message is not None and not isinstance(out.message, str):
        return f"a message that is not text ({brief(out.message)})"
    return None


#: relative slack of a bound below its own path's coverage (a solver's objective and the
#: evaluator's sum of the same terms differ in their last digits)
BOUND_TOL = 1e-6


def _status_fault(instance: Instance, res: Result) -> str | None:
    """What makes a result's claims false for its path ([contract, section 5][contract-5]): ``optimal``
    and ``feasible`` need a feasible path (the evaluator's, re-scored), ``infeasible`` and ``error``
    carry none, and a bound is at least the coverage of a feasible path; None when they hold.

    The bound may fall short of the coverage by :data:`BOUND_TOL` times the largest of the bound,
    the coverage and the instance's largest weight: the rounding of sums of terms no larger than
    that weight, so relative to the instance's own scale (weights of 1e-8 are held to what weights
    of 1 are: exact solvers, bounds and scale-free methods solve a copy scaled to order 1,
    :meth:`~cbpp_opt.instance.Instance.unit_scaled`, and scale their bounds back exactly). An
    infinite bound has no slack (``-inf`` is false for any path)."""
    if res.status in SOLUTION and not res.feasible:
        if res.path is None:
            return f"status {res.status} without a path"
        why = "; ".join(words for _, words in infeasibility(instance, res.path))
        return f"status {res.status} with an infeasible path ({why})"
    if res.status in NO_PATH and res.path is not None:
        return f"status {res.status} with a path"
    if res.bound is not None and res.feasible:
        scale = max(abs(res.bound), res.coverage, float(instance.weights.max(initial=0.0)))
        slack = BOUND_TOL * scale if math.isfinite(res.bound) else 0.0
        if res.bound < res.coverage - slack:
            return f"a bound {res.bound:.6g} below its own path's coverage {res.coverage:.6g}"
    return None


RunFn = Callable[[Instance, Any, np.random.Generator, Deadline], MethodOutput]
