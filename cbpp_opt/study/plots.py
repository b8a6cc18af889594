"""The comparison's figures (matplotlib, PNG): best paths over the weight heatmap, the exact
Pareto fronts, GA convergence curves ``F(g)`` and the parameter sweeps of paper Fig. 15-17."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .store import read_instances  # noqa: E402


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _variant(row) -> str:
    return json.dumps(json.loads(row["key"])[0])


def best_paths(df: pd.DataFrame, out: Path) -> list[Path]:
    """One figure per instance: each method's best feasible path (else its best path) over W."""
    instances = read_instances(out)
    pngs = []
    df = df[df["path"].notna()].copy()
    if df.empty:
        return pngs
    df["variant"] = df.apply(_variant, axis=1)
    for name, g in df.groupby("instance"):
        # the variant with the most methods, where sweeps made several
        variant = g.groupby("variant")["method"].nunique().idxmax()
        g = g[g["variant"] == variant]
        inst = instances.get(variant)
        if inst is None:
            continue
        methods = sorted(g["method"].unique())
        ncol = min(4, len(methods))
        nrow = int(np.ceil(len(methods) / ncol))
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 3.2 * nrow), squeeze=False)
        for ax, m in zip(axes.flat, methods):
            rows = g[g["method"] == m].sort_values(["feasible", "coverage"], ascending=False)
            best = rows.iloc[0]
            ax.imshow(inst.weights, origin="lower", cmap="YlOrRd", vmin=0, vmax=1,
                      extent=(-0.5, inst.width - 0.5, -0.5, inst.height - 0.5))
            pts = np.asarray(json.loads(best["path"]), dtype=float)
            ax.plot(pts[:, 0], pts[:, 1], "-", color="navy", lw=1.8)
            ax.plot(*inst.start, "o", color="green", ms=6)
            ax.plot(*inst.goal, "*", color="blue", ms=9)
            ax.set_title(f"{m}: f_c={best['coverage']:.2f}{'' if best['feasible'] else ' (infeasible)'}",
                         fontsize=8)
            ax.set_xticks([]), ax.set_yticks([])
        for ax in list(axes.flat)[len(methods):]:
            ax.axis("off")
        fig.suptitle(f"{name}: best path of each method over the priority weights", fontsize=9)
        pngs.append(_save(fig, out / f"paths_{_slug(name)}.png"))
    return pngs


def pareto(df: pd.DataFrame, out: Path) -> list[Path]:
    """Exact front (coverage vs eps_l, one curve per eps_s) with each heuristic's (f_l, f_c) points."""
    ex = df[(df["phase"] == 0) & df["status"].isin(["optimal", "time_limit"])]
    pngs = []
    for name, g in ex.groupby("instance"):
        if g["eps_length"].nunique() < 2:
            continue
        fig, ax = plt.subplots(figsize=(5.5, 4))
        for eps_s, c in g.groupby("eps_smoothness"):
            c = c.sort_values("eps_length")
            proven = c[c["status"] == "optimal"]
            line, = ax.plot(proven["eps_length"], proven["coverage"], "-o", ms=3,
                            label=f"exact, eps_s={eps_s:.2f}")
            open_ = c[c["status"] == "time_limit"]
            if not open_.empty:  # unproven points: the incumbent, and a bar up to the bound
                ax.plot(open_["eps_length"], open_["coverage"], "x", color=line.get_color(), ms=6)
                ax.vlines(open_["eps_length"], open_["coverage"], open_["bound"],
                          color=line.get_color(), lw=3, alpha=0.4)
        h = df[(df["instance"] == name) & (df["phase"] == 1) & df["feasible"]]
        for m, hm in h.groupby("method"):
            ax.plot(hm["length"], hm["coverage"], ".", alpha=0.6, label=m)
        ax.set_xlabel("length f_l (exact: budget eps_l)")
        ax.set_ylabel("coverage f_c")
        ax.set_title(f"{name}: epsilon-constraint front\n(x and bar: unproven, incumbent to bound)",
                     fontsize=9)
        ax.legend(fontsize=7)
        pngs.append(_save(fig, out / f"pareto_{_slug(name)}.png"))
    return pngs


def convergence(df: pd.DataFrame, histories: dict, out: Path) -> list[Path]:
    """Mean best fitness F(g) over seeds, per generational method and instance."""
    if not histories:
        return []
    d = df[df["key"].isin(histories)]
    pngs = []
    for name, g in d.groupby("instance"):
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for m, gm in g.groupby("method"):
            curves = []
            for key in gm["key"]:
                hist = histories[key]
                field = next((f for f in ("best_fitness", "best", "F") if f in hist[0]), None)
                if field is None:
                    continue
                curves.append([rec[field] for rec in hist])
            if not curves:
                continue
            n = min(len(c) for c in curves)
            arr = np.array([c[:n] for c in curves], dtype=float)
            ax.plot(np.arange(1, n + 1), arr.mean(axis=0), label=f"{m} (mean of {len(arr)})")
        ax.set_xlabel("generation g")
        ax.set_ylabel("best fitness F(g)")
        ax.set_title(f"{name}: convergence", fontsize=9)
        ax.legend(fontsize=7)
        pngs.append(_save(fig, out / f"convergence_{_slug(name)}.png"))
    return pngs


def sweeps(df: pd.DataFrame, out: Path) -> list[Path]:
    """Paper Fig. 15-17: f_l, f_s, f_c and f_R against each swept parameter, per method."""
    pngs = []
    d = df[(df["phase"] == 1) & df["feasible"]].copy()
    swept: list[tuple[str, str, pd.DataFrame]] = []
    if d["n_l"].nunique() > 1:
        swept.append(("N_l", "n_l", d))
    if d["eps_s_sweep"].nunique() > 1:
        swept.append(("eps_s", "eps_s_sweep", d))
    params = d["sweep"].fillna("{}").map(json.loads)
    numeric = {k for s in params for k, v in s.items()
               if isinstance(v, (int, float)) and not isinstance(v, bool)}
    for p in sorted(numeric - {"stage"}):  # "stage": the paper protocol's bookkeeping, not a parameter
        dd = d.assign(**{f"param_{p}": params.map(lambda s: s.get(p))})
        swept.append((p, f"param_{p}", dd[dd[f"param_{p}"].notna()]))
    for label, col, dd in swept:
        fig, axes = plt.subplots(1, 4, figsize=(13, 3.2))
        for m, g in dd.groupby("method"):
            if g[col].nunique() < 2:
                continue
            mean = g.groupby(col)[["length", "smoothness", "coverage", "rise"]].mean()
            for ax, metric in zip(axes, mean.columns):
                ax.plot(mean.index, mean[metric], "-o", ms=3, label=m)
        for ax, metric in zip(axes, ("f_l", "f_s", "f_c", "f_R")):
            ax.set_xlabel(label)
            ax.set_title(metric, fontsize=9)
        if axes[0].get_legend_handles_labels()[0]:
            axes[0].legend(fontsize=7)
        else:  # no method varied this parameter
            plt.close(fig)
            continue
        pngs.append(_save(fig, out / f"sweep_{_slug(label)}.png"))
    return pngs


def write_plots(df: pd.DataFrame, histories: dict, out: Path) -> list[Path]:
    return best_paths(df, out) + pareto(df, out) + convergence(df, histories, out) + sweeps(df, out)
