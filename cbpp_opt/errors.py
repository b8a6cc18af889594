"""The project's exception classes: a flat, small set (cf. ``cvxpy/error.py``).

Every error a user can cause by bad input is an :class:`InputError` that names the field at
fault; the command line turns it into one line on stderr and exit status 2.
"""

from __future__ import annotations


class CbppError(Exception):
    """Base class of every error raised on purpose by cbpp-opt."""


class InputError(CbppError, ValueError):
    """Bad input (instance file, path file, parameter, command-line value).

    ``field`` names what is wrong (``"fov"``, ``"weights[3][2]"``, ``"param.pop"``, ...).
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class SolverError(CbppError):
    """A method failed for a reason other than bad input (it becomes an ``error`` result)."""
