"""The command line: [contract, section 6][contract-6] (exit status, one-line errors, nothing
half-written)."""

import json
import shutil
import signal
import subprocess
import sys

import pytest

from cbpp_opt import list_methods
from cbpp_opt.cli import main
from helpers import ROOT

INST = ROOT / "data" / "paper" / "paper-bf-11x11.json"


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_prints_one_json_line_and_writes_out(capsys, tmp_path):
    out_file = tmp_path / "sub" / "r.json"
    code, out, err = run(capsys, "solve", INST, "--method", "shortest", "--out", out_file)
    assert code == 0 and err == ""
    assert len(out.strip().splitlines()) == 1
    r = json.loads(out)
    assert r["status"] == "feasible" and r["feasible"] and r["instance"] == "paper-bf-11x11"
    assert json.loads(out_file.read_text()) == r


def test_evaluate(capsys, tmp_path):
    p = tmp_path / "p.json"
    p.write_text(json.dumps([[0, 0], [10, 0], [10, 10]]))
    code, out, _ = run(capsys, "evaluate", INST, p)
    d = json.loads(out)
    assert code == 0 and set(d) == {"coverage", "length", "smoothness", "feasible"}
    assert d["length"] == 20 and d["feasible"] is True


def test_methods_lists_shortest(capsys):
    code, out, _ = run(capsys, "methods", "--json")
    rows = json.loads(out)
    assert code == 0 and any(r["name"] == "shortest" for r in rows)
    assert all({"name", "problem", "exact", "bound", "summary"} <= set(r) for r in rows)
    assert {r["name"] for r in rows if r["bound"]} == {"bound", "anyangle-bound"}
    assert not any(r["bound"] and r["exact"] for r in rows)


def write(tmp_path, name, data):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


GOOD = json.loads(INST.read_text())


@pytest.mark.parametrize("mutate,needle", [
    (lambda d: d.update(fov=4), "fov"),
    (lambda d: d.update(start=[11, 0]), "start"),
    (lambda d: d.update(eps_length=3), "eps_length"),
    (lambda d: d.update(colour="red"), "colour"),
    (lambda d: d["pattern"].update(kind="zigzag"), "pattern.kind"),
])
def test_bad_instance_exit_2_one_line_nothing_written(capsys, tmp_path, mutate, needle):
    d = json.loads(json.dumps(GOOD))
    mutate(d)
    inst = write(tmp_path, "bad.json", d)
    out_file = tmp_path / "r.json"
    code, out, err = run(capsys, "solve", inst, "--method", "shortest", "--out", out_file)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err
    assert not out_file.exists()
    assert list(tmp_path.iterdir()) == [inst]  # no temporary file left either


@pytest.mark.parametrize("argv,needle", [
    (["solve", INST, "--method", "nope"], "method"),
    (["solve", INST, "--method", "shortest", "--param", "pop=3"], "param.pop"),
    (["solve", INST, "--method", "shortest", "--param", "garbage"], "KEY=VALUE"),
    (["solve", INST, "--method", "abe", "--param", "pop=2.9"], "param.pop: expected an integer"),
    (["solve", INST, "--method", "abe", "--param", "g_max=true"], "param.g_max"),
    (["solve", INST, "--method", "abe", "--param", "alpha=x"], "param.alpha"),
    (["solve", INST, "--method", "shortest", "--time-limit", "-1"], "time_limit"),
    (["solve", INST, "--method", "shortest", "--seed", "x"], "seed"),
    (["solve", "/nonexistent.json", "--method", "shortest"], "instance"),
    (["solve", INST], "--method"),
    (["frobnicate"], "usage"),
    ([], "usage"),
])
def test_bad_arguments_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err


def test_non_integral_int_param_exit_2_nothing_written(capsys, tmp_path):
    out_file = tmp_path / "r.json"
    code, out, err = run(capsys, "solve", INST, "--method", "abe", "--param", "pop=2.9",
                         "--param", "g_max=2", "--out", out_file)
    assert code == 2 and out == "" and err.strip() == "cbpp: error: param.pop: expected an integer, got '2.9'"
    assert not out_file.exists()
    code, out, _ = run(capsys, "solve", INST, "--method", "abe", "--seed", "0", "--param", "pop=6.0",
                       "--param", "g_max=2")
    assert code == 0 and json.loads(out)["params"]["pop"] == 6


@pytest.mark.parametrize("path,needle", [
    ("[]", "path"), ("[[0, 0], [1]]", "path[1]"), ('[[0, 0], [1, "a"]]', "path[1]"),
    ("[[0, 0], [NaN, 1]]", "path[1]"), ("{", "path"), ('{"a": 1}', "path"),
])
def test_bad_path_exit_2(capsys, tmp_path, path, needle):
    p = write(tmp_path, "p.json", path)
    code, out, err = run(capsys, "evaluate", INST, p)
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err


def test_infeasible_exits_0(capsys, tmp_path):
    d = json.loads(json.dumps(GOOD))
    d.update(eps_smoothness=0.0)  # S=(0,0), G=(10,10) on a 4-lattice with no turn allowed
    code, out, _ = run(capsys, "solve", write(tmp_path, "i.json", d), "--method", "shortest")
    assert code == 0 and json.loads(out)["status"] == "infeasible"


def test_installed_entry_point():
    exe = shutil.which("cbpp") or str(__import__("pathlib").Path(sys.executable).with_name("cbpp"))
    done = subprocess.run([exe, "solve", str(INST), "--method", "shortest", "--seed", "1"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["seed"] == 1
    bad = subprocess.run([exe, "solve", str(INST), "--method", "nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and len(bad.stderr.splitlines()) == 1


SMALL = ROOT / "data" / "suite" / "suite-bf-5x5-m4-s90-nl0.5.json"
FAST = {"abe": ["--param", "pop=6", "--param", "g_max=3"], "nbe": ["--param", "pop=6", "--param", "g_max=3"],
        "refine": ["--param", "base_params=pop=6,g_max=3", "--param", "rounds=1"]}


@pytest.mark.parametrize("method", [m.name for m in list_methods()])
def test_every_method_prints_exactly_one_json_line(method):
    """Solvers that print from C (HiGHS's banner) must not reach stdout."""
    exe = shutil.which("cbpp") or str(__import__("pathlib").Path(sys.executable).with_name("cbpp"))
    done = subprocess.run([exe, "solve", str(SMALL), "--method", method, "--seed", "0",
                           "--time-limit", "60", *FAST.get(method, [])],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == 1
    r = json.loads(lines[0])
    assert r["method"] == method and r["status"] in ("optimal", "feasible", "error")
    assert r["path"] is not None


# --- issue 13: bad study input is refused before anything runs; closed pipes; --out -------------

def test_compare_bad_options_exit_2_before_anything_runs(capsys, tmp_path):
    out = tmp_path / "o"
    for argv, needle in [(["--time-limit", "-1"], "time_limit"), (["--time-limit", "nan"], "time_limit"),
                         (["--methods", ","], "methods"), (["--methods", " , ,"], "methods"),
                         (["--seeds", "0"], "seeds"), (["--jobs", "0"], "jobs")]:
        code, _, err = run(capsys, "compare", "--instances", SMALL, "--out", out, "--no-progress",
                           *argv)
        assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err, (argv, err)
        assert not out.exists()


@pytest.mark.parametrize("toml,needle", [
    ('seeds = "x"', "seeds"), ("seeds = true", "seeds"), ("seeds = 1.5", "seeds"),
    ('time_limit = "fast"', "time_limit"), ("time_limit = 0", "time_limit"),
    ("instances = 3", "instances"), ('methods = ["shortest", 1]', "methods[1]"),
    ('n_l = ["x"]', "n_l[0]"), ("n_l = [-0.5]", "n_l[0]"), ("eps_s = [4.0]", "eps_s[0]"),
    ("exact = 1", "exact"), ('exact_max_cells = "many"', "exact_max_cells"),
    ("exact_time_limit = -3", "exact_time_limit"), ('bounds = "yes"', "bounds"),
    ("out = 5", "out"), ("params = 3", "params"), ('protocol = "fancy"', "protocol"),
    ("paper = 1", "paper"), ("[params]\nshortest = 3", "params"),
])
def test_study_file_with_a_bad_value_exit_2_naming_the_field(capsys, tmp_path, toml, needle):
    cfg = write(tmp_path, "s.toml", toml + "\n")
    code, out, err = run(capsys, "compare", "--config", cfg, "--out", tmp_path / "o")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler_exit_2_quickly(capsys, tmp_path):
    import time

    t0 = time.monotonic()
    code, _, err = run(capsys, "compare", "--instances", SMALL, "--methods", "shortest",
                       "--scheduler", "tcp://127.0.0.1:1", "--out", tmp_path / "o", "--no-progress")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "scheduler" in err
    assert time.monotonic() - t0 < 10 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("out", ["file/r.json", "file/sub/r.json", "."])
def test_solve_out_that_cannot_be_written_exit_2_before_solving(capsys, tmp_path, monkeypatch, out):
    import cbpp_opt.cli as cli

    (tmp_path / "file").write_text("a regular file")

    def no_solve(*a, **k):
        raise AssertionError("solved before checking --out")

    monkeypatch.setattr(cli, "solve", no_solve)
    code, stdout, err = run(capsys, "solve", INST, "--method", "shortest", "--out", tmp_path / out)
    assert code == 2 and stdout == "" and len(err.strip().splitlines()) == 1 and "out" in err


def test_compare_out_under_a_regular_file_exit_2(capsys, tmp_path):
    (tmp_path / "file").write_text("x")
    code, _, err = run(capsys, "compare", "--instances", SMALL, "--methods", "shortest",
                       "--out", tmp_path / "file" / "o", "--no-progress")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "out" in err


def _exe():
    return shutil.which("cbpp") or str(__import__("pathlib").Path(sys.executable).with_name("cbpp"))


@pytest.mark.skipif(not __import__("os").path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("argv", [["methods"], ["methods", "--json"],
                                  ["solve", str(INST), "--method", "shortest"]])
def test_a_full_stdout_is_one_line_and_exit_2(argv):
    """``> /dev/full`` (a full disk): one line naming stdout, exit 2, no traceback (the output
    was a traceback of OSError, exit 1)."""
    with open("/dev/full", "w") as full:
        p = subprocess.run([_exe(), *argv], stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.strip().splitlines() == ["cbpp: error: stdout: cannot write the output: No space "
                                             "left on device"]


def test_a_short_write_on_stdout_is_not_a_cut_document():
    """A full disk behind stdout can take part of a write and then nothing (a tmpfs did): Python's
    buffered stdout then lost the rest without a word, and the command exited 0 with a cut
    document. ``console.write_stdout`` writes until every byte is out, or says it could not."""
    code = ("import os, sys\n"
            "from cbpp_opt import console\n"
            "real, calls = os.write, []\n"
            "def short(fd, b):\n"
            "    if fd != 1:\n"
            "        return real(fd, b)\n"
            "    calls.append(1)\n"
            "    return real(fd, bytes(b)[:4]) if len(calls) == 1 else 0\n"
            "os.write = short\n"
            "try:\n"
            "    console.write_stdout('0123456789')\n"
            "except Exception as exc:\n"
            "    print(type(exc).__name__, exc, file=sys.stderr)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout == "0123"
    assert p.stderr.strip() == "InputError stdout: cannot write the output: No space left on device"


@pytest.mark.parametrize("command", [["solve", str(INST), "--method", "shortest"],
                                     ["export", str(INST), "--instance", str(INST), "--format", "csv"]])
def test_an_empty_out_is_refused(capsys, command):
    """``--out ''`` printed to stdout as if no --out were given."""
    code, out, err = run(capsys, *command, "--out", "")
    assert code == 2 and out == "" and err.strip() == "cbpp: error: out: must be a file path, got ''"


@pytest.mark.parametrize("argv,codes", [(["methods"], {141}), (["methods", "--json"], {141}),
                                        (["--help"], {0, 141})])  # argparse ignores the error
def test_closed_stdout_gives_no_traceback(argv, codes):
    p = subprocess.Popen([_exe(), *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the first line (as `| head` after its lines)
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert "Traceback" not in err and "Exception ignored" not in err and err == ""
    assert p.returncode in codes  # 141: as a command killed by SIGPIPE


def test_compare_piped_into_head(tmp_path):
    out = tmp_path / "o"
    cmd = f"{_exe()} compare --instances {SMALL} --methods shortest "
    done = subprocess.run(["bash", "-c", cmd + f"--out {out} --no-progress | head -1; "
                           f"{_exe()} methods | head -1"],
                          capture_output=True, text=True, timeout=120)
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
    assert done.stdout.splitlines()[0] == f"results: {out / 'results.csv'}"
    assert len(done.stdout.splitlines()) == 2 and (out / "report.md").exists()
    p = subprocess.Popen([_exe(), "compare", "--instances", str(SMALL), "--methods", "shortest",
                          "--out", str(out), "--no-progress"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    assert p.returncode == 141 and "Traceback" not in err and "Exception ignored" not in err


# --- issue 13, item 5: one rule for bad input (exit 2, one line naming the field; InputError) ----

@pytest.mark.parametrize("argv,needle", [
    (["--method", "abe", "--param", "p_min=5"], "param.p_min"),
    (["--method", "abe", "--param", "p_min=-0.1"], "param.p_min"),
    (["--method", "nbe", "--param", "alpha=0"], "param.alpha"),
    (["--method", "abe", "--param", "beta=1.5"], "param.beta"),
    (["--method", "abe", "--param", "C_l=-1"], "param.C_l"),
    (["--method", "abe", "--param", "init_pairs_max=-2"], "param.init_pairs_max"),
    (["--method", "nbe", "--param", "radius=0"], "param.radius"),
    (["--method", "apf", "--param", "C=1"], "param.C"),
    (["--method", "dijkstra", "--param", "K=-1"], "param.K"),
    (["--method", "refine", "--param", "base=nope"], "param.base"),
    (["--method", "refine", "--param", "base=refine"], "param.base"),
    (["--method", "refine", "--param", "base_params=pop=0"], "param.base_params"),
    (["--method", "refine", "--param", "base_params=nope=1"], "param.base_params"),
    (["--method", "milp", "--param", "mip_gap=-1"], "param.mip_gap"),
    (["--method", "milp-casadi", "--param", "plugin=nope"], "param.plugin"),
    (["--method", "milp-casadi", "--param", "max_rounds=0"], "param.max_rounds"),
    (["--method", "lns", "--param", "window_min=0"], "param.window_min"),
    (["--method", "abe", "--seed", "-5"], "seed"),
    (["--method", "shortest", "--time-limit", "inf"], "time_limit"),
    (["--method", "shortest", "--time-limit", "0"], "time_limit"),
])
def test_bad_parameter_seed_or_limit_exit_2_one_line(capsys, tmp_path, argv, needle):
    out_file = tmp_path / "r.json"
    code, out, err = run(capsys, "solve", INST, *argv, "--out", out_file)
    assert code == 2 and out == "" and not out_file.exists()
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"cbpp: error: {needle}"), err


@pytest.mark.parametrize("path,needle", [
    ("[[0, 0], [1e308, 3], [10, 10]]", "path[1]"),
    ("[[0, 0], [3, -1e300], [10, 10]]", "path[1]"),
    ("[[0, 0], [" + "9" * 400 + ", 3], [10, 10]]", "path[1]"),
    ("[[0, 0], [Infinity, 3], [10, 10]]", "path[1]"),
    ("[[0, 0], [true, 3], [10, 10]]", "path[1]"),
    ("[[0, 0], [[1, 2], 3], [10, 10]]", "path[1]"),
    ("[" * 5000 + "]" * 5000, "path"),
])
def test_absurd_path_coordinates_exit_2_naming_the_point(capsys, tmp_path, path, needle):
    code, out, err = run(capsys, "evaluate", INST, write(tmp_path, "p.json", path))
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and needle in err, err
    assert "Traceback" not in err


def test_a_path_far_outside_the_area_is_scored_as_infeasible(capsys, tmp_path):
    code, out, err = run(capsys, "evaluate", INST,
                         write(tmp_path, "p.json", "[[0, 0], [9000000, 0], [0, 0], [10, 10]]"))
    d = json.loads(out)
    assert code == 0 and d["feasible"] is False and d["length"] == pytest.approx(18e6 + 20)
    # why, in one line on stderr (stdout keeps the contract's four fields)
    assert err.strip() == "cbpp: infeasible: point [9000000.0, 0.0] lies outside the area (cell " \
                          "centres 0..10 x 0..10); length 1.8e+07 > eps_length 28; smoothness " \
                          "3.14159 > eps_smoothness 1.5708"


@pytest.mark.parametrize("mutate,needle", [
    (lambda d: d.update(weights=[[0.5] * 2001] * 2000, start=[0, 0], goal=[1, 1]), "weights"),
    (lambda d: d["pattern"].update(width=3000, height=3000), "pattern.width"),
    (lambda d: d.update(fov=10 ** 12 + 1), "fov"),
    (lambda d: d.update(eps_length=10 ** 400), "eps_length"),
    (lambda d: d.update(start=[10 ** 400, 0]), "start[0]"),
])
def test_instances_beyond_the_caps_exit_2(capsys, tmp_path, mutate, needle):
    d = json.loads(json.dumps(GOOD))
    mutate(d)
    if "weights" in d:
        d.pop("pattern", None)
    code, out, err = run(capsys, "solve", write(tmp_path, "i.json", d), "--method", "shortest")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and needle in err, err


def test_an_absurd_budget_is_accepted_and_solved_in_time(capsys, tmp_path):
    d = json.loads(json.dumps(GOOD))
    d.update(eps_length=1e6)
    for method in ("abe", "milp", "bound"):
        code, out, _ = run(capsys, "solve", write(tmp_path, "i.json", d), "--method", method,
                           "--seed", "0", "--time-limit", "1")
        r = json.loads(out)
        assert code == 0 and r["runtime_s"] < 2.5 and r["status"] in ("feasible", "time_limit")


def test_the_python_api_takes_numpy_and_raises_input_error():
    import numpy as np

    from cbpp_opt import evaluate, load_instance, solve
    from cbpp_opt.errors import InputError
    from cbpp_opt.methods import abe

    inst = load_instance(INST)
    r = solve(inst, "abe", seed=np.int64(3), time_limit=np.float64(2),
              params={"pop": np.int64(8), "g_max": np.float64(3)})
    assert r.seed == 3 and type(r.seed) is int and json.loads(r.to_json())["params"]["pop"] == 8
    m = evaluate(inst, np.array([[0, 0], [10, 0], [10, 10]]))
    assert m.length == 20 and m.feasible
    assert evaluate(inst, [np.array([0, 0]), (np.int64(10), np.float32(0)), [10, 10]]) == m
    for kwargs, field in [({"seed": -1}, "seed"), ({"seed": True}, "seed"), ({"seed": 1.5}, "seed"),
                          ({"time_limit": "2"}, "time_limit"), ({"time_limit": np.nan}, "time_limit"),
                          ({"params": {"p_min": 5}}, "param.p_min")]:
        with pytest.raises(InputError) as exc:
            solve(inst, "abe", **kwargs)
        assert exc.value.field == field
    with pytest.raises(InputError) as exc:
        abe.Params(alpha=0)  # the dataclass itself: bad input, not a bare ValueError
    assert exc.value.field == "param.alpha"
    with pytest.raises(InputError, match="instance"):
        solve({"weights": [[1]]}, "shortest")
    with pytest.raises(InputError, match="method"):
        solve(inst, ["abe"])
    for bad in (np.array([["a", "b"]]), np.array([[True, False]]), [[0, 0], [np.nan, 1]]):
        with pytest.raises(InputError, match="path"):
            evaluate(inst, bad)


# --- issue 19: files written whole, with the umask's mode ----------------------------------------

@pytest.fixture
def umask():
    """Set the process umask for one test (``umask(0o022)``), restoring it afterwards."""
    import os

    saved = os.umask(0o022)
    yield os.umask
    os.umask(saved)


def _modes(folder):
    return {p.name: p.stat().st_mode & 0o777 for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("mask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_out_files_get_the_umask_mode(capsys, tmp_path, umask, mask, mode):
    import numpy as np

    umask(mask)
    np.save(tmp_path / "m.npy", np.arange(12.0).reshape(3, 4))
    o = tmp_path / "o"
    assert run(capsys, "solve", INST, "--method", "shortest", "--out", o / "r.json")[0] == 0
    assert run(capsys, "export", o / "r.json", "--instance", INST, "--format", "csv",
               "--out", o / "w.csv")[0] == 0
    assert run(capsys, "instance", tmp_path / "m.npy", "--start", "0,0", "--goal", "3,2",
               "--out", o / "m.json")[0] == 0
    assert _modes(o) == {"r.json": mode, "w.csv": mode, "m.json": mode}


@pytest.mark.parametrize("mask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_study_files_get_the_umask_mode(capsys, tmp_path, umask, mask, mode):
    umask(mask)
    out = tmp_path / "study"
    code, _, err = run(capsys, "compare", "--instances", SMALL, "--methods", "shortest,dijkstra",
                       "--out", out, "--jobs", "1", "--no-progress")
    assert code == 0, err
    ours = {n: m for n, m in _modes(out).items() if not n.startswith("results.sqlite")}
    assert {"results.csv", "report.md", "instances.json"} <= set(ours)
    assert any(name.endswith(".png") for name in ours)  # the figures go through the writer too
    assert set(ours.values()) == {mode}, ours
    assert not list(out.glob(".*.tmp"))


def test_a_failed_out_write_leaves_no_file_and_no_temp(capsys, tmp_path, monkeypatch):
    import errno

    def full_disk(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("os.fsync", full_disk)  # fails after the content went into the temp file
    code, out, err = run(capsys, "solve", INST, "--method", "shortest", "--out", tmp_path / "r.json")
    assert code == 2 and out == "" and err.startswith("cbpp: error: out: ")
    assert "No space left" in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_methods_text_says_bound_for_bound_methods(capsys):
    """`cbpp methods` calls a method whose answer is a bound (`bound`, `anyangle-bound`) a bound,
    as the methods table of the docs does, not a heuristic."""
    code, out, _ = run(capsys, "methods")
    kinds = {line.split()[0]: line.split(",")[1].split()[0] for line in out.splitlines()}
    assert code == 0 and kinds["bound"] == "bound" and kinds["anyangle-bound"] == "bound"
    assert kinds["exact"] == "exact" and kinds["shortest"] == "heuristic"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_stops_refine_inside_ipopt(sig):
    """Ctrl-C or SIGTERM during refine's IPOPT stages: casadi swallowed it (a warning), the run
    went on to its time limit and exited 0; now it exits 130 at once. (About half the signals
    land in IPOPT here, the others in the model's build, where Python stops it as before; the
    time limit, 40 s, is far beyond the wait.)"""
    import time

    p = subprocess.Popen([_exe(), "solve", str(INST), "--method", "refine", "--seed", "1",
                          "--time-limit", "40", "--param", "base=shortest", "--param", "starts=40",
                          "--param", "max_iter=3000"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)  # shortest takes milliseconds: refine's IPOPT stages are running (40 starts)
    t0 = time.perf_counter()
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130 and err.strip().endswith("cbpp: interrupted"), err
    assert time.perf_counter() - t0 < 15 and out == ""
