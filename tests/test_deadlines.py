"""Every method honours its deadline in every phase, set-up included (issue 13, item 4).

Absurd budgets (``eps_length = 1e6`` and ``1000`` on 5x5) and a large grid, each method with a short
time limit: the solve returns within the limit plus :data:`OVERHEAD` (the method's module is
imported first: imports are not the solve's), with status ``time_limit`` whenever the limit stopped
it. At the size cap (2000 x 2000 cells), in a subprocess: the same, and the peak memory of the
whole process stays under 2 GiB. The kernels that keep memory bounded on large grids (chunks,
cells near the path only) give the same coverage as the dense ones.
"""

import json
import math
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import cbpp_opt.evaluate  # noqa: F401  (the module, not the function of the same name)
from cbpp_opt import status
from cbpp_opt.errors import InputError
from cbpp_opt.instance import MAX_CELLS, instance_from_dict
from cbpp_opt.registry import get, methods, solve
from helpers import make_instance

ev = sys.modules["cbpp_opt.evaluate"]

LIMIT = 1.0
#: seconds a solve may take beyond its limit: the last uninterruptible step (one GA scoring batch,
#: one DP heading, 4096 Dijkstra nodes, a model compilation) and the evaluator's final scoring;
#: under 1 s measured at the cap, 2 s allowed for a busy shared machine (README, "Instances")
OVERHEAD = 2.0
METHODS = [m.name for m in methods()]
#: methods known to overrun at the size cap, and why (issue 13)
KNOWN_OVERRUN: dict[str, str] = {}  # method -> why it may still overrun (none now)
#: methods that always hand back a path when the limit stops them (an incumbent, or the best so far)
WITH_INCUMBENT = {"shortest", "abe", "nbe", "apf", "milp", "milp-casadi", "bound", "refine", "exact"}


def _weights(w, h, seed=0):
    return np.round(np.random.default_rng(seed).random((h, w)), 3)


def _absurd(eps):
    return instance_from_dict({"name": f"5x5-{eps:g}", "weights": _weights(5, 5), "start": [0, 0],
                               "goal": [4, 4], "fov": 3, "eps_length": eps,
                               "eps_smoothness": math.pi / 2})


@pytest.fixture(scope="module")
def big():
    return instance_from_dict({"name": "500x500", "weights": _weights(500, 500), "start": [0, 0],
                               "goal": [499, 499], "fov": 3, "eps_length": 1.5 * 998,
                               "eps_smoothness": math.pi / 2})


def _timed(inst, method):
    try:
        get(method).load()  # imports apart
    except InputError as exc:  # a method registered while its module is still being written
        pytest.skip(str(exc))
    t0 = time.perf_counter()
    r = solve(inst, method, seed=0, time_limit=LIMIT)
    return r, time.perf_counter() - t0


def _check(r, wall, method):
    assert wall <= LIMIT + OVERHEAD, f"{method}: {wall:.2f} s for a {LIMIT} s limit ({r.message})"
    assert r.status in status.ALL and r.status != status.ERROR, r.message
    if wall > LIMIT + 0.05 and r.status not in (status.TIME_LIMIT, status.INFEASIBLE):
        pytest.fail(f"{method} ran past its limit ({wall:.2f} s) but says {r.status}")
    if r.status == status.TIME_LIMIT and method in WITH_INCUMBENT:
        assert r.path is not None, f"{method}: time_limit without its best path"


@pytest.mark.parametrize("eps", [1e6, 1000.0])
@pytest.mark.parametrize("method", METHODS)
def test_absurd_budget_on_5x5(method, eps):
    r, wall = _timed(_absurd(eps), method)
    _check(r, wall, method)


@pytest.mark.parametrize("method", METHODS)
def test_500x500_grid(method, big):
    r, wall = _timed(big, method)
    _check(r, wall, method)


def _wide_fov(case):
    """A field of view as wide as the area, or far wider (found by a fuzz sweep: ``lns`` listed
    ``fov^2`` block cells per cell and ran for minutes on 3x3 with fov 4001; ``exact`` listed them
    per arc and took 10 s for a 5 s limit on 13x11 with fov 27)."""
    w, h, fov, eps_l, eps_s = {"3x3-fov4001": (3, 3, 4001, 8.0, math.pi),
                               "13x11-fov27": (13, 11, 27, 26.32, 3 * math.pi / 4)}[case]
    return instance_from_dict({"name": case, "weights": _weights(w, h), "start": [0, 0],
                               "goal": [w - 1, h - 1], "fov": fov, "moves": 8,
                               "eps_length": eps_l, "eps_smoothness": eps_s})


@pytest.mark.parametrize("case", ["3x3-fov4001", "13x11-fov27"])
@pytest.mark.parametrize("method", METHODS)
def test_a_field_of_view_wider_than_the_area(method, case):
    inst = _wide_fov(case)
    if get(method).problem == "lattice" and 8 not in get(method).moves:
        inst = inst.with_(moves=4)
    r, wall = _timed(inst, method)
    # the limit plus the overhead (a proof found just past the limit may still say optimal)
    assert wall <= LIMIT + OVERHEAD, f"{method}: {wall:.2f} s for a {LIMIT} s limit ({r.message})"
    assert r.status in status.ALL and r.status != status.ERROR, r.message


def test_the_exact_solvers_refuse_to_build_a_model_too_large_and_give_the_shortest_walk():
    inst = _absurd(1e6)
    for method in ("milp", "milp-casadi"):
        r = solve(inst, method, time_limit=30)
        assert r.status == status.TIME_LIMIT and r.feasible and "too large" in r.message
        assert r.runtime_s < 5


def test_the_bound_stays_valid_when_the_deadline_stops_it():
    inst = _absurd(1e6)
    r = solve(inst, "bound", time_limit=LIMIT)
    # the DP of a million layers cannot finish: the distinct-cell bound (all the weight) remains
    assert r.status == status.TIME_LIMIT and r.bound == pytest.approx(float(inst.weights.sum()))
    assert r.bound >= r.coverage - 1e-9


def test_abe_initial_walks_are_capped_by_the_cells_not_the_budget():
    from cbpp_opt.methods import abe

    inst = _absurd(1e6)
    ctx = abe.Context.of(inst, abe.Params())
    pop = abe.initial_population(ctx, inst, abe.Params(), np.random.default_rng(0))
    assert max(len(c) for c in pop) <= 8 + 2 * 25


_AT_THE_CAP = textwrap.dedent("""
    import json, math, resource, sys, time
    resource.setrlimit(resource.RLIMIT_AS, (6 * 2 ** 30, 6 * 2 ** 30))  # a runaway is a MemoryError
    import numpy as np
    from cbpp_opt.instance import instance_from_dict
    from cbpp_opt.registry import get, solve
    method, limit = sys.argv[1], float(sys.argv[2])
    get(method).load()
    W = np.round(np.random.default_rng(0).random((2000, 2000)), 3)
    inst = instance_from_dict({"weights": W, "start": [0, 0], "goal": [1999, 1999], "fov": 3,
                               "eps_length": 1.5 * 3998, "eps_smoothness": math.pi / 2})
    del W
    t0 = time.perf_counter()
    r = solve(inst, method, seed=0, time_limit=limit)
    print(json.dumps([time.perf_counter() - t0, r.status, r.message,
                      resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024]))
""")


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_every_method_at_the_size_cap_in_time_and_under_2_gib(method):
    """2000 x 2000 = the cap, a 1 s limit, in a subprocess of its own (with a 6 GiB address-space
    limit, so that a runaway fails alone); ru_maxrss is the peak of the whole process, the
    instance included."""
    res = subprocess.run([sys.executable, "-c", _AT_THE_CAP, method, str(LIMIT)],
                         capture_output=True, text=True, timeout=300)
    if res.returncode and "cannot import it" in res.stderr:
        pytest.skip("a method registered while its module is still being written")
    assert res.returncode == 0, res.stderr[-2000:]
    wall, st, message, rss_mib = json.loads(res.stdout.strip().splitlines()[-1])
    assert st != status.ERROR, message
    assert rss_mib < 2048, f"{method}: peak {rss_mib:.0f} MiB"
    if wall > LIMIT + OVERHEAD and method in KNOWN_OVERRUN:
        pytest.xfail(f"{method}: {wall:.1f} s; {KNOWN_OVERRUN[method]}")
    assert wall <= LIMIT + OVERHEAD, f"{method}: {wall:.2f} s for a {LIMIT} s limit ({message})"


def test_a_weights_grid_beyond_the_cap_is_refused():
    with pytest.raises(InputError, match="weights: area larger than 4,000,000 cells"):
        instance_from_dict({"weights": [[0.5] * 2001] * 2000, "start": [0, 0], "goal": [1, 1],
                            "eps_length": 10, "eps_smoothness": math.pi})
    assert MAX_CELLS == 4_000_000


# --- the bounded-memory kernels give the dense kernels' coverage ---------------------------------

STEPS8 = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]])


@pytest.mark.parametrize("seed", range(6))
def test_sparse_and_chunked_lattice_coverage_equal_the_dense_one(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        w, h = (int(v) for v in rng.integers(1, 25, size=2))
        fov = int(rng.choice([1, 3, 5, 9]))
        P, N = int(rng.integers(1, 7)), int(rng.integers(2, 40))
        start = np.stack([rng.integers(-3, w + 3, size=P), rng.integers(-3, h + 3, size=P)], 1)
        steps = STEPS8[rng.integers(0, 8, size=(P, N - 1))] * (rng.random((P, N - 1, 1)) > 0.2)
        pts = np.concatenate([start[:, None], start[:, None] + np.cumsum(steps, axis=1)], axis=1)
        W = rng.random((h, w))
        # the reference: the grid padded by m + 1 cells of weight 0 on every side
        q = (fov - 1) // 2 + 1
        Wp = np.zeros((h + 2 * q, w + 2 * q))
        Wp[q:q + h, q:q + w] = W
        ref = np.einsum("pyx,yx->p", ev.lattice_swept(pts + q, w + 2 * q, h + 2 * q, fov), Wp)
        assert np.allclose(ev._lattice_coverage_sparse(pts, W, fov), ref, atol=1e-9)
        monkeypatch.setattr(ev, "DENSE_CELLS", int(rng.choice([1, 50, 400])))
        assert np.allclose(ev.lattice_coverage(pts, W, fov), ref, atol=1e-9)
        monkeypatch.undo()


@pytest.mark.parametrize("seed", range(4))
def test_chunked_sweep_coverage_equals_the_dense_one(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    for _ in range(12):
        w, h = (int(v) for v in rng.integers(2, 20, size=2))
        fov = int(rng.choice([1, 3, 5, 41]))
        W = rng.random((h, w))
        paths = [np.column_stack([rng.uniform(-2, w + 1, n), rng.uniform(-2, h + 1, n)])
                 for n in rng.integers(1, 7, size=int(rng.integers(1, 10)))]
        dense = np.einsum("pyx,yx->p", ev.sweep_swept(paths, w, h, fov), W)
        monkeypatch.setattr(ev, "DENSE_CELLS", 1)
        monkeypatch.setattr(ev, "PIECES_MAX", int(rng.choice([30, 300, 3000])))
        monkeypatch.setattr(ev, "UNION_BATCH", 7)
        assert np.allclose(ev.sweep_coverage(paths, W, fov), dense, atol=1e-9)
        monkeypatch.undo()


def test_far_points_are_scored_exactly_and_cheaply():
    from reference_geometry import reference_H

    inst = make_instance(6, 5, fov=3)
    for path in ([[0, 0], [1e6, 3], [5, 4]], [[0, 0], [-1e7, 2.5], [5, 4]],
                 [[0, 0], [9_000_000, 0], [5, 4]]):  # a lattice path of 9e6 unit steps
        ref = np.array(reference_H(path, 6, 5, 3), dtype=float)
        for kernel in ("auto", "geos"):
            assert np.abs(ev.swept_fraction(inst, path, kernel=kernel) - ref).max() < 1e-9
        m = ev.evaluate(inst, path)
        assert not m.feasible and m.coverage == pytest.approx(float(np.sum(ref * inst.weights)))
    with pytest.raises(InputError, match=r"path\[1\]"):
        ev.evaluate(inst, [[0, 0], [1e308, 3], [5, 4]])
    with pytest.raises(InputError, match=r"path\[1\]"):
        ev.evaluate(inst, [[0, 0], [10 ** 400, 3], [5, 4]])
