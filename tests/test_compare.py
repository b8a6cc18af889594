"""Studies: expansion, resumable CSV, error rows, and the same rows serially, over processes and
over a Dask cluster."""

import csv
import json
import math
import os
import signal
import subprocess
import sys

import pytest

from cbpp_opt.study import execute, expand, load_study, make_run, make_study, read_results, run_study
from cbpp_opt.errors import InputError
from cbpp_opt.instance import save_instance
from cbpp_opt.study.report import write_report
from helpers import make_instance


@pytest.fixture
def instances(tmp_path):
    d = tmp_path / "inst"
    for i, (kind, moves) in enumerate([("squarel", 4), ("back_and_forth", 8)]):
        inst = make_instance(6, 6, pattern=kind, moves=moves, name=f"s{i}",
                             eps_length=10 if moves == 4 else 8.5, eps_smoothness=math.pi / 2)
        save_instance(inst, d / f"s{i}.json")
    return d


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def comparable(rs):
    drop = {"runtime_s", "params", "phase"}
    return sorted((tuple((k, v) for k, v in r.items() if k not in drop) for r in rs))


def study(instances, out, **kw):
    return make_study({"instances": [str(instances)], "methods": ["shortest"], "exact": None,
                       "out": str(out), "n_l": [0.2, 0.5], **kw})


def test_expand_sweeps_variants(instances, tmp_path):
    runs = expand(study(instances, tmp_path / "o"))
    assert len(runs) == 4  # 2 instances x 2 N_l, shortest is deterministic: one seed
    assert {r.n_l for r in runs} == {0.2, 0.5}
    assert len({r.key for r in runs}) == 4


def test_second_run_adds_no_rows_and_interrupted_study_resumes(instances, tmp_path):
    s = study(instances, tmp_path / "o")
    all_runs = expand(s)
    run_study(s, jobs=1, progress=False, runs=all_runs[:2])  # "interrupted" after two runs
    assert len(rows(tmp_path / "o" / "results.csv")) == 2
    path = run_study(s, jobs=1, progress=False)
    first = rows(path)
    assert len(first) == 4 and len({r["key"] for r in first}) == 4
    run_study(s, jobs=1, progress=False)
    assert rows(path) == first


def test_failing_run_gives_error_row_and_study_goes_on(instances, tmp_path, killer):
    s = study(instances, tmp_path / "o", methods=["killer", "shortest"],
              params={"killer": {"crash": True}})
    rs = rows(run_study(s, jobs=1, progress=False))
    crashed = [r for r in rs if r["method"] == "killer"]
    assert len(rs) == 8 and len(crashed) == 4  # 2 instances x 2 N_l x (killer + shortest)
    assert all(r["status"] == "error" and "RuntimeError: crashed on purpose" in r["message"]
               for r in crashed)
    assert all(r["status"] in ("feasible", "infeasible") for r in rs if r["method"] == "shortest")


def test_bad_method_params_in_a_study_are_refused_before_any_run(instances, tmp_path):
    """A parameter the method refuses is bad input (exit 2), named by its key in the study file,
    at every point of a sweep; it gave an error row per run and exit 0."""
    cases = [({"shortest": {"nonexistent": 1}}, "config.params.shortest.nonexistent", "unknown"),
             ({"abe": {"pop": [10, 0]}}, "config.params.abe.pop", ">= 1, got 0"),
             ({"abe": {"pop": 10, "g_max": "many"}}, "config.params.abe.g_max", "integer")]
    for params, field, words in cases:
        with pytest.raises(InputError) as e:
            study(instances, tmp_path / "o", methods=["shortest", "abe"], params=params)
        assert e.value.field == field and words in e.value.message, (params, e.value)
    assert not (tmp_path / "o").exists()


def test_params_of_a_method_the_study_does_not_run_are_refused(instances, tmp_path):
    """[params.nbe] in a study without nbe was ignored, silently; the phase-0 methods take their
    params (one value each: they run once per variant)."""
    with pytest.raises(InputError) as e:
        study(instances, tmp_path / "o", params={"nbe": {"pop": 10}})
    assert e.value.field == "config.params.nbe" and "does not run 'nbe'" in e.value.message
    with pytest.raises(InputError) as e:
        study(instances, tmp_path / "o", exact="exact", params={"exact": {"fixing_rounds": [1, 2]}})
    assert e.value.field == "config.params.exact.fixing_rounds" and "phase 0" in e.value.message
    with pytest.raises(InputError) as e:  # exact = None: no phase 0
        study(instances, tmp_path / "o", params={"exact": {"fixing_rounds": 1}})
    assert e.value.field == "config.params.exact"


def test_the_exact_solvers_params_reach_its_runs(instances, tmp_path):
    s = study(instances, tmp_path / "o", exact="milp", params={"milp": {"mip_gap": 0.5}})
    runs = [r for r in expand(s) if r.method == "milp"]
    assert len(runs) == 4 and all(r.params == {"mip_gap": 0.5} for r in runs)


def test_processes_give_the_same_rows_as_serial(instances, tmp_path):
    a = run_study(study(instances, tmp_path / "a"), jobs=1, progress=False)
    b = run_study(study(instances, tmp_path / "b"), jobs=2, progress=False)
    assert comparable(rows(a)) == comparable(rows(b))


def test_dask_local_cluster_gives_the_same_rows_as_serial(instances, tmp_path):
    distributed = pytest.importorskip("distributed")
    a = run_study(study(instances, tmp_path / "a"), jobs=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        b = run_study(study(instances, tmp_path / "b"), scheduler=cluster.scheduler_address,
                      progress=False)
    assert comparable(rows(a)) == comparable(rows(b))


def test_config_file_and_bad_keys(instances, tmp_path):
    cfg = tmp_path / "study.toml"
    cfg.write_text(f'instances = ["{instances}"]\nmethods = ["shortest"]\nexact = "none"\n'
                   f'n_l = [0.3]\nout = "{tmp_path / "o"}"\n')
    s = load_study(cfg)
    assert s.n_l == (0.3,) and s.methods == ("shortest",)
    cfg.write_text('colour = "red"\n')
    with pytest.raises(InputError) as e:
        load_study(cfg)
    assert e.value.field == "config.colour"
    with pytest.raises(InputError):
        make_study({"methods": ["nope"]})
    with pytest.raises(InputError) as e:
        expand(make_study({"instances": [str(tmp_path / "missing")]}))
    assert e.value.field == "instances"


def test_report_written_with_tables_and_plots(instances, tmp_path):
    path = run_study(study(instances, tmp_path / "o"), jobs=1, progress=False)
    rep = write_report(path.parent)
    text = rep.read_text()
    assert "## Per method" in text and "shortest" in text
    assert list(path.parent.glob("paths_*.png"))
    df = read_results(path)
    assert df["feasible"].all() and (df["coverage"] > 0).all()


def test_execute_records_instance_size(instances):
    inst = make_instance(6, 6, pattern="squarel", name="x", eps_length=12)
    r = make_run(json.dumps(["x", 12, math.pi]), inst.to_dict(), "shortest")
    rec = execute(r)
    assert rec.cells == 36 and rec.result.status == "feasible" and rec.d_min == 10
    assert rec.key == r.key and rec.phase == 1 and rec.width == 6 and rec.moves == inst.moves
    cells = rec.csv_row()
    assert cells["cells"] == "36" and cells["d_min"] == "10.0" and cells["gap"] == ""


@pytest.mark.parametrize("prover", ["milp", "auto"])
def test_gap_column_against_exhaustively_proven_optima(tmp_path, prover):
    """Every heuristic row's gap is (optimum - coverage) / optimum for the optimum that an
    independent enumeration of all walks proves (tests/exhaustive.py), with the plain MILP and
    with the default prover (``exact``)."""
    from exact_cases import CASES, make_case
    from exhaustive import best_walk

    d = tmp_path / "inst"
    picked = [CASES[0], CASES[9]]  # a 4-move and an 8-move 5x5 case
    for i, case in enumerate(picked):
        save_instance(make_case(case, name=f"c{i}"), d / f"c{i}.json")
    s = make_study({"instances": [str(d)], "methods": ["shortest", "apf", "abe"], "seeds": 2,
                    "exact": prover, "out": str(tmp_path / "o"),
                    "params": {"abe": {"pop": 8, "g_max": 5}}})
    df = read_results(run_study(s, jobs=1, progress=False))
    solver = "exact" if prover == "auto" else prover
    for i, case in enumerate(picked):
        ref, _ = best_walk(make_case(case))
        rows = df[df["instance"] == f"c{i}"]
        assert set(rows["method"]) >= {solver, "shortest", "apf"}
        assert rows["optimum"].dropna().unique() == pytest.approx([ref], abs=1e-6)
        lattice = rows[rows["method"].isin(["shortest", "abe", solver])]
        assert (lattice["gap_kind"] == "proven").all()
        for _, r in lattice.iterrows():
            assert r["gap"] == pytest.approx((ref - r["coverage"]) / ref, abs=1e-9)
        assert (lattice["gap"] >= -1e-9).all()  # nothing on the lattice beats the lattice optimum
        # apf solves the any-angle problem: measured against the any-angle bound (issue 12)
        bound = float(rows[rows["method"] == "anyangle-bound"]["bound"].iloc[0])
        assert bound >= ref - 1e-9
        for _, r in rows[rows["method"] == "apf"].iterrows():
            assert r["gap_kind"] == "anyangle-bound"
            assert r["gap"] == pytest.approx((bound - r["coverage"]) / bound, abs=1e-9) and r["gap"] >= 0


def test_default_prover_is_exact_on_every_variant_with_its_time_limit(tmp_path):
    """exact = "auto" means the ``exact`` method, on every variant whatever its size (its time
    limit is the rule; no ``bound`` run is needed beside it), and ``milp`` is no default method;
    the optional exact_max_cells brings back a size rule, with ``bound`` beyond it."""
    from cbpp_opt.study.runner import plan

    d = tmp_path / "inst"
    save_instance(make_instance(6, 6, pattern="squarel", name="small"), d / "small.json")
    save_instance(make_instance(40, 30, pattern="back_and_forth", name="big"), d / "big.json")
    def provers(runs):  # the lattice provers (phase 0 also has the any-angle bound, issue 12)
        return sorted((r.method, r.instance["name"], r.time_limit) for r in runs
                      if r.phase == 0 and r.method != "anyangle-bound")

    runs, skips = plan(make_study({"instances": [str(d)], "out": str(tmp_path / "o")}))
    assert provers(runs) == [("exact", "big", 120.0), ("exact", "small", 120.0)]
    assert {r.method for r in runs if r.phase == 1}.isdisjoint({"exact", "milp", "bound"})
    assert not skips
    runs, skips = plan(make_study({"instances": [str(d)], "out": str(tmp_path / "o"),
                                   "exact_max_cells": 144, "exact_time_limit": 30}))
    assert provers(runs) == [("bound", "big", 30.0), ("exact", "small", 30.0)]
    assert [(k.instance, k.method) for k in skips] == [("big", "exact")]
    assert "exact_max_cells = 144" in skips[0].reason


def test_paper_protocol_small(tmp_path):
    """The staged protocol on one small instance: budgets taken from APF and Dijkstra, sweeps,
    NBE at ABE's costs, and the Table II / III sections of the report."""
    from cbpp_opt.study.protocol import (dijkstra_table, equal_cost_table, protocol_options,
                                   protocol_sections, run_paper_protocol)

    d = tmp_path / "inst"
    save_instance(make_instance(6, 6, pattern="back_and_forth", name="p", eps_length=14,
                                eps_smoothness=math.pi / 2), d / "p.json")
    s = make_study({"instances": [str(d)], "seeds": 2, "exact": "milp", "out": str(tmp_path / "o"),
                    "protocol": "paper", "params": {"abe": {"pop": 6, "g_max": 4},
                                                    "nbe": {"pop": 6, "g_max": 4}}})
    opts = protocol_options({"apf_C": [0.0, 0.5], "n_l": [0.4], "eps_s": [math.pi / 2]})
    path, notes = run_paper_protocol(s, opts, jobs=1, progress=False)
    df = read_results(path)
    names = set(df["instance"])
    assert {"p", "p@dijkstra", "p@sweep", "p@abe-cost"} <= names
    dj = df[(df["instance"] == "p") & (df["method"] == "dijkstra")].iloc[0]
    at = df[(df["instance"] == "p@dijkstra") & (df["method"] == "abe")]
    assert len(at) == 2 and (at["eps_length"] - dj["length"]).abs().max() < 1e-6
    assert len(equal_cost_table(df)) == 1 and set(dijkstra_table(df)["method"]) == {"dijkstra", "abe", "nbe"}
    assert "Table II" in protocol_sections(df, notes)
    ga = df[df["method"].isin(["abe", "nbe"]) & df["feasible"].astype(bool)]  # stages 2-4
    kinds = dict(abe="proven", nbe="anyangle-bound")
    assert set(ga["method"]) == set(kinds)
    assert (ga["gap_kind"] == ga["method"].map(kinds)).all()
    assert (ga[ga["method"] == "nbe"]["gap"] >= -1e-9).all()  # an any-angle bound bounds NBE
    apf = df[df["method"] == "apf"]
    assert len(apf) == 2 and (apf["gap_kind"] == "anyangle-bound").all() and (apf["gap"] >= 0).all()
    n_rows = len(df)
    run_paper_protocol(s, opts, jobs=1, progress=False)  # resumes: nothing new
    assert len(read_results(path)) == n_rows


def test_welch_p_cases():
    from scipy import stats

    from cbpp_opt.study.report import welch_p

    a, b = [1.0, 2.0, 3.5], [2.0, 4.0, 4.5, 6.0]
    assert welch_p(a, b) == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)
    assert welch_p(a, [2.0]) == pytest.approx(stats.ttest_1samp(a, 2.0).pvalue)
    assert welch_p(a, [2.0, 2.0]) == pytest.approx(stats.ttest_1samp(a, 2.0).pvalue)
    assert welch_p([1.0, 1.0], [1.0]) == 1.0 and welch_p([1.0, 1.0], [2.0, 2.0]) == 0.0
    assert math.isnan(welch_p([1.0], [2.0]))


def test_summary_statistics_leave_out_infeasible_paths():
    import pandas as pd

    from cbpp_opt.study.report import method_summary

    df = pd.DataFrame({"method": ["a"] * 5, "coverage": [10.0, 20.0, 99.0, 50.0, None],
                       "feasible": [True, True, False, False, False],
                       "gap": [0.5, 0.0, -3.0, 0.1, None],
                       "length": [1.0, 1.0, 9.0, 9.0, None], "smoothness": [0.0] * 5,
                       "runtime_s": [1.0] * 5, "rise": [1.0] * 5,
                       "status": ["feasible", "feasible", "not_found", "not_found", "error"]})
    s = method_summary(df).loc[("a", "")]  # no gap kind: one row of kind ""
    assert s["runs"] == 5 and s["feasible_rate"] == pytest.approx(2 / 5)
    assert s["not_found"] == 2 and s["errors"] == 1  # counted apart
    assert s["coverage_mean"] == 15.0 and s["coverage_min"] == 10.0 and s["gap_min"] == 0.0


# --- a 4-move method on an 8-move instance: its 4-move restriction --------------------------------

def _eight(tmp_path, **kw):
    d = tmp_path / "inst8"
    inst = make_instance(6, 6, pattern="back_and_forth", moves=8, name="e8", eps_length=12,
                         eps_smoothness=math.pi / 2, **kw)
    save_instance(inst, d / "e8.json")
    return d, inst


def test_compare_runs_4move_methods_on_the_restriction_of_an_8move_instance(tmp_path):
    from cbpp_opt.evaluate import evaluate
    from cbpp_opt.study.runner import RESTRICTION_4

    d, inst = _eight(tmp_path)
    s = make_study({"instances": [str(d)], "methods": ["abe", "dijkstra", "shortest"], "seeds": 2,
                    "exact": None, "out": str(tmp_path / "o"),
                    "params": {"abe": {"pop": 6, "g_max": 3}}})
    path = run_study(s, jobs=1, progress=False)
    rs = rows(path)
    assert sorted(r["method"] for r in rs) == ["abe", "abe", "dijkstra", "shortest"]
    for r in rs:
        assert r["instance"] == "e8" and r["moves"] == "8" and r["d_min"] == str(inst.d_min)
        walk = json.loads(r["path"])
        if r["method"] == "shortest":  # solves 8-move problems itself
            assert r["solved_as"] == ""
            continue
        assert r["solved_as"] == RESTRICTION_4 and "4-move restriction" in r["message"]
        steps = {(q[0] - p[0], q[1] - p[1]) for p, q in zip(walk, walk[1:])}
        assert steps <= {(1, 0), (-1, 0), (0, 1), (0, -1)}  # a 4-move walk
        m = evaluate(inst, walk)  # the one evaluator, on the 8-move instance as given
        assert float(r["coverage"]) == pytest.approx(m.coverage, abs=1e-9)
        assert float(r["length"]) == pytest.approx(m.length) and r["feasible"] == str(m.feasible)
    text = write_report(path.parent, plots=False).read_text()
    assert "abe (4-move restriction)" in text and "dijkstra (4-move restriction)" in text
    assert "## Methods not run" not in text


def test_restriction_gap_is_against_the_8move_optimum(tmp_path):
    d = tmp_path / "inst"
    inst = make_instance(5, 5, pattern="back_and_forth", moves=8, name="r8", eps_length=9,
                         eps_smoothness=math.pi / 2)
    save_instance(inst, d / "r8.json")
    s = make_study({"instances": [str(d)], "methods": ["dijkstra"], "exact": "milp",
                    "out": str(tmp_path / "o")})
    df = read_results(run_study(s, jobs=1, progress=False))
    opt = df[df["method"] == "milp"].iloc[0]
    dj = df[df["method"] == "dijkstra"].iloc[0]
    assert opt["moves"] == 8 and opt["status"] == "optimal" and opt["solved_as"] != opt["solved_as"]
    assert dj["solved_as"] == "4-move restriction" and dj["moves"] == 8
    assert dj["optimum"] == pytest.approx(opt["coverage"])
    assert dj["gap"] == pytest.approx((opt["coverage"] - dj["coverage"]) / opt["coverage"])


def test_proofs_about_the_restriction_are_not_carried_over():
    from cbpp_opt.study.runner import solve_restricted

    inst = make_instance(5, 5, pattern="back_and_forth", moves=8, name="r8", eps_length=9,
                         eps_smoothness=math.pi / 2)
    r = solve_restricted(inst, "milp")  # optimal on the 4-move problem, not on the 8-move one
    assert r.status == "feasible" and r.bound is None and r.gap is None and r.feasible
    assert "status there optimal" in r.message
    tight = make_instance(5, 5, moves=8, start=(0, 0), goal=(2, 3), eps_length=9,
                          eps_smoothness=0.0)
    r = solve_restricted(tight, "shortest")  # infeasible on 4 moves, proves nothing on 8
    assert r.status == "not_found" and r.path is None and "status there infeasible" in r.message


def test_report_says_which_method_cannot_run_where_and_why(instances, tmp_path, monkeypatch):
    """s1 has 8 moves and eps_l = 1.2 * octile < 10 = the 4-move distance at N_l = 0.2 (no
    restriction), 1.5 * octile > 10 at N_l = 0.5 (restriction); "only8" solves only 8-move
    problems and s0 has 4 moves."""
    import dataclasses

    from cbpp_opt import registry

    only8 = dataclasses.replace(registry.get("shortest"), name="only8", moves=(8,))
    monkeypatch.setitem(registry._REGISTRY, "only8", only8)
    s = study(instances, tmp_path / "o", methods=["abe", "only8"],
              params={"abe": {"pop": 6, "g_max": 3}}, seeds=1)
    path = run_study(s, jobs=1, progress=False)
    rs = rows(path)
    got = sorted((r["instance"], r["n_l"], r["method"], r["solved_as"]) for r in rs)
    assert got == [("s0", "0.2", "abe", ""), ("s0", "0.5", "abe", ""),
                   ("s1", "0.2", "only8", ""), ("s1", "0.5", "abe", "4-move restriction"),
                   ("s1", "0.5", "only8", "")]
    text = write_report(path.parent, plots=False).read_text()
    assert "## Methods not run" in text
    lines = [ln for ln in text.splitlines() if ln.startswith("- `")]
    assert len(lines) == 3
    assert any(ln.startswith("- `abe` on `s1 N_l=0.2`") and "4-move restriction does not exist"
               in ln and "below the 4-move S-G distance 10" in ln for ln in lines)
    for n_l in ("0.2", "0.5"):
        assert any(ln.startswith(f"- `only8` on `s0 N_l={n_l}`") and "solves 8-move" in ln
                   and "moves = 4" in ln for ln in lines)
    # a re-run into the same folder keeps the lines, once each
    run_study(s, jobs=1, progress=False)
    again = write_report(path.parent, plots=False).read_text()
    assert [ln for ln in again.splitlines() if ln.startswith("- `")] == lines


def test_welch_table_compares_each_method_with_the_best_per_instance():
    import pandas as pd

    from cbpp_opt.study.report import t_tests, welch_p

    rows_ = []
    cov = {"a": [10.0, 11.0, 12.0], "b": [14.0, 15.0, 16.5], "c": [9.0], "d": [13.0, 13.5]}
    for inst, shift in (("i1", 0.0), ("i2", 0.0)):
        for m, vals in cov.items():
            for k, v in enumerate(vals):
                rows_.append({"instance": inst, "method": m, "coverage": v + shift, "rise": 1.0,
                              "feasible": True, "status": "feasible", "n_l": None,
                              "eps_s_sweep": None, "seed": k})
    # on i2, "c" also has a better but infeasible run, and "e" found nothing feasible
    rows_ += [{"instance": "i2", "method": "c", "coverage": 99.0, "rise": 1.0, "feasible": False,
               "status": "not_found", "n_l": None, "eps_s_sweep": None, "seed": 9},
              {"instance": "i2", "method": "e", "coverage": 50.0, "rise": 1.0, "feasible": False,
               "status": "not_found", "n_l": None, "eps_s_sweep": None, "seed": 0}]
    df = pd.DataFrame(rows_)
    t = t_tests(df)
    assert sorted(zip(t["variant"], t["method"])) == [("i1", "a"), ("i1", "c"), ("i1", "d"),
                                                      ("i2", "a"), ("i2", "c"), ("i2", "d"),
                                                      ("i2", "e")]
    assert (t["best"] == "b").all() and not (t["method"] == t["best"]).any()
    for _, r in t.iterrows():
        if r["method"] == "e":
            assert r["n"] == 0 and math.isnan(r["p_coverage"])
            continue
        assert r["p_coverage"] == pytest.approx(welch_p(cov["b"], cov[r["method"]]), nan_ok=True)
        assert r["coverage_mean_best"] == pytest.approx(sum(cov["b"]) / 3)
    assert t.loc[(t["variant"] == "i2") & (t["method"] == "c"), "n"].item() == 1


# --- worker processes: a death is an error row, and they die with the study (issue 13, item 3) -----

KILLER = '''
import os, signal, time
from dataclasses import dataclass
from pathlib import Path

from cbpp_opt.registry import MethodOutput
from cbpp_opt.status import FEASIBLE


@dataclass(frozen=True)
class Params:
    die: bool = False  # SIGKILL its own process
    die_once: str = ""  # SIGKILL its own process unless this file exists (then create it)
    sleep: float = 0.0
    crash: bool = False  # raise inside the method


def run(instance, params, rng, deadline):
    if params.crash:
        raise RuntimeError("crashed on purpose")
    if params.die:
        os.kill(os.getpid(), signal.SIGKILL)
    if params.die_once and not Path(params.die_once).exists():
        Path(params.die_once).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(params.sleep)
    return MethodOutput(FEASIBLE, [list(instance.start), list(instance.goal)])
'''


@pytest.fixture
def killer(tmp_path, monkeypatch):
    """A registered method ``killer`` (module in tmp_path/lib) that can SIGKILL its process."""
    from cbpp_opt import registry

    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "cbpp_test_killer.py").write_text(KILLER)
    monkeypatch.syspath_prepend(str(lib))
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    registry.register(registry.MethodSpec("killer", "cbpp_test_killer", "any-angle", (4, 8), False,
                                          in_default_study=False))
    return lib


def test_killed_worker_gives_an_error_row_and_the_others_complete(instances, tmp_path, killer):
    s = make_study({"instances": [str(instances)], "methods": ["killer", "shortest"], "exact": None,
                    "out": str(tmp_path / "o"),
                    "params": {"killer": {"die": [False, True], "sleep": 0.2}}})
    rs = rows(run_study(s, jobs=2, progress=False))
    assert len(rs) == 6  # 2 instances x (killer x 2 + shortest)
    dead = [r for r in rs if r["sweep"] == '{"die": true}']
    assert len(dead) == 2 and all(r["status"] == "error" for r in dead)
    assert all(r["message"].startswith("worker process died: killed by SIGKILL") and
               "retried once" in r["message"] for r in dead)
    assert all(r["status"] == "feasible" for r in rs if r not in dead)


def test_worker_that_dies_once_is_retried_in_a_fresh_process(instances, tmp_path, killer):
    s = make_study({"instances": [str(instances / "s0.json")], "methods": ["killer"],
                    "exact": None, "out": str(tmp_path / "o"),
                    "params": {"killer": {"die_once": str(tmp_path / "flag"), "sleep": [0.0, 0.1]}}})
    rs = rows(run_study(s, jobs=2, progress=False))
    assert len(rs) == 2 and all(r["status"] == "feasible" for r in rs)


def _children(pid):
    """The live child processes of ``pid`` (from /proc/*/stat: field 4 is the parent)."""
    found = set()
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
                found.add(int(d))
    return found


def _gone(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")  # a zombie is dead
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_workers_die_with_the_main_process(instances, tmp_path, killer, sig):
    """SIGTERM: handled as Ctrl-C (exit 130, one line), the workers killed; SIGKILL: the kernel
    kills the workers (PR_SET_PDEATHSIG). Either way no worker is left, and the folder is free."""
    import time

    cfg = tmp_path / "slow.toml"
    cfg.write_text(f'instances = ["{instances / "s0.json"}"]\nmethods = ["killer"]\n'
                   f'exact = "none"\nout = "{tmp_path / "o"}"\n'
                   "[params.killer]\nsleep = [60.0, 61.0, 62.0]\n")
    drive = tmp_path / "drive.py"
    drive.write_text("import sys\n"
                     f"sys.path.insert(0, {str(killer)!r})\n"
                     "from cbpp_opt.registry import MethodSpec, register\n"
                     "register(MethodSpec('killer', 'cbpp_test_killer', 'any-angle', (4, 8), False))\n"
                     "from cbpp_opt.cli import main\n"
                     "sys.exit(main(sys.argv[1:]))\n")
    p = subprocess.Popen([sys.executable, str(drive), "compare", "--config", str(cfg), "--jobs", "2",
                          "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        workers = set()
        while len(workers) < 2 and time.monotonic() - t0 < 30 and p.poll() is None:
            time.sleep(0.2)
            workers = _children(p.pid)
        assert len(workers) == 2, p.stderr.read() if p.poll() is not None else "no workers"
        time.sleep(0.5)  # the workers are in their runs
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    if sig == signal.SIGTERM:
        assert p.returncode == 130 and err.strip() == "cbpp: interrupted", err
    else:
        assert p.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 10
    while not all(_gone(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert all(_gone(w) for w in workers)
    from cbpp_opt.study.store import ResultsStore

    with ResultsStore(tmp_path / "o"):  # the lock went with the process
        pass


# --- any-angle rows against the any-angle bound (issue 12, step 4) ------------------------------------

def test_anyangle_rows_are_measured_against_the_anyangle_bound(instances, tmp_path):
    s = make_study({"instances": [str(instances)], "methods": ["shortest", "nbe", "apf"], "seeds": 2,
                    "exact": "milp", "out": str(tmp_path / "o"), "params": {"nbe": {"pop": 10, "g_max": 5}}})
    df = read_results(run_study(s, jobs=1, progress=False))
    ab = df[df["method"] == "anyangle-bound"]
    assert len(ab) == 2 and (ab["phase"] == 0).all() and (ab["gap_kind"] == "anyangle-bound").all()
    for inst, g in df.groupby("instance"):
        bound = float(ab[ab["instance"] == inst]["bound"].iloc[0])
        opt = float(g[g["method"] == "milp"]["coverage"].iloc[0])
        assert bound >= opt - 1e-9  # a lattice walk is an any-angle path
        for _, r in g[g["method"].isin(["nbe", "apf"])].iterrows():
            assert r["gap_kind"] == "anyangle-bound" and r["optimum"] != r["optimum"]  # NaN: no proof
            assert r["gap"] == pytest.approx((bound - r["coverage"]) / bound)
            assert not r["feasible"] or r["gap"] >= -1e-12
        lat = g[g["method"] == "shortest"].iloc[0]
        assert lat["gap_kind"] == "proven" and lat["optimum"] == pytest.approx(opt)
    feas = df[df["feasible"]]
    assert (feas["gap"] >= -1e-12).all()  # no negative gap anywhere
    text = write_report(tmp_path / "o", plots=False).read_text()
    assert "anyangle-bound" in text and "| problem" in text
    from cbpp_opt.study.report import method_summary

    summ = method_summary(df)  # one row per method and gap kind; the bound is no planner
    assert sorted(summ.index) == [("apf", "anyangle-bound"), ("milp", "proven"),
                                  ("nbe", "anyangle-bound"), ("shortest", "proven")]
    assert summ.loc[("nbe", "anyangle-bound"), "problem"] == "any-angle"
    assert summ.loc[("shortest", "proven"), "problem"] == "lattice"


def test_no_anyangle_bound_without_anyangle_methods(instances, tmp_path):
    runs = expand(study(instances, tmp_path / "o", methods=["shortest", "dijkstra"], exact="milp"))
    assert "anyangle-bound" not in {r.method for r in runs}
    runs = expand(study(instances, tmp_path / "o1", methods=["shortest", "apf"], exact="milp"))
    assert "anyangle-bound" in {r.method for r in runs}
    for kw in ({"bounds": False, "exact": "milp"}, {}):  # bounds off, or no exact solver: only when named
        runs = expand(study(instances, tmp_path / "o2", methods=["shortest", "apf"], **kw))
        assert "anyangle-bound" not in {r.method for r in runs}
    runs = expand(study(instances, tmp_path / "o3", methods=["shortest", "anyangle-bound"], bounds=False))
    ab = [r for r in runs if r.method == "anyangle-bound"]
    assert len(ab) == 4 and all(r.phase == 0 for r in ab)  # named: 2 instances x 2 N_l, phase 0


def test_lattice_rows_fall_back_to_the_anyangle_bound(instances, tmp_path):
    """No exact solver, so no lattice reference: with anyangle-bound named, the lattice rows take
    the any-angle bound (an upper bound on the lattice optimum too), so every row has a gap."""
    s = study(instances, tmp_path / "o", methods=["shortest", "apf", "anyangle-bound"], n_l=[0.5])
    df = read_results(run_study(s, jobs=1, progress=False))
    rows_ = df[df["phase"] == 1]
    assert len(rows_) == 4 and (rows_["gap_kind"] == "anyangle-bound").all()
    assert rows_["gap"].notna().all() and (rows_["gap"] >= 0).all()


# --- the report shows bounds as bounds (issue 19) ----------------------------------------------------

def test_report_lists_references_apart_from_the_planners(tmp_path):
    """A 4x4 variant the exact solver proves and a 6x6 one beyond exact_max_cells (the ``bound``
    method's bound): one reference table with the right figures and methods, no bound method in
    the planners' tables, and no table row or cell that mixes two gap kinds."""
    import pandas as pd

    from cbpp_opt.study.report import (gap_table, instance_table, method_summary, planner_runs,
                                       reference_table, t_tests)

    d = tmp_path / "inst"
    save_instance(make_instance(4, 4, pattern="squarel", name="small", eps_length=8,
                                eps_smoothness=math.pi / 2), d / "small.json")
    save_instance(make_instance(6, 6, pattern="back_and_forth", name="large", eps_length=12,
                                eps_smoothness=math.pi / 2), d / "large.json")
    s = make_study({"instances": [str(d)], "methods": ["shortest", "dijkstra", "apf"],
                    "exact_max_cells": 20, "exact_time_limit": 30, "out": str(tmp_path / "o")})
    path = run_study(s, jobs=1, progress=False)
    df = read_results(path)
    assert set(df["method"]) == {"exact", "bound", "anyangle-bound", "shortest", "dijkstra", "apf"}

    ref = reference_table(df)
    assert sorted(ref.index) == ["large", "small"]
    small, large = df[df["instance"] == "small"], df[df["instance"] == "large"]
    ex = small[small["method"] == "exact"].iloc[0]
    assert ex["status"] == "optimal"
    assert ref.loc["small", "lattice_reference"] == pytest.approx(ex["coverage"])
    assert (ref.loc["small", "lattice_kind"], ref.loc["small", "lattice_by"]) == ("proven", "exact")
    bd = large[large["method"] == "bound"].iloc[0]
    assert ref.loc["large", "lattice_reference"] == pytest.approx(bd["bound"])
    assert (ref.loc["large", "lattice_kind"], ref.loc["large", "lattice_by"]) == ("bound", "bound")
    for name, g in (("small", small), ("large", large)):
        ab = g[g["method"] == "anyangle-bound"].iloc[0]
        assert ref.loc[name, "anyangle_bound"] == pytest.approx(ab["bound"])
        assert ref.loc[name, "anyangle_by"] == "anyangle-bound"
        feas = g[g["feasible"] & ~g["method"].isin(["bound", "anyangle-bound"])]
        for problem, methods in (("lattice", ["exact", "shortest", "dijkstra"]),
                                 ("anyangle", ["apf"])):
            ran = feas[feas["method"].isin(methods)]
            best = ran["coverage"].max()
            assert ref.loc[name, f"best_{problem}"] == pytest.approx(best)
            by = ref.loc[name, f"best_{problem}_by"]  # a method that found it (one of a tie)
            assert by in methods and ran[ran["method"] == by]["coverage"].max() == best
    # the bound's incumbent is better than nothing but is no planner's path: on the 6x6 variant
    # the best lattice path is a planner's, whatever the bound's incumbent covers
    assert ref.loc["large", "best_lattice_by"] != "bound"

    bounds = {"bound", "anyangle-bound"}
    assert set(planner_runs(df)["method"]).isdisjoint(bounds)
    summ = method_summary(df)
    assert set(summ.index.get_level_values("method")).isdisjoint(bounds)
    assert set(instance_table(df).columns).isdisjoint(bounds)
    tt = t_tests(df)
    assert set(tt["method"]).isdisjoint(bounds) and set(tt["best"]).isdisjoint(bounds)
    # shortest has a proven gap on "small" and a bound gap on "large": two rows, each its own mean
    for kind, inst in (("proven", "small"), ("bound", "large")):
        own = df[(df["method"] == "shortest") & (df["instance"] == inst)]
        assert (own["gap_kind"] == kind).all()
        assert summ.loc[("shortest", kind), "gap_mean"] == pytest.approx(own["gap"].mean())
        assert summ.loc[("shortest", kind), "runs"] == len(own)
    gt = gap_table(df)
    assert not set(gt.columns) & bounds
    for (variant, kind), row in gt.iterrows():  # one kind per row, so per cell
        for method, value in row.dropna().items():
            cell = df[(df["instance"] == variant) & (df["method"] == method) & df["feasible"]]
            assert set(cell["gap_kind"]) == {kind}
            assert value == pytest.approx(cell["gap"].mean())
    assert {"anyangle-bound", "proven"} == {k for v, k in gt.index if v == "small"}

    text = write_report(path.parent, plots=False).read_text()
    sections = {part.split("\n", 1)[0]: part for part in text.split("\n## ")}
    refs = sections["References per instance variant"]
    assert "| proven" in refs and "| bound " in refs and "anyangle-bound" in refs
    for title in ("Per method", "Mean coverage per instance", "Mean gap per instance",
                  "Welch t-tests over seeds against the best method"):
        head, _, *body = [[c.strip() for c in ln.split("|")[1:-1]]
                          for ln in sections[title].splitlines() if ln.startswith("|")]
        assert body and not set(head) & bounds, title  # no bound method as a column
        for col in {"method", "best"} & set(head):  # ... nor as a row
            assert not {r[head.index(col)] for r in body} & bounds, title
        if "gap_kind" in head:  # one kind per row
            assert all(r[head.index("gap_kind")] in ("proven", "bound", "anyangle-bound")
                       for r in body), title


def test_an_infeasible_row_has_no_gap(tmp_path):
    """A heuristic's not_found path is given so that users see it, but its coverage solves
    nothing: its row has no gap. Here (eps_s = 0, so the straight S-G segment is the only
    feasible path) apf's turning path covers more than the any-angle bound, and its gap was
    negative."""
    from cbpp_opt.instance import instance_from_dict

    inst = instance_from_dict({
        "name": "straight", "start": [0, 0], "goal": [3, 0], "fov": 3, "eps_length": 5,
        "eps_smoothness": 0, "moves": 4,
        "weights": [[0.426, 0.405, 0.861, 0.584], [0.734, 0.898, 0.749, 0.493],
                    [0.746, 0.64, 0.649, 0.63], [0.407, 0.629, 0.634, 0.937]]})
    save_instance(inst, tmp_path / "inst" / "straight.json")
    s = make_study({"instances": [str(tmp_path / "inst")], "methods": ["apf", "shortest"],
                    "seeds": 1, "time_limit": 5, "out": str(tmp_path / "o")})
    df = read_results(run_study(s, jobs=1, progress=False))
    apf = df[df["method"] == "apf"].iloc[0]
    bound = float(df[df["method"] == "anyangle-bound"]["bound"].iloc[0])
    assert not apf["feasible"] and apf["status"] == "not_found" and apf["coverage"] > bound
    assert math.isnan(apf["gap"]) and apf["gap_kind"] == "anyangle-bound"
    ok = df[df["feasible"] & (df["method"] == "shortest")]
    assert len(ok) == 1 and ok["gap"].notna().all()  # a feasible row keeps its gap


def test_a_study_names_the_bad_instance_file_of_a_folder(tmp_path):
    d = tmp_path / "inst"
    save_instance(make_instance(5, 5, name="good", eps_length=10), d / "good.json")
    bad = json.loads((d / "good.json").read_text())
    bad["fov"] = 2
    (d / "yy.json").write_text(json.dumps(bad))
    with pytest.raises(InputError) as e:
        expand(make_study({"instances": [str(d)], "methods": ["shortest"]}))
    assert e.value.field == f"{d / 'yy.json'}: fov" and "odd" in e.value.message
    from cbpp_opt.study.protocol import protocol_options, run_paper_protocol

    paper = make_study({"instances": [str(d)], "seeds": 1, "exact": "milp",
                        "out": str(tmp_path / "p"), "protocol": "paper"})
    with pytest.raises(InputError) as e:
        run_paper_protocol(paper, protocol_options({"apf_C": [0.0], "n_l": [0.4]}), jobs=1,
                           progress=False)
    assert e.value.field == f"{d / 'yy.json'}: fov"


def test_an_nl_sweep_over_a_round_trip_is_refused(tmp_path):
    """S = G: d_min is 0, so every N_l gives the budget 0 (the sweep lost its variants and the
    file's own budget, silently); refused naming n_l, as cbpp instance --n-l refuses it."""
    d = tmp_path / "inst"
    save_instance(make_instance(3, 3, name="loop", start=(1, 1), goal=(1, 1), eps_length=8), d / "loop.json")
    with pytest.raises(InputError) as e:
        expand(make_study({"instances": [str(d)], "methods": ["shortest"], "n_l": [0.0, 0.5]}))
    assert e.value.field.endswith("loop.json: n_l") and "same cell" in e.value.message


def test_an_empty_sweep_and_a_heuristic_as_exact_are_refused(tmp_path):
    """pop = [] ran the default pop; exact = "abe" ran abe once, unseeded and without its
    params, in the prover's place: both are bad input now, named."""
    d = tmp_path / "inst"
    save_instance(make_instance(5, 5, name="a", eps_length=10), d / "a.json")
    with pytest.raises(InputError) as e:
        make_study({"instances": [str(d)], "methods": ["abe"], "params": {"abe": {"pop": []}}})
    assert e.value.field == "config.params.abe.pop" and "empty list" in e.value.message
    with pytest.raises(InputError) as e:
        expand(make_study({"instances": [str(d)], "methods": ["abe"], "exact": "abe"}))
    assert e.value.field == "config.exact" and "does not prove optima" in e.value.message


def test_the_paper_protocols_keys_are_checked_before_any_stage(instances, tmp_path):
    """Under protocol = "paper" the top-level methods and sweeps were ignored, a parameter list
    gave error rows, and bad [paper] options were tracebacks (some only after stages 1-2 ran)."""
    base = {"instances": [str(instances)], "protocol": "paper", "out": str(tmp_path / "o")}
    cases = [({"methods": ["abe"]}, "config.methods", "its own methods"),
             ({"n_l": [0.2]}, "config.n_l", "[paper] table"),
             ({"eps_s": [1.0]}, "config.eps_s", "[paper] table"),
             ({"params": {"abe": {"pop": [6, 8]}}}, "config.params.abe.pop", "one configuration"),
             ({"params": {"apf": {"C": 0.3}}}, "config.params.apf.C", "apf_C"),
             ({"params": {"lns": {"rounds": 1}}}, "config.params.lns", "does not run 'lns'"),
             ({"paper": {"n_l": 0.5, "eps_s": [5.0]}}, "config.paper.eps_s[0]", "[0, pi]"),
             ({"paper": {"apf_C": "ab"}}, "config.paper.apf_C", "a number"),
             ({"paper": {"apf_C": [0.2, 1.5]}}, "config.paper.apf_C[1]", "1.5"),
             ({"paper": {"ga_params": 3}}, "config.paper.ga_params", "table"),
             ({"paper": {"ga_params": {"apf": {"C": 0.1}}}}, "config.paper.ga_params.apf", "abe and nbe"),
             ({"paper": {"ga_params": {"nbe": {"pop": [4, 6]}}}}, "config.paper.ga_params.nbe.pop", "not a list"),
             ({"paper": {"ga_params": {"nbe": {"pop": 0}}}}, "config.paper.ga_params.nbe.pop", ">= 1"),
             ({"paper": {"colour": 1}}, "config.paper.colour", "unknown key")]
    for extra, field, words in cases:
        with pytest.raises(InputError) as e:
            make_study({**base, **extra})
        assert e.value.field == field and words in e.value.message, (extra, e.value)
    assert not (tmp_path / "o").exists()
    ok = make_study({**base, "params": {"apf": {"radius": 2}, "abe": {"pop": 6}},
                     "paper": {"n_l": 0.5, "ga_params": {"abe": {"g_max": 4}}}})
    from cbpp_opt.study.protocol import protocol_options
    assert protocol_options(ok.paper).n_l == (0.5,)


def test_the_paper_protocol_passes_the_studys_params_to_every_stage(tmp_path, monkeypatch):
    """[params.apf] and [params.dijkstra] reached no run of the protocol (only the GAs took the
    study's params), and [paper] ga_params replaced a GA's whole table instead of its keys."""
    from cbpp_opt.study import protocol

    d = tmp_path / "inst"
    save_instance(make_instance(5, 5, name="p", eps_length=10, eps_smoothness=math.pi / 2), d / "p.json")
    s = make_study({"instances": [str(d)], "protocol": "paper", "seeds": 1, "exact": None,
                    "out": str(tmp_path / "o"),
                    "params": {"apf": {"radius": 2}, "dijkstra": {"K": 5.0},
                               "abe": {"pop": 6, "g_max": 3}},
                    "paper": {"apf_C": [0.0], "n_l": [0.4], "eps_s": [math.pi / 2],
                              "ga_params": {"abe": {"g_max": 2}}}})
    seen = []
    real = protocol.run_study

    def spy(study, runs, **kw):
        seen.extend(runs)
        return real(study, runs=runs, **kw)

    monkeypatch.setattr(protocol, "run_study", spy)
    protocol.run_paper_protocol(s, protocol.protocol_options(s.paper), jobs=1, progress=False)
    by = {}
    for r in seen:
        by.setdefault(r.method, []).append(r.params)
    assert by["apf"] == [{"radius": 2, "C": 0.0}]
    assert by["dijkstra"] == [{"K": 5.0}]
    assert by["abe"] and all(p == {"pop": 6, "g_max": 2} for p in by["abe"])


def test_run_study_refuses_arguments_of_the_wrong_kind(instances, tmp_path):
    s = study(instances, tmp_path / "o")
    for kw, field in ((dict(jobs="2"), "jobs"), (dict(jobs=0), "jobs"), (dict(jobs=True), "jobs"),
                      (dict(scheduler=5), "scheduler"), (dict(scheduler=" "), "scheduler"),
                      (dict(runs=["a"]), "runs")):
        with pytest.raises(InputError) as e:
            run_study(s, progress=False, **kw)
        assert e.value.field == field
    with pytest.raises(InputError) as e:
        run_study({"instances": [str(instances)]}, progress=False)
    assert e.value.field == "study"
    assert not (tmp_path / "o").exists()
    import numpy as np
    assert len(rows(run_study(s, jobs=np.int64(1), progress=False))) == 4


def test_the_report_keeps_configurations_apart(instances, tmp_path):
    """A parameter sweep, and a study run again in its folder with another configuration, pooled
    in the report's tables under one method name; each configuration has its own label now."""
    from cbpp_opt.study.report import method_summary, t_tests

    out = tmp_path / "o"
    s = study(instances, out, methods=["apf", "shortest"], n_l=[0.5],
              params={"apf": {"C": [0.0, 0.6]}})
    run_study(s, jobs=1, progress=False)
    again = study(instances, out, methods=["apf", "shortest"], n_l=[0.5], params={"apf": {"radius": 2}})
    csv_path = run_study(again, jobs=1, progress=False)
    df = read_results(csv_path)
    assert len(df) == 8  # 2 instances x (apf x 3 configurations + shortest)
    labels = set(method_summary(df).reset_index()["method"])
    assert labels == {"apf C=0, radius=3", "apf C=0.6, radius=3", "apf C=0.5, radius=2", "shortest"}
    assert {"apf C=0.6, radius=3", "shortest"} <= set(t_tests(df)["method"]) | set(t_tests(df)["best"])
    report = write_report(out, plots=False).read_text()
    assert "apf C=0.5, radius=2" in report and "| apf |" not in report


def test_phase0_tables_take_single_values_wherever_the_method_is_named(instances, tmp_path):
    """exact, bound and anyangle-bound run in phase 0 only, also when named in methods or in the
    default set: a list for them gave an error row per variant and exit 0."""
    base = {"instances": [str(instances)], "out": str(tmp_path / "o")}
    cases = [({"methods": ["shortest", "exact"], "exact": "exact"}, "exact", {"beam": [100, 200]}),
             ({"exact": "exact"}, "exact", {"beam": [100, 200]}),  # the default set has exact
             ({"methods": ["shortest", "anyangle-bound"]}, "anyangle-bound",
              {"iterations": [5, 10]})]
    for kw, m, table in cases:
        with pytest.raises(InputError) as e:
            make_study({**base, **kw, "params": {m: table}})
        assert e.value.field == f"config.params.{m}.{next(iter(table))}", (kw, e.value)
        assert "phase 0" in e.value.message


def test_a_table_that_would_reach_no_run_is_refused(instances, tmp_path):
    """anyangle-bound runs beside an any-angle planner (or when named); with only lattice
    planners its table was accepted and ignored."""
    with pytest.raises(InputError) as e:
        study(instances, tmp_path / "o", exact="exact", methods=["shortest"],
              params={"anyangle-bound": {"iterations": 5}})
    assert e.value.field == "config.params.anyangle-bound"
    ok = study(instances, tmp_path / "o", exact="exact", methods=["shortest", "apf"],
               params={"anyangle-bound": {"iterations": 5}})
    assert [r.params for r in expand(ok) if r.method == "anyangle-bound"] == [{"iterations": 5}] * 4
    with pytest.raises(InputError) as e:
        make_study({"instances": [str(instances)], "protocol": "paper",
                    "params": {"lns": {"max_iters": 5}}})
    assert "the paper protocol runs no other" in e.value.message and "methods" not in e.value.message.split(";")[-1]


def test_unknown_methods_are_named_by_their_key(instances, tmp_path):
    for data, field in (({"params": {"nosuch": {"a": 1}}}, "config.params.nosuch"),
                        ({"exact": "nosuch"}, "config.exact"),
                        ({"methods": ["shortest", "nosuch"]}, "config.methods[1]")):
        with pytest.raises(InputError) as e:
            make_study({"instances": [str(instances)], **data})
        assert e.value.field == field and "unknown method 'nosuch'" in e.value.message


def test_methods_on_the_command_line_narrow_the_files_tables(instances, tmp_path, capsys):
    """--methods over a file with [params.abe]: the override was refused (the table's method was
    not run); now the tables of the methods left out go unused, with a warning."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'instances = ["{instances}"]\nmethods = ["abe", "shortest"]\n'
                   f'out = "{tmp_path / "o"}"\n[params.abe]\npop = 6\n[params.apf]\nC = 0.2\n')
    with pytest.raises(InputError) as e:  # the file alone: apf is not run
        load_study(cfg)
    assert e.value.field == "config.params.apf"
    s = load_study(cfg, methods=["shortest", "apf"])
    assert set(s.params) == {"apf"} and s.methods == ("shortest", "apf")
    assert "--methods leaves out abe" in capsys.readouterr().err


def test_a_study_made_in_python_meets_the_same_rules(instances, tmp_path):
    import dataclasses

    s = study(instances, tmp_path / "o")
    for bad, field in ((dataclasses.replace(s, params={"nbe": {"pop": 4}}), "config.params.nbe"),
                       (dataclasses.replace(s, paper={"n_l": [0.2]}), "config.paper")):
        with pytest.raises(InputError) as e:
            run_study(bad, jobs=1, progress=False)
        assert e.value.field == field
    assert not (tmp_path / "o").exists()
