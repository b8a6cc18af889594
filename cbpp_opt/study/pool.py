"""Where a study's runs go: this process (:class:`SerialPool`), local worker processes
(:class:`LocalPool`) or a Dask distributed cluster (:class:`DaskPool`).

The pools know nothing of studies: each maps a module-level function ``work`` over items and, where
a worker can die under an item, turns that item into ``failed(item, message)``. The runner passes
its safe execution of one run and its ``error`` row.
"""

from __future__ import annotations

import collections
import ctypes
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import uuid
from typing import Any, Callable, Iterator

from ..errors import InputError, one_line

#: seconds to wait for a Dask scheduler to answer
SCHEDULER_TIMEOUT = 5.0
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel SIGKILL this process when its parent dies (Linux ``PR_SET_PDEATHSIG``; a
    no-op elsewhere), and end now if the parent is already gone."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(ctypes.c_int(_PR_SET_PDEATHSIG), ctypes.c_ulong(signal.SIGKILL),
                       ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _worker_init(parent_pid: int, close_fds: tuple[int, ...] = ()) -> None:
    """Set up a worker process: it dies with its parent; Ctrl-C is the parent's to handle (it
    ends the workers); SIGTERM has its default action again (the command line's handler, which
    turns it into KeyboardInterrupt, is inherited over fork); the copy of the results store's lock
    inherited over fork is closed, so that only the study's own process holds it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent(parent_pid)
    for fd in close_fds:
        try:
            os.close(fd)
        except OSError:
            pass


def _worker_main(conn, parent_pid: int, close_fds: tuple[int, ...], work: Callable) -> None:
    """A worker process: items arrive on ``conn`` one at a time, ``work(item)`` goes back; None
    ends it."""
    _worker_init(parent_pid, close_fds)
    while True:
        try:
            item = conn.recv()
        except (EOFError, OSError):
            return
        if item is None:
            return
        conn.send(work(item))


def _death(exitcode: int | None) -> str:
    if exitcode is None:
        return "it ended without a result"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"killed by {name} (signal {-exitcode})"
    return f"exit status {exitcode}"


class LocalPool:
    """Worker processes that run ``work`` on one item at a time each (``jobs`` of them).

    A worker that dies while it holds an item (SIGKILL, the OOM killer, a crash in C code) takes
    only that item with it: the item is retried once in a fresh worker, and if that one dies too it
    gives ``failed(item, "worker process died: ...")`` (the study's ``error`` row); the other
    workers go on. Workers die with the study's process (:func:`_die_with_parent`), and
    :meth:`close` after an interrupt or an error kills them rather than waiting for their items.
    ``work`` must be a module-level function (it is sent to the workers).
    """

    def __init__(self, jobs: int, work: Callable[[Any], Any], failed: Callable[[Any, str], Any],
                 close_fds: tuple[int, ...] = ()):
        self.jobs = max(1, int(jobs))
        self.work, self.failed = work, failed
        self._ctx = multiprocessing.get_context()
        # only a forked worker has copies of this process's descriptors to close
        fork = self._ctx.get_start_method() == "fork"
        self.close_fds = tuple(fd for fd in close_fds if fd is not None) if fork else ()
        self._idle: list[tuple[Any, Any]] = []  # (connection, process)
        self._busy: dict[Any, tuple[Any, tuple[int, Any]]] = {}  # connection -> (process, item)
        self._all: list[Any] = []

    def _start(self):
        parent, child = self._ctx.Pipe(duplex=True)
        p = self._ctx.Process(target=_worker_main, args=(child, os.getpid(), self.close_fds, self.work),
                              name="cbpp-worker")  # not daemonic: a method may start processes
        p.start()
        child.close()
        self._all.append(p)
        return parent, p

    def _retire(self, conn, p) -> None:
        try:
            conn.close()
        except OSError:
            pass
        p.join(timeout=5)
        if p.is_alive():  # pragma: no cover - a dead worker that does not go
            p.kill()
            p.join(timeout=5)
        self._all = [q for q in self._all if q is not p]

    def map(self, items: list) -> Iterator[Any]:
        """``work(item)`` of every item (or ``failed(item, ...)``), as they finish."""
        queue = collections.deque(enumerate(items))
        died: dict[int, str] = {}  # item's index -> how its first worker died
        while queue or self._busy:
            while queue and len(self._busy) < self.jobs:
                reused = bool(self._idle)
                conn, p = self._idle.pop() if reused else self._start()
                job = queue.popleft()
                try:
                    if not p.is_alive():
                        raise BrokenPipeError
                    conn.send(job[1])
                except (BrokenPipeError, EOFError, OSError):
                    if reused:  # died idle, after an earlier item: this one never started
                        self._retire(conn, p)
                        queue.appendleft(job)
                        continue
                    self._busy[conn] = (p, job)  # a new worker that cannot start: a death
                    continue
                self._busy[conn] = (p, job)
            sentinels = {p.sentinel: conn for conn, (p, _) in self._busy.items()}
            ready = multiprocessing.connection.wait(list(self._busy) + list(sentinels))
            for conn in {c if c in self._busy else sentinels[c] for c in ready}:
                p, job = self._busy.pop(conn)
                out = None
                try:
                    if conn.poll():
                        out = conn.recv()
                except (EOFError, OSError):
                    out = None
                if out is not None:
                    self._idle.append((conn, p))
                    yield out
                    continue
                self._retire(conn, p)
                how = _death(p.exitcode)
                if job[0] in died:
                    yield self.failed(job[1], f"worker process died: {died[job[0]]}; retried "
                                              f"once in a fresh process, which died too: {how}")
                else:
                    died[job[0]] = how
                    queue.appendleft(job)  # once more, in a fresh worker

    def close(self, kill: bool = False) -> None:
        """End the workers: ask idle ones to stop, or (``kill``: after an interrupt or an error, or
        with runs still held) SIGKILL every one at once, without waiting for their runs."""
        procs = list(self._all)
        if kill or self._busy:
            for p in procs:
                try:
                    p.kill()
                except (OSError, ValueError, AttributeError):
                    pass
        else:
            for conn, _ in self._idle:
                try:
                    conn.send(None)
                except OSError:
                    pass
        for p in procs:
            p.join(timeout=2 if kill else 10)
            if p.is_alive():
                p.kill()
                p.join(timeout=2)
        for conn in [c for c, _ in self._idle] + list(self._busy):
            try:
                conn.close()
            except OSError:
                pass
        self._idle, self._busy, self._all = [], {}, []

    def __enter__(self) -> "LocalPool":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(kill=exc_type is not None)


class SerialPool:
    """``work`` in this process, one item after the other."""

    def __init__(self, work: Callable[[Any], Any]):
        self.work = work

    def map(self, items: list) -> Iterator[Any]:
        for item in items:
            yield self.work(item)

    def __enter__(self) -> "SerialPool":
        return self

    def __exit__(self, *exc) -> None:
        return None


class DaskPool:
    """``work`` on a Dask distributed cluster; connecting fails fast (:data:`SCHEDULER_TIMEOUT`)
    with an :class:`InputError` naming ``scheduler``. A task whose workers keep dying (Dask's
    ``KilledWorker``) gives ``failed(item, ...)``."""

    def __init__(self, address: str, work: Callable[[Any], Any],
                 failed: Callable[[Any, str], Any]):
        self.work, self.failed = work, failed
        try:
            from distributed import Client
        except ImportError:
            raise InputError("scheduler", "needs the 'distributed' package "
                                          "(pip install distributed)") from None
        _probe(address)
        try:
            self.client = Client(address, timeout=SCHEDULER_TIMEOUT)
        except Exception as exc:  # noqa: BLE001 - e.g. a server that is no Dask scheduler
            text = one_line(exc, 200) or type(exc).__name__
            raise InputError("scheduler", f"cannot connect to a Dask scheduler at {address!r}: "
                                          f"{text}") from None

    def map(self, items: list) -> Iterator[Any]:
        from distributed import as_completed as dask_completed

        tag = uuid.uuid4().hex[:8]
        futures = {self.client.submit(self.work, r, pure=False, key=f"cbpp-{tag}-{i}"): r
                   for i, r in enumerate(items)}
        try:
            for fut in dask_completed(list(futures)):
                try:
                    yield fut.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker and the like
                    yield self.failed(futures[fut], f"worker process died: {type(exc).__name__}: "
                                                   f"{one_line(exc)}")
        finally:
            self.client.cancel(list(futures))

    def __enter__(self) -> "DaskPool":
        return self

    def __exit__(self, *exc) -> None:
        self.client.close()


def _probe(address: str) -> None:
    """Fail at once on a TCP scheduler address that refuses connections or does not answer within
    :data:`SCHEDULER_TIMEOUT` (Dask's client would retry until its own timeout)."""
    import socket
    from urllib.parse import urlsplit

    if "://" not in address:
        address = "tcp://" + address
    parts = urlsplit(address)
    if parts.scheme not in ("tcp", "tls"):
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise InputError("scheduler", f"bad address {address!r}: {exc}") from None
    if not host:
        raise InputError("scheduler", f"bad address {address!r}: no host")
    try:
        socket.create_connection((host, port or 8786), timeout=SCHEDULER_TIMEOUT).close()
    except OSError as exc:
        text = exc.strerror or str(exc) or type(exc).__name__
        raise InputError("scheduler", f"cannot connect to {address!r}: {text}") from None


def make_pool(jobs: int, n_items: int, work: Callable[[Any], Any],
              failed: Callable[[Any, str], Any], close_fds: tuple[int, ...] = ()):
    """This process for ``jobs <= 1``, else :class:`LocalPool` with at most ``n_items`` workers
    (even for one item: a crash then takes only a worker)."""
    if jobs <= 1 or n_items < 1:
        return SerialPool(work)
    return LocalPool(min(jobs, n_items), work, failed, close_fds)
