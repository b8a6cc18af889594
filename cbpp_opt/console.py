"""Console hygiene: stdout carries only a command's own output, and an ``--out`` file is either
refused before any work or written whole ([contract, section 6][contract-6])."""

from __future__ import annotations

import contextlib
import os
import sys

try:
    import fcntl
except ImportError:  # (not on Windows: a descriptor's mode is then not checked)
    fcntl = None

from .atomicio import atomic_write, target, write_all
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
    a regular file or in a folder without write permission (for a symbolic link, its file's
    folder: the file is replaced there); a device or a pipe without write permission; a
    descriptor (``/dev/stdout``) open for reading only. Nothing is created
    (:func:`cbpp_opt.atomicio.target` says what writing the path means).

    Raises
    ------
    InputError
        Naming ``field``, when ``path`` could not be written.
    """
    if not str(path):
        raise InputError(field, "must be a file path, got ''")
    try:
        kind, where = target(path)
    except OSError as exc:
        raise InputError(field, f"cannot write {path!r}: {exc.strerror or exc}") from None
    if kind == "descriptor":  # /dev/stdout, /dev/fd/N: open here; for writing?
        if fcntl is not None and fcntl.fcntl(where, fcntl.F_GETFL) & os.O_ACCMODE == os.O_RDONLY:
            raise InputError(field, f"cannot write {path!r}: descriptor {where} is open for reading only")
        return
    if kind == "stream":  # a device or a pipe: written into, so its own permission counts
        if not os.access(where, os.W_OK):
            raise InputError(field, f"cannot write {path!r}: permission denied")
        return
    p = where  # (a symbolic link's end: the file replaced, beside which the temporary goes)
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


def write_stdout(text: str) -> None:
    """Write a command's output on stdout, whole: a stdout that cannot take it (a full disk,
    ``> /dev/full``) is an :class:`InputError` naming ``stdout`` (exit status 2, one line), not a
    traceback, nor a cut document with exit status 0 (Python's buffered stdout lost the rest of a
    document cut short by a full disk without a word). The bytes go to file descriptor 1 with
    ``os.write`` until all are written; what was not written is dropped (so that Python's flush
    at exit does not fail again). A reader that closed the pipe stays a :class:`BrokenPipeError`
    (the command line's exit status 141). Without a file descriptor (a captured stdout), the text
    goes to ``sys.stdout`` as it is."""
    try:
        sys.stdout.flush()
        fd = sys.stdout.fileno()
        data = text.encode(sys.stdout.encoding or "utf-8", sys.stdout.errors or "strict")
    except (AttributeError, ValueError, OSError):  # (io.UnsupportedOperation is an OSError)
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    try:
        write_all(fd, data)
    except BrokenPipeError:
        raise
    except OSError as exc:
        drop_stdout()
        raise InputError("stdout", f"cannot write the output: {exc.strerror or exc}") from None


def drop_stdout() -> None:
    """Point file descriptor 1 at the null device: what stdout still buffers goes nowhere."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
