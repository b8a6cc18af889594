"""The method registry and the one ``solve`` entry point every method goes through.

A method is a module with a frozen ``Params`` dataclass (the paper's defaults) and a function
``run(instance, params, rng, deadline) -> MethodOutput``. :func:`solve` resolves the parameters,
creates the one ``numpy.random.default_rng(seed)`` of the solve, times the run, turns a crash into an
``error`` result and re-scores the returned path with the evaluator (via :func:`make_result`).
Modules are imported lazily, so ``cbpp methods`` does not pay for cvxpy or casadi.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
import traceback
import typing
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .errors import InputError
from .instance import Instance
from .result import Result, make_result


@dataclass(frozen=True)
class MethodOutput:
    """What a method hands back; the runner turns it into a :class:`Result`."""

    status: str
    path: Any = None  # sequence of [x, y] points, or None
    bound: float | None = None  # proven upper bound on the optimum of the problem solved
    rise: float | None = None  # f_R (paper eq. 13) for generational methods
    history: list[dict] | None = None  # per-generation records
    message: str | None = None


class Deadline:
    """Wall-clock budget of one solve; every method loop checks it."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def remaining(self) -> float:
        return math.inf if self.seconds is None else self.seconds - self.elapsed()

    def expired(self) -> bool:
        return self.remaining() <= 0


@dataclass(frozen=True)
class MethodSpec:
    name: str
    module: str  # module under cbpp_opt.methods
    problem: str  # "lattice" or "any-angle"
    moves: tuple[int, ...]  # lattice moves the method accepts (any-angle methods: both)
    exact: bool
    summary: str
    default_time_limit: float = 60.0
    stochastic: bool = False  # uses the rng: a study runs it once per seed
    in_default_study: bool = True  # False: cbpp compare runs it only when named

    def load(self):
        return importlib.import_module(f"cbpp_opt.methods.{self.module}")


_REGISTRY: dict[str, MethodSpec] = {}


def register(spec: MethodSpec) -> None:
    _REGISTRY[spec.name] = spec


def methods() -> list[MethodSpec]:
    return list(_REGISTRY.values())


def get(name: str) -> MethodSpec:
    if name not in _REGISTRY:
        raise InputError("method", f"unknown method {name!r} (known: {', '.join(_REGISTRY)})")
    return _REGISTRY[name]


register(MethodSpec("shortest", "shortest", "lattice", (4, 8), False,
                    "a shortest eps_s-smooth lattice walk S-G (Dijkstra on cell x heading); the baseline"))
register(MethodSpec("abe", "abe", "lattice", (4,), False,
                    "action-based-encoding GA with Adaptive Pursuit (paper section 3)",
                    stochastic=True))
register(MethodSpec("nbe", "nbe", "any-angle", (4, 8), False,
                    "node-based-encoding GA with Adaptive Pursuit, straight segments (paper section 4)",
                    stochastic=True))
register(MethodSpec("apf", "apf", "any-angle", (4, 8), False,
                    "modified artificial potential field, priority-weight + toward-goal forces (paper section 5)"))
register(MethodSpec("dijkstra", "dijkstra", "lattice", (4,), False,
                    "Dijkstra on the grid with coverage edge weights K - W^dir (paper section 6)"))
register(MethodSpec("milp", "milp", "lattice", (4, 8), True,
                    "exact time-expanded MILP (cvxpy, HiGHS by default): proven optimum, bound and gap"))
register(MethodSpec("lns", "lns", "lattice", (4, 8), False,
                    "large-neighbourhood search: windows of the walk re-optimised exactly (branch and bound, or a sub-MILP)",
                    default_time_limit=15.0, stochastic=True))
register(MethodSpec("milp-casadi", "milp_casadi", "lattice", (4, 8), True,
                    "exact state-graph MILP with subtour cuts (casadi Opti, highs/cbc); cross-check of milp",
                    in_default_study=False))
register(MethodSpec("bound", "bound", "lattice", (4, 8), False,
                    "proven upper bound for any size (entering-line walk relaxations, Lagrangian pricing), shortest walk as incumbent",
                    in_default_study=False))
register(MethodSpec("refine", "refine", "any-angle", (4, 8), False,
                    "continuous refinement of a base method's path (param base=nbe): IPOPT on a smooth "
                    "coverage surrogate under the exact length and smoothness constraints",
                    default_time_limit=60.0, stochastic=True))


# --- parameters ---------------------------------------------------------------------------------

def _convert(value: Any, tp: Any, name: str) -> Any:
    args = typing.get_args(tp)
    if type(None) in args:
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            return None
        tp = next(a for a in args if a is not type(None))
    try:
        if tp is bool:
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if tp is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(float(value)) if isinstance(value, str) and "." in value else int(value)
        if tp is float:
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(value)
            return v
        if tp is str:
            return str(value)
    except (TypeError, ValueError):
        raise InputError(name, f"expected {tp.__name__}, got {value!r}") from None
    return value


def resolve_params(params_cls: type, overrides: dict[str, Any] | None) -> Any:
    """Build a method's frozen parameter dataclass from ``KEY=VALUE`` overrides."""
    overrides = dict(overrides or {})
    hints = typing.get_type_hints(params_cls)
    names = [f.name for f in dataclasses.fields(params_cls)]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise InputError(f"param.{unknown[0]}", f"unknown parameter (known: {', '.join(names) or 'none'})")
    values = {k: _convert(v, hints[k], f"param.{k}") for k, v in overrides.items()}
    try:
        return params_cls(**values)
    except (TypeError, ValueError) as exc:
        raise InputError("param", str(exc)) from None


def solve(instance: Instance, method: str, *, seed: int | None = None,
          time_limit: float | None = None, params: dict[str, Any] | None = None) -> Result:
    """Solve ``instance`` with ``method``; the one shape every method is called in."""
    spec = get(method)
    if spec.problem == "lattice" and instance.moves not in spec.moves:
        raise InputError("moves", f"method {method!r} solves {'/'.join(map(str, spec.moves))}-move "
                                  f"lattice problems, the instance has moves={instance.moves}")
    if time_limit is not None and not (time_limit > 0 and math.isfinite(time_limit)):
        raise InputError("time_limit", f"must be a positive number of seconds, got {time_limit!r}")
    module = spec.load()
    p = resolve_params(module.Params, params)
    limit = spec.default_time_limit if time_limit is None else float(time_limit)
    recorded = {**dataclasses.asdict(p), "time_limit": limit}
    rng = np.random.default_rng(seed)
    deadline = Deadline(limit)
    try:
        out: MethodOutput = module.run(instance, p, rng, deadline)
    except InputError:
        raise
    except Exception as exc:  # a crash inside a method is a result, not a traceback
        last = traceback.extract_tb(exc.__traceback__)[-1]
        return make_result(instance, method, "error", None, runtime_s=deadline.elapsed(), seed=seed,
                           params=recorded,
                           message=f"{type(exc).__name__}: {exc} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})")
    runtime = deadline.elapsed()
    rise = out.rise
    if rise is None and out.path is not None:
        rise = 1.0  # non-generational methods: f_R = 1 (paper section 7.1)
    return make_result(instance, method, out.status, out.path, bound=out.bound, runtime_s=runtime,
                       seed=seed, rise=rise, params=recorded, message=out.message,
                       history=out.history)


RunFn = Callable[[Instance, Any, np.random.Generator, Deadline], MethodOutput]
