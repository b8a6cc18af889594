"""The results store: run identity from content, one writer per folder, and a folder that survives
kills, truncated files, a damaged database and a full disk (issue 13, items 1-2)."""

import csv
import gzip
import json
import math
import os
import subprocess
import sys

import pytest

from cbpp_opt.errors import InputError
from cbpp_opt.instance import load_instance, save_instance
from cbpp_opt.study import make_study, read_results, run_study
from cbpp_opt.study import runner
from cbpp_opt.study.report import write_report
from cbpp_opt.study.store import (DB_NAME, RESULT_FIELDS, STUDY_FIELDS, ResultsStore, content_hash,
                                  read_histories, read_instances)
from helpers import make_instance


def rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture
def inst_dir(tmp_path):
    d = tmp_path / "inst"
    for i in range(2):
        save_instance(make_instance(5, 5, pattern="back_and_forth", name=f"s{i}", eps_length=10,
                                    eps_smoothness=math.pi / 2), d / f"s{i}.json")
    return d


def study(instances, out, **kw):
    return make_study({"instances": [str(instances)], "methods": ["shortest", "apf"],
                       "exact": None, "out": str(out), **kw})


def ga_study(instances, out):
    return make_study({"instances": [str(instances)], "methods": ["abe"], "seeds": 2,
                       "exact": None, "out": str(out), "params": {"abe": {"pop": 6, "g_max": 3}}})


def test_study_fields_keep_solved_as_and_add_a_short_instance_hash(inst_dir, tmp_path):
    assert "solved_as" in STUDY_FIELDS and "instance_hash" in STUDY_FIELDS
    path = run_study(study(inst_dir, tmp_path / "o"), jobs=1, progress=False)
    rs = rows(path)
    assert list(rs[0]) == list(RESULT_FIELDS)
    inst = load_instance(inst_dir / "s0.json")
    assert {r["instance_hash"] for r in rs if r["instance"] == "s0"} == {content_hash(inst)[:10]}


# --- typed records, strings only at the boundary (issue 19) ----------------------------------------

def _ga_record(inst_dir, out):
    import dataclasses

    run = runner.expand(ga_study(inst_dir, out))[0]
    rec = runner.execute(run)
    return run, dataclasses.replace(rec, optimum=rec.result.coverage + 1.5, gap_kind="proven",
                                    gap=0.125)


def test_record_round_trips_through_its_csv_row_typed(inst_dir, tmp_path):
    from cbpp_opt.study.store import RunRecord

    run, rec = _ga_record(inst_dir, tmp_path / "o")
    assert rec.history and rec.result.method == "abe" and rec.key == run.key
    cells = rec.csv_row()
    assert list(cells) == list(RESULT_FIELDS) and all(isinstance(v, str) for v in cells.values())
    assert cells["gap"] == "0.125" and cells["method_gap"] == ""  # the study's gap, the method's
    assert cells["sweep"] == "{}" and cells["seed"] == str(run.seed)
    assert cells["cells"] == "25" and cells["n_l"] == "" and cells["feasible"] == "True"
    back = RunRecord.from_csv_row(cells, history=rec.history)
    assert back == rec and back.history == rec.history
    assert isinstance(back.result.coverage, float) and isinstance(back.phase, int)
    assert isinstance(back.result.path, list) and isinstance(back.result.params, dict)
    assert back.n_l is None and back.result.seed == run.seed and back.result.feasible is True
    bad = {**cells, "width": "five"}
    with pytest.raises(ValueError):
        RunRecord.from_csv_row(bad)


def test_store_gives_back_the_records_it_was_given(inst_dir, tmp_path):
    out = tmp_path / "o"
    run, rec = _ga_record(inst_dir, out)
    with ResultsStore(out) as st:
        st.append(rec)
    assert rows(out / "results.csv") == [rec.csv_row()]
    with ResultsStore(out) as st:  # read back from the database
        (back,) = st.records
    assert back == rec and back.history is None  # histories are read apart ...
    assert read_histories(out) == {rec.key: rec.history}  # ... and are there
    assert back.result.coverage == rec.result.coverage and back.optimum == rec.optimum


# --- run identity ---------------------------------------------------------------------------------

def test_content_hash_sees_weights_budgets_and_moves_not_the_name():
    a = make_instance(4, 4, name="a", eps_length=8)
    assert content_hash(a) == content_hash(a.with_(name="b"))
    w = a.weights.tolist()
    w[1][2] = 0.5
    for other in (a.with_(weights=w), a.with_(eps_length=9), a.with_(moves=8), a.with_(fov=1),
                  a.with_(goal=[3, 2]), a.with_(eps_smoothness=1.0)):
        assert content_hash(other) != content_hash(a)


def test_edited_weights_rerun_and_the_report_shows_both_hashes(inst_dir, tmp_path):
    s = study(inst_dir, tmp_path / "o")
    path = run_study(s, jobs=1, progress=False)
    first = rows(path)
    h_old = {r["instance_hash"] for r in first if r["instance"] == "s0"}.pop()
    save_instance(make_instance(5, 5, weights=[[0.25] * 5] * 5, name="s0", eps_length=10,
                                eps_smoothness=math.pi / 2), inst_dir / "s0.json")
    run_study(s, jobs=1, progress=False)
    second = rows(path)
    s0 = [r for r in second if r["instance"] == "s0"]
    h_new = {r["instance_hash"] for r in s0} - {h_old}
    assert len(h_new) == 1 and len(s0) == 4  # both methods ran again on the new content
    fresh = [r for r in s0 if r["instance_hash"] in h_new]
    assert {r["method"] for r in fresh} == {"shortest", "apf"}
    assert all(float(r["coverage"]) <= 0.25 * 25 + 1e-9 for r in fresh)  # scored on the new weights
    assert len([r for r in second if r["instance"] == "s1"]) == 2  # s1 unchanged: not rerun
    text = write_report(path.parent, plots=False).read_text()
    assert f"s0 #{h_old}" in text and f"s0 #{h_new.pop()}" in text
    assert "s1 #" not in text  # a name with one content keeps its name


def test_two_files_with_one_name_both_run(tmp_path):
    d = tmp_path / "inst"
    save_instance(make_instance(5, 5, pattern="back_and_forth", name="same", eps_length=10),
                  d / "a.json")
    save_instance(make_instance(5, 5, weights=[[0.5] * 5] * 5, name="same", eps_length=10),
                  d / "b.json")
    save_instance(make_instance(5, 5, pattern="squarel", name="same", eps_length=10),
                  d / "c.json")  # the same weights as a.json at this size: the same instance
    path = run_study(study(d, tmp_path / "o"), jobs=1, progress=False)
    rs = rows(path)
    assert len(rs) == 4 and len({r["instance_hash"] for r in rs}) == 2
    df = read_results(path)
    assert df["instance"].nunique() == 2 and df["instance"].str.startswith("same #").all()
    assert set(read_results(path, label_instances=False)["instance"]) == {"same"}
    assert len(read_instances(path.parent)) == 2  # each variant keeps its own weights


def test_key_holds_resolved_params_and_version(inst_dir, tmp_path, monkeypatch):
    s = ga_study(inst_dir, tmp_path / "o")
    keys = [json.loads(r.key) for r in runner.expand(s)]
    resolved = keys[0][5]
    assert resolved["params"]["pop"] == 6 and "p_min" in resolved["params"]  # defaults filled in
    assert resolved["version"] == runner.__version__ and resolved["time_limit"] > 0
    path = run_study(s, jobs=1, progress=False)
    before = rows(path)
    monkeypatch.setattr(runner, "__version__", "99.0")  # another version reruns ...
    run_study(s, jobs=1, progress=False)
    after = rows(path)
    assert len(after) == len(before) == 4  # ... and replaces the older rows, never doubles them
    assert all('"99.0"' in r["key"] for r in after)
    assert len(read_histories(path.parent)) == 4


# --- one writer -------------------------------------------------------------------------------------

def test_second_writer_is_refused_while_the_first_holds_the_lock(inst_dir, tmp_path, capsys):
    from cbpp_opt.cli import main

    out = tmp_path / "o"
    first = ResultsStore(out)
    try:
        with pytest.raises(InputError) as e:
            ResultsStore(out)
        assert e.value.field == "out" and "in use" in str(e.value) and f"pid {os.getpid()}" in str(e.value)
        code = main(["compare", "--instances", str(inst_dir), "--methods", "shortest",
                     "--out", str(out), "--no-progress"])
        _, err = capsys.readouterr()
        assert code == 2 and len(err.strip().splitlines()) == 1 and "in use" in err
    finally:
        first.close()
    with ResultsStore(out) as again:  # released: the next writer gets it
        assert not again.records


def test_second_writer_in_another_process_is_refused(inst_dir, tmp_path):
    out = tmp_path / "o"
    with ResultsStore(out):
        done = subprocess.run([sys.executable, "-m", "cbpp_opt.cli", "compare", "--instances",
                               str(inst_dir), "--methods", "shortest", "--out", str(out)],
                              capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "in use by another study" in done.stderr and "Traceback" not in done.stderr


def test_lock_is_released_after_an_error(inst_dir, tmp_path, monkeypatch):
    s = study(inst_dir, tmp_path / "o")

    def boom(run):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "_execute_safely", boom)
    with pytest.raises(KeyboardInterrupt):
        run_study(s, jobs=1, progress=False)
    monkeypatch.undo()
    assert len(rows(run_study(s, jobs=1, progress=False))) == 4


# --- damaged folders -----------------------------------------------------------------------------

@pytest.mark.parametrize("cut", ["mid-line", "after-key", "after-key-newline"])
@pytest.mark.parametrize("with_db", [False, True])
def test_truncated_csv_requeues_the_cut_run(inst_dir, tmp_path, cut, with_db, capsys):
    s = study(inst_dir, tmp_path / "o")
    path = run_study(s, jobs=1, progress=False)
    full = rows(path)
    text = path.read_text(encoding="utf-8")
    last = text.rstrip("\n").rsplit("\n", 1)[1]
    head = text[: len(text.rstrip("\n")) - len(last)]
    rec = next(csv.reader([last]))
    key_at = RESULT_FIELDS.index("key")
    if cut == "mid-line":
        broken = last[: len(last) // 2]
    else:  # the fields up to and including the key column
        buf = __import__("io").StringIO()
        csv.writer(buf, lineterminator="").writerow(rec[: key_at + 1])
        broken = buf.getvalue() + ("\n" if cut == "after-key-newline" else "")
    path.write_text(head + broken, encoding="utf-8")
    if not with_db:  # a folder of the old format: results.csv alone
        os.remove(path.parent / DB_NAME)
    capsys.readouterr()
    assert len(read_results(path)) == len(full) - 1  # the reader skips the cut record
    run_study(s, jobs=1, progress=False)
    err = capsys.readouterr().err
    if not with_db:
        assert "cut short" in err and "queued again" in err
    final = rows(path)
    assert sorted(r["key"] for r in final) == sorted(r["key"] for r in full)  # each run once
    assert len(read_results(path)) == len(full)


def test_old_folder_with_other_columns_is_imported(inst_dir, tmp_path):
    s = study(inst_dir, tmp_path / "o")
    path = run_study(s, jobs=1, progress=False)
    full = rows(path)
    old = [f for f in RESULT_FIELDS if f not in ("solved_as", "instance_hash")] + ["legacy"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=old, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in full:
            w.writerow({**r, "legacy": "x"})
    os.remove(path.parent / DB_NAME)
    run_study(s, jobs=1, progress=False)  # imported, not refused; nothing to run again
    again = rows(path)
    assert [r["key"] for r in again] == [r["key"] for r in full]
    assert list(again[0]) == list(RESULT_FIELDS)
    assert all(r["solved_as"] == "" and r["instance_hash"] == "" for r in again)


def _legacy(key):
    """The key of the same run in cbpp-opt 0.1 (variant = name and budgets; no resolution)."""
    parts = json.loads(key)
    return json.dumps([parts[0][:3], *parts[1:5]], sort_keys=True)


def test_upgraded_folder_ends_with_one_row_per_run(inst_dir, tmp_path):
    """A folder of the old key format: every run is done again (its identity is unknown) and
    replaces its old row; results.csv never shows both."""
    s = study(inst_dir, tmp_path / "o")
    path = run_study(s, jobs=1, progress=False)
    full = rows(path)
    old = [f for f in RESULT_FIELDS if f not in ("solved_as", "instance_hash")]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=old, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in full:
            w.writerow({**r, "key": _legacy(r["key"]), "coverage": "-1"})
    os.remove(path.parent / DB_NAME)
    assert len(read_results(path)) == len(full)
    run_study(s, jobs=1, progress=False)
    again = rows(path)
    assert sorted(r["key"] for r in again) == sorted(r["key"] for r in full)
    assert all(r["coverage"] != "-1" for r in again)


def test_reader_keeps_the_last_row_of_a_run(inst_dir, tmp_path):
    path = run_study(study(inst_dir, tmp_path / "o"), jobs=1, progress=False)
    full = rows(path)
    newer = dict(full[0])
    parts = json.loads(newer["key"])
    parts[5]["version"] = "99.0"  # the same run at another version, appended later
    newer.update(key=json.dumps(parts, sort_keys=True), coverage="123.5")
    legacy = {**full[1], "key": _legacy(full[1]["key"])}  # an old row, before its new one
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=RESULT_FIELDS, lineterminator="\n")
        w.writeheader()
        w.writerows([legacy] + full + [newer])
    df = read_results(path)
    assert len(df) == len(full) and 123.5 in set(df["coverage"])
    assert legacy["key"] not in set(df["key"]) and full[0]["key"] not in set(df["key"])


def test_garbage_database_is_moved_aside_and_rebuilt(inst_dir, tmp_path, capsys):
    s = ga_study(inst_dir, tmp_path / "o")
    path = run_study(s, jobs=1, progress=False)
    full = rows(path)
    (path.parent / DB_NAME).write_bytes(b"this is not a database" * 100)
    capsys.readouterr()
    run_study(s, jobs=1, progress=False)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damaged" in err[0] and "rebuilt" in err[0]
    assert sorted(r["key"] for r in rows(path)) == sorted(r["key"] for r in full)
    assert list(path.parent.glob(f"{DB_NAME}.damaged-*"))
    assert len(read_histories(path.parent)) == 4  # the histories came back from the export


@pytest.mark.parametrize("with_db", [False, True])
def test_truncated_histories_and_instances_do_not_fail_a_rerun(inst_dir, tmp_path, with_db):
    s = ga_study(inst_dir, tmp_path / "o")
    path = run_study(s, jobs=1, progress=False)
    n = len(rows(path))
    out = path.parent
    for name in ("histories.jsonl.gz", "instances.json"):
        data = (out / name).read_bytes()
        (out / name).write_bytes(data[: len(data) // 2])
    if not with_db:
        os.remove(out / DB_NAME)
    run_study(s, jobs=1, progress=False)
    assert len(rows(path)) == n
    assert len(read_instances(out)) == 2
    write_report(out)  # plots read histories and instances
    with gzip.open(out / "histories.jsonl.gz", "rt") as fh:  # the export is whole again
        assert len(fh.read().splitlines()) == (4 if with_db else len(read_histories(out)))


def test_unreadable_csv_is_kept_aside_not_overwritten(inst_dir, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "results.csv").write_bytes(b"\xff\xfe not utf-8")
    run_study(study(inst_dir, out), jobs=1, progress=False)
    assert list(out.glob("results.csv.damaged-*"))[0].read_bytes() == b"\xff\xfe not utf-8"
    assert len(rows(out / "results.csv")) == 4


def test_full_disk_is_an_input_error_naming_out(inst_dir, tmp_path):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    out = tmp_path / "o"
    s = study(inst_dir, out)
    with pytest.raises(InputError) as at_close:
        with ResultsStore(out) as st:
            (out / "results.csv").unlink()
            (out / "results.csv").symlink_to("/dev/full")  # every write into it: ENOSPC
            row = runner.execute(runner.expand(s)[0])
            with pytest.raises(InputError) as e:
                st.append(row)
            assert e.value.field == "out" and "results.csv" in str(e.value)
            assert len(st.records) == 1  # the database has the run all the same
    # the disk is still full when the store closes: the exports fail the same way, and the
    # database is closed and the lock released all the same
    assert at_close.value.field == "out" and "results.csv" in str(at_close.value)
    assert os.path.samefile(out / "results.csv", "/dev/full")  # the device is written into, kept
    (out / "results.csv").unlink()
    with ResultsStore(out) as again:
        assert len(again.records) == 1
    assert len(rows(out / "results.csv")) == 1


def test_out_under_a_regular_file_is_an_input_error(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError) as e:
        ResultsStore(tmp_path / "f" / "o")
    assert e.value.field == "out"


def test_skipped_file_goes_through_the_store(tmp_path):
    out = tmp_path / "o"
    skip = runner.Skip(json.dumps(["x", 1, 1]), "x", "abe", "because")
    with ResultsStore(out) as st:
        runner.save_skipped(st, [skip])
    assert runner.read_skipped(out)[0]["reason"] == "because"
    with pytest.raises(InputError):
        runner.save_skipped(st, [skip])  # closed: no lock, no writing
    (out / runner.SKIPPED_FILE).write_text("[{")
    assert runner.read_skipped(out) == []


def test_a_resumed_study_gives_its_stored_rows_the_gaps_of_todays_rules(tmp_path):
    """A row keeps the gap it was stored with: one stored under an older rule (an infeasible
    path's gap, since made empty) or against an older reference kept it on every resume. Each
    run of the study now derives every stored row's gap again from the stored references, the
    rows' histories kept."""
    import dataclasses

    from cbpp_opt.study.store import read_histories
    from helpers import make_instance

    d = tmp_path / "inst"
    save_instance(make_instance(5, 5, name="g", eps_length=9, eps_smoothness=1.6), d / "g.json")
    s = make_study({"instances": [str(d)], "methods": ["abe", "shortest"], "seeds": 1,
                    "exact": "exact", "out": str(tmp_path / "o"),
                    "params": {"abe": {"pop": 6, "g_max": 3}}})
    before = read_results(run_study(s, jobs=1, progress=False))
    hist = read_histories(tmp_path / "o")
    assert hist and before["gap"].notna().all()
    with ResultsStore(tmp_path / "o") as st:  # rows as an older rule or reference left them
        stale = [dataclasses.replace(r, gap=0.5, gap_kind="bound", optimum=None)
                 for r in st.records if r.result.method == "abe"]
        assert st.update_rows(stale) == 1
    mid = read_results(tmp_path / "o" / "results.csv")
    assert (mid.loc[mid["method"] == "abe", "gap"] == 0.5).all()
    after = read_results(run_study(s, jobs=1, progress=False))  # nothing left to run
    cols = ["method", "gap", "gap_kind", "optimum"]
    key = ["method"]
    assert (after[cols].sort_values(key).reset_index(drop=True)
            .equals(before[cols].sort_values(key).reset_index(drop=True)))
    assert read_histories(tmp_path / "o") == hist
    with ResultsStore(tmp_path / "o") as st:
        assert runner.refresh_gaps(st) == 0  # nothing changes twice


@pytest.mark.parametrize("order", ["proof first", "bound first"])
def test_the_best_stored_reference_of_a_variant_counts_whatever_the_order(tmp_path, order):
    """Two phase-0 records of one variant (the exact solver's proof, and a bound run of another
    size rule): the last one stored was every row's reference, so a later bound run (or a time
    limit without a bound) took the proven gaps of the rows stored before; the proven optimum
    now counts, in either order."""
    from helpers import make_instance

    d = tmp_path / "inst"
    save_instance(make_instance(5, 5, name="g", eps_length=9, eps_smoothness=1.6), d / "g.json")
    base = {"instances": [str(d)], "methods": ["shortest", "dijkstra"], "exact": "exact",
            "out": str(tmp_path / "o")}
    proof, bound = make_study(base), make_study({**base, "exact_max_cells": 1})
    for s in ([proof, bound] if order == "proof first" else [bound, proof]):
        df = read_results(run_study(s, jobs=1, progress=False))
    assert set(df.loc[df["phase"] == 0, "method"]) == {"exact", "bound"}
    planners = df[df["phase"] == 1]
    optimum = float(df.loc[df["method"] == "exact", "coverage"].iloc[0])
    assert (planners["gap_kind"] == "proven").all() and (planners["optimum"] == optimum).all()
    assert len(planners) == 2  # shortest and dijkstra once: the same runs in both studies
