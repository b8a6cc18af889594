"""The one writer of the files cbpp-opt writes whole: ``--out`` files (``cbpp solve``, ``cbpp
instance``, ``cbpp export``), saved instances, and a study folder's exports, report and figures.

A file is either left as it was or replaced complete, never half-written
([contract, section 6][contract-6]), and it gets the permissions of any newly created file,
``0o666`` less the umask (``-rw-r--r--`` under ``umask 022``), not the ``0o600`` of
:func:`tempfile.mkstemp`: the temporary file is created with mode ``0o666`` and the kernel applies
the umask, so no process-wide umask is read or changed. """

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO, Union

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
    interrupt, the temporary file is removed and ``path`` keeps what it held.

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
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temp(p)
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(content):
                content(fh)
            else:
                fh.write(content.encode("utf-8") if isinstance(content, str) else content)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


__all__ = ["atomic_write", "Content"]
