"""Maps in ([contract, section 7][contract-7]): rasters to instances: row order, georeferencing,
resampling, nodata, normalisation, start and goal in world coordinates, and every bad raster as an
InputError."""

import json
import math
import sys

import numpy as np
import pytest
import rasterio
from rasterio.enums import Resampling
from rasterio.transform import Affine, from_origin

from cbpp_opt.errors import InputError
from cbpp_opt.instance import eps_length_for, instance_from_dict, load_instance, save_instance
from cbpp_opt.maps import (DEFAULT_EPS_SMOOTHNESS, DEFAULT_N_L, area_average,
                           instance_from_raster, world_to_cell)
from helpers import ROOT, run_cli

CRS = "EPSG:32633"
# a non-trivial transform: 20 m x 30 m cells, an origin off any round number
TRANSFORM = from_origin(600123.5, 4999876.25, 20.0, 30.0)


def write_tif(path, data, transform=TRANSFORM, crs=CRS, nodata=None, dtype=None):
    data = np.asarray(data)
    dtype = dtype or data.dtype
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=data.shape[0],
                       count=1, dtype=dtype, crs=crs, transform=transform, nodata=nodata) as dst:
        dst.write(data.astype(dtype), 1)
    return path


def values(h=6, w=9, seed=0):
    return np.random.default_rng(seed).random((h, w))


run = run_cli  # ``cbpp instance`` and the rest through cli.main


# --- row order and georeferencing ---------------------------------------------------------------

def test_csv_first_row_is_the_top_of_the_area(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("1.0,0.0,0.0,0.25\n0.0,0.5,0.0,0.0\n0.0,0.0,0.0,0.75\n")
    inst = instance_from_raster(p, start=(0, 0), goal=(3, 2), normalise="none")
    assert (inst.width, inst.height) == (4, 3)
    assert inst.weights[inst.height - 1].tolist() == [1.0, 0.0, 0.0, 0.25]  # the first CSV row
    assert inst.weights[0].tolist() == [0.0, 0.0, 0.0, 0.75]  # the last one is y = 0
    assert inst.weights[1, 1] == 0.5
    assert inst.geo is None and inst.name == "m"


@pytest.mark.parametrize("text", ["1;0;0.5\n0;0;0\n", "1\t0\t0.5\n0\t0\t0\n", "1 0  0.5\n0 0 0\n",
                                  "\ufeff1,0,0.5\r\n0,0,0\r\n\n"])
def test_csv_separators(tmp_path, text):
    p = tmp_path / "m.csv"
    p.write_text(text, encoding="utf-8")
    inst = instance_from_raster(p, start=(0, 0), goal=(2, 1), normalise="none")
    assert inst.weights.tolist() == [[0, 0, 0], [1, 0, 0.5]]


def test_npy_row_0_is_the_top(tmp_path):
    a = np.array([[2.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    np.save(tmp_path / "m.npy", a)
    inst = instance_from_raster(tmp_path / "m.npy", start=(0, 0), goal=(1, 2))
    assert np.array_equal(inst.weights, (a / 2.0)[::-1])


def test_image_grey_levels_and_colour(tmp_path):
    from PIL import Image

    grey = np.array([[255, 0, 51], [0, 102, 0]], dtype=np.uint8)
    Image.fromarray(grey, mode="L").save(tmp_path / "g.png")
    inst = instance_from_raster(tmp_path / "g.png", start=(0, 0), goal=(2, 1))
    assert np.allclose(inst.weights, (grey / 255.0)[::-1])
    rgb = np.zeros((2, 3, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 0, 0)  # pure red: luma 0.299
    rgb[1, 2] = (0, 0, 255)  # pure blue: luma 0.114
    rgb[0, 1] = (255, 255, 255)
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.png")
    inst = instance_from_raster(tmp_path / "c.png", start=(0, 0), goal=(2, 1))
    assert inst.weights[1, 1] == 1.0  # white
    assert inst.weights[1, 0] == pytest.approx(0.299, abs=2 / 255)
    assert inst.weights[0, 2] == pytest.approx(0.114, abs=2 / 255)
    rgba = np.full((2, 2, 4), 200, dtype=np.uint8)
    rgba[0, 1, 3] = 0  # transparent: nodata
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    inst = instance_from_raster(tmp_path / "a.png", start=(0, 0), goal=(1, 1))
    assert inst.weights.tolist() == [[1.0, 1.0], [1.0, 0.0]]


def test_geotiff_weights_and_geo(tmp_path):
    a = values()
    p = write_tif(tmp_path / "m.tif", a)
    inst = instance_from_raster(p, start=(0, 0), goal=(8, 5), normalise="none")
    assert inst.geo == {"crs": CRS, "transform": list(TRANSFORM[:6])}
    h = inst.height
    for row in range(a.shape[0]):
        for col in range(a.shape[1]):
            assert inst.weights[h - 1 - row, col] == a[row, col]  # cell (x, y) = (col, h-1-row)
    assert inst.eps_smoothness == DEFAULT_EPS_SMOOTHNESS == math.pi / 2
    assert inst.eps_length == pytest.approx((1 + DEFAULT_N_L) * (8 + 5))


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")
def test_plain_tiff_is_an_image(tmp_path):
    a = (values() * 100).astype(np.uint8)
    with rasterio.open(tmp_path / "m.tif", "w", driver="GTiff", width=9, height=6, count=1,
                       dtype="uint8") as dst:
        dst.write(a, 1)
    inst = instance_from_raster(tmp_path / "m.tif", start=(0, 0), goal=(8, 5))
    assert inst.geo is None and np.allclose(inst.weights, (a / a.max())[::-1])


def test_geo_survives_save_load_with_and_a_study(tmp_path):
    from cbpp_opt.study import make_study, run_study
    from cbpp_opt.study.store import read_instances

    inst = instance_from_raster(write_tif(tmp_path / "m.tif", values()), start=(0, 0),
                                goal=(8, 5), name="geo-map")
    save_instance(inst, tmp_path / "inst" / "m.json")
    back = load_instance(tmp_path / "inst" / "m.json")
    assert back.geo == inst.geo and np.array_equal(back.weights, inst.weights)
    assert back.with_(moves=8).geo == inst.geo
    study = make_study({"instances": [str(tmp_path / "inst")], "methods": ["shortest"],
                        "exact": None, "bounds": False, "out": str(tmp_path / "out")})
    run_study(study, jobs=1, progress=False)
    (stored,) = read_instances(tmp_path / "out").values()
    assert stored.geo == inst.geo


def test_plot_path_draws_world_axes(tmp_path):
    from cbpp_opt.registry import solve
    from cbpp_opt.study.plots import plot_path

    inst = instance_from_raster(write_tif(tmp_path / "m.tif", values()), start=(0, 0),
                                goal=(8, 5))
    fig = plot_path(inst, solve(inst, "shortest"))
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (cell of 20 x 30 m)" and ax.get_ylabel() == "y (cell)"
    top, right = ax.child_axes
    assert "easting" in top.get_xlabel() and CRS in top.get_xlabel()
    assert "northing" in right.get_ylabel()
    # the secondary axes span the raster's world extent: cell edges -0.5 .. w - 0.5 are the
    # raster's left and right edges, y = h - 0.5 its top (row 0)
    a, _, c, _, e, f = inst.geo["transform"]
    fig.draw_without_rendering()
    assert top.get_xlim() == pytest.approx((c, c + a * inst.width))
    assert sorted(right.get_ylim()) == pytest.approx(sorted((f + e * inst.height, f)))
    assert right.get_ylim()[1] == pytest.approx(f)  # the top of the plot is the raster's row 0
    fig.savefig(tmp_path / "p.png")
    # no geo: no world axes
    plain = instance_from_dict({**inst.to_dict(), "geo": None})
    assert not plot_path(plain, solve(plain, "shortest")).axes[0].child_axes


# --- world coordinates --------------------------------------------------------------------------

def test_world_start_and_goal_give_the_cell_that_holds_them(tmp_path):
    a = values()
    p = write_tif(tmp_path / "m.tif", a)
    # the centre of raster (row 1, col 2) and a point inside raster (row 5, col 8)
    sx, sy = TRANSFORM @ (2.5, 1.5)
    gx, gy = TRANSFORM @ (8.9, 5.1)
    inst = instance_from_raster(p, start_world=(sx, sy), goal_world=f"{gx},{gy}", n_l=1.0)
    assert inst.start == (2, 6 - 1 - 1) and inst.goal == (8, 0)
    assert inst.eps_length == pytest.approx(eps_length_for(inst.start, inst.goal, 4, 1.0))


def test_world_to_cell_edges():
    t = list(TRANSFORM[:6])
    # a point on an edge shared by two cells goes to the larger column and row (smaller y)
    assert world_to_cell(TRANSFORM @ (3.0, 2.0), t, 9, 6) == (3, 6 - 1 - 2)
    # the raster's far corner belongs to the last cell
    assert world_to_cell(TRANSFORM @ (9.0, 6.0), t, 9, 6) == (8, 0)
    assert world_to_cell(TRANSFORM @ (0.0, 0.0), t, 9, 6) == (0, 5)
    with pytest.raises(InputError) as e:
        world_to_cell(TRANSFORM @ (9.01, 3.0), t, 9, 6, "goal_world")
    assert e.value.field == "goal_world" and "outside the raster" in e.value.message


def test_start_on_a_nodata_cell_is_allowed(tmp_path):
    a = values()
    a[0, 0] = -1.0
    inst = instance_from_raster(write_tif(tmp_path / "m.tif", a, nodata=-1.0),
                                start=(0, 5), goal=(8, 0))
    assert inst.weights[5, 0] == 0.0 and inst.start == (0, 5)


# --- resampling ---------------------------------------------------------------------------------

@pytest.mark.parametrize("shape,cells", [((6, 9), (3, 2)),   # integer factors 3 x 3
                                         ((6, 9), (4, 4)),   # non-integer 2.25 x 1.5
                                         ((7, 10), (3, 5)),  # non-integer 3.33 x 1.4
                                         ((5, 4), (7, 9))])  # upsampling
def test_area_average_keeps_the_mass_and_equals_gdal_average(tmp_path, shape, cells):
    a = values(*shape, seed=3)
    W, H = cells
    out = area_average(a, W, H)
    assert out.shape == (H, W)
    assert out.sum() == pytest.approx(a.sum() * (W * H) / a.size, rel=1e-12)
    assert out.min() >= a.min() - 1e-12 and out.max() <= a.max() + 1e-12
    # GDAL's average resampling is area-weighted for non-integer factors too
    with rasterio.open(write_tif(tmp_path / "m.tif", a)) as src:
        ref = src.read(1, out_shape=(H, W), resampling=Resampling.average)
    if W <= shape[1] and H <= shape[0]:
        assert np.allclose(out, ref, atol=1e-12)


def test_area_average_by_hand():
    # 3 columns to 2: new cell 0 = old 0 + half of old 1, over 1.5
    a = np.array([[3.0, 6.0, 9.0]])
    assert area_average(a, 2, 1).tolist() == [[(3 + 3) / 1.5, (3 + 9) / 1.5]]


def test_resampled_geotiff_instance(tmp_path):
    a = values(6, 9)
    p = write_tif(tmp_path / "m.tif", a)
    inst = instance_from_raster(p, start=(0, 0), goal=(3, 3), cells="4x4", normalise="none")
    assert (inst.width, inst.height) == (4, 4)
    assert inst.weights.sum() == pytest.approx(a.sum() * 16 / 54, rel=1e-12)
    with rasterio.open(p) as src:
        scaled = src.transform @ src.transform.scale(src.width / 4, src.height / 4)
        ref = src.read(1, out_shape=(4, 4), resampling=Resampling.average)
    assert inst.geo["transform"] == pytest.approx(list(scaled[:6]), abs=1e-9)
    assert np.allclose(inst.weights[::-1], ref, atol=1e-12)
    # the world extent is the raster's: the new grid's far corner is the old one's
    t = Affine(*inst.geo["transform"])
    assert t @ (4, 4) == pytest.approx(TRANSFORM @ (9, 6))


def test_nodata_and_nan_get_weight_0_before_averaging(tmp_path):
    a = np.full((2, 4), 0.8)
    a[0, 0] = -9999.0
    a[1, 3] = np.nan
    p = write_tif(tmp_path / "m.tif", a, nodata=-9999.0)
    inst = instance_from_raster(p, start=(0, 0), goal=(3, 1), normalise="none")
    assert inst.weights[1, 0] == 0.0 and inst.weights[0, 3] == 0.0  # flipped rows
    assert inst.weights[1, 1] == 0.8
    # a 2x1 cell half nodata gets half the weight of its land: nodata counts as 0 in the average
    half = instance_from_raster(p, start=(0, 0), goal=(1, 0), cells=(2, 1), normalise="none")
    assert half.weights.tolist() == [[pytest.approx(0.8 * 3 / 4), pytest.approx(0.8 * 3 / 4)]]
    # minmax: nodata plays no part in the minimum
    b = np.array([[100.0, 150.0, 200.0, -1.0]])
    mm = instance_from_raster(write_tif(tmp_path / "b.tif", b, nodata=-1.0), start=(0, 0),
                              goal=(3, 0), normalise="minmax")
    assert mm.weights.tolist() == [[0.0, 0.5, 1.0, 0.0]]
    arr = np.array([[np.nan, 2.0], [4.0, 1.0]])
    np.save(tmp_path / "n.npy", arr)
    assert instance_from_raster(tmp_path / "n.npy", start=(0, 0), goal=(1, 1)).weights.tolist() \
        == [[1.0, 0.25], [0.0, 0.5]]
    (tmp_path / "n.csv").write_text("nan,2\n4,\n")
    assert instance_from_raster(tmp_path / "n.csv", start=(0, 0), goal=(1, 1)).weights.tolist() \
        == [[1.0, 0.0], [0.0, 0.5]]


def test_normalisations(tmp_path):
    np.save(tmp_path / "m.npy", np.array([[2.0, 4.0], [6.0, 8.0]]))
    get = lambda how: instance_from_raster(tmp_path / "m.npy", start=(0, 0), goal=(1, 1),  # noqa: E731
                                           normalise=how).weights[::-1].tolist()
    assert get("max") == [[0.25, 0.5], [0.75, 1.0]]
    assert get("minmax") == [[0.0, pytest.approx(1 / 3)], [pytest.approx(2 / 3), 1.0]]
    np.save(tmp_path / "c.npy", np.full((2, 2), 7.0))  # constant: all 1 under max and minmax
    for how in ("max", "minmax"):
        inst = instance_from_raster(tmp_path / "c.npy", start=(0, 0), goal=(1, 1), normalise=how)
        assert inst.weights.tolist() == [[1.0, 1.0], [1.0, 1.0]]


# --- bad input ------------------------------------------------------------------------------------

def _bad_files(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "blank.csv").write_text("\n \n")
    (tmp_path / "text.csv").write_text("1,2,3\n4,abc,6\n")
    (tmp_path / "header.csv").write_text("a,b\n1,2\n")
    (tmp_path / "ragged.csv").write_text("1,2,3\n4,5\n")
    (tmp_path / "inf.csv").write_text("1,inf\n")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00\x01")
    (tmp_path / "nodata.csv").write_text("nan,nan\n,\n")
    (tmp_path / "junk.tif").write_bytes(b"not a tiff at all")
    (tmp_path / "junk.png").write_bytes(b"\x89PNG not really")
    (tmp_path / "junk.npy").write_bytes(b"nonsense")
    (tmp_path / "m.xyz").write_text("1,2\n")
    np.save(tmp_path / "cube.npy", np.zeros((2, 2, 2)))
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    np.save(tmp_path / "strings.npy", np.array([["a", "b"]]))
    (tmp_path / "dir.csv").mkdir()
    write_tif(tmp_path / "allnodata.tif", np.full((3, 3), -5.0), nodata=-5.0)
    write_tif(tmp_path / "allnan.tif", np.full((3, 3), np.nan))
    write_tif(tmp_path / "ok.tif", values(3, 3))
    np.save(tmp_path / "neg.npy", np.array([[1.0, -2.0]]))
    np.save(tmp_path / "big.npy", np.array([[1.0, 2.0]]))
    np.save(tmp_path / "inf.npy", np.array([[1.0, np.inf], [1.0, 1.0]]))
    np.save(tmp_path / "zero.npy", np.zeros((2, 2)))


@pytest.mark.parametrize("name,kwargs,field,needle", [
    ("empty.csv", {}, "raster", "no rows"),
    ("blank.csv", {}, "raster", "no rows"),
    ("text.csv", {}, "raster", "line 2, column 2: 'abc' is not a number"),
    ("header.csv", {}, "raster", "no header line"),
    ("ragged.csv", {}, "raster", "line 2 has 2 values"),
    ("inf.csv", {}, "raster", "not a finite number"),
    ("inf.npy", {}, "raster", "row 0, col 1 (row 0 on top) is inf, not"),  # the value, not its numpy repr
    ("binary.csv", {}, "raster", "not UTF-8"),
    ("nodata.csv", {}, "raster", "every cell is nodata"),
    ("junk.tif", {}, "raster", "cannot read"),
    ("junk.png", {}, "raster", "cannot read"),
    ("junk.npy", {}, "raster", "cannot read"),
    ("missing.csv", {}, "raster", "no such file"),
    ("dir.csv", {}, "raster", "is a folder"),
    ("m.xyz", {}, "raster", "unknown raster format"),
    ("cube.npy", {}, "raster", "shape (2, 2, 2)"),
    ("empty.npy", {}, "raster", "no cells"),
    ("strings.npy", {}, "raster", "not real numbers"),
    ("allnodata.tif", {}, "raster", "every cell is nodata"),
    ("allnan.tif", {}, "raster", "every cell is nodata"),
    ("ok.tif", {"start": (3, 0)}, "start", "outside the 3x3 area"),
    ("ok.tif", {"goal": (0, -1)}, "goal", "outside"),
    ("ok.tif", {"start": None, "start_world": (0.0, 0.0)}, "start_world", "outside the raster"),
    ("ok.tif", {"start": None}, "start", "is required"),
    ("ok.tif", {"start_world": (1, 2)}, "start_world", "not both"),
    ("ok.tif", {"start": (0.5, 0)}, "start", "integers"),
    ("ok.tif", {"start": "1;2;3"}, "start", "X,Y"),
    ("ok.tif", {"cells": "4y3"}, "cells", "WxH"),
    ("ok.tif", {"cells": (0, 3)}, "cells", "at least 1x1"),
    ("ok.tif", {"normalise": "log"}, "normalise", "must be one of"),
    ("ok.tif", {"n_l": 0.5, "eps_length": 9.0}, "eps_length", "not both"),
    ("ok.tif", {"n_l": -1.0}, "n_l", ">= 0"),
    ("ok.tif", {"goal": (0, 0)}, "n_l", "round trip"),
    ("ok.tif", {"eps_length": 1.0}, "eps_length", "shorter than the shortest"),
    ("ok.tif", {"fov": 2}, "fov", "odd"),
    ("text.csv", {"start": None, "start_world": (1, 1)}, "raster", "not a number"),
    ("big.npy", {"goal": (1, 0), "normalise": "none"}, "normalise", "row 0, col 1 (row 0 on top) is 2.0 (use"),
    ("neg.npy", {"goal": (1, 0)}, "normalise", "'max' needs values >= 0; row 0, col 1 (row 0 on top) is -2.0 (use"),
    ("zero.npy", {"goal": (1, 1)}, "normalise", "every valid cell is 0"),
])
def test_bad_rasters_name_the_field(tmp_path, name, kwargs, field, needle):
    _bad_files(tmp_path)
    args = {"start": (0, 0), "goal": (2, 2), **kwargs}
    with pytest.raises(InputError) as e:
        instance_from_raster(tmp_path / name, **args)
    assert e.value.field == field, str(e.value)
    assert needle in e.value.message, str(e.value)
    assert "\n" not in str(e.value)


def test_world_start_needs_a_georeferenced_raster(tmp_path):
    np.save(tmp_path / "m.npy", values())
    with pytest.raises(InputError) as e:
        instance_from_raster(tmp_path / "m.npy", start_world=(1.0, 1.0), goal=(2, 2))
    assert e.value.field == "start_world" and "not georeferenced" in e.value.message


# --- the command --------------------------------------------------------------------------------

def test_cbpp_instance_writes_out_or_prints(capsys, tmp_path):
    p = write_tif(tmp_path / "m.tif", values())
    x, y = TRANSFORM @ (0.5, 5.5)
    code, out, err = run(capsys, "instance", p, f"--start-world={x},{y}", "--goal", "5,3",
                         "--cells", "6x4", "--n-l", "1", "--normalise", "minmax",
                         "--name", "cli-map", "--out", tmp_path / "sub" / "i.json")
    assert (code, out, err) == (0, "", "")
    inst = load_instance(tmp_path / "sub" / "i.json")
    assert (inst.width, inst.height, inst.name, inst.start, inst.goal) == (6, 4, "cli-map",
                                                                           (0, 0), (5, 3))
    assert inst.eps_length == 2 * 8 and inst.geo["crs"] == CRS
    code, out, err = run(capsys, "instance", p, "--start", "0,0", "--goal", "8,5",
                         "--eps-length", "20", "--moves", "8", "--fov", "5")
    assert code == 0 and err == ""
    d = json.loads(out)
    assert (d["eps_length"], d["moves"], d["fov"]) == (20.0, 8, 5) and "geo" in d


@pytest.mark.parametrize("argv,needle", [
    (["--start", "0,0", "--goal", "99,0"], "goal: [99, 0] is outside"),
    (["--start", "a,b", "--goal", "1,1"], "start: must be X,Y with numbers"),
    (["--start", "0,0", "--goal", "1,1", "--cells", "ten"], "cells: must be WxH"),
    (["--start", "0,0", "--goal", "1,1", "--n-l", "1", "--eps-length", "3"], "usage:"),
    (["--start", "0,0", "--goal", "1,1", "--normalise", "log"], "usage:"),
])
def test_cbpp_instance_bad_input_exit_2_one_line_nothing_written(capsys, tmp_path, argv, needle):
    p = write_tif(tmp_path / "m.tif", values())
    out_file = tmp_path / "i.json"
    code, out, err = run(capsys, "instance", p, *argv, "--out", out_file)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert needle in err
    assert not out_file.exists() and list(tmp_path.iterdir()) == [p]


def test_cbpp_instance_unreadable_raster_exit_2(capsys, tmp_path):
    (tmp_path / "m.csv").write_text("1,2\nx,4\n")
    code, out, err = run(capsys, "instance", tmp_path / "m.csv", "--start", "0,0", "--goal", "1,1")
    assert code == 2 and out == "" and "raster:" in err and "line 2, column 1" in err


# --- the bundled map ------------------------------------------------------------------------------

def test_bundled_map_is_what_cbpp_instance_makes_of_it(tmp_path):
    maps = ROOT / "data" / "maps"
    tif = maps / "lost-person.tif"
    committed = load_instance(maps / "lost-person.json")
    # the command that made it (data/maps/README.md)
    again = instance_from_raster(tif, start_world=(512010, 5152440), goal=(39, 27),
                                 name="lost-person")
    assert json.loads(json.dumps(again.to_dict())) == json.loads((maps / "lost-person.json")
                                                                 .read_text())
    assert (committed.width, committed.height) == (40, 30)
    assert committed.geo == {"crs": "EPSG:32633",
                             "transform": [25.0, 0.0, 512000.0, 0.0, -25.0, 5153000.0]}
    # the GeoTIFF is the documented model's
    sys.path.insert(0, str(maps))
    try:
        import make_map
    finally:
        sys.path.remove(str(maps))
    with rasterio.open(tif) as src:
        stored = src.read(1)
        assert src.crs.to_epsg() == 32633 and src.nodata == make_map.NODATA
    assert np.array_equal(stored, make_map.probability_map())
    land = stored != make_map.NODATA
    assert (~land).sum() > 0 and stored[land].sum() == pytest.approx(1.0, abs=1e-5)


def test_plot_path_on_a_rotated_grid_says_it_has_no_world_axes(tmp_path):
    from cbpp_opt.study.plots import plot_path

    t = [20.0, 5.0, 600000.0, 5.0, -20.0, 5000000.0]  # rotated: b, d != 0
    np.save(tmp_path / "m.npy", values())
    inst = instance_from_raster(tmp_path / "m.npy", start=(0, 0), goal=(8, 5))
    rot = instance_from_dict({**inst.to_dict(), "geo": {"crs": CRS, "transform": t}})
    ax = plot_path(rot, [[0, 0], [8, 0], [8, 5]]).axes[0]
    assert not ax.child_axes and "rotated grid" in ax.get_ylabel()
