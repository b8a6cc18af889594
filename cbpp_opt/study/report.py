"""The comparison report: pandas tables, Welch t-tests and the Pareto front, as ``report.md``.

Every number comes from ``results.csv``, whose figures the evaluator computed from each path.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from .store import read_histories, read_results

SUMMARY_COLS = ["coverage", "gap", "length", "smoothness", "runtime_s", "rise"]


def feasible_runs(df: pd.DataFrame) -> pd.DataFrame:
    """The rows whose path the evaluator found feasible: only those have a solution value. A
    heuristic that found no feasible path still shows its best (infeasible) path in results.csv,
    and its coverage must not enter the statistics."""
    return df[df["feasible"]]


def method_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per method: runs, feasibility rate and errors over all runs; mean/std/min of coverage and gap
    and the means of the rest over the feasible runs."""
    every = df.groupby("method", sort=True)
    g = feasible_runs(df).groupby("method", sort=True)
    out = pd.DataFrame({
        "runs": every.size(),
        "coverage_mean": g["coverage"].mean(), "coverage_std": g["coverage"].std(),
        "coverage_min": g["coverage"].min(),
        "gap_mean": g["gap"].mean(), "gap_std": g["gap"].std(), "gap_min": g["gap"].min(),
        "length_mean": g["length"].mean(), "smoothness_mean": g["smoothness"].mean(),
        "feasible_rate": every["feasible"].mean(), "runtime_s_mean": every["runtime_s"].mean(),
        "rise_mean": g["rise"].mean(),
        "errors": every["status"].apply(lambda s: int((s == "error").sum())),
    })
    return out


def instance_table(df: pd.DataFrame) -> pd.DataFrame:
    """Mean coverage of the feasible runs per instance variant and method, beside the optimum."""
    d = df.assign(variant=df["instance"] + _variant_suffix(df))
    opt = d.groupby("variant")["optimum"].max().rename("optimum")
    d = feasible_runs(d)
    cov = d.pivot_table(index="variant", columns="method", values="coverage", aggfunc="mean")
    return pd.concat([opt, cov], axis=1)


def gap_table(df: pd.DataFrame) -> pd.DataFrame:
    d = feasible_runs(df.assign(variant=df["instance"] + _variant_suffix(df)))
    d = d[d["gap"].notna()]
    if d.empty:
        return pd.DataFrame()
    t = d.pivot_table(index="variant", columns="method", values="gap", aggfunc="mean")
    kind = d.groupby("variant")["gap_kind"].first().rename("gap_kind")
    return pd.concat([kind, t], axis=1)


def _variant_suffix(df: pd.DataFrame) -> pd.Series:
    s = pd.Series("", index=df.index)
    if df["n_l"].notna().any():
        s = s + df["n_l"].map(lambda v: "" if pd.isna(v) else f" N_l={v:g}")
    if df["eps_s_sweep"].notna().any():
        s = s + df["eps_s_sweep"].map(lambda v: "" if pd.isna(v) else f" eps_s={v:.3f}")
    return s


def t_tests(df: pd.DataFrame, metrics=("coverage", "rise")) -> pd.DataFrame:
    """Welch t-tests (scipy.stats) over seeds between every two methods on each instance variant.

    Two stochastic methods: Welch's two-sample test. A stochastic method against a deterministic
    one (one value, as Dijkstra in the paper's Table III): the one-sample test of the seeds
    against that value. Rows where either side has fewer than two distinct runs are left out.
    """
    d = feasible_runs(df).assign(variant=df["instance"] + _variant_suffix(df))
    rows = []
    for variant, g in d.groupby("variant"):
        by = {m: x for m, x in g.groupby("method")}
        for a, b in itertools.combinations(sorted(by), 2):
            xa, xb = by[a], by[b]
            if len(xa) < 2 and len(xb) < 2:
                continue
            row = {"variant": variant, "a": a, "b": b, "n_a": len(xa), "n_b": len(xb)}
            for m in metrics:
                va, vb = xa[m].dropna().to_numpy(), xb[m].dropna().to_numpy()
                row[f"{m}_mean_a"], row[f"{m}_mean_b"] = _mean(va), _mean(vb)
                row[f"p_{m}"] = welch_p(va, vb)
            rows.append(row)
    return pd.DataFrame(rows)


def _mean(v: np.ndarray) -> float:
    return float(v.mean()) if len(v) else math.nan


def welch_p(va, vb) -> float:
    """p-value comparing two samples over seeds: Welch's t-test when both have two or more values,
    the one-sample t-test against the single value when one side has one (a deterministic
    method). Samples equal to within rounding count as constant: p is 1 if both sides agree, else 0.
    """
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
    ex = df[(df["phase"] == 0) & df["status"].isin(["optimal", "time_limit"])]
    if ex.empty:
        return pd.DataFrame()
    out = ex[["instance", "eps_smoothness", "eps_length", "status", "coverage", "bound"]]
    return out.sort_values(["instance", "eps_smoothness", "eps_length"]).reset_index(drop=True)


def _md(df: pd.DataFrame, floatfmt: str = ".4g") -> str:
    if df is None or df.empty:
        return "_(none)_\n"
    return df.to_markdown(floatfmt=floatfmt) + "\n"


def write_report(out: str | Path, title: str = "cbpp compare", notes: str = "",
                 plots: bool = True, extra: str = "") -> Path:
    """Write ``report.md`` (and the PNG plots) for the results in ``out``."""
    out = Path(out)
    df = read_results(out / "results.csv")
    lines = [f"# {title}\n", notes + "\n" if notes else "",
             f"{len(df)} runs: {df['instance'].nunique()} instances, methods "
             f"{', '.join(sorted(df['method'].unique()))}. Every figure is the evaluator's, "
             "recomputed from the path (SPEC section 2). Coverage, gap, length, smoothness and rise "
             "statistics are over the feasible runs; `runs`, `feasible_rate` and `errors` over all. "
             "`gap = (optimum - coverage) / optimum` "
             "against the proven optimum of the same **lattice** problem (`gap_kind = proven`), or "
             "against the exact solver's bound where it stopped early (`gap_kind = bound`, an upper "
             "bound on the true gap). Any-angle methods (`nbe`, `apf`) solve a larger problem, so "
             "their gap can be negative; it is never clipped.\n",
             "## Per method\n", _md(method_summary(df)),
             "## Mean coverage per instance\n", _md(instance_table(df)),
             "## Mean gap per instance\n", _md(gap_table(df)),
             "## Welch t-tests over seeds\n",
             "p-values of `scipy.stats.ttest_ind(equal_var=False)` between two stochastic methods, "
             "or `ttest_1samp` of one method's seeds against a deterministic method's single "
             "value.\n",
             _md(t_tests(df)),
             "## Exact epsilon-constraint Pareto front (lattice problem)\n",
             _md(pareto_front(df)), extra]
    errors = df[df["status"] == "error"]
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
    path.write_text("\n".join(x for x in lines if x), encoding="utf-8")
    return path


__all__ = ["method_summary", "instance_table", "gap_table", "t_tests", "welch_p", "pareto_front",
           "write_report"]
