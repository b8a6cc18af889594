"""Console hygiene: stdout carries only a command's own output (SPEC section 6)."""

from __future__ import annotations

import contextlib
import os
import sys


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
