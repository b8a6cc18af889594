"""The documentation: the site builds strictly, its examples run, its tables and links hold.

- ``mkdocs build --strict`` over ``docs/`` (skipped, with the reason, when mkdocs is not installed;
  the ``test`` extra installs it).
- Every ```` ```python ```` block of a page runs, in order, in one fresh namespace per page, with
  the repository root as the working directory.
- Every ```` ```console ```` block runs: a line ``$ COMMAND`` (continued by a trailing ``\\``) is a
  bash command, and the lines after it, up to the next ``$`` line, are its expected output
  (stdout and stderr, as a terminal shows them), where ``...`` matches anything (as doctest's
  ELLIPSIS). Each command must exit with status 0 (an example of a failing command shows its
  status with ``; echo "exit $?"``). The commands run in a fresh folder per page that holds links
  to the repository's ``data/`` and ``studies/``: the paths read as from the repository root,
  and what the examples write stays out of the checkout.
- A page marks a block not to run with ``<!-- norun -->`` on the line before it.
- The methods tables of ``docs/methods.md`` and ``README.md`` agree with ``cbpp methods --json``.
- No reference to "SPEC" (the team's copy of the contract, outside the repository) is left in the
  package, the docs, the formulations and the README, and every ``[...][contract-N]`` reference and
  ``docs/contract.md#contract-N`` link points at a heading of ``docs/contract.md``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_cli

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md")) + [ROOT / "README.md"]
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```[ \t]*$",
                   re.M | re.S)
NORUN = "<!-- norun -->"


def _blocks(page: Path, lang: str) -> list[tuple[int, str]]:
    """``(line, code)`` of the page's fenced blocks of ``lang`` that are to run."""
    text = page.read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        if m.group("lang") != lang:
            continue
        before = text[: m.start()].rstrip().splitlines()
        if before and before[-1].strip() == NORUN:
            continue
        indent = len(m.group("indent"))
        body = "".join(line[indent:] for line in m.group("body").splitlines(keepends=True))
        out.append((text.count("\n", 0, m.start()) + 1, body))
    return out


def _pages_with(lang: str) -> list[Path]:
    return [p for p in PAGES if _blocks(p, lang)]


def _id(page: Path) -> str:
    return str(page.relative_to(ROOT))


# --- the site ------------------------------------------------------------------------------------

def test_mkdocs_build_strict(tmp_path):
    missing = [m for m in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python")
               if importlib.util.find_spec(m.split(".")[0]) is None
               or (m.count(".") and importlib.util.find_spec(m) is None)]
    if missing:
        pytest.skip(f"the docs site needs {', '.join(missing)}: pip install '.[docs]'")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (tmp_path / "site" / "contract" / "index.html").is_file()
    api = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("cbpp_opt.solve", "cbpp_opt.maps.instance_from_raster", "cbpp_opt.study.run_study"):
        assert f'id="{name}"' in api, name


def _api_names() -> dict[str, object]:
    """What the API reference must show: ``cbpp_opt.__all__``, the public API of ``maps`` and
    ``export`` (less their command-line plumbing and constants), and the study entry points."""
    import cbpp_opt
    from cbpp_opt import export, maps, study
    from cbpp_opt.study import plots

    names = {f"cbpp_opt.{n}": getattr(cbpp_opt, n) for n in cbpp_opt.__all__ if n != "plot_path"}
    names["cbpp_opt.study.plots.plot_path"] = plots.plot_path  # cbpp_opt.plot_path, imported lazily
    for mod in (maps, export):
        for n in mod.__all__:
            obj = getattr(mod, n)
            if callable(obj) and n not in ("add_parsers", "cmd_instance", "cmd_export"):
                names[f"{mod.__name__}.{n}"] = obj
    for n in ("make_study", "load_study", "run_study", "Study", "read_results"):
        names[f"cbpp_opt.study.{n}"] = getattr(study, n)
    return names


def test_api_reference_covers_the_public_names():
    page = (DOCS / "api.md").read_text(encoding="utf-8")
    shown = set(re.findall(r"^::: (\S+)", page, re.M))
    # a name is shown as exported or under its defining module (cbpp_opt.evaluate is a module too)
    missing = [n for n, obj in _api_names().items()
               if n not in shown and f"{obj.__module__}.{obj.__qualname__}" not in shown]
    assert missing == []


@pytest.mark.parametrize("name", sorted(_api_names()))
def test_api_docstrings_are_numpydoc(name):
    """Functions say their Parameters (if they take any) and Returns (unless they return None),
    classes their Parameters or Attributes (an exception without arguments needs neither)."""
    import inspect

    obj = _api_names()[name]
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{name} has no docstring"
    sections = set(re.findall(r"^(\w[\w ]*)\n-{3,}$", doc, re.M))
    if inspect.isclass(obj):
        if issubclass(obj, Exception) and obj.__init__ is Exception.__init__:
            return
        assert sections & {"Parameters", "Attributes"}, f"{name}: {sorted(sections)}"
    else:
        sig = inspect.signature(obj)
        need = ({"Parameters"} if sig.parameters else set()) | (
            set() if sig.return_annotation in (None, "None") else {"Returns"})
        assert need <= sections, f"{name}: {sorted(sections)}"


# --- the examples --------------------------------------------------------------------------------

@pytest.mark.parametrize("page", _pages_with("python"), ids=_id)
def test_python_examples(page, monkeypatch):
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    from cbpp_opt import registry

    namespace: dict = {"__name__": "__docs__"}
    methods, path = dict(registry._REGISTRY), list(sys.path)  # a page may register a method
    try:
        for line, code in _blocks(page, "python"):
            exec(compile(code, f"{_id(page)}:{line}", "exec"), namespace)
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(methods)
        sys.path[:] = path
        if "matplotlib.pyplot" in sys.modules:
            sys.modules["matplotlib.pyplot"].close("all")


def _commands(body: str) -> list[tuple[str, list[str]]]:
    """``(command, expected output lines)`` of a console block."""
    out: list[tuple[str, list[str]]] = []
    lines = body.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.startswith("$ "):
            raise AssertionError(f"console block: output line {line!r} before any command")
        cmd = line[2:]
        while cmd.endswith("\\") and i + 1 < len(lines):
            i += 1
            cmd = cmd[:-1] + " " + lines[i].strip()
        expected = []
        while i + 1 < len(lines) and not lines[i + 1].startswith("$ "):
            i += 1
            expected.append(lines[i])
        out.append((cmd, expected))
        i += 1
    return out


def matches(expected: list[str], output: str) -> bool:
    """doctest ELLIPSIS over the whole output: ``...`` matches anything, spaces at line ends and
    blank lines at the end do not count."""
    want = "\n".join(line.rstrip() for line in expected).rstrip("\n")
    got = "\n".join(line.rstrip() for line in output.splitlines()).rstrip("\n")
    pattern = ".*?".join(re.escape(part) for part in want.split("..."))
    return re.fullmatch(pattern, got, re.S) is not None


@pytest.mark.parametrize("page", _pages_with("console"), ids=_id)
def test_console_examples(page, tmp_path):
    for name in ("data", "studies"):
        (tmp_path / name).symlink_to(ROOT / name)
    bin_dir = Path(sys.executable).parent  # the cbpp installed beside this interpreter
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg", "COLUMNS": "100"}
    assert shutil.which("cbpp", path=env["PATH"]), "the cbpp command is not installed"
    for line, body in _blocks(page, "console"):
        for cmd, expected in _commands(body):
            proc = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=300)
            where = f"{_id(page)}:{line}: $ {cmd}"
            assert proc.returncode == 0, f"{where}\nexit {proc.returncode}\n{proc.stdout}"
            assert matches(expected, proc.stdout), (f"{where}\nexpected:\n" + "\n".join(expected)
                                                    + f"\ngot:\n{proc.stdout}")


def test_matches_is_strict():
    """The comparison can fail: a wrong line, a missing line, and text beyond a line's end."""
    assert matches(["a ... c"], "a b c\n")
    assert matches(["a", "..."], "a\nb\nc")
    assert not matches(["a b c"], "a b d")
    assert not matches(["a", "b"], "a")
    assert not matches(["a"], "a\nb")
    assert not matches([], "anything")


# --- the methods tables --------------------------------------------------------------------------

def _methods_table(page: Path) -> dict[str, tuple[str, str]]:
    """``name -> (problem, exact)`` from the page's table headed ``| name | problem | exact |``."""
    rows, inside = {}, False
    for line in page.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[:3] == ["name", "problem", "exact"]:
            inside = True
        elif inside and line.startswith("|"):
            if set(cells[0]) <= set("-: "):
                continue
            rows[cells[0].strip("`")] = (cells[1], cells[2])
        elif inside:
            break
    return rows


@pytest.mark.parametrize("page", [DOCS / "methods.md", ROOT / "README.md"], ids=_id)
def test_methods_table_matches_registry(page, capsys):
    import json

    code, out, _ = run_cli(capsys, "methods", "--json")
    assert code == 0
    registered = {m["name"]: m for m in json.loads(out)}
    table = _methods_table(page)
    assert sorted(table) == sorted(registered), "the table's methods are not the registry's"
    for name, (problem, exact) in table.items():
        assert problem == registered[name]["problem"], name
        # "bound" marks a proven bound method: not an exact solver in the registry's sense
        assert exact in ("yes", "no", "bound"), (name, exact)
        assert (exact == "yes") == registered[name]["exact"], name


# --- references to the contract ------------------------------------------------------------------

def _contract_anchors() -> set[str]:
    return set(re.findall(r"\{#(contract-\d+)\}", (DOCS / "contract.md").read_text(encoding="utf-8")))


def _files(*where: str) -> list[Path]:
    out = []
    for w in where:
        p = ROOT / w
        out += [p] if p.is_file() else sorted(f for f in p.rglob("*") if f.suffix in (".py", ".md"))
    return out


def test_contract_has_every_section():
    assert _contract_anchors() == {f"contract-{n}" for n in range(1, 10)}


def test_no_bare_spec_reference():
    bare = [f"{f.relative_to(ROOT)}:{n}: {line.strip()}"
            for f in _files("cbpp_opt", "docs", "formulations", "README.md")
            for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1)
            if re.search(r"\bSPEC\b", line)]
    assert not bare, "references to SPEC instead of docs/contract.md:\n" + "\n".join(bare)


def test_contract_references_resolve():
    anchors = _contract_anchors()
    used = set()
    for f in _files("cbpp_opt", "docs", "formulations", "tests", "benchmarks", "README.md"):
        if f == Path(__file__).resolve():
            continue  # this file's docstring names the scheme, not a section
        text = f.read_text(encoding="utf-8")
        used |= {(f, a) for a in re.findall(r"\]\[(contract-[\w-]+)\]", text)}
        used |= {(f, a) for a in re.findall(r"contract\.md#(contract-[\w-]+)", text)}
    missing = sorted(f"{f.relative_to(ROOT)}: {a}" for f, a in used if a not in anchors)
    assert not missing, missing
