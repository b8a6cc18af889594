"""The project's exception classes: a flat, small set (cf. ``cvxpy/error.py``).

Every error a user can cause by bad input is an :class:`InputError` that names the field at
fault; the command line turns it into one line on stderr and exit status 2. The few helpers that
word a value, an exception or a warning as one line of a message live here too, so that every
module says them the same way.
"""

from __future__ import annotations

import sys
import traceback


class CbppError(Exception):
    """Base class of every error raised on purpose by cbpp-opt."""


class InputError(CbppError, ValueError):
    """Bad input (instance file, path file, parameter, command-line value).

    The command line prints it as one line, ``cbpp: error: FIELD: MESSAGE``, and exits with 2.

    Parameters
    ----------
    field : str
        What is wrong: ``"fov"``, ``"weights[3][2]"``, ``"param.pop"``, ``"path[1]"``, ...
    message : str
        What is wrong with it, in words.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class SolverError(CbppError):
    """A method failed for a reason other than bad input (it becomes an ``error`` result)."""


# --- one-line texts for messages: every error and warning of the project stays one readable line ---

def brief(value: object, limit: int = 60) -> str:
    """``repr(value)`` on one line (runs of whitespace as one space) cut to ``limit`` characters,
    so that a message quoting a bad value stays one readable line.

    Examples
    --------
    >>> brief("x" * 100, limit=10)
    "'xxxxxx..."
    """
    text = " ".join(repr(value).split())  # an array's repr spans lines
    return text if len(text) <= limit else text[: limit - 3] + "..."


def one_line(exc: BaseException, limit: int | None = None) -> str:
    """The message of ``exc`` with its whitespace (line breaks of a library's message) collapsed,
    cut to ``limit`` characters when given.

    Examples
    --------
    >>> one_line(ValueError("bad value\\n  at line 3"))
    'bad value at line 3'
    """
    text = " ".join(str(exc).split())
    return text if limit is None else text[:limit]


def crash_text(exc: BaseException) -> str:
    """``"Type: message (file.py:line)"`` of an unexpected exception, at its innermost frame: how a
    crash inside a method or a run becomes the ``message`` of an ``error`` result."""
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


def warn(message: str) -> None:
    """Say ``cbpp: warning: message`` on stderr (what the run does instead goes in the message)."""
    print(f"cbpp: warning: {message}", file=sys.stderr)
