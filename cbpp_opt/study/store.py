"""The results store of a study: ``results.sqlite`` (the truth) and its exports.

A study folder (``--out``) holds:

- ``results.sqlite``: every finished run, keyed by :func:`run_key`; its row and its history are
  written in one SQLite transaction (``synchronous = FULL``), so neither is ever kept without the
  other, and a kill at any moment (SIGINT, SIGTERM, SIGKILL, a full disk) loses at most the run
  that was being written;
- ``results.csv``: the user's export of the same rows ([contract, section 5][contract-5] fields,
  then the study's; inside the program a row is a typed :class:`RunRecord`, which becomes strings
  only here), rewritten atomically when the store opens and closes and appended one row per finished
  run in between, so a kill can cut at most its last line, which the next open repairs and
  :func:`read_results` skips;
- ``histories.jsonl.gz`` (the GAs' per-generation records, one gzip member per run, appended before
  the run's row is committed) and ``instances.json`` (the instance variants, for the plots):
  exports, rewritten atomically from the database when the store opens and closes;
- ``skipped.json`` (:func:`cbpp_opt.study.runner.save_skipped`), written through the store;
- ``.lock``: an exclusive ``flock`` held by the one process writing the folder, so a second
  ``cbpp compare`` on the same ``--out`` is refused with one line. The kernel releases the lock
  when its holder ends, however it ends, so a killed study never wedges the folder.

A folder from before the database (``results.csv`` alone, possibly with other columns, e.g. without
``solved_as``: missing columns are left empty) is imported on first use: its complete records count
as done; a record cut short by a kill (a last line without its newline, or with too few columns)
is dropped and its run queued again. A damaged database is moved aside with a one-line warning and
rebuilt from the exports; a damaged export is rebuilt from the database. A full disk is an
:class:`~cbpp_opt.errors.InputError` naming ``out``: every run finished before it is kept.

Run identity (:func:`run_key`): the instance variant (its name, budgets, the short hash of the
study's instance file and the hash of the variant's content, :func:`content_hash`), the method,
seed, the parameters and time limit as given, and the *resolved* parameters (the method's
``Params`` with its defaults filled in), the resolved time limit and the package version. Editing
an instance, a method's defaults or upgrading cbpp-opt therefore reruns what it changes; a rerun of
the same run as given (same :func:`run_slot`) replaces the row of the older resolution, so
``results.csv`` never holds two rows of one run.
"""

from __future__ import annotations

import csv
import gzip
import hashlib
import io
import json
import os
import sqlite3
import time
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomicio import atomic_write
from ..errors import InputError
from ..errors import warn as _warn  # (``warn`` is a parameter name here)
from ..instance import Instance, instance_from_dict
from ..result import CSV_FIELDS, Result

try:  # POSIX; elsewhere the folder is not locked
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

#: columns of results.csv: [contract, section 5][contract-5] fields, then the study's own
#: (``solved_as``: "4-move restriction" when a 4-move method solved an 8-move instance's 4-move
#: restriction, the row's figures being the 8-move instance's; empty otherwise;
#: ``instance_hash``: the first 10 hex digits of :func:`content_hash` of the study's instance as
#: read from its file, before sweeps: two instances of one name tell apart by it)
STUDY_FIELDS = ("key", "instance_hash", "phase", "n_l", "eps_s_sweep", "width", "height", "cells",
                "moves", "solved_as", "fov", "eps_length", "eps_smoothness", "d_min", "optimum",
                "gap_kind", "method_gap", "sweep")
RESULT_FIELDS = CSV_FIELDS + STUDY_FIELDS
#: length of the ``instance_hash`` column
SHORT_HASH = 10
DB_NAME, CSV_NAME, HIST_NAME, INST_NAME, LOCK_NAME = (
    "results.sqlite", "results.csv", "histories.jsonl.gz", "instances.json", ".lock")
_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (seq INTEGER PRIMARY KEY AUTOINCREMENT, key TEXT UNIQUE NOT NULL,
                                 slot TEXT NOT NULL, row TEXT NOT NULL, history BLOB);
CREATE INDEX IF NOT EXISTS runs_slot ON runs (slot);
CREATE TABLE IF NOT EXISTS instances (variant TEXT PRIMARY KEY, data TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
"""
#: SQLite errors that mean "this file is no (longer a) database", as opposed to a full disk, a
#: permission problem or a lock: only these move the database aside
_DAMAGED = ("SQLITE_NOTADB", "SQLITE_CORRUPT")


# --- identity -------------------------------------------------------------------------------------

def content_hash(inst: Instance) -> str:
    """SHA-256 (hex) of an instance's canonical content: weights (as float64, whether the file gave
    them or a pattern), S, G, fov, budgets, moves, ``geo``, ``no_fly`` and ``min_leg`` where set; not its name.
    Equal content, equal hash; an edited weight, budget or zone changes it."""
    head = {"shape": list(inst.weights.shape), "start": list(inst.start), "goal": list(inst.goal),
            "fov": int(inst.fov), "moves": int(inst.moves),
            "eps_length": float(inst.eps_length).hex(),
            "eps_smoothness": float(inst.eps_smoothness).hex()}
    if getattr(inst, "geo", None):  # the map's placement is content too ([contract, section 7][contract-7])
        head["geo"] = inst.geo
    if inst.no_fly:  # the zones are content ([contract, section 8][contract-8]); none: the hash of before
        head["no_fly"] = [list(c) for c in inst.no_fly]
    if getattr(inst, "min_leg", 0.0):  # the shortest leg is content; 0: the hash of before
        head["min_leg"] = float(inst.min_leg).hex()
    h = hashlib.sha256(json.dumps(head, sort_keys=True).encode("utf-8"))
    h.update(b"\0")
    h.update((np.ascontiguousarray(inst.weights, dtype="<f8") + 0.0).tobytes())  # +0.0: no -0.0
    return h.hexdigest()


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=repr)


def run_key(variant: str, method: str, seed, params: dict, time_limit, resolved: Any = None) -> str:
    """The identity of one run: the instance variant (a JSON list, first element of the key), the
    method, seed, parameters and time limit as given, then ``resolved``: what they resolve to (the
    method's parameters with defaults, the time limit, the package version), see
    :func:`cbpp_opt.study.runner.resolve`."""
    return _canonical([json.loads(variant), method, seed, params, time_limit, resolved])


def run_slot(key: str) -> str:
    """The run as given (:func:`run_key` without its resolution): a newer resolution of the same
    slot replaces the older row. A key of another format is its own slot."""
    try:
        parts = json.loads(key)
    except ValueError:
        return key
    if isinstance(parts, list) and len(parts) == 6:
        return _canonical(parts[:5])
    return key


def legacy_key(key: str) -> str | None:
    """The key the same run had before run identity came from content (cbpp-opt 0.1: variant =
    name and budgets only; no resolution): such a row of an older folder is replaced when the run
    is done again, so that an upgraded folder holds one row per run."""
    try:
        parts = json.loads(key)
    except ValueError:
        return None
    if not (isinstance(parts, list) and len(parts) == 6 and isinstance(parts[0], list)):
        return None
    return _canonical([parts[0][:3], *parts[1:5]])


def variant_of(key: str) -> str | None:
    """The instance variant of a run key (its first element), or None for a malformed key."""
    try:
        parts = json.loads(key)
        return json.dumps(parts[0]) if isinstance(parts, list) and parts else None
    except (ValueError, TypeError):
        return None


# --- the record of one run --------------------------------------------------------------------

@dataclass(frozen=True)
class RunRecord:
    """One finished run of a study, typed: a row of results.csv (:data:`RESULT_FIELDS`) before it
    becomes strings, which it does only where it is written (:meth:`csv_row`) and read back
    (:meth:`from_csv_row`).

    ``result`` is the run's :class:`~cbpp_opt.result.Result` as the method gave it: the
    [contract, section 5][contract-5] columns, its own ``gap`` (column ``method_gap``: an exact
    solver's bound against its incumbent) and its ``history`` (the GAs' per-generation records,
    ``histories.jsonl.gz``). The run's and its instance variant's columns follow
    (:data:`STUDY_FIELDS`; ``eps_s_sweep`` is the swept ``eps_s``, ``sweep`` the swept method
    parameters); ``optimum``, ``gap_kind`` and ``gap`` are the study's reference and gap (column
    ``gap``), which the runner sets (:mod:`cbpp_opt.study.runner`, "Gap columns"). """

    result: Result
    key: str
    instance_hash: str
    phase: int
    n_l: float | None
    eps_s_sweep: float | None
    width: int
    height: int
    moves: int
    solved_as: str
    fov: int
    eps_length: float
    eps_smoothness: float
    d_min: float
    sweep: dict = field(default_factory=dict)
    optimum: float | None = None
    gap_kind: str = ""
    gap: float | None = None

    @property
    def cells(self) -> int:
        return self.width * self.height

    @property
    def history(self) -> list[dict] | None:
        return self.result.history

    def csv_row(self) -> dict[str, str]:
        """The row of results.csv, every cell a string: the result's (:meth:`Result.csv_row`,
        whose ``gap`` is the study's here and the method's own in ``method_gap``), then the
        study's columns (``sweep`` as JSON with sorted keys); ``None`` is an empty cell."""
        row: dict[str, Any] = self.result.csv_row()
        row.update({k: getattr(self, k) for k in STUDY_FIELDS if k not in ("method_gap", "sweep")})
        row.update(gap=self.gap, method_gap=self.result.gap,
                   sweep=json.dumps(self.sweep, sort_keys=True))
        return {k: _cell(row[k]) for k in RESULT_FIELDS}

    @classmethod
    def from_csv_row(cls, row: Mapping[str, str],
                     history: list[dict] | None = None) -> "RunRecord":
        """The record of a row of results.csv as :meth:`csv_row` writes it (``history`` from
        ``histories.jsonl.gz``, which the row does not hold).

        Raises
        ------
        KeyError, ValueError
            A column is missing, or a cell is not of its column's type (a foreign row).
        """
        num = lambda k: None if row[k] == "" else float(row[k])  # noqa: E731
        result = Result(instance=row["instance"], method=row["method"], status=row["status"],
                        path=json.loads(row["path"]) if row["path"] else None,
                        coverage=num("coverage"), length=num("length"),
                        smoothness=num("smoothness"), feasible=_flag(row["feasible"]),
                        bound=num("bound"), gap=num("method_gap"),
                        runtime_s=float(row["runtime_s"]),
                        seed=None if row["seed"] == "" else int(row["seed"]), rise=num("rise"),
                        params=json.loads(row["params"]) if row["params"] else {},
                        message=row["message"] or None, history=history)
        return cls(result=result, key=row["key"], instance_hash=row["instance_hash"],
                   phase=int(row["phase"]), n_l=num("n_l"), eps_s_sweep=num("eps_s_sweep"),
                   width=int(row["width"]), height=int(row["height"]), moves=int(row["moves"]),
                   solved_as=row["solved_as"], fov=int(row["fov"]),
                   eps_length=float(row["eps_length"]),
                   eps_smoothness=float(row["eps_smoothness"]), d_min=float(row["d_min"]),
                   sweep=json.loads(row["sweep"]) if row["sweep"] else {}, optimum=num("optimum"),
                   gap_kind=row["gap_kind"], gap=num("gap"))


def _flag(text: str) -> bool:
    if text not in ("True", "False"):
        raise ValueError(f"feasible must be True or False, got {text!r}")
    return text == "True"


# --- small helpers ------------------------------------------------------------------------------

def _errname(exc: BaseException) -> str:
    return getattr(exc, "sqlite_errorname", "") or ""


def _is_damage(exc: BaseException) -> bool:
    text = str(exc).lower()
    return (_errname(exc) in _DAMAGED or "not a database" in text or "malformed" in text
            or "quick_check" in text)


def _disk_error(exc: BaseException, what: Path) -> InputError:
    text = getattr(exc, "strerror", None) or str(exc)
    return InputError("out", f"cannot write {str(what)!r}: {text} (every finished run is kept; "
                             "free space and run again to resume)")


def _aside(path: Path) -> Path:
    """A free name beside ``path`` for a damaged file."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for i in range(1000):
        p = path.with_name(f"{path.name}.damaged-{stamp}" + (f"-{i}" if i else ""))
        if not p.exists():
            return p
    return path.with_name(f"{path.name}.damaged-{stamp}-{os.getpid()}")


def _csv_records(path: Path, warn: bool = True) -> tuple[list[str], list[list[str]], int] | None:
    """Header, complete records and the number of records left out of a CSV file; None when it is
    missing or unreadable. A record cut short by a kill (the file does not end with a newline, or a
    record has another number of fields than the header) is left out."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        if warn:
            _warn(f"{path} cannot be read ({exc.strerror or exc}); its rows are ignored")
        return None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        if warn:
            _warn(f"{path} is not UTF-8 text (byte {exc.start}); its rows are ignored")
        return None
    try:
        records = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        if warn:
            _warn(f"{path} is not CSV ({exc}); its rows are ignored")
        return None
    if not records:
        return [], [], 0
    header = records[0]
    body = [r for r in records[1:] if r]  # csv gives [] for a blank line
    cut = 0
    if body and not text.endswith(("\n", "\r")):  # the last record was being written
        body, cut = body[:-1], 1
    good = [r for r in body if len(r) == len(header)]
    return header, good, cut + len(body) - len(good)


def read_csv_records(path: Path) -> list[dict]:
    """The complete records of a results.csv as rows of :data:`RESULT_FIELDS` (a column the file
    lacks is empty, one it has beyond them is dropped); records without a key are left out."""
    got = _csv_records(path)
    return [] if got is None else _as_rows(got)


def _as_rows(got) -> list[dict]:
    header, records = got[0], got[1]
    if "key" not in header:
        return []
    rows = []
    for rec in records:
        row = dict(zip(header, rec))
        if row.get("key"):
            rows.append({k: row.get(k, "") for k in RESULT_FIELDS})
    return rows


def _read_history_export(path: Path, warn: bool = True) -> dict[str, list]:
    """histories.jsonl.gz, tolerant of a damaged end (a kill while it was written): the records
    before the damage are kept; a later record of a key wins."""
    out: dict[str, list] = {}
    if not path.exists():
        return out
    try:
        with gzip.open(path, "rt", encoding="utf-8") as fh:
            for line in fh:
                if line.strip():
                    d = json.loads(line)
                    out[d["key"]] = d["history"]
    except (OSError, EOFError, ValueError, KeyError, TypeError, UnicodeDecodeError, zlib.error):
        if warn:
            _warn(f"{path} is damaged; the {len(out)} histories before the damage are kept")
    return out


def _read_instance_export(path: Path, warn: bool = True) -> dict[str, dict]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}
    except (OSError, ValueError, UnicodeDecodeError):
        if warn:
            _warn(f"{path} is damaged; it is rebuilt from the study")
        return {}
    return data if isinstance(data, dict) else {}


def _pack(history) -> bytes | None:
    return None if not history else gzip.compress(json.dumps(history).encode("utf-8"), mtime=0)


def _unpack(blob: bytes | None):
    return None if blob is None else json.loads(gzip.decompress(blob).decode("utf-8"))


def _cell(v: Any) -> str:
    return "" if v is None else str(v)


# --- the store ------------------------------------------------------------------------------------

class ResultsStore:
    """The one writer of a study folder (module docstring). Use as a context manager, or call
    :meth:`close`: it writes the exports and releases the lock.

    Raises
    ------
    InputError
        (field ``out``) when ``out`` is not a folder that can be written, or another process holds
        its lock.
    """

    def __init__(self, out: str | os.PathLike):
        self.out = Path(out)
        self.path = self.out / CSV_NAME
        self._db: sqlite3.Connection | None = None
        self._csv = None
        self._lock = None
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise InputError("out", f"{str(self.out)!r} is not a folder (a file is in the way)") from None
        except OSError as exc:
            raise InputError("out", f"cannot create {str(self.out)!r}: {exc.strerror or exc}") from None
        self._lock = self._acquire()
        try:
            self._db = self._open()
            self._rows: dict[str, dict[str, str]] = {}  # key -> its cells, as the exports hold them
            self._slots: dict[str, str] = {}
            for key, slot, row in self._db.execute("SELECT key, slot, row FROM runs ORDER BY seq"):
                self._rows[key] = json.loads(row)
                self._slots[slot] = key
            self._export_all()  # repairs a cut, foreign or missing export
        except BaseException:
            self.close(export=False)
            raise

    # --- what is stored ---------------------------------------------------------------------------

    @property
    def records(self) -> list[RunRecord]:
        """Every stored run as a :class:`RunRecord` (without its history: :func:`read_histories`),
        in the order stored. A row that reads as no record (a foreign row of an imported
        results.csv) is left out here; the exports keep it as it is."""
        out = []
        for row in self._rows.values():
            try:
                out.append(RunRecord.from_csv_row(row))
            except (KeyError, ValueError, TypeError):
                continue
        return out

    @property
    def done(self):
        """The keys of the stored runs."""
        return self._rows.keys()

    @property
    def lock_fd(self) -> int | None:
        """File descriptor of the lock (worker processes close their inherited copy)."""
        return None if self._lock is None else self._lock.fileno()

    @property
    def closed(self) -> bool:
        return self._db is None

    # --- lock and database ------------------------------------------------------------------------

    def _acquire(self):
        if fcntl is None:  # pragma: no cover - no flock on this platform
            return None
        try:
            fh = open(self.out / LOCK_NAME, "a+", encoding="utf-8")
        except OSError as exc:
            raise InputError("out", f"cannot write in {str(self.out)!r}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                fh.seek(0)
                holder = fh.read().strip()[:80] or "another process"
            except (OSError, UnicodeDecodeError):
                holder = "another process"
            fh.close()
            raise InputError("out", f"{str(self.out)!r} is in use by another study ({holder}); "
                                    "wait for it to end or use another --out") from None
        except OSError as exc:  # e.g. a file system without locks
            fh.close()
            raise InputError("out", f"cannot lock {str(self.out / LOCK_NAME)!r}: "
                                    f"{exc.strerror or exc}") from None
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(f"pid {os.getpid()}\n")
            fh.flush()
        except OSError:  # only informative; the flock is what counts
            pass
        return fh

    def _connect(self, db_path: Path) -> sqlite3.Connection:
        db = sqlite3.connect(db_path, isolation_level=None, timeout=30)
        try:
            db.execute("PRAGMA synchronous=FULL")
            db.execute("PRAGMA journal_mode=DELETE")
            check = db.execute("PRAGMA quick_check").fetchone()
            if not check or check[0] != "ok":
                raise sqlite3.DatabaseError(f"quick_check: {check[0] if check else 'no answer'}")
            db.executescript(_SCHEMA)
            cols = {r[1] for r in db.execute("PRAGMA table_info(runs)")}
            if not {"key", "slot", "row", "history"} <= cols:
                raise sqlite3.DatabaseError("malformed: not a cbpp results database")
        except BaseException:
            db.close()
            raise
        return db

    def _open(self) -> sqlite3.Connection:
        db_path = self.out / DB_NAME
        try:
            db = self._connect(db_path)
        except sqlite3.DatabaseError as exc:
            if not _is_damage(exc):
                raise _disk_error(exc, db_path) from None
            aside = _aside(db_path)
            try:
                os.replace(db_path, aside)
                for suffix in ("-journal", "-wal", "-shm"):  # never replay them onto the new file
                    side = db_path.with_name(db_path.name + suffix)
                    if side.exists():
                        os.replace(side, aside.with_name(aside.name + suffix))
            except OSError as err:
                raise _disk_error(err, db_path) from None
            _warn(f"{db_path} is damaged ({exc}); moved to {aside.name}, rebuilt from {CSV_NAME}")
            try:
                db = self._connect(db_path)
            except sqlite3.DatabaseError as err:
                raise _disk_error(err, db_path) from None
        try:
            if db.execute("SELECT value FROM meta WHERE name = 'imported'").fetchone() is None:
                self._import_exports(db)
        except sqlite3.DatabaseError as exc:
            db.close()
            raise _disk_error(exc, db_path) from None
        return db

    def _import_exports(self, db: sqlite3.Connection) -> None:
        """Rows, histories and instances of the export files (a folder from before the database,
        or a database rebuilt), in one transaction that also marks the import done."""
        got = _csv_records(self.path)
        if self.path.exists() and (got is None or (got[0] and "key" not in got[0])):
            # unreadable, or no results file of a study: keep it, never overwrite it
            aside = _aside(self.path)
            try:
                os.replace(self.path, aside)
            except OSError as exc:
                raise _disk_error(exc, self.path) from None
            _warn(f"{self.path} holds no study rows that can be read; moved to {aside.name}")
            got = None
        rows = _as_rows(got) if got is not None else []
        if got is not None and got[2]:
            _warn(f"{self.path}: {got[2]} record(s) cut short (a kill while writing) left out; "
                  "their runs are queued again")
        hist = _read_history_export(self.out / HIST_NAME) if rows else {}
        inst = _read_instance_export(self.out / INST_NAME)
        with db:
            db.execute("BEGIN IMMEDIATE")
            for r in rows:
                slot = run_slot(r["key"])
                db.execute("DELETE FROM runs WHERE slot = ? AND key != ?", (slot, r["key"]))
                db.execute("INSERT OR IGNORE INTO runs (key, slot, row, history) VALUES (?, ?, ?, ?)",
                           (r["key"], slot, json.dumps(r), _pack(hist.get(r["key"]))))
            db.executemany("INSERT OR REPLACE INTO instances VALUES (?, ?)",
                           [(k, json.dumps(v)) for k, v in inst.items() if isinstance(v, dict)])
            db.execute("INSERT OR REPLACE INTO meta VALUES ('imported', ?)", (str(len(rows)),))
            db.execute("INSERT OR REPLACE INTO meta VALUES ('schema', '1')")

    def _need_open(self) -> sqlite3.Connection:
        if self._db is None:
            raise InputError("out", f"the results store of {str(self.out)!r} is closed")
        return self._db

    # --- writing ----------------------------------------------------------------------------------

    def append(self, record: RunRecord) -> None:
        """Store one finished run: its history first in the export (so that a row of the CSV always
        has its history there too), then row and history in one transaction, then the CSV line.
        A row of the same :func:`run_slot` and another key (an older resolution) is replaced."""
        db = self._need_open()
        history = record.history
        clean = record.csv_row()
        key = record.key
        slot = run_slot(key)
        if history:
            try:
                with gzip.open(self.out / HIST_NAME, "at", encoding="utf-8", compresslevel=6) as fh:
                    fh.write(json.dumps({"key": key, "history": history}) + "\n")
            except OSError as exc:
                raise _disk_error(exc, self.out / HIST_NAME) from None
        legacy = legacy_key(key)
        stale = [legacy] if legacy is not None and legacy in self._rows else []
        try:
            with db:
                db.execute("BEGIN IMMEDIATE")
                db.execute("DELETE FROM runs WHERE slot = ? AND key != ?", (slot, key))
                db.executemany("DELETE FROM runs WHERE key = ?", [(k,) for k in stale])
                db.execute("INSERT INTO runs (key, slot, row, history) VALUES (?, ?, ?, ?) "
                           "ON CONFLICT (key) DO UPDATE SET slot = excluded.slot, "
                           "row = excluded.row, history = excluded.history",
                           (key, slot, json.dumps(clean), _pack(history)))
        except sqlite3.Error as exc:
            raise _disk_error(exc, self.out / DB_NAME) from None
        old = self._slots.get(slot)
        rewrite = key in self._rows  # the same run again: its line changes in place
        for k in ([old] if old is not None and old != key else []) + stale:
            self._rows.pop(k, None)
            self._slots.pop(run_slot(k), None)
        self._rows[key] = clean
        self._slots[slot] = key
        if rewrite:
            self._export_csv()
        else:  # a replaced older row stays in the file until it is rewritten (at close; the
            self._append_csv(clean)  # reader keeps the last row of a run)

    def update_rows(self, records: list[RunRecord]) -> int:
        """Replace the rows of runs already stored (same keys) whose cells changed, their histories
        kept: one transaction, then one export of results.csv. Returns how many rows changed.
        Records of keys not stored are ignored."""
        changed = [(r.key, r.csv_row()) for r in records if r.key in self._rows]
        changed = [(k, row) for k, row in changed if row != self._rows[k]]
        if not changed:
            return 0
        db = self._need_open()
        try:
            with db:
                db.execute("BEGIN IMMEDIATE")
                db.executemany("UPDATE runs SET row = ? WHERE key = ?",
                               [(json.dumps(row), k) for k, row in changed])
        except sqlite3.Error as exc:
            raise _disk_error(exc, self.out / DB_NAME) from None
        for k, row in changed:
            self._rows[k] = row
        self._export_csv()
        return len(changed)

    def _append_csv(self, clean: dict) -> None:
        try:
            if self._csv is None:
                self._csv = open(self.path, "a", newline="", encoding="utf-8")
            w = csv.DictWriter(self._csv, fieldnames=RESULT_FIELDS, lineterminator="\n")
            w.writerow(clean)
            self._csv.flush()
        except OSError as exc:
            self._drop_csv()
            raise _disk_error(exc, self.path) from None

    def _drop_csv(self) -> None:
        """Close the appending handle; what it could not write is in the database anyway."""
        if self._csv is not None:
            fh, self._csv = self._csv, None
            try:
                fh.close()
            except OSError:
                try:  # the buffer would be flushed again: drop it with the descriptor
                    os.close(fh.fileno())
                except (OSError, ValueError):
                    pass

    def save_instances(self, variants: dict[str, dict]) -> None:
        """Record the instance variants of a study (the plots draw their weights)."""
        db = self._need_open()
        try:
            with db:
                db.execute("BEGIN IMMEDIATE")
                db.executemany("INSERT OR REPLACE INTO instances VALUES (?, ?)",
                               [(k, json.dumps(v)) for k, v in variants.items()])
        except sqlite3.Error as exc:
            raise _disk_error(exc, self.out / DB_NAME) from None
        self._export_instances()

    def write_text(self, name: str, text: str) -> None:
        """Write an export file of the folder atomically (only the lock holder writes the folder)."""
        self._need_open()
        try:
            atomic_write(self.out / name, text)
        except OSError as exc:
            raise _disk_error(exc, self.out / name) from None

    # --- exports ----------------------------------------------------------------------------------

    def _export_all(self) -> None:
        self._export_csv()
        self._export_instances()
        self._export_histories()

    def _export_csv(self) -> None:
        self._drop_csv()
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=RESULT_FIELDS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(self._rows.values())
        self.write_text(CSV_NAME, buf.getvalue())

    def _export_instances(self) -> None:
        data = {k: json.loads(v) for k, v in self._need_open().execute(
            "SELECT variant, data FROM instances ORDER BY variant")}
        if data or (self.out / INST_NAME).exists():
            self.write_text(INST_NAME, json.dumps(data))

    def _export_histories(self) -> None:
        db = self._need_open()
        path = self.out / HIST_NAME
        (n,) = db.execute("SELECT count(*) FROM runs WHERE history IS NOT NULL").fetchone()
        if n == 0 and not path.exists():
            return
        def write(raw) -> None:
            with gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=6, mtime=0) as gz:
                for key, blob in db.execute("SELECT key, history FROM runs "
                                            "WHERE history IS NOT NULL ORDER BY seq"):
                    line = json.dumps({"key": key, "history": _unpack(blob)}) + "\n"
                    gz.write(line.encode("utf-8"))

        try:
            atomic_write(path, write)
        except OSError as exc:
            raise _disk_error(exc, path) from None

    def close(self, export: bool = True) -> None:
        """Write the exports (unless ``export`` is false), close the database, release the lock."""
        try:
            if export and self._db is not None:
                self._export_all()
        finally:
            self._drop_csv()
            if self._db is not None:
                self._db.close()
                self._db = None
            if self._lock is not None:
                self._lock.close()  # releases the flock
                self._lock = None

    def __enter__(self) -> "ResultsStore":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # on a full disk (InputError) the exports would fail again; an interrupt still writes them
        self.close(export=exc_type is None or issubclass(exc_type, KeyboardInterrupt))


# --- readers (report, plots, protocol): no lock; the database when there is a sound one -------------

def _db_rows(out: Path, query: str):
    db_path = out / DB_NAME
    if not db_path.exists():
        return None
    try:
        db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True, timeout=10)
        try:
            return db.execute(query).fetchall()
        finally:
            db.close()
    except sqlite3.Error:
        return None  # damaged or busy: the exports are complete up to the last finished run


def read_instances(out: str | os.PathLike) -> dict[str, Instance]:
    """The instance variants of a study folder (variant key -> :class:`Instance`); an entry that
    does not validate is left out."""
    out = Path(out)
    rows = _db_rows(out, "SELECT variant, data FROM instances")
    if rows:
        data = {}
        for k, v in rows:
            try:
                data[k] = json.loads(v)
            except ValueError:
                continue
    else:
        data = _read_instance_export(out / INST_NAME)
    got = {}
    for k, v in data.items():
        try:
            got[k] = instance_from_dict(v)
        except (InputError, TypeError, ValueError):
            continue
    return got


def read_histories(out: str | os.PathLike) -> dict[str, list[dict]]:
    """The per-generation histories of a study folder (run key -> records)."""
    out = Path(out)
    rows = _db_rows(out, "SELECT key, history FROM runs WHERE history IS NOT NULL")
    if rows is None:
        return _read_history_export(out / HIST_NAME)
    hist = {}
    for k, blob in rows:
        try:
            hist[k] = _unpack(blob)
        except (OSError, EOFError, ValueError, zlib.error):
            continue
    return hist


#: numeric columns of results.csv
NUMERIC = ("coverage", "length", "smoothness", "bound", "gap", "runtime_s", "rise", "optimum",
           "method_gap", "n_l", "eps_s_sweep", "eps_length", "eps_smoothness")


def read_results(path: str | os.PathLike, label_instances: bool = True):
    """results.csv as a pandas DataFrame with numeric columns typed.

    A record cut short by a kill is left out (the store rewrites the file on every open, so only a
    folder whose study was killed, or an old one, has one). With ``label_instances``, an instance
    name that stands for several contents in the file (an edited instance, two files of one name:
    several ``instance_hash`` values) becomes ``"NAME #HASH"`` in the ``instance`` column, so that
    the report's tables and the plots keep them apart; a row without a hash (a folder of an older
    cbpp-opt) gets ``"NAME #?"``.

    Parameters
    ----------
    path : str or os.PathLike
        A study's ``results.csv`` (what :func:`cbpp_opt.study.run_study` returns).
    label_instances : bool
        Tell apart the contents that share an instance name, as above.

    Returns
    -------
    pandas.DataFrame
        One row per run, the columns of ``results.csv``.
    """
    import pandas as pd

    got = _csv_records(Path(path))
    if got is None:
        if not Path(path).exists():
            raise InputError("results", f"{str(path)!r} does not exist")
        got = ([], [], 0)
    header, records = got[0], got[1]
    if not header:
        header = list(RESULT_FIELDS)
    if "key" in header:
        records = _latest(records, header.index("key"))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(records)
    buf.seek(0)
    dtype = {c: str for c in ("key", "instance_hash", "instance", "method", "status")
             if c in header}
    if "seed" in header:
        dtype["seed"] = "Int64"
    df = pd.read_csv(buf, dtype=dtype, keep_default_na=True)
    for col in NUMERIC:
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    if "feasible" in df:
        df["feasible"] = df["feasible"].astype(str).str.lower() == "true"
    if label_instances:
        df = label_instance_names(df)
    return df


def _latest(records: list[list[str]], at: int) -> list[list[str]]:
    """The records without those a later record of the same run replaces (:func:`run_slot`,
    :func:`legacy_key`): what the file holds between a rerun's append and its rewrite."""
    last: dict[str, int] = {}
    later: dict[str, int] = {}
    for i, rec in enumerate(records):
        last[run_slot(rec[at])] = i
        legacy = legacy_key(rec[at])
        if legacy is not None:
            later[legacy] = i
    return [rec for i, rec in enumerate(records)
            if last[run_slot(rec[at])] == i and later.get(rec[at], -1) < i]


def label_instance_names(df):
    """``instance`` as ``"NAME #HASH"`` where one name has several ``instance_hash`` values."""
    if df.empty or "instance_hash" not in df or "instance" not in df:
        return df
    h = df["instance_hash"].fillna("").astype(str)
    many = h.groupby(df["instance"]).transform("nunique") > 1
    if not many.any():
        return df
    df = df.copy()
    df.loc[many, "instance"] = (df.loc[many, "instance"].astype(str) + " #"
                                + h[many].map(lambda x: x or "?"))
    return df


__all__ = ["STUDY_FIELDS", "RESULT_FIELDS", "RunRecord", "ResultsStore", "content_hash", "run_key", "run_slot",
           "legacy_key", "variant_of", "read_results", "read_histories", "read_instances", "read_csv_records",
           "label_instance_names"]
