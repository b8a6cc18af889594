"""The ``cbpp`` command line ([contract, section 6][contract-6]).

Exit status 0 on any result (``infeasible`` and ``error`` results included), 2 on bad input with
one line on stderr naming the problem, and nothing written at ``--out`` in that case; 130 with one
line after Ctrl-C or SIGTERM (a study's worker processes are ended, its finished runs kept); 141
when standard output is closed early (``cbpp methods | head -1``), without a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys

from . import __version__
from .console import (check_writable_file, drop_stdout, stdout_to_stderr, write_output_file,
                      write_stdout)
from .errors import InputError
from .evaluate import as_path, evaluate, infeasibility
from .runtime import interrupting
from .instance import load_instance, read_json
from . import atomicio, export as _export, maps as _maps
from .registry import get, methods, solve


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise InputError("usage", message)


def _param(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"--param takes KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cbpp", description="Constrained coverage-based path planning (cbpp-opt).")
    p.add_argument("--version", action="version", version=f"cbpp-opt {__version__}")
    # each sub-command names its own handler (set_defaults), so the commands that maps and export
    # add dispatch as these do
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("solve", help="solve one instance with one method; prints the result JSON")
    s.add_argument("instance", help="instance JSON file (docs/contract.md, section 4)")
    s.add_argument("--method", required=True, help="method name (see 'cbpp methods')")
    s.add_argument("--seed", type=int, default=None)
    s.add_argument("--time-limit", type=float, default=None, metavar="S")
    s.add_argument("--param", type=_param, action="append", default=[], metavar="KEY=VALUE")
    s.add_argument("--out", default=None, metavar="RESULT.json")
    s.set_defaults(handler=_cmd_solve)

    e = sub.add_parser("evaluate", help="score a path: coverage, length, smoothness, feasible")
    e.add_argument("instance")
    e.add_argument("path", help="JSON list of [x, y] points")
    e.set_defaults(handler=_cmd_evaluate)

    c = sub.add_parser("compare", help="run a study: every method on every instance, CSV + report")
    c.add_argument("--instances", nargs="+", default=None, metavar="FILE_OR_DIR",
                   help="instance files or folders (default: data/paper)")
    c.add_argument("--methods", default=None, help="comma-separated method names (default: the default study "
                   "methods, MethodSpec.in_default_study)")
    c.add_argument("--seeds", type=int, default=None, help="seeds per stochastic method (default 3)")
    c.add_argument("--time-limit", type=float, default=None, metavar="S", help="per run")
    c.add_argument("--out", default=None, metavar="DIR", help="default: reports/latest")
    c.add_argument("--jobs", type=int, default=None, help="local processes (default: all cores)")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask distributed scheduler, e.g. tcp://HOST:8786")
    c.add_argument("--config", default=None, metavar="FILE", help="study description (TOML)")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(handler=_cmd_compare)

    m = sub.add_parser("methods", help="list the methods and what each solves")
    m.add_argument("--json", action="store_true", help="machine-readable output")
    m.set_defaults(handler=_cmd_methods)
    _maps.add_parsers(sub)
    _export.add_parsers(sub)
    return p


def _cmd_solve(args) -> int:
    instance = load_instance(args.instance)
    get(args.method)
    params = dict(args.param)
    if args.out is not None:
        check_writable_file(args.out)
    with stdout_to_stderr():
        result = solve(instance, args.method, seed=args.seed, time_limit=args.time_limit,
                       params=params)
    text = result.to_json()
    if args.out is not None:
        write_output_file(args.out, text + "\n")
    write_stdout(text + "\n")
    return 0


def _cmd_evaluate(args) -> int:
    instance = load_instance(args.instance)
    pts = as_path(read_json(args.path, "path"))
    metrics = evaluate(instance, pts)
    write_stdout(json.dumps(metrics.to_dict()) + "\n")
    if not metrics.feasible:  # stdout stays the contract's four fields; why, on stderr
        print(f"cbpp: infeasible: {'; '.join(w for _, w in infeasibility(instance, pts))}",
              file=sys.stderr)
    return 0


def _cmd_compare(args) -> int:
    from .study.config import load_study, make_study

    methods = None
    if args.methods is not None:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        if not methods:
            raise InputError("methods", f"names no method, got {args.methods!r} (comma-separated "
                                        "names, see 'cbpp methods'; leave it out for all)")
    overrides = {"instances": args.instances, "seeds": args.seeds, "time_limit": args.time_limit,
                 "out": args.out, "methods": methods}
    if args.jobs is not None and args.jobs < 1:
        raise InputError("jobs", f"must be at least 1, got {args.jobs}")
    if args.scheduler is not None and not args.scheduler.strip():
        raise InputError("scheduler", "must be an address such as tcp://HOST:8786")
    if args.config:
        study = load_study(args.config, **overrides)
    else:
        study = make_study({k: v for k, v in overrides.items() if v is not None}, prefix="")
    with stdout_to_stderr():
        csv_path, report = _run_compare(study, args)
    write_stdout(f"results: {csv_path}\nreport:  {report}\n")
    return 0


def _run_compare(study, args):
    from .study.runner import run_study
    from .study.report import write_report

    if study.protocol == "paper":
        from .study.store import read_results
        from .study.protocol import protocol_options, protocol_sections, run_paper_protocol

        csv_path, notes = run_paper_protocol(study, protocol_options(study.paper), jobs=args.jobs,
                                             scheduler=args.scheduler,
                                             progress=not args.no_progress)
        extra = protocol_sections(read_results(csv_path), notes)
        report = write_report(csv_path.parent, title="cbpp compare: the paper's protocol",
                              extra=extra)
    else:
        csv_path = run_study(study, jobs=args.jobs, scheduler=args.scheduler,
                             progress=not args.no_progress)
        report = write_report(csv_path.parent)
    return csv_path, report


def _cmd_methods(args) -> int:
    rows = [{"name": m.name, "problem": m.problem if m.problem == "any-angle"
             else f"lattice {'/'.join(map(str, m.moves))}", "exact": m.exact, "bound": m.is_bound,
             "summary": m.summary}
            for m in methods()]
    if args.json:
        write_stdout(json.dumps(rows) + "\n")
        return 0
    width = max(len(r["name"]) for r in rows)
    lines = []
    for r in rows:  # a bound method is neither exact nor a heuristic planner
        kind = f"{r['problem']}, {'exact' if r['exact'] else 'bound' if r['bound'] else 'heuristic'}"
        lines.append(f"{r['name']:<{width}}  {kind:<24}  {r['summary']}\n")
    write_stdout("".join(lines))
    return 0


@interrupting
def _interrupt(signum, frame):
    """SIGTERM handled as Ctrl-C: the study ends its workers and keeps its finished runs."""
    raise KeyboardInterrupt


#: seconds a SIGTERM waits for the clean stop before the process ends anyway (the main thread may
#: be inside a long C call, e.g. a MILP solve, where Python runs no signal handler)
SIGTERM_GRACE = 10.0


def _sigterm_watchdog(read_fd: int) -> None:
    """Force the exit a SIGTERM asked for if the clean stop does not come in time: Python's own
    C-level handler writes the signal number to the wakeup file descriptor at once, even while the
    main thread is stuck in C code. Finished runs are safe in the results database, the folder's
    lock goes with the process and the workers die with it."""
    import time

    while True:
        try:
            data = os.read(read_fd, 64)
        except OSError:
            data = b""
        if not data:
            os.close(read_fd)
            return
        if signal.SIGTERM in data:
            time.sleep(SIGTERM_GRACE)
            try:
                print("cbpp: interrupted (forced)", file=sys.stderr, flush=True)
            finally:
                os._exit(130)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    try:
        old = signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:  # not the main thread (embedded use): leave signals alone
        yield
        return
    wake = None
    try:
        import threading

        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            wake = (signal.set_wakeup_fd(w, warn_on_full_buffer=False), r, w)
        except (ValueError, OSError):
            os.close(r)
            os.close(w)
        else:
            threading.Thread(target=_sigterm_watchdog, args=(r,), daemon=True,
                             name="cbpp-sigterm").start()
        yield
    finally:
        if wake is not None:
            signal.set_wakeup_fd(wake[0])
            os.close(wake[2])  # the watchdog reads EOF and ends
        signal.signal(signal.SIGTERM, old)


def _stdout_gone() -> int:
    """Standard output was closed by its reader (``| head``): no traceback, and none again when
    Python flushes stdout at exit."""
    drop_stdout()
    return 141  # as a command killed by SIGPIPE


def main(argv: list[str] | None = None) -> int:
    try:  # (the descriptors given, before the program opens its own: --out /dev/fd/N)
        with atomicio.given_descriptors(), _sigterm_as_interrupt():
            args = _parser().parse_args(argv)
            code = args.handler(args)
            sys.stdout.flush()
            return code
    except InputError as exc:
        print(f"cbpp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cbpp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return _stdout_gone()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
