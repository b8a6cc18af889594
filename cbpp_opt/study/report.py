"""The comparison report: pandas tables, Welch t-tests and the Pareto front, as ``report.md``.

Every number comes from ``results.csv``, whose figures the evaluator computed from each path. The
methods whose answer is a bound (:attr:`cbpp_opt.registry.MethodSpec.is_bound`: ``bound``,
``anyangle-bound``) are no planners: their bounds are in each instance variant's references
(:func:`reference_table`) and their rows in none of the planners' tables. A gap is a ratio to a
reference of one kind (column ``gap_kind``), so no row or cell of a table mixes two kinds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from .. import status
from ..atomicio import atomic_write
from ..instance import Instance
from .config import ANYANGLE_BOUND
from .runner import read_skipped
from .store import read_histories, read_instances, read_results, variant_of

SUMMARY_COLS = ["coverage", "gap", "length", "smoothness", "runtime_s", "rise"]


def feasible_runs(df: pd.DataFrame) -> pd.DataFrame:
    """The rows whose path the evaluator found feasible, of a status that may carry a path
    (:data:`cbpp_opt.status.WITH_PATH`): only those have a solution value. A heuristic that found
    no feasible path (``not_found``, or ``time_limit``) still shows its best (infeasible) path in
    results.csv, and its coverage must not enter the statistics."""
    return df[df["feasible"] & df["status"].isin(status.WITH_PATH)]


def _solved_as(df: pd.DataFrame) -> pd.Series:
    if "solved_as" not in df:
        return pd.Series("", index=df.index)
    return df["solved_as"].map(lambda v: "" if pd.isna(v) else str(v))


def _params_of(value) -> dict:
    """A row's ``params`` (JSON text in results.csv) as a dict; {} when it has none."""
    if isinstance(value, Mapping):
        return dict(value)
    if not isinstance(value, str) or not value.strip():
        return {}
    try:
        got = json.loads(value)
    except ValueError:
        return {}
    return got if isinstance(got, dict) else {}


def _config_suffix(df: pd.DataFrame) -> pd.Series:
    """``" k=v, ..."`` of the parameters (the time limit among them) whose values differ between
    the rows of one method, else ``""``: a swept parameter, or the runs of an earlier
    configuration kept in the same folder."""
    out = pd.Series("", index=df.index, dtype=object)
    if "params" not in df or df.empty:
        return out
    params = df["params"].map(_params_of)
    for _, idx in df.groupby("method", sort=False).groups.items():
        ps = params.loc[idx]
        keys = sorted(set().union(*ps))
        varying = [k for k in keys if len({json.dumps(p.get(k), sort_keys=True) for p in ps}) > 1]
        if varying:
            out.loc[idx] = ps.map(lambda p: " " + ", ".join(f"{k}={_shown(p.get(k))}"
                                                            for k in varying))
    return out


def _shown(v) -> str:
    return f"{v:g}" if isinstance(v, float) else json.dumps(v) if not isinstance(v, str) else v


def method_label(df: pd.DataFrame) -> pd.Series:
    """The method of each row as the report's tables name it, so that runs that are not of one
    configuration never pool: with ``" (4-move restriction)"`` where it solved the 8-move
    instance's 4-move restriction (column ``solved_as``), and with the parameters whose values
    differ between the method's rows (``"apf C=0.4"``: a swept parameter, or an earlier
    configuration of the study run in the same folder, whose finished runs the folder keeps)."""
    how = _solved_as(df)
    return (df["method"].astype(str) + how.map(lambda h: f" ({h})" if h else "")
            + _config_suffix(df))


def _spec(method: str):
    """The registry's entry of a method, or None for one it does not know (e.g. from another
    process's ``register``): an unknown method is no reason to fail a report."""
    from ..registry import get

    try:
        return get(str(method))
    except Exception:  # noqa: BLE001
        return None


def problem_of(method: str) -> str:
    """The problem a method solves ([contract, section 3][contract-3]): ``any-angle`` or
    ``lattice``; empty for a method the registry does not know."""
    spec = _spec(method)
    return "" if spec is None else spec.problem


def is_bound_method(method: str) -> bool:
    """Whether a method's answer is a bound, its path only an incumbent
    (:attr:`~cbpp_opt.registry.MethodSpec.is_bound`); False for a method the registry does not
    know."""
    spec = _spec(method)
    return spec is not None and spec.is_bound


def planner_runs(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the planners: every method but those whose answer is a bound."""
    return df[~df["method"].map(is_bound_method).astype(bool)]


def _kinds(df: pd.DataFrame) -> pd.Series:
    """Column ``gap_kind`` as strings (empty: no reference)."""
    if "gap_kind" not in df:
        return pd.Series("", index=df.index)
    return df["gap_kind"].map(lambda v: "" if pd.isna(v) else str(v))


def method_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per planner (and per way of solving, see :func:`method_label`) and gap kind: the problem it
    solves, runs, feasibility rate, runs that found no feasible path (``not_found``), runs that
    proved that none exists (``infeasible``: an instance whose zones leave no path, [contract,
    section 8][contract-8]) and runs that failed (``errors``: a crash or a solver failure) over
    all runs; mean/std/min of coverage and
    gap and the means of the rest over the feasible runs.

    A method whose runs have gaps of two kinds (e.g. ``proven`` on the variants the exact solver
    proved and ``bound`` on the others) has one row per kind, each over its own runs: a gap mean
    never mixes two references. Indexed by (``method``, ``gap_kind``)."""
    df = planner_runs(df)
    df = df.assign(method=method_label(df), gap_kind=_kinds(df),
                   _problem=df["method"].map(problem_of))
    by = ["method", "gap_kind"]
    every = df.groupby(by, sort=True)
    g = feasible_runs(df).groupby(by, sort=True)
    out = pd.DataFrame({
        "problem": every["_problem"].first(),
        "runs": every.size(),
        "coverage_mean": g["coverage"].mean(), "coverage_std": g["coverage"].std(),
        "coverage_min": g["coverage"].min(),
        "gap_mean": g["gap"].mean(), "gap_std": g["gap"].std(), "gap_min": g["gap"].min(),
        "length_mean": g["length"].mean(), "smoothness_mean": g["smoothness"].mean(),
        "feasible_rate": every["feasible"].mean(), "runtime_s_mean": every["runtime_s"].mean(),
        "rise_mean": g["rise"].mean(),
        "not_found": every["status"].apply(lambda s: int(s.eq(status.NOT_FOUND).sum())),
        "infeasible": every["status"].apply(lambda s: int(s.eq(status.INFEASIBLE).sum())),
        "errors": every["status"].apply(lambda s: int(s.isin(status.FAILED).sum())),
    })
    return out


def _with_variant(df: pd.DataFrame) -> pd.DataFrame:
    return df.assign(variant=df["instance"] + _variant_suffix(df))


def _best(rows: pd.DataFrame, value: str, lowest: bool = False) -> tuple[float, str]:
    """The highest (``lowest``: the lowest) ``value`` of ``rows`` and the method of its row
    (:func:`method_label`); NaN and "" when there is none."""
    rows = rows[rows[value].notna()]
    if rows.empty:
        return math.nan, ""
    at = rows[value].idxmin() if lowest else rows[value].idxmax()
    label = rows.at[at, "_label"] if "_label" in rows else method_label(rows.loc[[at]]).iloc[0]
    return float(rows.at[at, value]), str(label)


def no_fly_cells(df: pd.DataFrame, instances: Mapping[str, Instance]) -> dict[str, int]:
    """The number of no-fly cells ([contract, section 8][contract-8]) of each instance variant of
    ``df`` (its label, as the tables' ``variant``), from ``instances`` (variant key ->
    :class:`Instance`, as :func:`cbpp_opt.study.store.read_instances`); empty when no variant has
    a zone, so that the report of a study without zones shows none."""
    if df.empty or "key" not in df:
        return {}
    d = _with_variant(df)
    counts = d["key"].map(variant_of).map(
        lambda k: len(instances[k].no_fly) if k in instances else math.nan)
    per = counts.groupby(d["variant"]).max()
    if not (per > 0).any():
        return {}
    return {str(v): int(n) for v, n in per.items() if not math.isnan(n)}


def reference_table(df: pd.DataFrame, no_fly: Mapping[str, int] | None = None) -> pd.DataFrame:
    """Per instance variant, what its gaps refer to and the best paths found, with their methods:

    - ``no_fly``, only when ``no_fly`` (variant -> count, :func:`no_fly_cells`) is not empty: the
      variant's number of no-fly cells;
    - ``lattice_reference``, ``lattice_kind`` and ``lattice_by``: the proven optimum of the lattice
      problem (kind ``proven``), else the proof that it has no feasible path (kind ``infeasible``,
      no reference: [contract, section 8][contract-8]), else the exact solver's or the ``bound``
      method's upper bound on it (kind ``bound``), from the study's phase 0;
    - ``anyangle_bound``, ``anyangle_kind`` and ``anyangle_by``: the proven upper bound on the
      any-angle optimum (``anyangle-bound``, kind ``bound``), or its proof that no any-angle path
      exists (kind ``infeasible``);
    - ``best_lattice`` / ``best_anyangle`` and their ``_by``: the highest coverage of a feasible
      run of a lattice / any-angle planner (a bound method's incumbent is no planner's path).
    """
    if df.empty:
        return pd.DataFrame()
    d = _with_variant(df).assign(_kind=_kinds(df), _label=method_label(df))
    refs = d[d["phase"] == 0]
    plans = feasible_runs(planner_runs(d))
    problem = plans["method"].map(problem_of)
    rows = []
    for variant in sorted(d["variant"].unique()):
        r = refs[refs["variant"] == variant]
        proven, bounded = r[r["_kind"] == "proven"], r[r["_kind"] == "bound"]
        # a proof that no feasible path exists (contract, section 8): the problem's answer
        none = r[r["status"] == status.INFEASIBLE]
        no_lattice = none[none["method"].map(problem_of) == "lattice"]
        no_anyangle = none[none["method"] == ANYANGLE_BOUND]
        if not proven.empty:
            lattice, by = _best(proven, "optimum", lowest=True)
            kind = "proven"
        elif not no_lattice.empty:
            lattice, by, kind = math.nan, str(no_lattice["_label"].iloc[0]), "infeasible"
        else:
            lattice, by = _best(bounded, "bound", lowest=True)
            kind = "bound" if by else ""
        anyangle, any_by = _best(r[r["_kind"] == "anyangle-bound"], "bound", lowest=True)
        any_kind = "bound" if any_by else ""
        if not any_by and not no_anyangle.empty:
            any_by, any_kind = str(no_anyangle["_label"].iloc[0]), "infeasible"
        mine = plans["variant"] == variant
        best_l, best_l_by = _best(plans[mine & (problem == "lattice")], "coverage")
        best_a, best_a_by = _best(plans[mine & (problem == "any-angle")], "coverage")
        zones = {"no_fly": no_fly.get(variant, math.nan)} if no_fly else {}
        rows.append({"variant": variant, **zones, "lattice_reference": lattice,
                     "lattice_kind": kind, "lattice_by": by, "anyangle_bound": anyangle,
                     "anyangle_kind": any_kind, "anyangle_by": any_by,
                     "best_lattice": best_l, "best_lattice_by": best_l_by,
                     "best_anyangle": best_a, "best_anyangle_by": best_a_by})
    return pd.DataFrame(rows).set_index("variant")


def instance_table(df: pd.DataFrame) -> pd.DataFrame:
    """Mean coverage of the planners' feasible runs per instance variant and method (the
    variant's references: :func:`reference_table`)."""
    d = _with_variant(planner_runs(df))
    d = feasible_runs(d.assign(method=method_label(d)))  # labels of all the planners' runs
    if d.empty:
        return pd.DataFrame()
    return d.pivot_table(index="variant", columns="method", values="coverage", aggfunc="mean")


def gap_table(df: pd.DataFrame) -> pd.DataFrame:
    """Mean gap of the planners' feasible runs per instance variant, gap kind and method: one row
    per variant and kind, so that no row mixes two references."""
    d = _with_variant(planner_runs(df))
    d = feasible_runs(d.assign(method=method_label(d)))  # labels of all the planners' runs
    d = d[d["gap"].notna()].assign(gap_kind=_kinds(d))
    if d.empty:
        return pd.DataFrame()
    return d.pivot_table(index=["variant", "gap_kind"], columns="method", values="gap",
                         aggfunc="mean")


def _variant_suffix(df: pd.DataFrame) -> pd.Series:
    s = pd.Series("", index=df.index)
    if df["n_l"].notna().any():
        s = s + df["n_l"].map(lambda v: "" if pd.isna(v) else f" N_l={v:g}")
    if df["eps_s_sweep"].notna().any():
        s = s + df["eps_s_sweep"].map(lambda v: "" if pd.isna(v) else f" eps_s={v:.3f}")
    return s


def t_tests(df: pd.DataFrame, metrics=("coverage", "rise")) -> pd.DataFrame:
    """Welch t-tests (scipy.stats) over seeds of each planner against the best one, per instance
    variant.

    The best method of a variant has the highest mean coverage over its feasible runs (on a tie,
    the first by name). Every other method that ran on the variant gets one row: ``best`` and
    ``method``, their numbers of feasible runs, the metrics' means and the p-values of
    :func:`welch_p` (Welch's two-sample test between two stochastic methods; the one-sample test of
    the seeds against a deterministic method's single value, as in the paper's Table III; NaN where
    no test is possible, e.g. two single values or a method without a feasible run).
    """
    d = _with_variant(planner_runs(df))
    d = d.assign(method=method_label(d))
    ran = d.groupby("variant")["method"].agg(lambda m: sorted(set(m)))
    feas = feasible_runs(d)
    rows = []
    for variant, g in feas.groupby("variant", sort=True):
        by = {m: x for m, x in g.groupby("method", sort=True)}
        means = pd.Series({m: x["coverage"].mean() for m, x in by.items()}).sort_index()
        best = str(means.idxmax())
        xb = by[best]
        for m in ran[variant]:
            if m == best:
                continue
            xm = by.get(m, g.iloc[0:0])
            row = {"variant": variant, "best": best, "method": m, "n_best": len(xb), "n": len(xm)}
            for k in metrics:
                vb, vm = xb[k].dropna().to_numpy(), xm[k].dropna().to_numpy()
                row[f"{k}_mean_best"], row[f"{k}_mean"] = _mean(vb), _mean(vm)
                row[f"p_{k}"] = welch_p(vb, vm)
            rows.append(row)
    return pd.DataFrame(rows)


def _mean(v: np.ndarray) -> float:
    return float(v.mean()) if len(v) else math.nan


def welch_p(va, vb) -> float:
    """p-value comparing two samples over seeds: Welch's t-test when both have two or more values,
    the one-sample t-test against the single value when one side has one (a deterministic
    method). Samples equal to within rounding count as constant: p is 1 if both sides agree, else 0.
    """
    from scipy import stats  # here: the plots import this module, and need no scipy

    va, vb = np.asarray(va, dtype=float), np.asarray(vb, dtype=float)
    va, vb = va[~np.isnan(va)], vb[~np.isnan(vb)]
    if min(len(va), len(vb)) == 0 or max(len(va), len(vb)) < 2:
        return math.nan
    scale = max(1.0, np.abs(np.concatenate([va, vb])).max())
    const = lambda v: np.ptp(v) <= 1e-9 * scale  # noqa: E731
    if const(va) and const(vb):
        return 1.0 if abs(va.mean() - vb.mean()) <= 1e-9 * scale else 0.0
    if not const(va) and not const(vb) and len(va) >= 2 and len(vb) >= 2:
        return float(stats.ttest_ind(va, vb, equal_var=False).pvalue)
    # one side constant (or a single value): Welch's statistic and degrees of freedom reduce to
    # the one-sample test of the other side against that value
    fixed, many = (va, vb) if const(va) else (vb, va)
    return float(stats.ttest_1samp(many, fixed.mean()).pvalue)


def pareto_front(df: pd.DataFrame) -> pd.DataFrame:
    """The exact epsilon-constraint front: coverage against eps_l, per eps_s and instance.

    ``optimum`` where the exact solver proved it; where its time limit stopped it, the incumbent's
    coverage and the proven ``bound`` bracket the front point.
    """
    ex = df[(df["phase"] == 0) & df["status"].isin(status.EXACT_FRONT)]
    if ex.empty:
        return pd.DataFrame()
    out = ex[["instance", "eps_smoothness", "eps_length", "status", "coverage", "bound"]]
    return out.sort_values(["instance", "eps_smoothness", "eps_length"]).reset_index(drop=True)


def not_run_lines(skips: list[dict]) -> list[str]:
    """One markdown line per (method, instance variant) the study could not run, with the reason."""
    out = []
    for k in sorted(skips, key=lambda k: (k["instance"], str(k.get("n_l")), str(k.get("eps_s")),
                                         k["method"])):
        where = k["instance"]
        if k.get("n_l") is not None:
            where += f" N_l={k['n_l']:g}"
        if k.get("eps_s") is not None:
            where += f" eps_s={k['eps_s']:.3f}"
        out.append(f"- `{k['method']}` on `{where}`: {k['reason']}.")
    return out


def _md(df: pd.DataFrame, floatfmt: str = ".4g", index: bool = True) -> str:
    if df is None or df.empty:
        return "_(none)_\n"
    df = df.astype(object).where(df.notna(), "")  # a missing figure is an empty cell, not "nan"
    return df.to_markdown(floatfmt=floatfmt, index=index) + "\n"


def write_report(out: str | Path, title: str = "cbpp compare", notes: str = "",
                 plots: bool = True, extra: str = "") -> Path:
    """Write ``report.md`` (and the PNG plots) for the results in ``out``."""
    out = Path(out)
    df = read_results(out / "results.csv")
    bounds = sorted({m for m in df["method"].unique() if is_bound_method(m)})
    planners = sorted(set(df["method"].unique()) - set(bounds))
    no_fly = no_fly_cells(df, read_instances(out))
    lines = [f"# {title}\n", notes + "\n" if notes else "",
             f"{len(df)} runs: {df['instance'].nunique()} instances, methods "
             f"{', '.join(planners)}" + (f"; bounds {', '.join(bounds)}" if bounds else "") +
             ". Every figure is the evaluator's, "
             "recomputed from the path (docs/contract.md, section 2). Coverage, gap, length, smoothness and rise "
             "statistics are over the feasible runs; `runs`, `feasible_rate`, `not_found` (a "
             "heuristic ended without a feasible path), `infeasible` (a proof that no feasible "
             "path exists) and `errors` (a crash or a solver failure) over all. A method marked `(4-move restriction)` is a 4-move method that solved an "
             "8-move instance's 4-move restriction (column `solved_as` of results.csv); its walk is "
             "scored on the 8-move instance as given, and its gap is against the 8-move optimum. "
             "Column `problem` says which problem each method solves (docs/contract.md, section 3). For a "
             "**lattice** method, `gap = (optimum - coverage) / optimum` against the proven optimum "
             "of the same lattice problem (`gap_kind = proven`), or against the exact solver's or "
             "the `bound` method's upper bound (`gap_kind = bound`, an upper bound on the true gap). "
             "An **any-angle** method (`nbe`, `apf`, `refine`, `anyangle`, ...) solves a larger "
             "problem, whose optimum can exceed the lattice one; its gap is measured against the "
             "proven any-angle upper bound of `anyangle-bound` (`gap_kind = anyangle-bound`), so no "
             "gap is negative. Gaps are never clipped, and gaps of two kinds are never averaged "
             "together: the gap tables have one row per gap kind.\n",
             "## References per instance variant\n",
             "What the gaps of each variant refer to, and the best paths found. " +
             ("`no_fly`: the variant's number of no-fly cells (docs/contract.md, section 8: a "
              "feasible path has no point in one; the field of view still sees into them), "
              "hatched in the path figures. " if no_fly else "") +
             "`lattice_reference`: the proven optimum of the lattice problem (`lattice_kind = "
             "proven`) or an upper bound on it (`bound`), found by `lattice_by`; "
             "`lattice_kind = infeasible`: `lattice_by` proved that no feasible lattice path "
             "exists (no reference, no gap); "
             "`anyangle_bound`: the proven upper bound on the any-angle optimum "
             "(`anyangle_kind = bound`), or `anyangle_kind = infeasible`: no any-angle path "
             "exists either; `best_lattice`, "
             "`best_anyangle`: the highest coverage of a feasible run of a lattice and of an "
             "any-angle planner, with its method. The methods whose answer is a bound "
             "(`MethodSpec.is_bound`) are here only, not in the planners' tables below: their "
             "paths are incumbents, not planners' results.\n",
             _md(reference_table(df, no_fly)),
             "## Per method\n",
             "One row per planner and gap kind (a method whose gaps have two kinds has two rows, "
             "each over its own runs).\n",
             _md(method_summary(df).reset_index(), index=False),
             "## Mean coverage per instance\n", _md(instance_table(df)),
             "## Mean gap per instance\n", "One row per instance variant and gap kind.\n",
             _md(gap_table(df).reset_index(), index=False),
             "## Welch t-tests over seeds against the best method\n",
             "Per instance variant, each planner against the best one there (`best`: the highest "
             "mean coverage over feasible runs), one row per other planner. p-values of "
             "`scipy.stats.ttest_ind(equal_var=False)` between two stochastic methods, or "
             "`ttest_1samp` of one method's seeds against a deterministic method's single "
             "value; empty where no test is possible.\n",
             _md(t_tests(df), index=False),
             "## Exact epsilon-constraint Pareto front (lattice problem)\n",
             _md(pareto_front(df)), extra]
    skipped = not_run_lines(read_skipped(out))
    if skipped:
        lines += ["## Methods not run\n", "\n".join(skipped) + "\n"]
    errors = df[df["status"].isin(status.FAILED)]
    if not errors.empty:
        grouped = (errors.assign(variant=errors["instance"] + _variant_suffix(errors))
                   .groupby(["variant", "method", "message"], dropna=False).size()
                   .rename("runs").reset_index())
        lines += ["## Errors\n", _md(grouped)]
    if plots:
        from .plots import write_plots

        pngs = write_plots(df, read_histories(out), out)
        if pngs:
            lines.append("## Plots\n")
            lines += [f"![{p.stem}]({p.name})\n" for p in pngs]
    path = out / "report.md"
    atomic_write(path, "\n".join(x for x in lines if x))
    return path


__all__ = ["feasible_runs", "method_label", "problem_of", "is_bound_method", "planner_runs",
           "method_summary", "no_fly_cells", "reference_table", "instance_table", "gap_table",
           "t_tests", "welch_p", "pareto_front", "not_run_lines", "write_report"]
