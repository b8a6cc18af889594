"""The run-time types every method and engine works with, and the rule of a method's parameters.

- :class:`Deadline` (and :class:`DeadlineExpired`): the wall-clock budget of one solve;
- :class:`MethodOutput`: what a method's ``run`` hands back to :func:`cbpp_opt.registry.solve`;
- :func:`keep_interrupts`: a Ctrl-C or SIGTERM that a C solver swallows is raised again after it;
- :class:`CheckedParams`, :func:`param` and :class:`Interval`: a method's frozen ``Params``
  dataclass states each field's constraint beside the field (cf. scikit-learn's
  ``utils/_param_validation.py``), and one ``__post_init__`` checks them when the parameters are
  made (``abe.Params(pop=-1)``, ``solve(..., params=...)``, ``--param``, a study file), raising
  the one :class:`~cbpp_opt.errors.InputError` that names ``param.<field>``.

They live here, not in the registry, so that an engine needs nothing of the registry; the registry
re-exports them (``from cbpp_opt.registry import MethodOutput`` keeps working).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import numbers
import os
import signal
import threading
import time
import unicodedata
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from .errors import InputError


@dataclass(frozen=True)
class MethodOutput:
    """What a method hands back; :func:`cbpp_opt.registry.solve` turns it into a
    :class:`~cbpp_opt.result.Result`."""

    status: str
    path: Any = None  # sequence of [x, y] points, or None
    bound: float | None = None  # proven upper bound on the optimum of the problem solved
    rise: float | None = None  # f_R (paper eq. 13) for generational methods
    history: list[dict] | None = None  # per-generation records
    message: str | None = None


def is_real(value: Any) -> bool:
    """A real number (Python's or numpy's, finite or not), not a bool: the one test of "is a
    number" of parameters, study keys and methods' answers."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_name(value: Any) -> bool:
    """Text that every output can carry as it is (a name: an instance's, a method's, a status):
    a string without control characters (Unicode's Cc, tab, newline and carriage return
    included: a name is one line), surrogates or the non-characters U+FFFE and U+FFFF (XML 1.0,
    that KML and GPX are, refuses the C0 codes, surrogates and those two; the C1 codes it allows
    are refused here as well). Other characters, no-break and other spaces included, are names'
    own."""
    return isinstance(value, str) and not any(
        unicodedata.category(c) in ("Cc", "Cs") or c in "\ufffe\uffff" for c in value)


#: signal handlers known to raise KeyboardInterrupt: Python's own, and those marked
#: :func:`interrupting` (the command line's SIGTERM handler)
INTERRUPTING: set[Callable] = {signal.default_int_handler}


def interrupting(handler: Callable) -> Callable:
    """Mark a signal handler as one that raises KeyboardInterrupt (:func:`keep_interrupts` may then
    hand its signal to a solver as a Ctrl-C)."""
    INTERRUPTING.add(handler)
    return handler


@contextlib.contextmanager
def keep_interrupts() -> Iterator[None]:
    """Around a C solver that swallows interrupts (casadi's IPOPT interface reads a Ctrl-C with
    ``PyOS_InterruptOccurred``, which clears it before Python's handler runs, and turns it into a
    warning; a SIGTERM's KeyboardInterrupt it catches likewise): each SIGINT or SIGTERM that
    arrived meanwhile is handed, when the solver returns, to the Python handler in place. Python's
    own and the command line's raise KeyboardInterrupt, so that ``cbpp`` stops with exit 130 and a
    study keeps its finished runs; an embedding program's own handler does what it does (a
    SIGTERM's handler may so run twice: once inside the solver, once here).

    The signals are seen through a wakeup file descriptor of its own (:func:`signal.set_wakeup_fd`,
    written by Python's C-level handler whatever the solver does), relayed at once by a thread to
    the descriptor it replaces (the command line's SIGTERM watchdog forces the exit of a solver
    that does not return). IPOPT listens to Ctrl-C only: when both signals have handlers that raise
    KeyboardInterrupt (:data:`INTERRUPTING`), a SIGTERM is handed to it as a SIGINT as well, so
    that it stops at once rather than at its iteration or time limit (that SIGINT is not handed
    on again). Python's own C-level handlers are installed again afterwards: CBC (``milp-casadi``'s
    ``plugin = "cbc"``) sets its own for SIGINT and leaves it, so that no Ctrl-C reached Python
    again in that process. Main thread only; elsewhere it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    r, w = os.pipe()
    os.set_blocking(w, False)
    try:
        outer = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    except (ValueError, OSError):
        os.close(r)
        os.close(w)
        yield
        return
    seen = bytearray()
    sent: list[int] = []  # the SIGINTs the relay sent for a SIGTERM
    pass_term = (signal.getsignal(signal.SIGINT) in INTERRUPTING
                 and signal.getsignal(signal.SIGTERM) in INTERRUPTING)

    def relay() -> None:
        while True:
            try:
                data = os.read(r, 64)
            except OSError:
                return
            if not data:  # w closed: the solve is over
                return
            if signal.SIGTERM in data and pass_term and not sent:
                sent.append(signal.SIGINT)  # the solver listens to Ctrl-C only: hand it one
                os.kill(os.getpid(), signal.SIGINT)
            seen.extend(data)
            if outer >= 0:
                try:
                    os.write(outer, data)
                except OSError:
                    pass

    thread = threading.Thread(target=relay, daemon=True, name="cbpp-keep-interrupts")
    closing = False
    try:
        thread.start()
        yield
    except GeneratorExit:  # closed unresumed (an interrupt ended the with statement's exit)
        closing = True
        raise
    finally:
        try:  # the descriptors first: a handler that runs below cannot leak them
            try:  # (run late, by the generator's close, the outer descriptor may be gone)
                signal.set_wakeup_fd(outer, warn_on_full_buffer=False)
            except (ValueError, OSError):
                signal.set_wakeup_fd(-1)
        finally:
            os.close(w)
            if thread.ident is not None:
                thread.join(1.0)
            os.close(r)
        for signum in (signal.SIGINT, signal.SIGTERM):  # a solver's own C handler left behind
            handler = signal.getsignal(signum)          # (CBC's takes Ctrl-C for good): Python's
            if handler is not None:                     # again
                signal.signal(signum, handler)
        if not closing:
            signals = list(dict.fromkeys(seen))  # each once, in the order they came
            if sent and seen.count(signal.SIGINT) <= len(sent):
                signals = [x for x in signals if x != signal.SIGINT]  # only the relay's own
            for signum in signals:
                if signum in (signal.SIGINT, signal.SIGTERM):
                    handler = signal.getsignal(signum)
                    if callable(handler):  # over the solver's own error, if it raised one
                        handler(signum, None)


class DeadlineExpired(Exception):
    """Raised by :meth:`Deadline.check` in a phase that has nothing to hand back when the time is
    up (a model half built). A method catches it to return its best path so far; one that does not
    gets a ``time_limit`` result without a path from :func:`cbpp_opt.registry.solve`."""


class Deadline:
    """Wall-clock budget of one solve; every method loop checks it, set-up phases included.

    ``seconds=None`` is no limit. Phases that can stop anywhere call :meth:`expired` or
    :meth:`check`; a phase that cannot be interrupted (one C call) bounds its size up front instead.
    A function with a ``deadline=None`` keyword starts with ``deadline = Deadline.of(deadline)``.
    """

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def remaining(self) -> float:
        return math.inf if self.seconds is None else self.seconds - self.elapsed()

    def expired(self) -> bool:
        return self.remaining() <= 0

    def check(self, what: str = "") -> None:
        """Raise :class:`DeadlineExpired` (naming ``what``, the phase) once the time is up."""
        if self.expired():
            raise DeadlineExpired(f"time limit reached{' while ' + what if what else ''}")

    @staticmethod
    def of(deadline: "Deadline | None") -> "Deadline":
        """``deadline``, or an unlimited one for ``None`` (the ``deadline=None`` keywords)."""
        return Deadline(None) if deadline is None else deadline


# --- parameters ---------------------------------------------------------------------------------

#: a constraint: called with a field's value, it returns what is wrong with it, or None
Check = Callable[[Any], "str | None"]


def _num(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Interval:
    """The constraint of a number field: a finite real number in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float, optional
        The ends; None is no end on that side.
    closed : {"both", "left", "right", "neither"}
        Which ends belong to the interval.
    text : str, optional
        What a bad value is told (``"must be ..."``) when the interval alone says too little
        (e.g. what the value -1 means); default, the interval in words.

    Examples
    --------
    >>> Interval(0, 1, closed="left")(1.0)
    'must lie in [0, 1), got 1.0'
    >>> Interval(1)(3) is None
    True
    """

    lo: float | None = None
    hi: float | None = None
    closed: str = "both"
    text: str | None = None

    def __post_init__(self):
        if self.closed not in ("both", "left", "right", "neither"):
            raise ValueError(f"closed must be both, left, right or neither, got {self.closed!r}")

    def describe(self) -> str:
        """The interval in words: ``"must lie in [0, 1)"``, ``"must be >= 1"``, ``"must be positive"``."""
        if self.text is not None:
            return self.text
        lo_in, hi_in = self.closed in ("both", "left"), self.closed in ("both", "right")
        if self.lo is not None and self.hi is not None:
            return (f"must lie in {'[' if lo_in else '('}{_num(self.lo)}, "
                    f"{_num(self.hi)}{']' if hi_in else ')'}")
        if self.lo is not None:
            if self.lo == 0 and not lo_in:
                return "must be positive"
            return f"must be {'>=' if lo_in else '>'} {_num(self.lo)}"
        if self.hi is not None:
            return f"must be {'<=' if hi_in else '<'} {_num(self.hi)}"
        return "must be a finite number"

    def __call__(self, value: Any) -> str | None:
        if not is_real(value):
            return f"expected a number, got {value!r}"
        lo_in, hi_in = self.closed in ("both", "left"), self.closed in ("both", "right")
        if not math.isfinite(value):  # inf and nan: no parameter takes them
            return f"must be a finite number, got {value}"
        if self.lo is not None and not (value >= self.lo if lo_in else value > self.lo):
            return f"{self.describe()}, got {value}"
        if self.hi is not None and not (value <= self.hi if hi_in else value < self.hi):
            return f"{self.describe()}, got {value}"
        return None


def param(default: Any, *checks: Check) -> Any:
    """A ``Params`` field: its default and its constraints (:class:`Interval`, or any function
    of the value that returns what is wrong with it or None), checked by :class:`CheckedParams`.

    Examples
    --------
    >>> @dataclass(frozen=True)
    ... class Params(CheckedParams):
    ...     pop: int = param(50, Interval(1))  #: n_pop
    >>> Params(pop=0)
    Traceback (most recent call last):
    ...
    cbpp_opt.errors.InputError: param.pop: must be >= 1, got 0
    """
    return dataclasses.field(default=default, metadata={"checks": checks})


class CheckedParams:
    """Base of a method's frozen ``Params`` dataclass: one ``__post_init__`` checks every field's
    constraints (:func:`param`), then :meth:`relations`, and raises
    ``InputError("param.<field>", ...)`` for the first that fails, so that a bad value is bad input
    (exit 2), never an ``error`` result.

    A subclass that redeclares a field only to change its default keeps the base's constraints.
    """

    def __post_init__(self):
        for name, checks in _checks_of(type(self)).items():
            for check in checks:
                problem = check(getattr(self, name))
                if problem:
                    raise InputError(f"param.{name}", problem)
        for name, problem in self.relations():
            raise InputError(f"param.{name}", problem)

    def relations(self) -> Iterable[tuple[str, str]]:
        """``(field, what is wrong)`` for each broken rule between fields (none by default);
        runs after every field's own constraints hold. A check that has its own InputError (the
        parameters of a nested method, :func:`cbpp_opt.registry.nested_params`) may raise it."""
        return ()


_CHECKS: dict[type, dict[str, tuple[Check, ...]]] = {}


def _checks_of(cls: type) -> dict[str, tuple[Check, ...]]:
    """Each field's constraints: its own, else those of the nearest base class that declares it."""
    if cls not in _CHECKS:
        checks: dict[str, tuple[Check, ...]] = {}
        for klass in reversed(cls.__mro__):  # the most derived declaration wins
            if dataclasses.is_dataclass(klass):
                for f in dataclasses.fields(klass):
                    if f.metadata.get("checks"):
                        checks[f.name] = f.metadata["checks"]
        _CHECKS[cls] = {f.name: checks[f.name] for f in dataclasses.fields(cls) if f.name in checks}
    return _CHECKS[cls]
