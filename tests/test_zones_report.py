"""The studies show the no-fly zones (the contract's section 8): the figures hatch each no-fly cell,
the report says how many cells of each variant are no-fly, and a study without zones shows
neither."""

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PatchCollection

from cbpp_opt.instance import instance_from_dict, save_instance
from cbpp_opt.registry import solve
from cbpp_opt.study import load_study, make_study, read_results, run_study
from cbpp_opt.study.plots import best_paths_figures, plot_path, plot_paths
from cbpp_opt.study.report import no_fly_cells, reference_table, write_report
from cbpp_opt.study.store import read_instances

ROOT = Path(__file__).resolve().parents[1]
ZONES = [(2, 2), (3, 2), (2, 3), (4, 0)]


def _instance(name: str, no_fly=()):
    d = {"name": name, "start": [0, 0], "goal": [5, 5], "fov": 3, "eps_length": 14.0,
         "eps_smoothness": math.pi, "moves": 4,
         "weights": np.random.default_rng(7).random((6, 6)).round(3).tolist()}
    if no_fly:
        d["no_fly"] = [list(c) for c in no_fly]
    return instance_from_dict(d)


def _hatched(ax) -> list[PatchCollection]:
    return [c for c in ax.collections if isinstance(c, PatchCollection) and c.get_hatch()]


def _cells(collection: PatchCollection) -> set[tuple[int, int]]:
    """The cells of a collection of unit squares, from their vertices in data coordinates."""
    out = set()
    for p in collection.get_paths():
        v = p.vertices
        lo, hi = v.min(axis=0), v.max(axis=0)
        assert np.allclose(hi - lo, 1.0)  # one whole cell, [x - 0.5, x + 0.5] x [y - 0.5, y + 0.5]
        centre = (lo + hi) / 2
        assert np.allclose(centre, np.round(centre))
        out.add((int(round(centre[0])), int(round(centre[1]))))
    return out


def _study(folder, out, methods):
    return make_study({"instances": [str(folder)], "methods": methods, "time_limit": 5.0,
                       "exact_time_limit": 10.0, "seeds": 1, "out": str(out)})


@pytest.fixture(scope="module")
def zone_study(tmp_path_factory):
    """A small study of an instance with zones and one without: shortest, dijkstra and exact."""
    tmp = tmp_path_factory.mktemp("zones")
    save_instance(_instance("zoned", ZONES), tmp / "inst" / "zoned.json")
    save_instance(_instance("open"), tmp / "inst" / "open.json")
    csv = run_study(_study(tmp / "inst", tmp / "o", ["shortest", "dijkstra"]), jobs=1,
                    progress=False)
    return csv.parent


@pytest.fixture(scope="module")
def open_study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("open")
    save_instance(_instance("open"), tmp / "inst" / "open.json")
    csv = run_study(_study(tmp / "inst", tmp / "o", ["shortest", "dijkstra"]), jobs=1,
                    progress=False)
    return csv.parent


def test_plot_path_hatches_exactly_the_zone_cells():
    inst = _instance("zoned", ZONES)
    fig = plot_path(inst, solve(inst, "exact", time_limit=10))
    ax = fig.axes[0]
    (zones,) = _hatched(ax)
    assert _cells(zones) == set(ZONES) and len(zones.get_paths()) == len(ZONES)
    assert "no-fly" in [t.get_text() for t in ax.get_legend().get_texts()]
    # over the weights, under the swept field of view and the path
    image = ax.get_images()[0]
    above = [p.get_zorder() for p in ax.patches] + [ln.get_zorder() for ln in ax.get_lines()]
    assert image.get_zorder() < zones.get_zorder() < min(above)
    # a visible hatch: an edge colour that is not transparent
    assert zones.get_edgecolor()[0][3] > 0


def test_no_zones_no_hatch_and_no_legend_entry():
    inst = _instance("open")
    fig = plot_path(inst, solve(inst, "dijkstra"))
    ax = fig.axes[0]
    assert not _hatched(ax) and not ax.collections
    assert "no-fly" not in [t.get_text() for t in ax.get_legend().get_texts()]
    fig = plot_paths(inst, [solve(inst, "shortest")] * 2)
    assert not any(_hatched(a) for a in fig.axes)
    assert "no-fly" not in [t.get_text() for t in fig.legends[0].get_texts()]


def test_panels_hatch_the_zones_even_without_a_path():
    inst = _instance("zoned", ZONES)
    fig = plot_paths(inst, [solve(inst, "exact", time_limit=10),
                                {"method": "shortest", "status": "not_found", "path": None}], ncols=2)
    panels = [a for a in fig.axes if a.get_images()]
    assert len(panels) == 2
    for ax in panels:  # a panel with "no path" still shows where the UAV may not fly
        (zones,) = _hatched(ax)
        assert _cells(zones) == set(ZONES)
    assert "no-fly" in [t.get_text() for t in fig.legends[0].get_texts()]


def test_report_counts_no_fly_cells_and_hatches_the_figure(zone_study):
    text = write_report(zone_study).read_text()
    refs = text.split("## References per instance variant")[1].split("## Per method")[0]
    header = next(ln for ln in refs.splitlines() if ln.startswith("| variant"))
    cols = [c.strip() for c in header.strip("|").split("|")]
    assert cols[:2] == ["variant", "no_fly"]
    rows = {ln.split("|")[1].strip(): ln.split("|")[2].strip() for ln in refs.splitlines()
            if ln.startswith("| zoned") or ln.startswith("| open")}
    assert rows == {"zoned": str(len(ZONES)), "open": "0"}
    assert "`no_fly`: the variant's number of no-fly cells" in refs
    assert (zone_study / "paths_zoned.png").is_file() and "paths_zoned.png" in text
    figs = best_paths_figures(read_results(zone_study / "results.csv"), read_instances(zone_study))
    for ax in [a for a in figs["paths_zoned"].axes if a.get_images()]:
        (zones,) = _hatched(ax)
        assert _cells(zones) == set(ZONES)
    assert not any(_hatched(a) for a in figs["paths_open"].axes)


def test_report_without_zones_has_no_no_fly_column(open_study):
    text = write_report(open_study, plots=False).read_text()
    assert "no_fly" not in text and "no-fly" not in text
    df = read_results(open_study / "results.csv")
    assert no_fly_cells(df, read_instances(open_study)) == {}
    assert "no_fly" not in reference_table(df).columns


def test_bundled_no_fly_study_config():
    study = load_study(ROOT / "studies" / "maps-nofly.toml")
    maps = load_study(ROOT / "studies" / "maps.toml")
    assert study.instances[0].endswith("lost-person-nofly.json")
    assert study.out.endswith("maps-nofly")
    assert study.exact_time_limit == 120
    # the settings of the zone-free maps study, apart from the instance and the folder
    for field in ("methods", "seeds", "time_limit", "n_l", "eps_s", "params", "exact", "bounds",
                  "exact_max_cells", "exact_time_limit", "protocol"):
        assert getattr(study, field) == getattr(maps, field), field


def test_n_l_sweep_of_an_instance_with_no_walk_is_refused_before_anything_runs(tmp_path):
    """Zones that wall S in leave the instance valid (contract, section 8) but with no d_min, so an
    ``n_l`` sweep has no budget: the study and the paper protocol refuse it, naming ``n_l`` and the
    instance, before any run is written."""
    from cbpp_opt.errors import InputError
    from cbpp_opt.study.protocol import protocol_options, run_paper_protocol

    save_instance(_instance("walled", [(1, 0), (0, 1), (1, 1)]), tmp_path / "inst" / "walled.json")
    study = make_study({"instances": [str(tmp_path / "inst")], "methods": ["shortest"], "seeds": 1,
                        "n_l": [0.5], "out": str(tmp_path / "o")})
    with pytest.raises(InputError) as err:
        run_study(study, jobs=1, progress=False)
    assert err.value.field.endswith("walled.json: n_l") and "'walled'" in err.value.message
    paper = make_study({"instances": [str(tmp_path / "inst")], "seeds": 1, "exact": "milp",
                        "out": str(tmp_path / "p"), "protocol": "paper"})
    with pytest.raises(InputError) as err:
        run_paper_protocol(paper, protocol_options({"apf_C": [0.0], "n_l": [0.4]}), jobs=1,
                           progress=False)
    assert err.value.field.endswith("walled.json: n_l") and "'walled'" in err.value.message
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").rglob("*.csv"))
    assert not (tmp_path / "p").exists() or not any((tmp_path / "p").rglob("*.csv"))
    # without the sweep, the same instance is studied: shortest proves there is no path
    csv = run_study(make_study({"instances": [str(tmp_path / "inst")], "methods": ["shortest"],
                                "seeds": 1, "out": str(tmp_path / "q")}), jobs=1, progress=False)
    rows = read_results(csv)
    assert set(rows[rows["method"] == "shortest"]["status"]) == {"infeasible"}


def test_report_says_when_a_variant_has_no_feasible_path(tmp_path):
    """A wall of zones between S and G: the exact solver, ``anyangle-bound`` and ``shortest``
    prove that no path exists. The report said so nowhere (empty references, runs counted with
    nothing else); its references give kind ``infeasible`` with the prover, the per-method table
    counts the proofs."""
    wall = [(3, y) for y in range(6)]
    save_instance(_instance("walled", wall), tmp_path / "inst" / "walled.json")
    save_instance(_instance("open"), tmp_path / "inst" / "open.json")
    study = _study(tmp_path / "inst", tmp_path / "o", ["shortest", "anyangle-bound"])
    df = read_results(run_study(study, jobs=1, progress=False))
    refs = reference_table(df)
    assert refs.loc["walled", ["lattice_kind", "lattice_by", "anyangle_kind", "anyangle_by"]].tolist() == [
        "infeasible", "exact", "infeasible", "anyangle-bound"]
    assert math.isnan(refs.loc["walled", "lattice_reference"]) and math.isnan(refs.loc["walled", "anyangle_bound"])
    assert refs.loc["open", ["lattice_kind", "anyangle_kind"]].tolist() == ["proven", "bound"]
    text = write_report(tmp_path / "o", plots=False).read_text()
    assert "| walled" in text and "infeasible" in text.split("## Per method")[0].split("walled")[1]
    from cbpp_opt.study.report import method_summary

    summary = method_summary(df)
    assert summary.loc[("shortest", ""), "infeasible"] == 1 and summary.loc[("exact", ""), "infeasible"] == 1
