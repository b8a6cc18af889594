"""The package as it was at an earlier commit, importable beside today's, for "how much faster than
before" measured in one run on one machine.

``package(rev)`` writes ``git archive REV cbpp_opt`` once into a cache directory as a package named
``cbpp_opt_<rev>`` and imports it. The package's own imports are relative, so the old modules use
the old evaluator, the old instance and the old engines: the comparison is of the whole code, not
of one module against today's helpers. It needs the repository's history; without it (an sdist, a
shallow clone) it raises :class:`BaselineUnavailable` with the reason, and the benchmarks say so.
"""

from __future__ import annotations

import importlib
import io
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: where the extracted packages are kept: inside the repository (ignored by git), so that no other
#: user's directory is ever imported
CACHE = ROOT / ".cache" / "baselines"


class BaselineUnavailable(RuntimeError):
    """The earlier code cannot be had here (no git, no history, or no such commit)."""


def package(rev: str):
    """The top module of the package at commit ``rev`` (cached; safe against a second writer:
    each writer extracts into a directory of its own and renames it into place)."""
    name = f"cbpp_opt_{rev}"
    if name in sys.modules:
        return sys.modules[name]
    home = CACHE / rev
    if not (home / name / "__init__.py").exists():
        try:
            tar = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "cbpp_opt"],
                                 capture_output=True, check=True).stdout
        except (OSError, subprocess.CalledProcessError) as exc:
            why = getattr(exc, "stderr", b"") or str(exc).encode()
            raise BaselineUnavailable(f"git archive {rev}: {why.decode(errors='replace').strip()}") \
                from None
        try:
            home.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=home))
            with tarfile.open(fileobj=io.BytesIO(tar)) as t:
                try:
                    t.extractall(tmp, filter="data")
                except TypeError:  # Python before 3.10.12 has no extraction filters
                    t.extractall(tmp)
        except OSError as exc:
            raise BaselineUnavailable(f"cannot extract {rev} into {home}: {exc}") from None
        try:
            os.rename(tmp / "cbpp_opt", home / name)
        except OSError:  # another writer got there first: its copy is the same commit
            pass
        shutil.rmtree(tmp, ignore_errors=True)
    if str(home) not in sys.path:
        sys.path.insert(0, str(home))
    return importlib.import_module(name)


def module(rev: str, dotted: str):
    """``cbpp_opt.<dotted>`` as it was at ``rev``, e.g. ``module(rev, "methods.abe")``."""
    return importlib.import_module(f"{package(rev).__name__}.{dotted}")
