"""Flights out (SPEC section 7): a result's path as GeoJSON (RFC 7946, WGS84) and CSV waypoints, in
world coordinates that are the raster's cell centres."""

import csv
import io
import json
import math

import numpy as np
import pytest
import rasterio
from pyproj import Geod, Transformer
from rasterio.transform import from_origin
from shapely.geometry import LineString, Point, shape

from cbpp_opt.errors import InputError
from cbpp_opt.export import (lonlat_points, to_geojson, to_waypoints_csv,
                             world_points)
from cbpp_opt.instance import instance_from_dict, save_instance
from cbpp_opt.maps import instance_from_raster
from cbpp_opt.registry import solve
from cbpp_opt.result import make_result
from helpers import run_cli

CRS = "EPSG:32633"
TRANSFORM = from_origin(600123.5, 4999876.25, 20.0, 30.0)  # 20 m x 30 m cells


def write_tif(path, data, transform=TRANSFORM, crs=CRS, nodata=None):
    data = np.asarray(data, dtype="float64")
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=data.shape[0],
                       count=1, dtype="float64", crs=crs, transform=transform,
                       nodata=nodata) as dst:
        dst.write(data, 1)
    return path


@pytest.fixture
def tif(tmp_path):
    return write_tif(tmp_path / "m.tif", np.random.default_rng(1).random((6, 9)))


@pytest.fixture
def inst(tif):
    return instance_from_raster(tif, start=(0, 0), goal=(8, 5), n_l=1.0, name="m")


def cell_centres_by_rasterio(tif, path, height):
    """World coordinates of the path's cells as rasterio gives them: transform @ (col+.5, row+.5),
    with cell (x, y) = raster col x, row height - 1 - y (SPEC section 7)."""
    with rasterio.open(tif) as src:
        t = src.transform
    return np.array([t @ (x + 0.5, (height - 1 - y) + 0.5) for x, y in path])


run = run_cli  # ``cbpp export`` and the rest through cli.main


# --- round trip: raster -> instance -> path -> GeoJSON -> world = the raster's cell centres -------

@pytest.mark.parametrize("method", ["dijkstra", "abe"])
def test_round_trip_world_coordinates_are_the_rasters_cell_centres(tif, inst, method):
    r = solve(inst, method, seed=0)
    assert r.path and r.feasible
    gj = to_geojson(r, inst)
    points = [f for f in gj["features"] if f["geometry"]["type"] == "Point"]
    world = np.array([[f["properties"]["world_x"], f["properties"]["world_y"]] for f in points])
    expect = cell_centres_by_rasterio(tif, r.path, inst.height)
    assert np.abs(world - expect).max() < 1e-6
    assert np.abs(world_points(r.path, inst) - expect).max() < 1e-6
    # and lon/lat are pyproj's of those centres
    tr = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)
    lon, lat = tr.transform(expect[:, 0], expect[:, 1])
    got = np.array([f["geometry"]["coordinates"] for f in points])
    assert np.abs(got - np.c_[lon, lat]).max() < 1e-9
    # the cells' weights are the raster's values at those cells
    with rasterio.open(tif) as src:
        a = src.read(1)
    for x, y in r.path:
        assert inst.weights[y, x] == pytest.approx(a[inst.height - 1 - y, x] / a.max())


def test_round_trip_after_resampling(tif):
    inst = instance_from_raster(tif, start=(0, 0), goal=(3, 2), cells=(4, 3))
    path = [[0, 0], [1, 0], [1, 1], [2, 1], [3, 1], [3, 2]]
    with rasterio.open(tif) as src:
        t = src.transform @ src.transform.scale(src.width / 4, src.height / 3)
    expect = np.array([t @ (x + 0.5, 3 - 1 - y + 0.5) for x, y in path])
    assert np.abs(world_points(path, inst) - expect).max() < 1e-6


def test_any_angle_points_map_linearly(inst):
    # a path point (px, py) is raster (col, row) = (px + 0.5, height - 0.5 - py)
    pts = [[0, 0], [2.25, 1.5], [8, 5]]
    w = world_points(pts, inst)
    for (px, py), (X, Y) in zip(pts, w):
        assert (X, Y) == pytest.approx(TRANSFORM @ (px + 0.5, inst.height - 0.5 - py), abs=1e-6)


# --- GeoJSON: RFC 7946 structure, read back by shapely --------------------------------------------

def test_geojson_structure_read_back_by_shapely(inst):
    r = solve(inst, "dijkstra")
    gj = json.loads(json.dumps(to_geojson(r, inst), allow_nan=False))  # plain JSON
    assert gj["type"] == "FeatureCollection" and "crs" not in gj  # RFC 7946: WGS84 only
    feats = gj["features"]
    assert all(f["type"] == "Feature" and set(f) == {"type", "geometry", "properties"}
               for f in feats)
    line = shape(feats[0]["geometry"])
    assert isinstance(line, LineString) and line.is_valid and len(line.coords) == len(r.path)
    pts = [shape(f["geometry"]) for f in feats[1:]]
    assert all(isinstance(p, Point) for p in pts) and len(pts) == len(r.path)
    assert [f["properties"]["seq"] for f in feats[1:]] == list(range(len(r.path)))
    assert [f["properties"]["role"] for f in feats[1:]][::len(r.path) - 1] == ["start", "goal"]
    assert [[f["properties"]["x"], f["properties"]["y"]] for f in feats[1:]] == r.path
    for p, (lon, lat) in zip(pts, line.coords):
        assert (p.x, p.y) == (lon, lat)  # positions are [longitude, latitude]
        assert -180 <= lon <= 180 and -90 <= lat <= 90
    # UTM 33N at northing 5,000 km, easting 600 km: about 45.1 N, 16.3 E
    lon, lat = line.coords[0]
    assert 15 < lon < 18 and 44 < lat < 46
    minx, miny, maxx, maxy = line.bounds
    assert gj["bbox"] == pytest.approx([minx, miny, maxx, maxy])
    props = feats[0]["properties"]
    assert props["method"] == "dijkstra" and props["status"] == r.status
    assert props["coverage"] == r.coverage and props["length_cells"] == r.length
    assert props["crs"] == CRS and props["kind"] == "path"


def test_length_in_metres(tmp_path):
    # square 25 m cells: a lattice path's length in metres is 25 times its length in cells
    tif = write_tif(tmp_path / "sq.tif", np.ones((5, 5)), transform=from_origin(500000, 5e6, 25, 25))
    inst = instance_from_raster(tif, start=(0, 0), goal=(4, 4), n_l=1.0)
    r = solve(inst, "shortest")
    props = to_geojson(r, inst)["features"][0]["properties"]
    assert props["length_m"] == pytest.approx(25 * r.length, rel=1e-12)
    # the ground distance differs from the UTM grid one by the scale factor (0.9996 at the
    # central meridian, easting 500 km), well under 0.1%
    assert props["length_geodesic_m"] == pytest.approx(props["length_m"], rel=1e-3)
    assert props["length_geodesic_m"] != props["length_m"]


def test_length_in_metres_20_by_30_cells(inst):
    path = [[0, 0], [3, 0], [3, 2]]  # 3 cells east (60 m), 2 north (60 m)
    r = make_result(inst, "mine", "feasible", path)
    props = to_geojson(r, inst)["features"][0]["properties"]
    assert props["length_cells"] == 5 and props["length_m"] == pytest.approx(120.0)


def test_geographic_crs_length_is_geodesic(tmp_path):
    t = from_origin(15.0, 46.5, 0.001, 0.001)
    tif = write_tif(tmp_path / "ll.tif", np.ones((4, 6)), transform=t, crs="EPSG:4326")
    inst = instance_from_raster(tif, start=(0, 0), goal=(5, 3), n_l=1.0)
    path = [[0, 0], [5, 0], [5, 3]]
    r = make_result(inst, "mine", "feasible", path)
    gj = to_geojson(r, inst)
    ll = np.array(gj["features"][0]["geometry"]["coordinates"])
    expect = np.array([t @ (x + 0.5, 4 - 1 - y + 0.5) for x, y in path])
    assert np.abs(ll - expect).max() < 1e-9  # WGS84 lon/lat are the world coordinates
    geod = Geod(ellps="WGS84").line_length(expect[:, 0], expect[:, 1])
    props = gj["features"][0]["properties"]
    assert props["length_m"] == pytest.approx(geod, rel=1e-9)
    # 0.005 deg of longitude at 46.5 N and 0.003 deg of latitude: about 383 m + 333 m
    assert 700 < props["length_m"] < 730


def test_one_point_path_gives_a_two_position_linestring(tmp_path, tif):
    inst = instance_from_raster(tif, start=(2, 2), goal=(2, 2), eps_length=4.0)
    r = make_result(inst, "mine", "feasible", [[2, 2]])
    line = shape(to_geojson(r, inst)["features"][0]["geometry"])
    assert len(line.coords) == 2 and line.length == 0


# --- CSV ------------------------------------------------------------------------------------------

def test_waypoints_csv_with_geo(tif, inst):
    r = solve(inst, "dijkstra")
    rows = list(csv.DictReader(io.StringIO(to_waypoints_csv(r, inst))))
    assert list(rows[0]) == ["seq", "x", "y", "world_x", "world_y", "lon", "lat"]
    assert [int(row["seq"]) for row in rows] == list(range(len(r.path)))
    assert [[int(row["x"]), int(row["y"])] for row in rows] == r.path
    world = np.array([[float(row["world_x"]), float(row["world_y"])] for row in rows])
    assert np.abs(world - cell_centres_by_rasterio(tif, r.path, inst.height)).max() < 1e-6
    ll = np.array([[float(row["lon"]), float(row["lat"])] for row in rows])
    assert np.abs(ll - lonlat_points(r.path, inst)).max() < 1e-12


def test_waypoints_csv_without_geo_is_cells_only_and_geojson_is_refused(inst):
    plain = instance_from_dict({**inst.to_dict(), "geo": None})
    r = solve(plain, "shortest")
    text = to_waypoints_csv(r, plain)
    assert text.splitlines()[0] == "seq,x,y" and len(text.splitlines()) == len(r.path) + 1
    assert text.splitlines()[1] == "0,0,0"
    with pytest.raises(InputError) as e:
        to_geojson(r, plain)
    assert e.value.field == "instance.geo" and "no geo" in e.value.message
    with pytest.raises(InputError) as e:
        world_points(r.path, plain)
    assert e.value.field == "instance.geo"


@pytest.mark.parametrize("result,field", [
    ({"method": "milp", "status": "infeasible", "path": None}, "result.path"),
    ({"method": "x", "status": "feasible", "path": [[0, 0], "a"]}, "result.path[1]"),
    ({"method": "x", "status": "feasible", "path": [[0, 0], [20, 0]]}, "result.path[1]"),
    ({"method": "x", "status": "feasible", "path": [[0, 0]], "coverage": "big"}, "result.coverage"),
    ("not a result", "result"),
])
def test_bad_results_name_the_field(inst, result, field):
    for fn in (to_geojson, to_waypoints_csv):
        with pytest.raises(InputError) as e:
            fn(result, inst)
        assert e.value.field == field


# --- the command ----------------------------------------------------------------------------------

def test_cbpp_export_geojson_and_csv(capsys, tmp_path, inst):
    save_instance(inst, tmp_path / "i.json")
    r = solve(inst, "dijkstra")
    (tmp_path / "r.json").write_text(r.to_json())
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance", tmp_path / "i.json",
                         "--format", "geojson")
    assert code == 0 and err == ""
    assert json.loads(out) == json.loads(json.dumps(to_geojson(r, inst)))
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance", tmp_path / "i.json",
                         "--format", "csv", "--out", tmp_path / "sub" / "w.csv")
    assert (code, out, err) == (0, "", "")
    assert (tmp_path / "sub" / "w.csv").read_text() == to_waypoints_csv(r, inst)


@pytest.mark.parametrize("mutate,argv_tail,needle", [
    (lambda d: d.pop("geo"), ["--format", "geojson"], "instance.geo: instance 'm' has no geo"),
    (None, ["--format", "kml"], "usage:"),
    (None, [], "usage:"),
    (lambda d: d["geo"].update(crs="EPSG:0"), ["--format", "csv"], "geo.crs: pyproj cannot read"),
])
def test_cbpp_export_bad_input_exit_2_nothing_written(capsys, tmp_path, inst, mutate, argv_tail,
                                                      needle):
    d = inst.to_dict()
    if mutate:
        mutate(d)
    (tmp_path / "i.json").write_text(json.dumps(d))
    (tmp_path / "r.json").write_text(solve(inst, "shortest").to_json())
    out_file = tmp_path / "out.geojson"
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance", tmp_path / "i.json",
                         *argv_tail, "--out", out_file)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert needle in err
    assert not out_file.exists()


def test_cli_main_instance_solve_export(capsys, tmp_path, tif):
    """The wired command line: ``cbpp instance``, ``cbpp solve``, ``cbpp export`` (cli.py)."""
    from cbpp_opt.cli import main

    x, y = TRANSFORM @ (0.5, 5.5)
    argv = [["instance", tif, f"--start-world={x},{y}", "--goal", "8,5", "--out",
             tmp_path / "i.json"],
            ["solve", tmp_path / "i.json", "--method", "dijkstra", "--out", tmp_path / "r.json"],
            ["export", tmp_path / "r.json", "--instance", tmp_path / "i.json", "--format",
             "geojson", "--out", tmp_path / "p.geojson"]]
    for a in argv:
        assert main(list(map(str, a))) == 0, capsys.readouterr().err
    gj = json.loads((tmp_path / "p.geojson").read_text())
    line = shape(gj["features"][0]["geometry"])
    assert gj["features"][0]["properties"]["method"] == "dijkstra"
    path = json.loads((tmp_path / "r.json").read_text())["path"]
    assert path[0] == [0, 0] and len(line.coords) == len(path)
    capsys.readouterr()
    # without geo: GeoJSON refused, exit 2, one line, nothing written
    d = json.loads((tmp_path / "i.json").read_text())
    d.pop("geo")
    (tmp_path / "plain.json").write_text(json.dumps(d))
    code = main(["export", str(tmp_path / "r.json"), "--instance", str(tmp_path / "plain.json"),
                 "--format", "geojson", "--out", str(tmp_path / "no.geojson")])
    err = capsys.readouterr().err
    assert code == 2 and "instance.geo" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "no.geojson").exists()
    assert math.isfinite(gj["features"][0]["properties"]["length_m"])
