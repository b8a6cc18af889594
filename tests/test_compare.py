"""Studies: expansion, resumable CSV, error rows, and the same rows serially, over processes and
over a Dask cluster."""

import csv
import json
import math

import pytest

from cbpp_opt.study import Run, execute, expand, load_study, make_study, read_results, run_study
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


def test_failing_run_gives_error_row_and_study_goes_on(instances, tmp_path):
    s = study(instances, tmp_path / "o", params={"shortest": {"nonexistent": 1}})
    path = run_study(s, jobs=1, progress=False)
    rs = rows(path)
    assert len(rs) == 4 and all(r["status"] == "error" and "nonexistent" in r["message"] for r in rs)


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
    r = Run("k", 1, json.dumps(["x", 12, math.pi]), inst.to_dict(), "shortest", None, {}, None,
            None, None, {})
    row = execute(r)
    assert row["cells"] == 36 and row["status"] == "feasible" and row["d_min"] == 10


def test_gap_column_against_exhaustively_proven_optima(tmp_path):
    """Every heuristic row's gap is (optimum - coverage) / optimum for the optimum that an
    independent enumeration of all walks proves (tests/exhaustive.py)."""
    from exact_cases import CASES, make_case
    from exhaustive import best_walk

    d = tmp_path / "inst"
    picked = [CASES[0], CASES[9]]  # a 4-move and an 8-move 5x5 case
    for i, case in enumerate(picked):
        save_instance(make_case(case, name=f"c{i}"), d / f"c{i}.json")
    s = make_study({"instances": [str(d)], "methods": ["shortest", "apf", "abe"], "seeds": 2,
                    "exact": "milp", "out": str(tmp_path / "o"),
                    "params": {"abe": {"pop": 8, "g_max": 5}}})
    df = read_results(run_study(s, jobs=1, progress=False))
    for i, case in enumerate(picked):
        ref, _ = best_walk(make_case(case))
        rows = df[df["instance"] == f"c{i}"]
        assert set(rows["method"]) >= {"milp", "shortest", "apf"}
        assert rows["optimum"].dropna().unique() == pytest.approx([ref], abs=1e-6)
        assert (rows["gap_kind"] == "proven").all()
        for _, r in rows.iterrows():
            assert r["gap"] == pytest.approx((ref - r["coverage"]) / ref, abs=1e-9)
        lattice = rows[rows["method"].isin(["shortest", "abe", "milp"])]
        assert (lattice["gap"] >= -1e-9).all()  # nothing on the lattice beats the lattice optimum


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

    df = pd.DataFrame({"method": ["a", "a", "a"], "coverage": [10.0, 20.0, 99.0],
                       "feasible": [True, True, False], "gap": [0.5, 0.0, -3.0],
                       "length": [1.0, 1.0, 9.0], "smoothness": [0.0] * 3, "runtime_s": [1.0] * 3,
                       "rise": [1.0] * 3, "status": ["feasible", "feasible", "error"]})
    s = method_summary(df).loc["a"]
    assert s["runs"] == 3 and s["errors"] == 1 and s["feasible_rate"] == pytest.approx(2 / 3)
    assert s["coverage_mean"] == 15.0 and s["coverage_min"] == 10.0 and s["gap_min"] == 0.0
