import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cbpp_opt.engines import ga


@settings(max_examples=60, deadline=None)
@given(k=st.integers(1, 9), p_frac=st.floats(0.0, 0.99), alpha=st.floats(0.01, 1.0),
       beta=st.floats(0.01, 1.0), seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 30))
def test_adaptive_pursuit_stays_a_distribution_above_p_min(k, p_frac, alpha, beta, seed, steps):
    p_min = p_frac / k
    ap = ga.AdaptivePursuit([f"op{i}" for i in range(k)], p_min, alpha, beta)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        applied = rng.choice(k, size=rng.integers(1, k + 1), replace=False)
        ap.update({int(i): float(rng.normal(scale=100)) for i in applied})
        assert ap.s.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(ap.s >= p_min - 1e-12)
        assert 0 <= ap.select(rng) < k


def test_adaptive_pursuit_converges_on_the_winner():
    ap = ga.AdaptivePursuit(["a", "b", "c"], 0.05, 0.9, 0.9)
    for _ in range(20):
        ap.update({0: 0.0, 1: 5.0, 2: -1.0})
    assert ap.s[1] == pytest.approx(1 - 2 * 0.05) and ap.s[0] == pytest.approx(0.05)


def test_adaptive_pursuit_rejects_bad_p_min():
    with pytest.raises(ValueError):
        ga.AdaptivePursuit(["a", "b"], 0.5, 0.9, 0.9)


def test_penalised_fitness_eq12():
    f = ga.penalised_fitness([10.0, 10.0, 10.0], [20.0, 21.0, 19.0], [1.0, 1.0, 2.0],
                             eps_l=20.0, eps_s=1.5, C_l=1000.0, C_s=1000.0)
    assert f[0] == 10.0  # feasible: coverage
    assert f[1] == pytest.approx(10.0 - 1000.0)  # length over by 1, smoothness slack not rewarded
    assert f[2] == pytest.approx(10.0 - 500.0)


def test_rise_eq13():
    assert ga.rise([1.0, 2.0, 4.0, 4.0]) == pytest.approx((0.25 + 0.5 + 1 + 1) / 4)
    assert ga.rise([5.0] * 7) == 1.0
    assert math.isnan(ga.rise([-3.0, -1.0]))
    assert math.isnan(ga.rise([]))


class _Problem:
    def path(self, chrom):
        return [[0, 0], [int(chrom), 0]]


def _outcome(feasible: bool, stopped: bool) -> ga.Outcome:
    return ga.Outcome(best=2, best_fitness=-5.0, best_feasible=1 if feasible else None,
                      history=[{"gen": 0}], rise=0.5, stopped_by_limit=stopped, generations=3)


def test_to_output_status_rule():
    """[contract, section 5][contract-5]: feasible / time_limit with the best feasible path; without
    one, time_limit if the limit stopped the run, else not_found with the best infeasible path;
    never error (a crash) nor a proven status (a heuristic proves nothing)."""
    from cbpp_opt import status

    p = _Problem()
    out = ga.to_output(p, _outcome(True, False))
    assert out.status == status.FEASIBLE and out.path == [[0, 0], [1, 0]] and out.message is None
    out = ga.to_output(p, _outcome(True, True))
    assert out.status == status.TIME_LIMIT and out.path == [[0, 0], [1, 0]]
    out = ga.to_output(p, _outcome(False, True))
    assert out.status == status.TIME_LIMIT and out.path == [[0, 0], [2, 0]]
    assert out.message.startswith(ga.NO_FEASIBLE)
    out = ga.to_output(p, _outcome(False, False))
    assert out.status == status.NOT_FOUND and out.path == [[0, 0], [2, 0]]
    assert out.message.startswith(ga.NO_FEASIBLE) and "infeasible" in out.message
    for f in (True, False):
        for s in (True, False):
            assert ga.to_output(p, _outcome(f, s)).status in status.HEURISTIC - status.FAILED


@pytest.mark.parametrize("method", ["abe", "nbe"])
def test_a_crash_in_the_ga_is_still_an_error(monkeypatch, method):
    from cbpp_opt import status
    from cbpp_opt.registry import solve
    from helpers import make_instance

    def boom(*a, **k):
        raise ZeroDivisionError("in the generation loop")

    monkeypatch.setattr(ga, "evolve", boom)
    r = solve(make_instance(5, 5, eps_length=12), method, seed=0)
    assert r.status == status.ERROR and r.path is None
    assert "ZeroDivisionError: in the generation loop" in r.message


# --- issue 13: ranges are checked when the parameters are made; the deadline holds in every phase --

@pytest.mark.parametrize("method", ["abe", "nbe"])
@pytest.mark.parametrize("field,value", [("p_min", 5.0), ("p_min", 1 / 7), ("p_min", -0.01),
                                         ("alpha", 0.0), ("alpha", 1.5), ("beta", -1.0),
                                         ("C_l", -1.0), ("C_s", float("nan")), ("pop", 0),
                                         ("n_offspring", -1)])
def test_out_of_range_ga_parameters_are_input_errors_naming_the_field(method, field, value):
    from cbpp_opt.errors import InputError
    from cbpp_opt.registry import get, resolve_params

    params_cls = get(method).load().Params
    with pytest.raises(InputError) as exc:
        params_cls(**{field: value})
    assert exc.value.field == f"param.{field}"
    if value == value:  # NaN is refused by the value check of resolve_params already
        with pytest.raises(InputError) as exc:
            resolve_params(params_cls, {field: str(value)})
        assert exc.value.field == f"param.{field}"


class _SlowProblem:
    """Scores take 0.05 s a batch: a generation is several batches of SCORE_BATCH."""

    def key(self, c):
        return bytes(c)

    def cost(self, c):
        return ga.SCORE_BATCH // 4

    def score(self, chroms):
        import time

        time.sleep(0.05)
        f = np.array([float(sum(c)) for c in chroms])
        return f, f, np.ones(len(chroms), dtype=bool)

    def path(self, c):
        return [[0, 0]]


def test_evolve_stops_between_scoring_batches_and_keeps_what_was_scored():
    import time

    from cbpp_opt.registry import Deadline

    rng = np.random.default_rng(0)
    init = [bytes(rng.integers(0, 9, size=4).astype(np.uint8)) for _ in range(40)]
    ops = ga.registry(ga.Operator("same", lambda ctx, parents, rng: [[parents[0]]]))
    params = ga.GAParams(pop=40, g_max=100, p_min=0.0)
    t0 = time.perf_counter()
    out = ga.evolve(_SlowProblem(), None, init, ops, params, rng, Deadline(0.12))
    assert time.perf_counter() - t0 < 0.5  # 40 chromosomes = 10 batches of 0.05 s, stopped early
    assert out.stopped_by_limit and out.generations == 0 and out.best_feasible is not None
