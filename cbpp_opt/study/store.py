"""The results store of a study: ``results.csv``, ``histories.jsonl.gz`` and ``instances.json``.

Each finished run is appended to ``results.csv`` at once and flushed, so an interrupted study loses
nothing, and a re-run skips every key already in the file (:func:`run_key`).
"""

from __future__ import annotations

import csv
import gzip
import json
import os
from pathlib import Path

from ..errors import InputError
from ..instance import Instance, instance_from_dict
from ..result import CSV_FIELDS

#: columns of results.csv: SPEC section 5 fields, then the study's own
STUDY_FIELDS = ("key", "phase", "n_l", "eps_s_sweep", "width", "height", "cells", "moves", "fov",
                "eps_length", "eps_smoothness", "d_min", "optimum", "gap_kind", "method_gap",
                "sweep")
RESULT_FIELDS = CSV_FIELDS + STUDY_FIELDS


def run_key(variant: str, method: str, seed, params: dict, time_limit) -> str:
    """The identity of one run: instance variant, method, seed, parameters and time limit."""
    return json.dumps([json.loads(variant), method, seed, params, time_limit], sort_keys=True)


class ResultsFile:
    """results.csv, appended one flushed row at a time, plus histories.jsonl.gz for the GAs."""

    def __init__(self, out: Path):
        self.path = out / "results.csv"
        self.hist_path = out / "histories.jsonl.gz"  # appended gzip members: one per run
        out.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = []
        if self.path.exists():
            with self.path.open(newline="", encoding="utf-8") as fh:
                reader = csv.DictReader(fh)
                if reader.fieldnames and tuple(reader.fieldnames) != RESULT_FIELDS:
                    raise InputError("out", f"{self.path} was written with other columns; "
                                            "use another --out")
                self.rows = [r for r in reader if r.get("key")]
        self.done = {r["key"] for r in self.rows}

    def append(self, row: dict) -> None:
        history = row.pop("_history", None)
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=RESULT_FIELDS, extrasaction="ignore",
                               lineterminator="\n")
            if new:
                w.writeheader()
            w.writerow({k: ("" if row.get(k) is None else row.get(k, "")) for k in RESULT_FIELDS})
            fh.flush()
            os.fsync(fh.fileno())
        if history:
            with gzip.open(self.hist_path, "at", encoding="utf-8") as fh:
                fh.write(json.dumps({"key": row["key"], "history": history}) + "\n")
        self.rows.append({k: str(row.get(k, "")) for k in RESULT_FIELDS})
        self.done.add(row["key"])


def save_instances(out: Path, runs) -> None:
    """instances.json: every instance variant of the study (the plots draw their weights)."""
    p = out / "instances.json"
    known = json.loads(p.read_text(encoding="utf-8")) if p.exists() else {}
    known.update({r.variant: r.instance for r in runs})
    tmp = p.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(known), encoding="utf-8")
    os.replace(tmp, p)


def read_instances(out: str | os.PathLike) -> dict[str, Instance]:
    p = Path(out) / "instances.json"
    if not p.exists():
        return {}
    return {k: instance_from_dict(v) for k, v in json.loads(p.read_text(encoding="utf-8")).items()}


def read_results(path: str | os.PathLike):
    """results.csv as a pandas DataFrame with numeric columns typed."""
    import pandas as pd

    df = pd.read_csv(path, dtype={"key": str, "seed": "Int64"})
    for col in ("coverage", "length", "smoothness", "bound", "gap", "runtime_s", "rise",
                "optimum", "method_gap", "n_l", "eps_s_sweep", "eps_length", "eps_smoothness"):
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    df["feasible"] = df["feasible"].astype(str).str.lower() == "true"
    return df


def read_histories(out: str | os.PathLike) -> dict[str, list[dict]]:
    p = Path(out) / "histories.jsonl.gz"
    if not p.exists():
        return {}
    hist = {}
    with gzip.open(p, "rt", encoding="utf-8") as fh:
        text = fh.read()
    for line in text.splitlines():
        if line.strip():
            d = json.loads(line)
            hist[d["key"]] = d["history"]
    return hist
