import json
import math

import numpy as np
import pytest

from cbpp_opt.cli import main
from cbpp_opt.errors import InputError
from cbpp_opt.evaluate import evaluate
from cbpp_opt.methods import refine
from cbpp_opt.registry import solve
from helpers import ROOT, make_instance

FAST = {"rounds": 2, "max_iter": 60}
SMALL_GA = "pop=8,g_max=4"


def side_instance(eps_smoothness=math.pi / 2):
    """A 9x6 grid whose weight sits in the top rows, S and G on the bottom row, spare budget."""
    weights = [[0.05] * 9 for _ in range(3)] + [[1.0] * 9 for _ in range(3)]
    return make_instance(9, 6, weights=weights, start=(0, 0), goal=(8, 0), eps_length=14.0,
                         eps_smoothness=eps_smoothness)


def test_simplify_and_add_waypoints_keep_the_path():
    pts = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [3, 3]], dtype=float)
    s = refine.simplify(pts)
    assert s.tolist() == [[0, 0], [2, 0], [2, 2], [3, 3]]
    a = refine.add_waypoints(s, 3, split_length=1.5)
    assert a.tolist() == [[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [3, 3]]  # 1.41 < 1.5: not split
    inst = make_instance(5, 5)
    for p in (s, a):
        assert evaluate(inst, p.tolist()) == evaluate(inst, pts.tolist())


def test_surrogate_tends_to_the_exact_coverage():
    inst = make_instance(9, 9, pattern="squarel", eps_length=30.0)
    path = [[0, 0], [3.3, 1.2], [5.0, 6.5], [8, 8]]
    exact = evaluate(inst, path).coverage
    rough = refine.surrogate_coverage(inst, path, samples=2, quad=2, beta=4)
    fine = refine.surrogate_coverage(inst, path, samples=8, quad=6, beta=40)
    assert abs(fine - exact) < 0.02 * exact
    assert abs(fine - exact) < abs(rough - exact) + 1e-9


def test_improves_a_straight_base_path_with_high_weights_to_one_side():
    inst = side_instance()
    base = solve(inst, "shortest")
    r = solve(inst, "refine", seed=0, params={"base": "shortest", **FAST})
    assert base.path == [[x, 0] for x in range(9)]
    assert r.status == "feasible" and r.feasible and r.rise == 1.0 and r.bound is None
    assert r.coverage > base.coverage + 3.0
    assert r.length <= inst.eps_length + 1e-9 and r.smoothness <= inst.eps_smoothness + 1e-9
    assert r.message.startswith("refined shortest path")


@pytest.mark.parametrize("base,eps_s", [("shortest", math.pi / 2), ("dijkstra", math.pi / 2),
                                         ("apf", math.pi / 4), ("shortest", math.pi),
                                         ("nbe", math.pi / 2)])
def test_never_worse_than_the_base_nor_infeasible(base, eps_s):
    for inst in (make_instance(6, 6, pattern="back_and_forth", eps_length=13.0, eps_smoothness=eps_s),
                 make_instance(7, 5, pattern="squarel", start=(1, 3), goal=(6, 0), eps_length=9.0,
                               eps_smoothness=eps_s)):
        bp = SMALL_GA if base == "nbe" else ""
        b = solve(inst, base, seed=3, params={"pop": 8, "g_max": 4} if base == "nbe" else None)
        r = solve(inst, "refine", seed=3, params={"base": base, "base_params": bp, **FAST})
        assert r.status in ("feasible", "time_limit")
        if b.feasible:
            assert r.feasible and r.coverage >= b.coverage - 1e-9
            if r.path == b.path:
                assert "kept" in r.message
            else:
                assert r.coverage > b.coverage


def test_deterministic_for_a_seed():
    inst = make_instance(7, 7, pattern="squarel", eps_length=16.0, eps_smoothness=math.pi / 2)
    p = {"base": "nbe", "base_params": SMALL_GA, "starts": 2, **FAST}
    r1, r2 = solve(inst, "refine", seed=11, params=p), solve(inst, "refine", seed=11, params=p)
    assert r1.path == r2.path and r1.coverage == r2.coverage and r1.status == r2.status
    base = solve(inst, "nbe", seed=11, params={"pop": 8, "g_max": 4})  # the same seed reaches the base
    assert r1.coverage >= base.coverage - 1e-9


def test_tiny_time_limit_returns_a_status():
    inst = side_instance()
    r = solve(inst, "refine", seed=0, time_limit=1e-3, params={"base": "nbe", "base_params": SMALL_GA})
    assert r.status in ("time_limit", "feasible", "error")
    if r.status == "feasible":
        assert r.feasible


def test_nothing_to_cover_keeps_the_base_path():
    """All weights 0: no IPOPT stage has anything to gain (it used to fail in casadi with no
    iterate); the base path is kept, feasible."""
    inst = make_instance(6, 6, weights=[[0.0] * 6] * 6, start=(0, 0), goal=(5, 5), eps_length=14,
                         eps_smoothness=math.pi)
    r = solve(inst, "refine", seed=1, time_limit=10, params={"base_params": SMALL_GA})
    assert r.status == "feasible" and r.feasible and r.coverage == 0.0


def test_base_without_path_is_not_found_not_infeasible():
    # no straight lattice walk, so the lattice base proves "infeasible"; the any-angle problem that
    # refine solves has a feasible path (the straight diagonal), so refine claims no proof
    inst = make_instance(4, 4, start=(0, 0), goal=(3, 3), eps_smoothness=0.0)
    assert solve(inst, "shortest").status == "infeasible"
    r = solve(inst, "refine", params={"base": "shortest"})
    assert r.status == "not_found" and r.path is None and "shortest" in r.message
    assert evaluate(inst, [[0, 0], [3, 3]]).feasible



def test_no_feasible_path_message_starts_as_every_heuristics_does():
    # min_leg 6 > |SG| = eps_l = 5: no path at all; nbe's best path is infeasible and refinement
    # finds none (found by a fuzz sweep: the message did not start "no feasible path found")
    from cbpp_opt.engines.ga import NO_FEASIBLE

    inst = make_instance(6, 1, start=(0, 0), goal=(5, 0), eps_length=5.0).with_(min_leg=6.0)
    r = solve(inst, "refine", seed=0, time_limit=5)
    assert r.status == "not_found" and r.message.startswith(NO_FEASIBLE), r.message
    assert r.path is None or not r.feasible

@pytest.mark.parametrize("params,field", [({"base": "nope"}, "param.base"),
                                          ({"base": "refine"}, "param.base"),
                                          ({"base": "nbe", "base_params": "pop"}, "param.base_params"),
                                          ({"base": "nbe", "base_params": "zz=1"}, "param.base_params")])
def test_bad_base_is_an_input_error_naming_the_param(params, field):
    with pytest.raises(InputError) as e:
        solve(side_instance(), "refine", params=params)
    assert e.value.field == field


def test_cli_solve_with_a_base(capsys):
    code = main(["solve", str(ROOT / "data/paper/paper-sq-11x11.json"), "--method", "refine",
                 "--param", "base=dijkstra", "--param", "rounds=1", "--param", "max_iter=40"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["method"] == "refine" and out["feasible"]
    assert out["params"]["base"] == "dijkstra"


def test_the_base_and_its_parameters_are_checked_when_the_parameters_are_made():
    for kwargs, field in [({"base": "nope"}, "param.base"), ({"base": "refine"}, "param.base"),
                          ({"base_params": "pop=0"}, "param.base_params"),
                          ({"base_params": "garbage"}, "param.base_params"),
                          ({"base": "apf", "base_params": "C=2"}, "param.base_params")]:
        with pytest.raises(InputError) as exc:
            refine.Params(**kwargs)
        assert exc.value.field == field


def test_a_model_too_large_for_the_time_left_is_not_built():
    inst = make_instance(11, 11, pattern="squarel", eps_length=28, eps_smoothness=math.pi / 2)
    x0 = np.array([[0, 0], [10, 0], [10, 10]], dtype=float)
    x, st, iters = refine._solve_stage(inst, x0, refine.Params(), 4.0, 1e-4)
    assert st.startswith(refine.TOO_LARGE) and "time left" in st and iters == 0
    assert np.array_equal(x, x0)


def _tight_arc_path():
    """S -> (5, 3), then a U-turn made of 18 segments of 1e-7 turning 10 degrees each (every
    junction within eps_s = pi/2), then on to G."""
    a = np.array([5.0, 3.0])
    d = a - np.array([1.0, 1.0])
    ang = math.atan2(d[1], d[0])
    pts = [np.array([1.0, 1.0]), a]
    for k in range(1, 19):
        t = ang + math.radians(10 * k)
        pts.append(pts[-1] + 1e-7 * np.array([math.cos(t), math.sin(t)]))
    return np.vstack(pts + [np.array([1.0, 5.0])])


def test_simplify_keeps_the_turns_of_nearly_repeated_points():
    """A cluster of nearly repeated points turns for real: simplify keeps it (an absolute
    collinearity test dropped it, leaving one 170-degree turn the instance forbids)."""
    inst = make_instance(8, 8, start=(1, 1), goal=(1, 5), eps_length=20, eps_smoothness=math.pi / 2)
    P = _tight_arc_path()
    assert evaluate(inst, P).feasible
    S = refine.simplify(P)
    assert evaluate(inst, S).feasible and len(S) == len(P)
    straight = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [2.0, 3.0]])
    assert refine.simplify(straight).tolist() == [[0.0, 0.0], [2.0, 2.0], [2.0, 3.0]]


def test_polish_takes_a_feasible_path_with_nearly_repeated_points():
    from cbpp_opt.methods.anyangle import polish
    from cbpp_opt.registry import Deadline

    inst = make_instance(8, 8, start=(1, 1), goal=(1, 5), eps_length=20, eps_smoothness=math.pi / 2)
    P = _tight_arc_path()
    path, cov, _ = polish(inst, P, Deadline(5), 2.0, np.random.default_rng(0))
    assert evaluate(inst, path).feasible and cov >= evaluate(inst, P).coverage - 1e-12


def test_an_interrupt_during_ipopt_is_not_swallowed():
    """casadi's IPOPT interface reads a Ctrl-C itself (PyOS_InterruptOccurred clears it before
    Python's handler runs) and turns it into a warning: `cbpp solve --method anyangle` went on to
    its time limit and exited 0 after Ctrl-C or SIGTERM, 3 times in 4. keep_interrupts raises it
    again when the solver returns."""
    import os
    import signal
    import threading
    import time

    import casadi as ca

    from cbpp_opt.runtime import keep_interrupts

    for sig in (signal.SIGINT, signal.SIGTERM):
        opti = ca.Opti()  # a fresh problem each time (an interrupted Opti may not solve again)
        x = opti.variable(20000)
        opti.minimize(ca.sumsqr(ca.sin(x) * ca.cos(3 * x) - 0.3) + ca.sum1(ca.exp(-x ** 2)))
        opti.solver("ipopt", {"print_time": False, "error_on_fail": False},
                    {"print_level": 0, "sb": "yes", "max_iter": 100000, "max_wall_time": 20.0,
                     "tol": 1e-14, "hessian_approximation": "limited-memory"})
        old = signal.signal(signal.SIGTERM, signal.default_int_handler)  # as cbpp's handler
        timer = threading.Timer(0.5, os.kill, (os.getpid(), sig))
        t0 = time.perf_counter()
        try:
            timer.start()
            with pytest.raises(KeyboardInterrupt):
                with keep_interrupts():
                    try:
                        opti.solve_limited()
                    except RuntimeError:  # as refine does: the last iterate is used
                        pass
        finally:
            timer.cancel()
            signal.signal(signal.SIGTERM, old)
        assert time.perf_counter() - t0 < 10.0  # the solve stopped at the signal, not at 20 s
    with keep_interrupts():  # no signal: nothing raised
        pass


def test_every_casadi_solve_runs_inside_keep_interrupts(monkeypatch):
    """The wiring of the fix above: refine's IPOPT stages and milp-casadi's solves each run
    inside keep_interrupts (removing it from either module fails this)."""
    import contextlib

    from cbpp_opt.methods import milp_casadi, refine

    entered = []

    @contextlib.contextmanager
    def recorder():
        entered.append(1)
        yield

    inst = make_instance(5, 5, eps_length=10, eps_smoothness=math.pi / 2)
    for module, method, kw in ((refine, "refine", {"params": {"base": "shortest", "rounds": 1}}),
                               (milp_casadi, "milp-casadi", {})):
        entered.clear()
        monkeypatch.setattr(module, "keep_interrupts", recorder)
        r = solve(inst, method, time_limit=20, **kw)
        assert r.status in ("optimal", "feasible") and entered, method


def test_keep_interrupts_relays_every_signal_to_the_outer_wakeup_fd_at_once():
    """cbpp's SIGTERM watchdog reads the wakeup descriptor keep_interrupts replaces: a signal must
    reach it while the solver runs (it forces the exit of a solver that does not return), not
    after. The outer descriptor is restored afterwards."""
    import os
    import signal
    import time

    from cbpp_opt.runtime import keep_interrupts

    r, w = os.pipe()
    os.set_blocking(r, False)
    os.set_blocking(w, False)
    old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    old_handler = signal.signal(signal.SIGUSR1, lambda signum, frame: None)
    try:
        with keep_interrupts():
            os.kill(os.getpid(), signal.SIGUSR1)
            deadline = time.monotonic() + 5
            got = b""
            while signal.SIGUSR1 not in got and time.monotonic() < deadline:
                time.sleep(0.01)
                try:
                    got += os.read(r, 64)
                except BlockingIOError:
                    pass
            assert signal.SIGUSR1 in got  # relayed while inside
        assert signal.set_wakeup_fd(w, warn_on_full_buffer=False) == w  # restored
    finally:
        signal.signal(signal.SIGUSR1, old_handler)
        signal.set_wakeup_fd(old_fd)
        os.close(r)
        os.close(w)


def test_keep_interrupts_leaves_an_embedding_programs_handler_its_own():
    """A program whose SIGTERM handler sets a flag got a KeyboardInterrupt (the SIGINT handed to
    IPOPT for a SIGTERM): that hand-over is only for handlers that raise KeyboardInterrupt."""
    import os
    import signal
    import time

    from cbpp_opt.runtime import keep_interrupts

    got = []
    old = signal.signal(signal.SIGTERM, lambda signum, frame: got.append(signum))
    try:
        with keep_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.3)
        time.sleep(0.3)  # a stray SIGINT would raise here
    finally:
        signal.signal(signal.SIGTERM, old)
    assert got and set(got) == {signal.SIGTERM}


def test_the_best_of_several_references_counts():
    from cbpp_opt.study.runner import _better

    assert _better((5.0, "proven"), (4.0, "bound"))  # a proof over any bound
    assert not _better((4.0, "bound"), (5.0, "proven"))
    assert _better((6.0, "bound"), (7.0, "bound")) and not _better((7.0, "bound"), (6.0, "bound"))
    assert _better((5.0 + 1e-12, "proven"), (5.0, "proven"))  # a path's coverage, the larger
    assert not _better((None, None), (7.0, "bound")) and _better((7.0, "bound"), (None, None))
    assert _better((7.0, "anyangle-bound"), None)
