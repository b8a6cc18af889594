"""The figures: a path over the weight map (:func:`plot_path`), and the comparison's PNGs (best
paths, the exact Pareto fronts, GA convergence curves ``F(g)``, the parameter sweeps of paper
Fig. 15-17).

Everything is drawn with matplotlib's object-oriented API (:class:`matplotlib.figure.Figure`,
saved with ``fig.savefig``): importing this module never touches pyplot or the backend, so figures
show inline in a notebook, and the ``*_figures`` functions return figures rather than only files.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.collections import PatchCollection
from matplotlib.patches import Patch, PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.ticker import MaxNLocator

from ..atomicio import atomic_write
from ..errors import InputError
from ..evaluate import as_path, drop_repeats, evaluate, swept_region
from ..instance import Instance, load_instance, read_json, require_instance
from ..result import Result
from ..status import EXACT_FRONT, OPTIMAL, TIME_LIMIT
from .report import is_bound_method, method_label, problem_of
from .store import read_instances

#: colours of :func:`plot_path`
WEIGHT_CMAP = "YlOrRd"
PATH_COLOUR = "navy"
SWEPT_COLOUR = "#1f4e9c"
SWEPT_FACE = (0.12, 0.31, 0.61, 0.10)
START_COLOUR = "limegreen"
GOAL_COLOUR = "deepskyblue"
#: the no-fly cells ([contract, section 8][contract-8]): cross-hatched, unlike the swept field of
#: view's "///", over a grey veil that leaves the weights readable (the camera sees into a zone)
NO_FLY_FACE = (0.2, 0.2, 0.2, 0.35)
NO_FLY_EDGE = "black"
NO_FLY_HATCH = "xx"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _save(fig: Figure, path: Path) -> Path:
    return atomic_write(path, lambda fh: fig.savefig(fh, dpi=110, format=path.suffix[1:] or None))


def _variant(row) -> str:
    return json.dumps(json.loads(row["key"])[0])


# --- one path -------------------------------------------------------------------------------------

def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, str) and v == "") or (isinstance(v, float) and math.isnan(v))


def _as_record(result: Any) -> dict:
    """``result`` as ``{method, status, path, bound}``: a Result, a result JSON file, a result
    mapping (a result JSON dict, a results.csv row) or a bare path."""
    if isinstance(result, Result):
        return {"method": result.method, "status": result.status, "path": result.path,
                "bound": result.bound}
    if isinstance(result, (str, os.PathLike)):
        data = read_json(result, "result")
        if not isinstance(data, Mapping):
            raise InputError("result", f"{str(result)!r} is not a result JSON object")
        result = data
    if isinstance(result, (Mapping, pd.Series)):
        path = result.get("path")
        if isinstance(path, str):
            path = json.loads(path) if path else None
        bound = result.get("bound")
        return {"method": result.get("method") or "path", "status": result.get("status") or "",
                "path": None if _missing(path) else path,
                "bound": None if _missing(bound) else float(bound)}
    if isinstance(result, (Sequence, np.ndarray)):
        return {"method": "path", "status": "", "path": result, "bound": None}
    raise InputError("result", "expected a Result, a result JSON file or a path (a list of "
                               f"[x, y] points), got {type(result).__name__}")


def _polygon_path(region) -> MplPath | None:
    """A shapely (multi)polygon, holes included, as one matplotlib path."""
    verts, codes = [], []
    for poly in getattr(region, "geoms", [region]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)
            verts.append(xy)
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY]
    if not verts:
        return None
    return MplPath(np.concatenate(verts), codes)


def _draw_swept(ax, pts: np.ndarray, instance: Instance) -> None:
    """The region swept by the field of view (:func:`cbpp_opt.evaluate.swept_region`, the
    evaluator's geometry), clipped to the area, hatched so that the weights stay readable."""
    import shapely

    area = shapely.box(-0.5, -0.5, instance.width - 0.5, instance.height - 0.5)
    region = shapely.intersection(swept_region(pts, instance.fov), area)
    path = _polygon_path(region)
    if path is None:
        return
    patch = PathPatch(path, facecolor=SWEPT_FACE, edgecolor=SWEPT_COLOUR, lw=1.0, hatch="///",
                      zorder=3)
    if hasattr(patch, "set_hatch_linewidth"):  # matplotlib >= 3.10
        patch.set_hatch_linewidth(0.6)
    ax.add_patch(patch)


def _draw_no_fly(ax, instance: Instance) -> Patch | None:
    """Hatch each no-fly cell, over the weights and under the swept region and the path; returns
    the legend handle, None for an instance without zones (nothing drawn: the figure of before)."""
    if not instance.no_fly:
        return None
    cells = [Rectangle((x - 0.5, y - 0.5), 1.0, 1.0) for x, y in instance.no_fly]
    zones = PatchCollection(cells, facecolor=NO_FLY_FACE, edgecolor=NO_FLY_EDGE, lw=0.4,
                            hatch=NO_FLY_HATCH, zorder=2)
    if hasattr(zones, "set_hatch_linewidth"):  # matplotlib >= 3.10
        zones.set_hatch_linewidth(0.6)
    ax.add_collection(zones)
    return Patch(facecolor=NO_FLY_FACE, edgecolor=NO_FLY_EDGE, hatch=NO_FLY_HATCH, label="no-fly")


def _draw(ax, instance: Instance, rec: dict, *, colorbar: bool, legend: bool,
          fontsize: float) -> tuple[Any, list]:
    """Draw one record into ``ax``; returns the weight image and the legend handles."""
    w, h = instance.width, instance.height
    fig = ax.figure
    extent = (-0.5, w - 0.5, -0.5, h - 0.5)  # cell (x, y) is centred on the point (x, y)
    im = ax.imshow(instance.weights, origin="lower", cmap=WEIGHT_CMAP, vmin=0, vmax=1,
                   extent=extent, interpolation="nearest", zorder=1)
    if colorbar:
        cb = fig.colorbar(im, ax=ax, shrink=0.9, pad=0.03)
        cb.set_label("priority weight W", fontsize=fontsize)
        cb.ax.tick_params(labelsize=fontsize - 1)
    zones = _draw_no_fly(ax, instance)
    handles = []
    method, status = rec["method"], rec["status"]
    pts = None if rec["path"] is None else drop_repeats(as_path(rec["path"]))
    if is_bound_method(method):
        # a bound method's answer is its bound; its incumbent (a segment, a shortest walk) is no
        # planner's path
        b = rec["bound"]
        text = f"upper bound {b:.4g}" if b is not None else f"no bound ({status or 'none'})"
        problem = problem_of(method)
        on = f"\non the {problem + ' ' if problem else ''}coverage optimum" if b is not None else ""
        ax.text(0.5, 0.5, text + on, transform=ax.transAxes, ha="center", va="center",
                fontsize=fontsize + 2, zorder=6,
                bbox=dict(boxstyle="round", facecolor="white", alpha=0.9, edgecolor="grey"))
        title = (f"{method}: {text}\n(eps_l {instance.eps_length:.2f}, "
                 f"eps_s {instance.eps_smoothness:.2f})")
    elif pts is None:
        ax.text(0.5, 0.5, "no path", transform=ax.transAxes, ha="center", va="center",
                fontsize=fontsize + 2, zorder=6,
                bbox=dict(boxstyle="round", facecolor="white", alpha=0.9, edgecolor="grey"))
        title = f"{method}: {status or 'no path'}"
    else:
        m = evaluate(instance, pts)
        _draw_swept(ax, pts, instance)
        handles.append(Patch(facecolor=SWEPT_FACE, edgecolor=SWEPT_COLOUR, hatch="///",
                             label=f"swept field of view (fov {instance.fov})"))
        ax.plot(pts[:, 0], pts[:, 1], "-", color=PATH_COLOUR, lw=1.8, zorder=4)
        handles.append(Line2D([], [], color=PATH_COLOUR, lw=1.8, label="path"))
        verdict = "" if m.feasible else " (infeasible)"
        head = f"{method}: {status}" if status else method
        title = (f"{head}, coverage f_c = {m.coverage:.2f}{verdict}\n"
                 f"f_l = {m.length:.2f} (eps_l {instance.eps_length:.2f}), "
                 f"f_s = {m.smoothness:.2f} (eps_s {instance.eps_smoothness:.2f})")
    ax.plot(*instance.start, "o", color=START_COLOUR, mec="black", ms=8, zorder=5)
    ax.plot(*instance.goal, "*", color=GOAL_COLOUR, mec="black", ms=12, zorder=5)
    handles += [Line2D([], [], ls="", marker="o", color=START_COLOUR, mec="black", ms=7,
                       label=f"S {tuple(instance.start)}"),
                Line2D([], [], ls="", marker="*", color=GOAL_COLOUR, mec="black", ms=10,
                       label=f"G {tuple(instance.goal)}")]
    if zones is not None:
        handles.append(zones)
    if legend:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2,
                  fontsize=fontsize - 1, frameon=False)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=min(11, max(w, h)), integer=True))
    ax.tick_params(labelsize=fontsize - 1)
    ax.set_xlabel("x (cell)", fontsize=fontsize, labelpad=1)
    ax.set_ylabel("y (cell)", fontsize=fontsize, labelpad=1)
    if instance.geo is not None:
        _world_axes(ax, instance, fontsize)
    ax.set_title(title, fontsize=fontsize)
    return im, handles


def _world_labels(instance: Instance) -> tuple[str, str, str]:
    """The world axes' labels and the unit of a cell's side, from the instance's CRS."""
    from ..instance import parse_crs

    crs = parse_crs(instance.geo["crs"])
    a, _, _, _, e, _ = instance.geo["transform"]
    short = instance.geo["crs"] if len(instance.geo["crs"]) <= 24 else crs.name
    if crs.is_geographic:
        return f"longitude (deg, {short})", "latitude (deg)", f"{abs(a):.3g} x {abs(e):.3g} deg"
    unit = crs.axis_info[0].unit_name if crs.axis_info else "unit"
    unit = {"metre": "m", "US survey foot": "US ft", "foot": "ft"}.get(unit, unit)
    size = f"{abs(a):.4g} {unit}" if abs(a) == abs(e) else f"{abs(a):.4g} x {abs(e):.4g} {unit}"
    return f"easting X ({unit}, {short})", f"northing Y ({unit})", size


def _world_axes(ax, instance: Instance, fontsize: float) -> None:
    """World coordinates ([contract, section 7][contract-7]) as a second pair of axes, top and
    right, beside the cell axes: cell ``x`` is world ``X = a (x + 0.5) + c`` and cell ``y`` is ``Y =
    e (height - 0.5 - y)
    + f``. A rotated grid (``b`` or ``d`` not 0) has no such axes: its labels say so."""
    from matplotlib.ticker import ScalarFormatter

    a, b, c, d, e, f = instance.geo["transform"]
    xlabel, ylabel, size = _world_labels(instance)
    ax.set_xlabel(f"x (cell of {size})", fontsize=fontsize, labelpad=1)
    if b != 0 or d != 0:
        ax.set_ylabel(f"y (cell; rotated grid in {instance.geo['crs']}: no world axes)",
                      fontsize=fontsize, labelpad=1)
        return
    h = instance.height
    top = ax.secondary_xaxis("top", functions=(lambda x: a * (np.asarray(x) + 0.5) + c,
                                               lambda X: (np.asarray(X) - c) / a - 0.5))
    right = ax.secondary_yaxis("right", functions=(lambda y: e * (h - 0.5 - np.asarray(y)) + f,
                                                   lambda Y: h - 0.5 - (np.asarray(Y) - f) / e))
    for sec, label in ((top, xlabel), (right, ylabel)):
        axis = sec.xaxis if sec is top else sec.yaxis
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        axis.set_major_formatter(fmt)
        axis.set_major_locator(MaxNLocator(nbins=5 if sec is top else 6))
        sec.tick_params(labelsize=fontsize - 2, colors="dimgrey")
        sec.set_xlabel(label, fontsize=fontsize - 1, color="dimgrey") if sec is top else \
            sec.set_ylabel(label, fontsize=fontsize - 1, color="dimgrey")


def plot_path(instance: Instance | str | os.PathLike, result: Any, ax=None, *,
              colorbar: bool = True, legend: bool = True) -> Figure:
    """Draw a path over the priority weights: the weight map, the no-fly cells, the path, S and G,
    and the field of view it sweeps.

    The weights are an image with a colour bar ("priority weight W"); cell ``(x, y)`` is centred
    on the integer point ``(x, y)``, ``x`` to the right and ``y`` up
    ([contract, section 1][contract-1]). The swept field of view is hatched: the evaluator's own
    region (:func:`cbpp_opt.evaluate.swept_region`, whose area in each cell is the swept fraction
    ``H`` of ``f_c = sum W H``), clipped to the area. Each no-fly cell
    ([contract, section 8][contract-8]) is cross-hatched over its weight (legend entry "no-fly"); an
    instance without zones has no such patch. The title gives the method, the status and the
    coverage ``f_c`` (recomputed on ``instance`` from the path), with the length and smoothness
    against their limits. A result of a method whose answer is a bound
    (:attr:`~cbpp_opt.registry.MethodSpec.is_bound`: ``bound``, ``anyangle-bound``) shows its upper
    bound, not its incumbent path.

    Parameters
    ----------
    instance : Instance or str or os.PathLike
        The instance, or its JSON file.
    result : Result or str or os.PathLike or mapping or sequence of [x, y]
        A :class:`cbpp_opt.Result`, a result JSON file (``cbpp solve --out``), a result mapping
        (a result JSON dict or a ``results.csv`` row), or a bare path.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes (e.g. from ``plt.subplots()``). Default: a new
        :class:`matplotlib.figure.Figure` (no pyplot, no backend change).
    colorbar, legend : bool, default True
        Draw the colour bar and the legend.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn into (``ax.figure`` when ``ax`` is given); ``fig.savefig("p.png")``
        writes it, and a notebook shows it inline.

    Examples
    --------
    >>> from cbpp_opt import load_instance, solve, plot_path
    >>> inst = load_instance("data/paper/paper-bf-11x11.json")  # doctest: +SKIP
    >>> fig = plot_path(inst, solve(inst, "dijkstra"))  # doctest: +SKIP
    >>> fig.savefig("dijkstra.png")  # doctest: +SKIP
    """
    if isinstance(instance, (str, os.PathLike)):
        instance = load_instance(instance)
    require_instance(instance)
    rec = _as_record(result)
    if ax is not None and not isinstance(ax, Axes):
        raise InputError("ax", f"must be matplotlib Axes (e.g. from plt.subplots()) or None, got "
                               f"{type(ax).__name__}")
    if ax is None:
        aspect = min(max(instance.height / instance.width, 0.3), 2.0)
        side = 4.4 if aspect <= 1 else 4.4 * 1.5 / aspect  # the axes' width, inches
        fig = Figure(figsize=(side + 1.8, side * aspect + 1.8), layout="constrained")
        ax = fig.add_subplot()
    _draw(ax, instance, rec, colorbar=colorbar, legend=legend, fontsize=9)
    return ax.figure


def plot_paths(instance: Instance, results: Sequence[Any], title: str | None = None,
               ncols: int = 3) -> Figure:
    """Several results on one instance side by side, one :func:`plot_path` panel each.

    Parameters
    ----------
    instance : Instance
        The instance all results solve.
    results : sequence
        Anything :func:`plot_path` takes as ``result``.
    title : str, optional
        The figure's title.
    ncols : int, default 3
        Panels per row.

    Returns
    -------
    matplotlib.figure.Figure
    """
    require_instance(instance)
    if not isinstance(results, Sequence) or isinstance(results, str):
        raise InputError("results", f"must be a list of results or paths, got {type(results).__name__}")
    if isinstance(ncols, bool) or not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise InputError("ncols", f"must be a positive integer, got {ncols!r}")
    n = max(len(results), 1)
    ncols = max(1, min(int(ncols), n))
    nrows = math.ceil(n / ncols)
    aspect = min(max(instance.height / instance.width, 0.4), 2.5)
    fig = Figure(figsize=(4.0 * ncols + 0.8, (3.4 * aspect + 1.3) * nrows + 0.5),
                 layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    handles: dict[str, Any] = {}
    im = None
    for ax, r in zip(axes.flat, results):
        im, hs = _draw(ax, instance, _as_record(r), colorbar=False, legend=False, fontsize=8)
        handles.update({h.get_label(): h for h in hs})
    for ax in list(axes.flat)[len(results):]:
        ax.axis("off")
    if im is not None:  # one colour bar and one legend for every panel
        cb = fig.colorbar(im, ax=axes, shrink=min(0.9, 0.5 + 0.2 * nrows), pad=0.01)
        cb.set_label("priority weight W", fontsize=8)
        cb.ax.tick_params(labelsize=7)
        order = sorted(handles, key=lambda k: ("swept" not in k, k != "path", k[:1] != "S", k))
        fig.legend([handles[k] for k in order], order, loc="outside lower center",
                   ncol=len(order), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# --- the comparison's figures ------------------------------------------------------------------

def best_paths_figures(df: pd.DataFrame, instances: Mapping[str, Instance]) -> dict[str, Figure]:
    """One figure per instance: each method's best feasible run (else its best run) over W; a
    bound method's panel shows its bound (:func:`plot_path`).

    ``instances``: instance variant key -> :class:`Instance` (``read_instances(out)``). Returns
    ``{file stem: Figure}``."""
    figs: dict[str, Figure] = {}
    df = df[df["path"].notna() | df["method"].map(is_bound_method).astype(bool)].copy()
    if df.empty:
        return figs
    df["variant"] = df.apply(_variant, axis=1)
    for name, g in df.groupby("instance"):
        # the variant with the most methods, where sweeps made several
        variant = g.groupby("variant")["method"].nunique().idxmax()
        g = g[g["variant"] == variant]
        inst = instances.get(variant)
        if inst is None:
            continue
        best = [g[g["method"] == m].sort_values(["feasible", "coverage"], ascending=False).iloc[0]
                for m in sorted(g["method"].unique())]
        figs[f"paths_{_slug(name)}"] = plot_paths(
            inst, best, title=f"{name}: the best path of each method",
            ncols=min(4, len(best)))
    return figs


def best_paths(df: pd.DataFrame, out: Path) -> list[Path]:
    """Write :func:`best_paths_figures` as ``paths_<instance>.png`` in ``out``."""
    figs = best_paths_figures(df, read_instances(out))
    return [_save(fig, Path(out) / f"{stem}.png") for stem, fig in figs.items()]


def pareto_figures(df: pd.DataFrame) -> dict[str, Figure]:
    """Exact front (coverage vs eps_l, one curve per eps_s) with each heuristic's (f_l, f_c) points."""
    ex = df[(df["phase"] == 0) & df["status"].isin(EXACT_FRONT)]
    labelled = df.assign(_label=method_label(df))  # configurations apart, as in the tables
    figs: dict[str, Figure] = {}
    for name, g in ex.groupby("instance"):
        if g["eps_length"].nunique() < 2:
            continue
        fig = Figure(figsize=(5.5, 4), layout="constrained")
        ax = fig.add_subplot()
        for eps_s, c in g.groupby("eps_smoothness"):
            c = c.sort_values("eps_length")
            proven = c[c["status"] == OPTIMAL]
            line, = ax.plot(proven["eps_length"], proven["coverage"], "-o", ms=3,
                            label=f"exact, eps_s={eps_s:.2f}")
            open_ = c[c["status"] == TIME_LIMIT]
            if not open_.empty:  # unproven points: the incumbent, and a bar up to the bound
                ax.plot(open_["eps_length"], open_["coverage"], "x", color=line.get_color(), ms=6)
                ax.vlines(open_["eps_length"], open_["coverage"], open_["bound"],
                          color=line.get_color(), lw=3, alpha=0.4)
        h = labelled[(labelled["instance"] == name) & (labelled["phase"] == 1)
                     & labelled["feasible"]]
        for m, hm in h.groupby("_label"):
            ax.plot(hm["length"], hm["coverage"], ".", alpha=0.6, label=m)
        ax.set_xlabel("length f_l (exact: budget eps_l)")
        ax.set_ylabel("coverage f_c")
        ax.set_title(f"{name}: epsilon-constraint front\n(x and bar: unproven, incumbent to bound)",
                     fontsize=9)
        ax.legend(fontsize=7)
        figs[f"pareto_{_slug(name)}"] = fig
    return figs


def pareto(df: pd.DataFrame, out: Path) -> list[Path]:
    """Write :func:`pareto_figures` as ``pareto_<instance>.png`` in ``out``."""
    return [_save(fig, Path(out) / f"{stem}.png") for stem, fig in pareto_figures(df).items()]


def convergence_figures(df: pd.DataFrame, histories: dict) -> dict[str, Figure]:
    """Mean best fitness F(g) over seeds, per generational method (each configuration apart:
    :func:`~cbpp_opt.study.report.method_label`) and instance."""
    if not histories:
        return {}
    d = df.assign(_label=method_label(df))  # configurations apart, as in the tables
    d = d[d["key"].isin(histories)]
    figs: dict[str, Figure] = {}
    for name, g in d.groupby("instance"):
        fig = Figure(figsize=(5.5, 3.6), layout="constrained")
        ax = fig.add_subplot()
        for m, gm in g.groupby("_label"):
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
        figs[f"convergence_{_slug(name)}"] = fig
    return figs


def convergence(df: pd.DataFrame, histories: dict, out: Path) -> list[Path]:
    """Write :func:`convergence_figures` as ``convergence_<instance>.png`` in ``out``."""
    return [_save(fig, Path(out) / f"{stem}.png")
            for stem, fig in convergence_figures(df, histories).items()]


def sweep_figures(df: pd.DataFrame) -> dict[str, Figure]:
    """Paper Fig. 15-17: f_l, f_s, f_c and f_R against each swept parameter, per method."""
    figs: dict[str, Figure] = {}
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
        fig = Figure(figsize=(13, 3.2), layout="constrained")
        axes = fig.subplots(1, 4)
        for m, g in dd.groupby("method"):
            if g[col].nunique() < 2:
                continue
            mean = g.groupby(col)[["length", "smoothness", "coverage", "rise"]].mean()
            for ax, metric in zip(axes, mean.columns):
                ax.plot(mean.index, mean[metric], "-o", ms=3, label=m)
        for ax, metric in zip(axes, ("f_l", "f_s", "f_c", "f_R")):
            ax.set_xlabel(label)
            ax.set_title(metric, fontsize=9)
        if not axes[0].get_legend_handles_labels()[0]:
            continue  # no method varied this parameter
        axes[0].legend(fontsize=7)
        figs[f"sweep_{_slug(label)}"] = fig
    return figs


def sweeps(df: pd.DataFrame, out: Path) -> list[Path]:
    """Write :func:`sweep_figures` as ``sweep_<parameter>.png`` in ``out``."""
    return [_save(fig, Path(out) / f"{stem}.png") for stem, fig in sweep_figures(df).items()]


def write_plots(df: pd.DataFrame, histories: dict, out: Path) -> list[Path]:
    """Write every figure of the report in ``out``; returns the PNG paths."""
    return best_paths(df, out) + pareto(df, out) + convergence(df, histories, out) + sweeps(df, out)


__all__ = ["plot_path", "plot_paths", "best_paths_figures", "pareto_figures",
           "convergence_figures", "sweep_figures", "best_paths", "pareto", "convergence", "sweeps",
           "write_plots"]
