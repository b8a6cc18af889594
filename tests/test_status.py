"""cbpp_opt.status: the six statuses of [contract, section 5][contract-5] as constants, their
groups, and no status literal left in the package."""

import ast
from pathlib import Path

import pytest

from cbpp_opt import status

PACKAGE = Path(status.__file__).resolve().parent

GROUPS = ("PROVEN", "SOLUTION", "WITH_PATH", "NO_PATH", "NO_SOLUTION", "STOPPED", "HEURISTIC",
          "FAILED", "EXACT_FRONT")


def test_the_six_statuses_of_spec_section_5():
    assert status.ORDER == ("optimal", "feasible", "time_limit", "infeasible", "not_found", "error")
    assert status.ALL == frozenset(status.ORDER)
    assert (status.OPTIMAL, status.FEASIBLE, status.TIME_LIMIT, status.INFEASIBLE,
            status.NOT_FOUND, status.ERROR) == status.ORDER


def test_groups():
    for name in GROUPS:
        g = getattr(status, name)
        assert isinstance(g, frozenset) and g and g <= status.ALL, name
    assert status.PROVEN == {"optimal", "infeasible"}
    assert status.FAILED == {"error"}
    assert status.SOLUTION == {"optimal", "feasible"}
    assert status.NOT_FOUND not in status.FAILED  # finding nothing is not failing
    assert not status.HEURISTIC & status.PROVEN  # a heuristic proves nothing
    assert status.WITH_PATH | status.NO_PATH == status.ALL
    assert not status.WITH_PATH & status.NO_PATH
    assert status.SOLUTION <= status.WITH_PATH and not status.SOLUTION & status.NO_SOLUTION
    assert status.EXACT_FRONT == {"optimal", "time_limit"}


def test_check():
    for s in status.ORDER:
        assert status.check(s) == s
    for bad in ("OPTIMAL", "not found", None, ["error"]):
        with pytest.raises(ValueError):
            status.check(bad)


def _status_literals(path: Path) -> list[int]:
    """Lines where a status string is the status of a MethodOutput / make_result, or is compared
    with a ``status``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hits = []

    def literal(n):
        return isinstance(n, ast.Constant) and n.value in status.ALL

    def mentions_status(n):
        return any((isinstance(x, ast.Name) and "status" in x.id)
                   or (isinstance(x, ast.Attribute) and x.attr == "status")
                   or (isinstance(x, ast.Constant) and x.value == "status")
                   for x in ast.walk(n))

    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            name = getattr(node.func, "id", getattr(node.func, "attr", ""))
            args = list(node.args) + [k.value for k in node.keywords if k.arg == "status"]
            if name in ("MethodOutput", "make_result", "Result"):
                args = (node.args[:1] if name == "MethodOutput" else node.args[2:3]) + \
                       [k.value for k in node.keywords if k.arg == "status"]
                hits += [a.lineno for a in args for x in ast.walk(a) if literal(x)]
            elif name == "isin":
                hits += [x.lineno for a in node.args for x in ast.walk(a) if literal(x)]
        elif isinstance(node, ast.Compare) and mentions_status(node):
            hits += [x.lineno for x in [node.left, *node.comparators] for x in ast.walk(x)
                     if literal(x)]
        elif isinstance(node, (ast.Assign, ast.keyword)):
            target = node.targets[0] if isinstance(node, ast.Assign) else None
            named = (isinstance(target, ast.Name) and target.id == "status") or \
                    (isinstance(node, ast.keyword) and node.arg == "status")
            if named:
                hits += [x.lineno for x in ast.walk(node.value) if literal(x)]
    return sorted(set(hits))


def test_no_status_literal_left_in_the_package():
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "status.py":
            continue
        lines = _status_literals(path)
        if lines:
            found[rel] = lines
    assert not found, f"status string literals instead of cbpp_opt.status constants: {found}"


def test_the_literal_finder_finds_literals(tmp_path):
    p = tmp_path / "m.py"
    p.write_text('a = MethodOutput("error", None)\nif out.status == "infeasible":\n    pass\n'
                 'status = "time_limit" if x else "feasible"\n'
                 'df[df["status"].isin(["optimal", "time_limit"])]\n'
                 'row.update(status="error")\n'
                 'ok = MethodOutput(FEASIBLE, None, message="error")\n')
    assert _status_literals(p) == [1, 2, 4, 5, 6]
