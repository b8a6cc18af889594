"""Console hygiene: stdout carries only a command's own output, and an ``--out`` file is either
refused before any work or written whole ([contract, section 6][contract-6])."""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

from .atomicio import atomic_write
from .errors import InputError


@contextlib.contextmanager
def stdout_to_stderr():
    """Send what solvers print on file descriptor 1 (HiGHS's banner, C-level logs) to stderr, so
    that stdout carries only the command's own output. Not thread-safe (it swaps the process's
    descriptor 1); the study runner uses processes."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real file descriptor 1 (embedded use): nothing to redirect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def check_writable_file(path: str, field: str = "out") -> None:
    """Refuse, before any work, an output file that could not be written: a folder, or a path under
    a regular file or in a folder without write permission. Nothing is created.

    Raises
    ------
    InputError
        Naming ``field``, when ``path`` could not be written.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError(field, f"{path!r} is a folder, not a file")
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(field, f"cannot write {path!r}: {str(parent)!r} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(field, f"cannot write {path!r}: no write permission in {str(parent)!r}")


def write_output_file(path: str, text: str, field: str = "out") -> None:
    """Write a command's output at ``path`` whole, with the umask's mode
    (:func:`~cbpp_opt.atomicio.atomic_write`), a failure becoming an :class:`InputError` naming
    ``field``. Check the path first with :func:`check_writable_file`, before the work that makes
    ``text``."""
    try:
        atomic_write(path, text)
    except OSError as exc:
        raise InputError(field, f"cannot write {path!r}: {exc.strerror or exc}") from None
