"""Figures: no backend change on import, plot_path's content, and the report's path figures."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch

from cbpp_opt.evaluate import swept_fraction
from cbpp_opt.instance import save_instance
from cbpp_opt.registry import solve
from cbpp_opt.result import make_result
from cbpp_opt.study import make_study, read_results, run_study
from cbpp_opt.study.plots import best_paths, best_paths_figures, plot_path, plot_paths
from cbpp_opt.study.store import read_instances
from helpers import make_instance


def _python(code: str, **env) -> str:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, **env})
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_plots_keeps_the_backend():
    code = ("import matplotlib, sys\n"
            "import cbpp_opt.study.plots\n"
            "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)")
    assert _python(code, MPLBACKEND="svg") == "svg False"


def test_importing_cbpp_opt_imports_no_matplotlib():
    code = ("import sys, cbpp_opt, cbpp_opt.cli, cbpp_opt.study\n"
            "before = 'matplotlib' in sys.modules\n"
            "f = cbpp_opt.plot_path\n"
            "print(before, f.__module__, 'matplotlib.pyplot' in sys.modules)")
    assert _python(code, MPLBACKEND="svg") == "False cbpp_opt.study.plots False"


@pytest.fixture
def inst():
    return make_instance(7, 5, pattern="squarel", start=(0, 0), goal=(6, 4), eps_length=14,
                         eps_smoothness=math.pi / 2, name="plot-7x5")


def _legend_labels(ax):
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def _colorbar_axes(fig):
    return [ax for ax in fig.axes if ax.get_ylabel() == "priority weight W"]


def test_plot_path_figure(inst):
    r = solve(inst, "dijkstra")
    fig = plot_path(inst, r)
    assert isinstance(fig, Figure)
    assert len(_colorbar_axes(fig)) == 1
    (ax,) = [a for a in fig.axes if a not in _colorbar_axes(fig)]
    labels = _legend_labels(ax)
    assert any(t.startswith("S ") for t in labels) and any(t.startswith("G ") for t in labels)
    assert "path" in labels and any("swept" in t for t in labels)
    title = ax.get_title()
    assert "dijkstra" in title and r.status in title and f"{r.coverage:.2f}" in title
    # cell (x, y) centred on the integer point (x, y), x right, y up
    assert ax.get_xlim() == (-0.5, 6.5) and ax.get_ylim() == (-0.5, 4.5)
    image = ax.get_images()[0]
    assert np.array_equal(image.get_array(), inst.weights) and image.origin == "lower"
    line = next(ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1)
    assert np.array_equal(np.c_[line.get_xdata(), line.get_ydata()], np.asarray(r.path, float))
    # the swept field of view is the evaluator's: it holds the path, and cells it misses (H = 0)
    (patch,) = [p for p in ax.patches if isinstance(p, PathPatch)]
    region = patch.get_path()
    assert region.contains_points(np.asarray(r.path, float)).all()
    H = swept_fraction(inst, r.path)
    ys, xs = np.nonzero(H == 0)
    assert len(xs) and not region.contains_points(np.c_[xs, ys]).any()
    ys, xs = np.nonzero(H == 1)
    assert region.contains_points(np.c_[xs, ys] + 0.01).all()


def test_plot_path_reads_well_as_png(inst, tmp_path):
    fig = plot_path(inst, solve(inst, "apf"))
    fig.savefig(tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_path_takes_a_path_a_result_file_and_axes(inst, tmp_path):
    pts = [[0, 0], [6, 0], [6, 4]]
    fig = plot_path(inst, pts)
    assert "path" in fig.axes[0].get_title()
    r = solve(inst, "shortest")
    (tmp_path / "r.json").write_text(r.to_json())
    save_instance(inst, tmp_path / "i.json")
    fig2 = plot_path(tmp_path / "i.json", str(tmp_path / "r.json"))
    assert "shortest" in fig2.axes[0].get_title()
    host = Figure()
    ax = host.add_subplot()
    assert plot_path(inst, r, ax=ax, colorbar=False) is host
    assert not _colorbar_axes(host) and len(host.axes) == 1


def test_bound_shows_its_bound_not_a_path(inst):
    r = make_result(inst, "bound", "feasible", [[0, 0], [6, 0], [6, 4]], bound=12.345)
    fig = plot_path(inst, r)
    ax = fig.axes[0]
    assert "upper bound 12.35" in ax.get_title()
    assert any("upper bound 12.35" in t.get_text() for t in ax.texts)
    assert not any(len(ln.get_xdata()) > 1 for ln in ax.get_lines())  # no walk drawn
    assert "path" not in _legend_labels(ax)


def test_anyangle_bound_shows_its_bound_not_its_segment(inst):
    r = make_result(inst, "anyangle-bound", "feasible", [[0, 0], [6, 4]], bound=20.5)
    ax = plot_path(inst, r).axes[0]
    assert ax.get_title().startswith("anyangle-bound: upper bound 20.5")
    assert any("upper bound 20.5\non the any-angle coverage optimum" == t.get_text()
               for t in ax.texts)
    assert not any(len(ln.get_xdata()) > 1 for ln in ax.get_lines())  # no segment drawn
    assert not [p for p in ax.patches if isinstance(p, PathPatch)]  # nor its swept region


def test_no_path(inst):
    r = make_result(inst, "abe", "error", None, message="boom")
    ax = plot_path(inst, r).axes[0]
    assert "error" in ax.get_title() and any(t.get_text() == "no path" for t in ax.texts)


def test_report_path_figures(inst, tmp_path):
    save_instance(inst, tmp_path / "inst" / "i.json")
    study = make_study({"instances": [str(tmp_path / "inst")],
                        "methods": ["shortest", "dijkstra", "apf"],
                        "exact": "milp", "exact_max_cells": 1, "exact_time_limit": 5,
                        "out": str(tmp_path / "out")})  # the instance is "large": a bound run
    csv_path = run_study(study, jobs=1, progress=False)
    df = read_results(csv_path)
    assert set(df["method"]) == {"anyangle-bound", "apf", "bound", "dijkstra", "shortest"}
    figs = best_paths_figures(df, read_instances(csv_path.parent))
    (fig,) = figs.values()
    panels = {a.get_title().split(":")[0]: a for a in fig.axes if a.get_title()}
    assert sorted(panels) == ["anyangle-bound", "apf", "bound", "dijkstra", "shortest"]
    for name, problem in (("bound", "lattice"), ("anyangle-bound", "any-angle")):
        b = df[df["method"] == name]["bound"].iloc[0]
        ax = panels[name]  # the bound, not the incumbent's path
        assert ax.get_title().startswith(f"{name}: upper bound {b:.4g}")
        assert any(t.get_text().endswith(f"on the {problem} coverage optimum") for t in ax.texts)
        assert not any(len(ln.get_xdata()) > 1 for ln in ax.get_lines())
    assert any(len(ln.get_xdata()) > 1 for ln in panels["apf"].get_lines())  # a planner's path
    assert len(_colorbar_axes(fig)) == 1
    legend_labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"S (0, 0)", "G (6, 4)", "path"} <= set(legend_labels)
    pngs = best_paths(df, csv_path.parent)
    assert [p.name for p in pngs] == ["paths_plot-7x5.png"] and pngs[0].stat().st_size > 0


def test_plot_paths_panels(inst):
    rs = [solve(inst, m) for m in ("shortest", "dijkstra", "apf")]
    fig = plot_paths(inst, rs, title="three", ncols=2)
    panels = [a for a in fig.axes if a.get_title()]
    assert len(panels) == 3 and fig.get_suptitle() == "three"
    assert json.dumps(sorted(a.get_title().split(":")[0] for a in panels)) == \
        '["apf", "dijkstra", "shortest"]'


def test_plot_path_refuses_axes_and_instances_of_the_wrong_kind(inst):
    from cbpp_opt.errors import InputError
    from cbpp_opt.study.plots import plot_path, plot_paths

    walk = [list(inst.start), list(inst.goal)]
    for call, field in ((lambda: plot_path(inst, walk, ax=5), "ax"),
                        (lambda: plot_path(inst.to_dict(), walk), "instance"),
                        (lambda: plot_paths(inst, walk[0][0]), "results"),
                        (lambda: plot_paths(inst, [walk], ncols=0), "ncols"),
                        (lambda: plot_paths("x", [walk]), "instance")):
        with pytest.raises(InputError) as e:
            call()
        assert e.value.field == field
