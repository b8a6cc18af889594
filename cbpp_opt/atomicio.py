"""The one writer of the files cbpp-opt writes whole: ``--out`` files (``cbpp solve``, ``cbpp
instance``, ``cbpp export``), saved instances, and a study folder's exports, report and figures.

A file is either left as it was or replaced complete, never half-written
([contract, section 6][contract-6]). A new file gets the permissions of any newly created file,
``0o666`` less the umask (``-rw-r--r--`` under ``umask 022``), not the ``0o600`` of
:func:`tempfile.mkstemp`: the temporary file is created with mode ``0o666`` and the kernel applies
the umask, so no process-wide umask is read or changed. A file replaced keeps its permission
bits. A symbolic link stays: the file it points to is replaced. A target that is no regular file
(a device such as ``/dev/null``, a named pipe) is written into as a shell redirection would, since
there is no file to replace (it was replaced by a regular file before: ``--out /dev/full`` run as
root deleted the device), and a path that names one of the process's open descriptors
(``/dev/stdout``, ``/dev/fd/3``) is written through that descriptor, at its offset, whatever it
points at (:func:`target`). """

from __future__ import annotations

import contextlib
import contextvars
import errno
import io
import os
import re
import secrets
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO, Union

#: what :func:`atomic_write` writes: text (as UTF-8), bytes, or a function writing a binary file
Content = Union[str, bytes, Callable[[BinaryIO], object]]

#: temporary names tried before giving up (as :data:`tempfile.TMP_MAX` bounds mkstemp)
_TRIES = 100


def _create_temp(path: Path) -> tuple[int, Path]:
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(_TRIES):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {str(path)!r}")


def atomic_write(path: str | os.PathLike, content: Content) -> Path:
    """Write ``content`` at ``path`` so that the file is either untouched or complete.

    The content goes into a temporary file beside ``path`` (missing folders are made), is flushed
    to the disk (``fsync``), then renamed over ``path`` (``os.replace``). On any error, or an
    interrupt, the temporary file is removed and ``path`` keeps what it held. A file replaced
    keeps its permission bits; a symbolic link stays (its file is replaced); a device or a named
    pipe at ``path`` is written into directly (there is no file to keep whole).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    content : str, bytes or callable
        Text (written as UTF-8, newlines as given), bytes, or a function called with the open
        binary file that writes into it (to stream, e.g. a gzip member or ``Figure.savefig``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        When the file cannot be written; the caller names the field (e.g. ``InputError("out")``).
    """
    p = Path(path)
    kind, where = target(p)
    if kind == "descriptor":  # /dev/stdout, /dev/fd/N: this process's own file, at its offset
        _write_descriptor(where, content)
        return p
    if kind == "stream":  # a device or a pipe: nothing to replace, written straight in
        with open(where, "wb") as fh:
            _write(fh, content)
        return p
    try:
        st = os.stat(where)
    except OSError:  # none yet (or a path the writing below refuses in its own words)
        st = None
    where.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temp(where)
    try:
        if st is not None and hasattr(os, "fchmod"):
            os.fchmod(fd, st.st_mode & 0o777)  # the file replaced keeps its permissions
        with os.fdopen(fd, "wb") as fh:
            _write(fh, content)
            os.fsync(fh.fileno())
        os.replace(tmp, where)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


#: a path that names an open file descriptor of this process
_DESCRIPTOR = re.compile(r"/(?:dev|proc/self|proc/\d+)/fd/(\d+)")

#: the descriptors a program was given when it started (:func:`given_descriptors`), or None
#: (the Python API: every open descriptor may be named); per thread and task
_GIVEN: contextvars.ContextVar[frozenset[int] | None] = contextvars.ContextVar("given", default=None)


@contextlib.contextmanager
def given_descriptors() -> Iterator[None]:
    """Within it, ``/dev/fd/N`` names only a descriptor open when it began, one the shell gave the
    program (the command line runs in it), never one the program opened for itself later (its
    signal pipe, a study's database or lock), which would swallow the output."""
    try:
        listed = [int(n) for n in os.listdir("/dev/fd") if n.isdigit()]
    except OSError:
        listed = None
    given = set()
    for fd in listed or ():  # (the listing's own descriptor is closed again by now)
        try:
            os.fstat(fd)
        except OSError:
            continue
        given.add(fd)
    token = _GIVEN.set(frozenset(given) if listed is not None else _GIVEN.get())
    try:
        yield
    finally:
        _GIVEN.reset(token)


def target(path: str | os.PathLike) -> tuple[str, Any]:
    """What writing ``path`` means (the one statement, for :func:`atomic_write` and the command
    line's check of ``--out`` before any work): ``("descriptor", n)`` when the path, or a link on
    the way, names this process's open file descriptor ``n`` (``/dev/stdout``, ``/dev/fd/3``,
    ``/proc/self/fd/1``: the file the shell opened, written at its offset, as a redirection does);
    ``("stream", path)`` for an existing device, named pipe or socket (written into); else
    ``("file", path)``, the regular file to replace (a symbolic link's end: the link stays).

    Raises
    ------
    OSError
        ``EBADF`` for a descriptor that is not open, or that the program opened for itself
        (:func:`given_descriptors`); ``ELOOP`` for symbolic links in a loop."""
    p = Path(path)
    for _ in range(40):  # the links on the way (as the kernel's limit of 40)
        m = _DESCRIPTOR.fullmatch(os.path.abspath(p))
        if m and (m.group(0).startswith(("/dev/", "/proc/self/")) or
                  m.group(0).startswith(f"/proc/{os.getpid()}/")):
            fd = int(m.group(1))
            try:
                os.fstat(fd)
            except OSError:
                raise OSError(errno.EBADF, f"descriptor {fd} is not open") from None
            given = _GIVEN.get()
            if given is not None and fd not in given:
                raise OSError(errno.EBADF, f"descriptor {fd} was not given to the program")
            return "descriptor", fd
        if not p.is_symlink():
            break
        p = Path(os.path.join(os.path.dirname(os.path.abspath(p)), os.readlink(p)))
    try:
        st = os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # links in a loop: nothing to write (it replaced a link)
            raise OSError(errno.ELOOP, os.strerror(errno.ELOOP)) from None
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode):
        return "stream", Path(path)
    return "file", Path(os.path.realpath(path)) if Path(path).is_symlink() else Path(path)


def _write_descriptor(fd: int, content: Content) -> None:
    """``content`` written to the open descriptor ``fd`` whole (``os.write`` until every byte is
    out, after what Python's own stdout and stderr still buffer), the descriptor left open."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):
            pass
    buf = io.BytesIO()
    _write(buf, content)
    write_all(fd, buf.getvalue())


def write_all(fd: int, data: bytes) -> None:
    """Every byte of ``data`` to the descriptor ``fd`` (``os.write`` until all are out: a pipe or
    a disk may take part of a write; one that takes none is a full disk, ``ENOSPC``)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        if n <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        view = view[n:]


def _write(fh: BinaryIO, content: Content) -> None:
    if callable(content):
        content(fh)
    else:
        fh.write(content.encode("utf-8") if isinstance(content, str) else content)
    fh.flush()


__all__ = ["atomic_write", "target", "write_all", "Content"]
