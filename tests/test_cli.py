"""The command line: SPEC section 6 (exit status, one-line errors, nothing half-written)."""

import json
import shutil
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
    assert all({"name", "problem", "exact", "summary"} <= set(r) for r in rows)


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
