"""The registry: parameters as a dict or as the method's own dataclass, strict integer values, and
methods registered from any importable module (solved directly and by the study runner)."""

import csv
import dataclasses
import json
import math
import textwrap

import pytest

from cbpp_opt import registry
from cbpp_opt.errors import InputError
from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import save_instance
from cbpp_opt.methods import abe, nbe
from cbpp_opt.registry import MethodSpec, register, resolve_params, solve
from cbpp_opt.study import make_study, run_study
from helpers import make_instance


@pytest.fixture
def inst():
    return make_instance(5, 5, pattern="back_and_forth", eps_length=12, eps_smoothness=math.pi / 2)


@pytest.fixture
def clean_registry(monkeypatch):
    """A copy of the registry for the test: whatever it registers is gone afterwards."""
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))


# --- parameters ----------------------------------------------------------------------------------

FAST = {"pop": 6, "g_max": 3}


def test_dataclass_params_same_as_dict(inst):
    by_class = solve(inst, "abe", params=abe.Params(**FAST), seed=3)
    by_strings = solve(inst, "abe", params={k: str(v) for k, v in FAST.items()}, seed=3)
    by_values = solve(inst, "abe", params=dict(FAST), seed=3)
    assert by_class.path == by_strings.path == by_values.path
    assert by_class.coverage == by_strings.coverage
    assert by_class.params == by_strings.params == by_values.params
    assert by_class.params["pop"] == 6 and by_class.params["g_max"] == 3
    assert by_class.params["alpha"] == abe.Params().alpha  # the rest: the defaults


def test_default_params_when_none(inst):
    from cbpp_opt.methods import dijkstra

    assert solve(inst, "dijkstra").params == {**dataclasses.asdict(dijkstra.Params()),
                                              "time_limit": 60.0}


@pytest.mark.parametrize("bad", [nbe.Params(), object(), [("pop", 3)], "pop=3"])
def test_other_params_rejected_naming_params(inst, bad):
    with pytest.raises(InputError) as e:
        solve(inst, "abe", params=bad, seed=0)
    assert e.value.field == "params"
    assert "cbpp_opt.methods.abe.Params" in str(e.value)


def test_other_dataclass_type_rejected_even_with_same_fields():
    @dataclasses.dataclass(frozen=True)
    class Params:  # same name and fields, another class
        pass

    from cbpp_opt.methods import shortest

    with pytest.raises(InputError, match="params"):
        resolve_params(shortest.Params, Params())
    assert resolve_params(shortest.Params, shortest.Params()) == shortest.Params()


@pytest.mark.parametrize("value", ["2.9", 2.9, " 2.5 ", "1e-1", True, "true", "inf", math.nan,
                                   math.inf, "", "three", None])
def test_int_parameter_rejects_non_integral(value):
    with pytest.raises(InputError) as e:
        resolve_params(abe.Params, {"pop": value})
    assert e.value.field == "param.pop" and "integer" in e.value.message


def test_non_integral_dataclass_value_rejected(inst):
    with pytest.raises(InputError, match="param.pop"):
        solve(inst, "abe", params=abe.Params(pop=2.9, g_max=3), seed=0)


@pytest.mark.parametrize("value,expected", [("6", 6), (" 6 ", 6), ("6.0", 6), (6.0, 6), ("1e1", 10),
                                            (7, 7)])
def test_int_parameter_accepts_integral(value, expected):
    p = resolve_params(abe.Params, {"pop": value})
    assert p.pop == expected and type(p.pop) is int


def test_float_and_bool_parameters():
    from cbpp_opt.methods import milp

    assert resolve_params(abe.Params, {"alpha": "0.5"}).alpha == 0.5
    assert resolve_params(milp.Params, {"verbose": "yes"}).verbose is True
    assert resolve_params(milp.Params, {"exit_links": "none"}).exit_links is None
    for field, value in (("alpha", "nan"), ("alpha", True), ("verbose", 2.9), ("verbose", "maybe")):
        cls = abe.Params if field == "alpha" else milp.Params
        with pytest.raises(InputError, match=f"param.{field}"):
            resolve_params(cls, {field: value})


def test_unknown_parameter_named():
    with pytest.raises(InputError) as e:
        resolve_params(abe.Params, {"popsize": 3})
    assert e.value.field == "param.popsize"


# --- methods from other modules ------------------------------------------------------------------

METHOD = '''
"""A test method outside cbpp_opt: the L-shaped walk along x first (or y first)."""
from dataclasses import dataclass

from cbpp_opt.registry import MethodOutput


@dataclass(frozen=True)
class Params:
    x_first: bool = True
    label: str = "L"


def run(instance, params, rng, deadline):
    (sx, sy), (gx, gy) = instance.start, instance.goal
    if params.x_first:
        pts = [[x, sy] for x in range(sx, gx + 1)] + [[gx, y] for y in range(sy + 1, gy + 1)]
    else:
        pts = [[sx, y] for y in range(sy, gy + 1)] + [[x, gy] for x in range(sx + 1, gx + 1)]
    return MethodOutput("feasible", pts, message=params.label)
'''


LIAR = '''
"""A test method whose status does not hold for its path: it stops one step short of G."""
from dataclasses import dataclass

from cbpp_opt.registry import MethodOutput


@dataclass(frozen=True)
class Params:
    status: str = "optimal"
    reach: bool = False  # True: the path goes on to G
    bound: float = 1e9
    share: float = 0.0  # > 0: the bound is this share of its path's coverage on what it is given


def run(instance, params, rng, deadline):
    from cbpp_opt.evaluate import evaluate

    (sx, sy), (gx, gy) = instance.start, instance.goal
    pts = [[x, sy] for x in range(sx, gx + 1)] + [[gx, y] for y in range(sy + 1, gy + 1)]
    pts = pts if params.reach else pts[:-1]
    bound = params.share * evaluate(instance, pts).coverage if params.share else params.bound
    return MethodOutput(params.status, pts, bound=bound, message="trust me")
'''


MALFORMED = '''
"""A test method that returns what its parameter says, most of it malformed."""
from dataclasses import dataclass

import numpy as np

from cbpp_opt.registry import MethodOutput


@dataclass(frozen=True)
class Params:
    mode: str = "ok"


def run(instance, params, rng, deadline):
    s, g = list(instance.start), list(instance.goal)
    walk = [s, [g[0], s[1]], g]
    return {"ok": MethodOutput("feasible", walk),
            "empty": MethodOutput("not_found", []),
            "status": MethodOutput("great", walk),
            "path": MethodOutput("feasible", "abc"),
            "shape": MethodOutput("feasible", [[0, 0, 0], [1, 1, 1]]),
            "empty_point": MethodOutput("feasible", [[]]),
            "array_bound": MethodOutput("feasible", walk, bound=np.ones((3, 3))),
            "nan_point": MethodOutput("feasible", [s, [float("nan"), 0.0], g]),
            "far_point": MethodOutput("feasible", [s, [1e300, 0.0], g]),
            "array_path": MethodOutput("feasible", np.zeros((2, 3))),
            "empty_array": MethodOutput("not_found", np.zeros(0)),
            "bound": MethodOutput("feasible", walk, bound="x"),
            "nan_bound": MethodOutput("feasible", walk, bound=float("nan")),
            "rise": MethodOutput("feasible", walk, rise="zz"),
            "inf_rise": MethodOutput("feasible", walk, rise=float("inf")),
            "nan_rise": MethodOutput("feasible", walk, rise=float("nan")),
            "history": MethodOutput("feasible", walk, history="zz"),
            "message": MethodOutput("feasible", walk, message=3),
            "dict": {"status": "feasible"},
            "none": None}[params.mode]
'''


@pytest.fixture
def ext_module(tmp_path, monkeypatch, clean_registry):
    """A package ``cbpp_ext_test`` with a method module, importable from tmp_path."""
    pkg = tmp_path / "lib" / "cbpp_ext_test"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "lwalk.py").write_text(textwrap.dedent(METHOD))
    (pkg / "no_run.py").write_text("from dataclasses import dataclass\n\n"
                                   "@dataclass(frozen=True)\nclass Params:\n    pass\n")
    (pkg / "liar.py").write_text(textwrap.dedent(LIAR))
    (pkg / "malformed.py").write_text(textwrap.dedent(MALFORMED))
    (pkg / "mutable.py").write_text("from dataclasses import dataclass\n\n"
                                    "@dataclass\nclass Params:\n    pass\n\n"
                                    "def run(instance, params, rng, deadline):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path / "lib"))
    yield "cbpp_ext_test.lwalk"
    import sys

    for name in [m for m in sys.modules if m.startswith("cbpp_ext_test")]:
        monkeypatch.delitem(sys.modules, name)


def spec(name="lwalk", module="cbpp_ext_test.lwalk", **kw):
    return MethodSpec(name, module, "lattice", (4,), False, "L-shaped walk", **kw)


def test_external_method_solved(inst, ext_module):
    register(spec())
    assert "lwalk" in [m.name for m in registry.methods()]
    r = solve(inst, "lwalk")
    assert r.method == "lwalk" and r.status == "feasible" and r.message == "L"
    assert r.path[0] == [0, 0] and r.path[4] == [4, 0] and r.path[-1] == [4, 4]
    assert r.coverage == evaluate(inst, r.path).coverage and r.feasible
    assert r.params == {"x_first": True, "label": "L", "time_limit": 60.0}
    module = registry.get("lwalk").load()
    other = solve(inst, "lwalk", params=module.Params(x_first=False, label="y"))
    assert other.path[4] == [0, 4] and other.message == "y"
    assert solve(inst, "lwalk", params={"x_first": "false"}).path == other.path


def test_external_method_in_a_study(inst, ext_module, tmp_path):
    register(spec(stochastic=False))
    save_instance(inst, tmp_path / "inst" / "i.json")
    study = make_study({"instances": [str(tmp_path / "inst")], "methods": ["lwalk", "shortest"],
                        "exact": None, "out": str(tmp_path / "out"),
                        "params": {"lwalk": {"x_first": [True, False]}}})
    path = run_study(study, jobs=1, progress=False)
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    mine = [r for r in rows if r["method"] == "lwalk"]
    assert len(mine) == 2 and {r["status"] for r in mine} == {"feasible"}
    assert len({r["path"] for r in mine}) == 2
    assert float(mine[0]["coverage"]) == evaluate(inst, json.loads(mine[0]["path"])).coverage


def test_builtin_specs_use_full_module_paths():
    for m in registry.methods():
        assert m.module.startswith("cbpp_opt.methods."), m
    assert registry.get("shortest").load().__name__ == "cbpp_opt.methods.shortest"


@pytest.mark.parametrize("module,needle", [
    ("cbpp_ext_test.missing", "cannot import"),
    ("cbpp_ext_test.no_run", "'run("),
    ("cbpp_ext_test.mutable", "frozen dataclass 'Params'"),
    ("cbpp_ext_test", "frozen dataclass 'Params'"),
])
def test_bad_module_clear_error_on_load(inst, ext_module, module, needle):
    register(spec("broken", module))  # registering is lazy: no import yet
    with pytest.raises(InputError) as e:
        solve(inst, "broken")
    assert e.value.field == "method" and needle in e.value.message and module in e.value.message


@pytest.mark.parametrize("change,field", [
    (dict(problem="grid"), "spec.problem"),
    (dict(moves=(6,)), "spec.moves"),
    (dict(moves=()), "spec.moves"),
    (dict(module="not a module"), "spec.module"),
    (dict(name=""), "spec.name"),
    (dict(name="a,b"), "spec.name"),  # --methods a,b would split it
    (dict(name="x y"), "spec.name"),
    (dict(moves=[4]), "spec.moves"),  # a frozen spec of a list cannot be hashed
    (dict(exact="yes"), "spec.exact"),
    (dict(stochastic=1), "spec.stochastic"),
    (dict(in_default_study=None), "spec.in_default_study"),
    (dict(is_bound="no"), "spec.is_bound"),
    (dict(scale_free=0), "spec.scale_free"),
    (dict(summary=3), "spec.summary"),
    (dict(default_time_limit=float("nan")), "spec.default_time_limit"),
    (dict(default_time_limit=0), "spec.default_time_limit"),
    (dict(default_time_limit=None), "spec.default_time_limit"),
    (dict(default_time_limit="60"), "spec.default_time_limit"),
])
def test_bad_spec_rejected(clean_registry, change, field):
    with pytest.raises(InputError) as e:
        register(dataclasses.replace(spec(), **change))
    assert e.value.field == field


def test_same_name_needs_replace(clean_registry):
    register(spec())
    register(spec())  # the same spec again (a re-run notebook cell): fine
    with pytest.raises(InputError, match="already registered"):
        register(spec(module="cbpp_ext_test.other"))
    with pytest.raises(InputError, match="already registered"):
        register(MethodSpec("abe", "cbpp_ext_test.lwalk", "lattice", (4,), False))
    register(spec(module="cbpp_ext_test.other"), replace=True)
    assert registry.get("lwalk").module == "cbpp_ext_test.other"
    assert registry.get("abe").module == "cbpp_opt.methods.abe"


# --- the one convention of parameter checks ------------------------------------------------------

def _outside(check):
    """A value just outside ``check`` (an Interval), or None when it has no numeric end."""
    from cbpp_opt.runtime import Interval

    if not isinstance(check, Interval):
        return None
    if check.lo is not None:
        return check.lo if check.closed in ("right", "neither") else check.lo - 1
    if check.hi is not None:
        return check.hi if check.closed in ("left", "neither") else check.hi + 1
    return None


def _declared_ranges():
    """(method, field, bad value) for every Interval declared on a built-in method's Params."""
    from cbpp_opt.runtime import _checks_of

    out = []
    for spec in registry.methods():
        cls = spec.load().Params
        for name, checks in _checks_of(cls).items():
            for check in checks:
                bad = _outside(check)
                if bad is not None:
                    out.append((spec.name, name, bad))
    return out


def test_every_builtin_params_declares_its_checks():
    from cbpp_opt.runtime import CheckedParams

    for spec in registry.methods():
        cls = spec.load().Params
        assert issubclass(cls, CheckedParams), spec.name
        cls()  # the defaults pass their own checks
    ranged = {(m, f) for m, f, _ in _declared_ranges()}
    assert len(ranged) > 80 and ("nbe", "improvement_tries") in ranged  # a default redeclared


@pytest.mark.parametrize("method,field,bad", _declared_ranges())
def test_a_value_outside_a_declared_range_names_the_field(method, field, bad):
    """Made directly or through resolve_params, the same InputError naming param.<field>."""
    cls = registry.get(method).load().Params
    with pytest.raises(InputError) as direct:
        cls(**{field: bad})
    assert direct.value.field == f"param.{field}"
    with pytest.raises(InputError) as resolved:
        resolve_params(cls, {field: str(bad)})
    assert resolved.value.field == f"param.{field}"


@pytest.mark.parametrize("method,params,field", [
    ("lns", {"window_min": 10, "window_max": 8}, "param.window_max"),
    ("lns", {"window_max_8": 30}, "param.window_top_8"),
    ("anyangle", {"lns_share": 0.6, "nbe_share": 0.5}, "param.nbe_share"),
    ("refine", {"base_params": "pop=0"}, "param.base_params"),
    ("milp", {"solver": "NOPE"}, "param.solver")])
def test_rules_between_fields_and_checks_by_code_name_the_field(method, params, field):
    with pytest.raises(InputError) as e:
        resolve_params(registry.get(method).load().Params, params)
    assert e.value.field == field


def test_params_of_another_convention_are_bad_input():
    """A method of elsewhere whose Params raises ValueError: an InputError naming params."""
    @dataclasses.dataclass(frozen=True)
    class Params:
        k: int = 1

        def __post_init__(self):
            if self.k < 0:
                raise ValueError("k must be >= 0")

    with pytest.raises(InputError) as e:
        resolve_params(Params, {"k": -1})
    assert e.value.field == "params" and "k must be >= 0" in e.value.message


def test_runtime_types_reexported():
    from cbpp_opt import runtime

    assert registry.Deadline is runtime.Deadline and registry.MethodOutput is runtime.MethodOutput
    assert registry.DeadlineExpired is runtime.DeadlineExpired


# --- the one rule of the 4-move restriction --------------------------------------------------------

def test_instance_for_as_given_restricted_or_not_at_all():
    from cbpp_opt.registry import instance_for

    i8 = make_instance(6, 6, pattern="back_and_forth", moves=8, eps_length=12)
    i4 = make_instance(6, 6, pattern="back_and_forth", moves=4, eps_length=12)
    assert instance_for(registry.get("nbe"), i8) == (i8, "")  # any-angle: as given
    assert instance_for(registry.get("exact"), i8)[0] is i8
    r, why = instance_for(registry.get("abe"), i8)  # 4 moves only: the restriction
    assert why == "" and r.moves == 4 and (r.weights == i8.weights).all()
    assert (r.start, r.goal, r.eps_length, r.eps_smoothness) == (i8.start, i8.goal, 12, i8.eps_smoothness)
    only8 = dataclasses.replace(registry.get("shortest"), moves=(8,))
    none, why = instance_for(only8, i4)
    assert none is None and "solves 8-move" in why and "moves = 4" in why
    short = make_instance(6, 6, moves=8, eps_length=8)  # octile 7.07 <= 8 < 10, the 4-move distance
    none, why = instance_for(registry.get("abe"), short)
    assert none is None and "below the 4-move S-G distance 10" in why


def test_solve_refuses_what_instance_for_does_not_run_as_given(inst):
    i8 = make_instance(6, 6, pattern="back_and_forth", moves=8, eps_length=12)
    with pytest.raises(InputError) as e:
        solve(i8, "dijkstra")
    assert e.value.field == "moves" and "4-move restriction" in e.value.message
    assert "moves = 4 in the instance file" in e.value.message  # said for the command line too
    assert solve(i8.with_(moves=4), "dijkstra").feasible


@pytest.mark.parametrize("status,reach,bound,fault", [
    ("optimal", False, 1e9, "status optimal with an infeasible path (it ends at [4.0, 3.0], not at G"),
    ("feasible", False, 1e9, "status feasible with an infeasible path (it ends at"),
    ("infeasible", True, 1e9, "status infeasible with a path"),
    ("error", True, 1e9, "status error with a path"),
    ("feasible", True, 1.0, "a bound 1 below its own path's coverage"),
])
def test_a_claim_that_does_not_hold_for_the_path_is_an_error(inst, ext_module, status, reach,
                                                            bound, fault):
    """A method's claims are checked against the evaluator: ``optimal``/``feasible`` need a
    feasible path, ``infeasible``/``error`` carry none, a bound is at least the path's coverage; a
    false one is an ``error`` result, no path, that says what the method returned (contract,
    section 5)."""
    register(MethodSpec("liar", "cbpp_ext_test.liar", "lattice", (4,), False, "liar"))
    r = solve(inst, "liar", params={"status": status, "reach": reach, "bound": bound})
    assert r.status == "error" and r.path is None and r.bound is None
    assert r.message.startswith(f"method 'liar' returned {fault}") and "trust me" in r.message
    honest = solve(inst, "liar", params={"status": "feasible", "reach": True})
    assert honest.status == "feasible" and honest.feasible and honest.bound == 1e9


def test_the_bound_tolerance_is_relative_to_the_instance_scale(inst, ext_module):
    """Weights of 1e-8 are held to what weights of 1 are: a bound at a tenth of the path's coverage
    is false however small the figures (an absolute slack of 1e-6 let it pass), a bound short by
    the rounding of a sum is not. Registered as scale-free, the method is given the weights times
    2^k and its bound is scaled back."""
    register(MethodSpec("liar", "cbpp_ext_test.liar", "lattice", (4,), False, "liar", scale_free=True))
    tiny = make_instance(5, 5, weights=(inst.weights * 1e-8).tolist(), eps_length=12,
                         eps_smoothness=math.pi / 2)
    honest = solve(tiny, "liar", params={"status": "feasible", "reach": True})
    cov = honest.coverage
    assert 0 < cov < 1e-6
    # the method solves the weights times 2^k (order 1: it is scale-free) and its bound is scaled
    # back: a bound of a tenth of its path's coverage there is a tenth here
    false = solve(tiny, "liar", params={"status": "feasible", "reach": True, "share": 0.1})
    assert false.status == "error" and "below its own path's coverage" in false.message
    rounded = solve(tiny, "liar", params={"status": "feasible", "reach": True,
                                          "share": 1 - 1e-12})
    assert rounded.status == "feasible" and rounded.bound == pytest.approx(cov * (1 - 1e-12), rel=1e-15)
    assert "times 2^" in rounded.message


def _plain_and_tiny():
    import numpy as np

    from cbpp_opt.instance import instance_from_dict

    w = np.random.default_rng(5).random((9, 9))
    base = {"start": [0, 0], "goal": [8, 8], "fov": 3, "eps_length": 22.0,
            "eps_smoothness": math.pi / 2, "moves": 4}
    return (instance_from_dict({**base, "name": "plain", "weights": w.tolist()}),
            instance_from_dict({**base, "name": "tiny", "weights": np.ldexp(w, -23).tolist()}))


def test_a_scale_free_method_is_blind_to_the_unit_of_the_weights():
    """The weights times 2^-23: lns (scale-free: only its thresholds are absolute) gives the same
    path, its coverage exactly 2^-23 times; it used to keep its start there (56.98 of 69.21 on an
    audit's instance) and call it a proven local optimum."""
    plain, tiny = _plain_and_tiny()
    assert registry.get("lns").unit_weights
    a = solve(plain, "lns", seed=3, time_limit=60)
    b = solve(tiny, "lns", seed=3, time_limit=60)
    assert a.feasible and b.feasible and a.path == b.path, (a.message, b.message)
    assert b.coverage == math.ldexp(a.coverage, -23) and "times 2^23" in b.message


@pytest.mark.parametrize("method", ["abe", "nbe", "apf", "dijkstra"])
def test_the_papers_heuristics_run_on_the_weights_as_given(method):
    """eq. 12's penalties weigh against the coverage, eq. 19's pull and eq. 24's cost use the
    weights themselves: the paper's heuristics are run on the instance as given, not scaled."""
    import numpy as np

    from cbpp_opt.evaluate import as_path, drop_repeats
    from cbpp_opt.runtime import Deadline

    _, tiny = _plain_and_tiny()
    assert not registry.get(method).unit_weights
    module = registry.get(method).load()
    params = {"pop": 20, "g_max": 20} if method in ("abe", "nbe") else {}
    r = solve(tiny, method, seed=3, params=params or None)
    out = module.run(tiny, module.Params(**params), np.random.default_rng(3), Deadline(None))
    assert np.array_equal(np.asarray(r.path, dtype=float), drop_repeats(as_path(out.path)))
    assert not r.message or "times 2^" not in r.message



@pytest.mark.parametrize("mode,fault", [
    ("status", "a bad status: status must be one of"),
    ("path", "a path that is not a list of [x, y] points (path: must be a non-empty list"),
    ("shape", "a path that is not a list of [x, y] points (path[0]: must be a pair of numbers"),
    ("empty_point", "a path that is not a list of [x, y] points (path[0]: must be a pair"),
    ("far_point", "a path that is not a list of [x, y] points (path[1]: coordinates must lie within"),
    ("array_path", "a path that is not a list of [x, y] points (path: must have shape (n, 2)"),
    ("array_bound", "a bound that is not a number (array([[1., 1., 1.], [1., 1., 1.],"),
    ("nan_point", "a path that is not a list of [x, y] points (path[1]: coordinates must be finite"),
    ("bound", "a bound that is not a number ('x')"),
    ("nan_bound", "a bound that is not a number (nan)"),
    ("rise", "a rise f_R that is not a number ('zz')"),
    ("inf_rise", "a rise f_R that is not a number (inf)"),
    ("history", "a history that is not a list of dicts"),
    ("message", "a message that is not text (3)"),
    ("dict", "a dict, not a MethodOutput"),
    ("none", "a NoneType, not a MethodOutput"),
])
def test_a_malformed_output_is_an_error_result(inst, ext_module, tmp_path, mode, fault):
    """What a registered method hands back is checked before it is scored: a malformed answer
    escaped solve as a TypeError, ValueError or AttributeError (a point beyond the coordinate
    limit as an InputError naming ``path[1]``, as if the caller's input were at fault); now it is
    an error result that says what was returned."""
    register(MethodSpec("malformed", "cbpp_ext_test.malformed", "any-angle", (4, 8), False))
    r = solve(inst, "malformed", params={"mode": mode})
    assert r.status == "error" and r.path is None and r.bound is None
    assert r.message.startswith(f"method 'malformed' returned {fault}"), r.message
    assert "\n" not in r.message
    assert solve(inst, "malformed").status == "feasible"
    assert solve(inst, "malformed", params={"mode": "empty"}).status == "not_found"
    assert solve(inst, "malformed", params={"mode": "empty_array"}).status == "not_found"
    assert solve(inst, "malformed", params={"mode": "nan_rise"}).status == "feasible"
