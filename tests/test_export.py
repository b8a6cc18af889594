"""Flights out ([contract, sections 7][contract-7] and [9][contract-9]): a result's path as GeoJSON
(RFC 7946, WGS84), CSV waypoints and missions (QGroundControl plan, QGC WPL 110, KML, GPX), in world
coordinates that are the raster's cell centres; the camera's footprint."""

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Geod, Transformer
from rasterio.transform import from_origin
from shapely.geometry import LineString, Point, shape

from cbpp_opt.errors import InputError
from cbpp_opt.export import (cell_size_m, export_text, fov_from_camera, lonlat_points,
                             mission_points, to_geojson, to_gpx, to_kml, to_plan, to_waypoints,
                             to_waypoints_csv, world_points)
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
    with cell (x, y) = raster col x, row height - 1 - y ([contract, section 7][contract-7])."""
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
    path = [[0, 0], [8, 0], [8, 5]]  # 8 cells east (160 m), 5 north (150 m)
    r = make_result(inst, "mine", "feasible", path)
    props = to_geojson(r, inst)["features"][0]["properties"]
    assert props["length_cells"] == 13 and props["length_m"] == pytest.approx(310.0)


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
    (None, ["--format", "shp"], "usage:"),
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


# --- a result must be a feasible S-G path of the instance it is exported on -----------------------

PAPER = Path(__file__).resolve().parents[1] / "data" / "paper"
MAPS = Path(__file__).resolve().parents[1] / "data" / "maps"
EVERY_FORMAT = ["geojson", "csv", "plan", "waypoints", "kml", "gpx"]


def export_fn(fmt):
    """The Python API of one format, as a function of (result, instance)."""
    return {"geojson": to_geojson, "csv": to_waypoints_csv, "plan": to_plan,
            "waypoints": to_waypoints, "kml": to_kml, "gpx": to_gpx}[fmt]


@pytest.mark.parametrize("fmt", EVERY_FORMAT)
@pytest.mark.parametrize("path,needle", [
    ([[1, 0], [8, 0], [8, 5]], "starts at [1, 0], but S of instance 'm'"),
    ([[0, 0], [8, 0], [8, 4]], "ends at [8, 4], but G of instance 'm'"),
    ([[x, y] for x in range(9) for y in ((0, 5) if x % 2 == 0 else (5, 0))],  # a boustrophedon
     "length 53 > eps_length 26"),
    ([[0, 0], [4, 0], [3, 1], [8, 1], [8, 5]], "smoothness 2.35619 > eps_smoothness 1.5708"),
])
def test_a_path_that_is_not_a_feasible_path_of_the_instance_is_refused(inst, fmt, path, needle):
    r = make_result(inst, "mine", "feasible", path)
    with pytest.raises(InputError) as e:
        export_fn(fmt)(r, inst)
    assert e.value.field == "result.path" and needle in e.value.message


@pytest.mark.parametrize("fmt", EVERY_FORMAT)
def test_no_path_is_refused_in_every_format(inst, fmt):
    with pytest.raises(InputError) as e:
        export_fn(fmt)({"method": "milp", "status": "infeasible", "path": None}, inst)
    assert e.value.field == "result.path" and "no path" in e.value.message


@pytest.mark.parametrize("fmt", EVERY_FORMAT)
def test_cbpp_export_refuses_a_result_of_another_instance(capsys, tmp_path, fmt):
    """The issue's case: a paper-sq-11x11 result exported with the lost-person map (S (0, 7))."""
    code, out, err = run(capsys, "solve", PAPER / "paper-sq-11x11.json", "--method", "shortest",
                         "--out", tmp_path / "r.json")
    assert code == 0
    out_file = tmp_path / f"out.{fmt}"
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance",
                         MAPS / "lost-person.json", "--format", fmt, "--out", out_file)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert ("result.instance: the result is of instance 'paper-sq-11x11', not 'lost-person'"
            in err), err
    assert not out_file.exists()
    # a result that names no instance: its path is checked on the instance given
    data = json.loads((tmp_path / "r.json").read_text())
    del data["instance"]
    (tmp_path / "r.json").write_text(json.dumps(data))
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance",
                         MAPS / "lost-person.json", "--format", fmt, "--out", out_file)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert ("result.path: starts at [0, 0], but S of instance 'lost-person' (the result names "
            "no instance)") in err, err
    assert not out_file.exists()


# --- missions: each file read back by the parser its users' tools use -----------------------------

@pytest.fixture
def mission(inst):
    """A dijkstra result on the UTM 33N map and its merged waypoints in lon/lat."""
    r = solve(inst, "dijkstra")
    assert r.feasible
    return r, mission_points(r, inst)


def cli_export(capsys, tmp_path, r, inst, fmt, *extra):
    save_instance(inst, tmp_path / "i.json")
    (tmp_path / "r.json").write_text(r.to_json())
    out = tmp_path / f"m.{fmt}"
    code, stdout, err = run(capsys, "export", tmp_path / "r.json", "--instance",
                            tmp_path / "i.json", "--format", fmt, "--out", out, *extra)
    assert (code, stdout, err) == (0, "", ""), err
    return out


#: QGroundControl's documented plan format (docs/en/qgc-dev-guide/file_formats/plan.md)
PLAN_KEYS = {"version", "fileType", "groundStation", "mission", "geoFence", "rallyPoints"}
MISSION_KEYS = {"version", "firmwareType", "globalPlanAltitudeMode", "vehicleType", "cruiseSpeed",
                "hoverSpeed", "items", "plannedHomePosition"}
SIMPLE_ITEM_KEYS = {"type", "AMSLAltAboveTerrain", "Altitude", "AltitudeMode", "autoContinue",
                    "command", "doJumpId", "frame", "params"}


def test_plan_has_the_documented_fields(capsys, tmp_path, inst, mission):
    r, ll = mission
    plan = json.loads(cli_export(capsys, tmp_path, r, inst, "plan", "--altitude", "72.5")
                      .read_text())
    assert plan == to_plan(r, inst, 72.5)
    assert set(plan) == PLAN_KEYS
    assert (plan["fileType"], plan["version"]) == ("Plan", 1)
    assert isinstance(plan["groundStation"], str) and plan["groundStation"]
    m = plan["mission"]
    assert set(m) == MISSION_KEYS and m["version"] == 2
    assert m["firmwareType"] == 12 and m["vehicleType"] == 2 and m["globalPlanAltitudeMode"] == 1
    assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0
    assert m["plannedHomePosition"] == [ll[0, 1], ll[0, 0], 0.0]  # [lat, lon, alt] at S
    items = m["items"]
    assert len(items) == len(ll) >= 2
    for k, (item, (lon, lat)) in enumerate(zip(items, ll), start=1):
        assert set(item) == SIMPLE_ITEM_KEYS and item["type"] == "SimpleItem"
        assert (item["command"], item["frame"], item["doJumpId"]) == (16, 3, k)
        assert item["params"] == [0, 0, 0, None, lat, lon, 72.5]
        assert item["autoContinue"] is True and item["Altitude"] == 72.5
        assert item["AltitudeMode"] == 1
    assert plan["geoFence"] == {"circles": [], "polygons": [], "version": 2}
    assert plan["rallyPoints"] == {"points": [], "version": 2}


def test_waypoints_read_back_by_pymavlink(capsys, tmp_path, inst, mission):
    from pymavlink import mavwp

    r, ll = mission
    f = cli_export(capsys, tmp_path, r, inst, "waypoints")
    lines = f.read_text().splitlines()
    assert lines[0] == "QGC WPL 110" and all(len(x.split("\t")) == 12 for x in lines[1:])
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(f)) == len(ll) + 1
    home = loader.wp(0)
    assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
    assert (home.x, home.y) == pytest.approx((ll[0, 1], ll[0, 0]), abs=1e-12)
    for i, (lon, lat) in enumerate(ll, start=1):
        w = loader.wp(i)
        assert (w.seq, w.current, w.frame, w.command, w.autocontinue) == (i, 0, 3, 16, 1)
        assert (w.x, w.y, w.z) == pytest.approx((lat, lon, 50.0), abs=1e-12)  # x is latitude


def test_gpx_read_back_by_gpxpy(capsys, tmp_path, inst, mission):
    import gpxpy

    r, ll = mission
    g = gpxpy.parse(cli_export(capsys, tmp_path, r, inst, "gpx").read_text())
    assert g.version == "1.1" and len(g.routes) == 1 and not g.tracks and not g.waypoints
    pts = g.routes[0].points
    assert len(pts) == len(ll)
    assert np.abs(np.array([[p.longitude, p.latitude] for p in pts]) - ll).max() < 1e-12
    assert [pts[0].name, pts[-1].name] == ["S", "G"]
    assert all(p.elevation is None for p in pts)  # GPX's ele is above sea level: not known


def test_kml_read_back_by_fastkml(capsys, tmp_path, inst, mission):
    from fastkml import kml

    r, ll = mission
    doc = kml.KML.parse(str(cli_export(capsys, tmp_path, r, inst, "kml", "--altitude", "30")))
    placemarks = {pm.name: pm for pm in doc.features[0].features}
    assert set(placemarks) == {"path", "S", "G"}
    line = placemarks["path"]
    assert line.geometry.geom_type == "LineString"
    coords = np.array(list(line.geometry.coords))
    assert np.abs(coords[:, :2] - ll).max() < 1e-12 and (coords[:, 2] == 30).all()  # lon, lat
    assert "relative_to_ground" in str(line.kml_geometry.altitude_mode)
    for name, k in (("S", 0), ("G", -1)):
        assert list(placemarks[name].geometry.coords)[0] == (ll[k, 0], ll[k, 1], 30.0)


def test_latitude_and_longitude_are_never_swapped(capsys, tmp_path):
    """A map near Santiago de Chile (UTM 19S: latitude -33.4, longitude -70.7): the first waypoint
    of every format is pyproj's own longitude and latitude of S's cell centre."""
    import gpxpy
    from fastkml import kml
    from pymavlink import mavwp

    t = from_origin(346000.0, 6302000.0, 30.0, 30.0)
    tif = write_tif(tmp_path / "chile.tif", np.random.default_rng(3).random((5, 7)),
                    transform=t, crs="EPSG:32719")
    inst = instance_from_raster(tif, start=(1, 2), goal=(6, 4), n_l=1.0, name="chile")
    r = solve(inst, "dijkstra")
    X, Y = t @ (1 + 0.5, (5 - 1 - 2) + 0.5)
    lon, lat = Transformer.from_crs("EPSG:32719", "EPSG:4326", always_xy=True).transform(X, Y)
    assert -34 < lat < -33 and -71 < lon < -70
    item = to_plan(r, inst)["mission"]["items"][0]["params"]
    assert item[4:6] == pytest.approx([lat, lon], abs=1e-12)
    loader = mavwp.MAVWPLoader()
    loader.load(str(cli_export(capsys, tmp_path, r, inst, "waypoints")))
    assert (loader.wp(1).x, loader.wp(1).y) == pytest.approx((lat, lon), abs=1e-12)
    doc = kml.KML.parse(str(cli_export(capsys, tmp_path, r, inst, "kml")))
    first = list(doc.features[0].features[0].geometry.coords)[0]
    assert first[:2] == pytest.approx((lon, lat), abs=1e-12)
    p = gpxpy.parse(to_gpx(r, inst)).routes[0].points[0]
    assert (p.latitude, p.longitude) == pytest.approx((lat, lon), abs=1e-12)
    gj = to_geojson(r, inst)
    assert gj["features"][1]["geometry"]["coordinates"] == pytest.approx([lon, lat], abs=1e-12)


def test_collinear_waypoints_merge_into_one_leg(tmp_path):
    tif = write_tif(tmp_path / "line.tif", np.ones((3, 10)),
                    transform=from_origin(5e5, 5e6, 10, 10))
    inst = instance_from_raster(tif, start=(0, 1), goal=(9, 1), n_l=0.0)
    path = [[x, 1] for x in range(10)]  # a straight lattice path of 10 points
    r = make_result(inst, "mine", "feasible", path)
    full = lonlat_points(path, inst)
    ll = mission_points(r, inst)
    assert np.array_equal(ll, full[[0, -1]])  # S and G
    assert len(to_plan(r, inst)["mission"]["items"]) == 2
    assert len(to_waypoints(r, inst).splitlines()) == 1 + 1 + 2
    # the same polyline in the map's plane (a straight UTM line bends by 0.1 mm in lon/lat)
    back = np.c_[Transformer.from_crs("EPSG:4326", CRS, always_xy=True).transform(*ll.T)]
    assert LineString(back).hausdorff_distance(LineString(world_points(path, inst))) < 1e-6
    # GeoJSON and CSV keep every point
    assert len(to_geojson(r, inst)["features"]) == 1 + 10
    assert len(to_waypoints_csv(r, inst).splitlines()) == 1 + 10


def test_turns_and_reversals_are_kept(tmp_path):
    tif = write_tif(tmp_path / "sq.tif", np.ones((5, 5)), transform=from_origin(5e5, 5e6, 10, 10))
    inst = instance_from_raster(tif, start=(0, 0), goal=(4, 2), eps_length=20.0,
                                eps_smoothness=math.pi)
    path = [[0, 0], [1, 0], [2, 0], [3, 0], [2, 0], [2, 1], [2, 2], [3, 2], [4, 2]]
    r = make_result(inst, "mine", "feasible", path)
    ll = mission_points(r, inst)
    assert np.array_equal(ll, lonlat_points([[0, 0], [3, 0], [2, 0], [2, 2], [4, 2]], inst))


# --- the geofence: one exclusion polygon per connected no-fly zone --------------------------------

def with_zones(instance, cells):
    """The instance with ``no_fly`` cells ([contract, section 8][contract-8])."""
    return instance.with_(no_fly=[list(c) for c in cells])


def test_plan_geofence_from_no_fly_zones(tif):
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    inst = instance_from_raster(tif, start=(0, 0), goal=(8, 5), n_l=1.0, name="m")
    # zone A: a 3-cell bar and a cell below its end (an L, 4-connected); zone B: one cell touching A
    # only at a corner; zone C: a 2x2 block
    a = [(2, 2), (3, 2), (4, 2), (4, 1)]
    b = [(5, 3)]
    c = [(6, 0), (7, 0), (6, 1), (7, 1)]
    inst = with_zones(inst, a + b + c)
    path = [[0, 0], [0, 5], [8, 5]]  # clear of every zone
    r = make_result(inst, "mine", "feasible", path)
    assert r.feasible
    fence = to_plan(r, inst)["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    polys = fence["polygons"]
    assert len(polys) == 3
    assert all(set(p) == {"inclusion", "polygon", "version"} and p["inclusion"] is False
               and p["version"] == 1 for p in polys)
    to_utm = Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    shapes = []
    for p in polys:
        lat, lon = np.array(p["polygon"]).T  # [lat, lon] pairs
        ring = Polygon(np.c_[lon, lat])
        assert ring.is_valid and not ring.exterior.is_ccw  # clockwise on the map
        assert p["polygon"][0] != p["polygon"][-1]  # the closing vertex is not repeated
        shapes.append(Polygon(np.c_[to_utm.transform(lon, lat)]))
    n_vertices = sorted(len(p["polygon"]) for p in polys)
    assert n_vertices == [4, 4, 6]  # the L has 6 corners; collinear vertices dropped
    # each zone's polygon is the union of its cells' raster squares (in the map's plane)
    for cells in (a, b, c):
        want = unary_union([Polygon([TRANSFORM @ (x + dx, inst.height - 1 - y + dy)
                                     for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))])
                            for x, y in cells])
        got = min(shapes, key=lambda s: s.symmetric_difference(want).area)
        assert got.symmetric_difference(want).area < 1e-9 * want.area
        assert got.area == pytest.approx(len(cells) * 20 * 30)
    # without zones: no polygons
    plain = instance_from_raster(tif, start=(0, 0), goal=(8, 5), n_l=1.0, name="m")
    fence = to_plan(make_result(plain, "mine", "feasible", path), plain)["geoFence"]
    assert fence["polygons"] == []


@pytest.mark.parametrize("ring_at", [(2, 2), (1, 1)])
def test_a_zone_that_encloses_the_start_is_cut_into_hole_free_polygons(tif, ring_at):
    """A plan's polygon has no holes: a zone around S (here a ring of 8 cells, and one of 12 around
    a 2x1 hole with a second hole elsewhere) becomes several exclusion polygons whose union is the
    zone, S in none of them; the zone's other hole is filled."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    x0, y0 = ring_at
    inst = instance_from_raster(tif, start=(x0 + 1, y0 + 1), goal=(x0 + 1, y0 + 1), eps_length=4.0,
                                name="m")
    if ring_at == (2, 2):
        hole = {(3, 3)}
        cells = [(x, y) for x in (2, 3, 4) for y in (2, 3, 4) if (x, y) not in hole]
    else:  # a 4x5 block with two holes, S in the first: (2, 2)-(3, 2), and (2, 4)
        hole = {(2, 2), (3, 2), (2, 4)}
        cells = [(x, y) for x in range(1, 5) for y in range(1, 6) if (x, y) not in hole]
    inst = with_zones(inst, cells)
    r = make_result(inst, "mine", "feasible", [list(inst.start)])
    assert r.feasible
    polys = to_plan(r, inst)["geoFence"]["polygons"]
    assert len(polys) >= 2 and all(p["inclusion"] is False for p in polys)
    to_utm = Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    shapes = []
    for p in polys:
        lat, lon = np.array(p["polygon"]).T
        ring = Polygon(np.c_[lon, lat])
        assert ring.is_valid and not ring.exterior.is_ccw and not ring.interiors
        shapes.append(Polygon(np.c_[to_utm.transform(lon, lat)]))

    def square(x, y):
        return Polygon([TRANSFORM @ (x + dx, inst.height - 1 - y + dy)
                        for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))])
    # the zone, the hole without S filled (the path cannot reach it)
    filled = set(cells) | (hole - {(2, 2), (3, 2), (3, 3)})
    want = unary_union([square(x, y) for x, y in filled])
    got = unary_union(shapes)
    assert got.symmetric_difference(want).area < 1e-9 * want.area
    assert sum(s.area for s in shapes) == pytest.approx(want.area)  # the pieces do not overlap
    s = square(*inst.start).centroid
    assert not any(sh.covers(Point(s)) for sh in shapes)
    assert len(to_waypoints(r, inst).splitlines()) == 3  # the other formats carry no fence


# --- altitude and geo -----------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", ["plan", "waypoints", "kml", "gpx"])
@pytest.mark.parametrize("altitude", [0, -5.0, math.nan, math.inf, "50", True, 1e5 + 1, 1e308])
def test_bad_altitude_is_refused(inst, mission, fmt, altitude):
    with pytest.raises(InputError) as e:
        export_fn(fmt)(mission[0], inst, altitude)
    assert e.value.field == "altitude"


@pytest.mark.parametrize("argv_tail,needle", [
    (["--format", "plan", "--altitude", "0"], "altitude: must be a positive number"),
    (["--format", "kml", "--altitude", "nan"], "altitude: must be a positive number"),
    (["--format", "gpx", "--altitude", "high"], "usage: argument --altitude"),
    (["--format", "geojson", "--altitude", "40"], "altitude: is a mission's flight height"),
])
def test_cbpp_export_bad_altitude_exit_2(capsys, tmp_path, inst, argv_tail, needle):
    save_instance(inst, tmp_path / "i.json")
    (tmp_path / "r.json").write_text(solve(inst, "shortest").to_json())
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance", tmp_path / "i.json",
                         *argv_tail, "--out", tmp_path / "o")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and needle in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("fmt", ["plan", "waypoints", "kml", "gpx"])
def test_missions_need_geo(capsys, tmp_path, inst, fmt):
    d = inst.to_dict()
    d.pop("geo")
    plain = instance_from_dict(d)
    r = solve(plain, "shortest")
    with pytest.raises(InputError) as e:
        export_fn(fmt)(r, plain)
    assert e.value.field == "instance.geo"
    (tmp_path / "i.json").write_text(json.dumps(d))
    (tmp_path / "r.json").write_text(r.to_json())
    code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance", tmp_path / "i.json",
                         "--format", fmt, "--out", tmp_path / "o")
    assert code == 2 and "instance.geo: instance 'm' has no geo" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_export_text_is_what_the_command_prints(capsys, tmp_path, inst, mission):
    r, _ = mission
    save_instance(inst, tmp_path / "i.json")
    (tmp_path / "r.json").write_text(r.to_json())
    for fmt in EVERY_FORMAT:
        code, out, err = run(capsys, "export", tmp_path / "r.json", "--instance",
                             tmp_path / "i.json", "--format", fmt)
        assert (code, err) == (0, "") and out == export_text(r, inst, fmt)


# --- the camera's footprint -----------------------------------------------------------------------

@pytest.mark.parametrize("altitude,deg,fov", [
    (100, 90, 7),      # 200 m footprint, 25 m cells: 8 cells, the largest odd 7
    (37.5, 90, 3),     # exactly 3 cells (75 m; tan 45 deg is 0.9999999999999999 in floating point)
    (50, 60, 1),       # 57.7 m: 2 cells, so 1
    (12.5, 90, 1),     # exactly one cell
])
def test_fov_from_camera(tmp_path, altitude, deg, fov):
    tif = write_tif(tmp_path / "sq.tif", np.ones((9, 9)), transform=from_origin(5e5, 5e6, 25, 25))
    inst = instance_from_raster(tif, start=(0, 0), goal=(8, 8))
    out, info = fov_from_camera(inst, altitude, deg)
    assert out.fov == info["fov"] == fov and info["cell_size_m"] == [25.0, 25.0]
    assert info["footprint_m"] == pytest.approx(2 * altitude * math.tan(math.radians(deg) / 2))
    assert out.weights.tolist() == inst.weights.tolist() and out.geo == inst.geo


def test_fov_from_camera_takes_the_larger_side_of_a_cell(inst):
    # 20 m x 30 m cells, a 100 m footprint: 3 cells of 30 m fit (5 of 20 m would not, along y)
    out, info = fov_from_camera(inst, 50, 90)
    assert info["cell_size_m"] == pytest.approx([20.0, 30.0]) and out.fov == 3


def test_cell_size_of_a_geographic_raster_is_geodesic(tmp_path):
    t = from_origin(15.0, 46.5, 0.001, 0.001)
    tif = write_tif(tmp_path / "ll.tif", np.ones((4, 6)), transform=t, crs="EPSG:4326")
    inst = instance_from_raster(tif, start=(0, 0), goal=(5, 3))
    sx, sy = cell_size_m(inst)
    geod = Geod(ellps="WGS84")
    lat = 46.5 - 0.002
    assert sx == pytest.approx(geod.inv(15.0025, lat, 15.0035, lat)[2], rel=1e-6)  # about 76.6 m
    assert sy == pytest.approx(111.2, rel=1e-2) and 76 < sx < 77


@pytest.mark.parametrize("kwargs,field,needle", [
    ({"altitude": 0, "camera_fov": 60}, "altitude", "positive"),
    ({"altitude": -3, "camera_fov": 60}, "altitude", "positive"),
    ({"altitude": 50, "camera_fov": 0}, "camera_fov", "degrees below 180"),
    ({"altitude": 50, "camera_fov": 180}, "camera_fov", "degrees below 180"),
    ({"altitude": 50, "camera_fov": math.nan}, "camera_fov", "degrees below 180"),
    ({"altitude": 5, "camera_fov": 60}, "camera_fov", "smaller than one cell"),
    ({"altitude": 50, "camera_fov": 60, "cell_size": 2.0}, "cell_size", "has geo"),
])
def test_fov_from_camera_bad_input(inst, kwargs, field, needle):
    with pytest.raises(InputError) as e:
        fov_from_camera(inst, **kwargs)
    assert e.value.field == field and needle in e.value.message


def test_fov_from_camera_without_geo_needs_the_cell_size(inst):
    d = inst.to_dict()
    d.pop("geo")
    plain = instance_from_dict(d)
    with pytest.raises(InputError) as e:
        fov_from_camera(plain, 50, 60)
    assert e.value.field == "cell_size" and "no geo" in e.value.message
    for bad in (0, -1.0, math.inf):
        with pytest.raises(InputError) as e:
            fov_from_camera(plain, 50, 60, bad)
        assert e.value.field == "cell_size"
    assert fov_from_camera(plain, 50, 60, 10.0)[0].fov == 5  # 57.7 m over 10 m cells


def test_cbpp_instance_camera_fov(capsys, tmp_path):
    tif = write_tif(tmp_path / "sq.tif", np.ones((9, 9)), transform=from_origin(5e5, 5e6, 25, 25))
    code, out, err = run(capsys, "instance", tif, "--start", "0,0", "--goal", "8,8",
                         "--altitude", "100", "--camera-fov", "90")
    assert code == 0 and json.loads(out)["fov"] == 7
    assert len(err.strip().splitlines()) == 1
    assert "footprint 200 m" in err and "cells 25 x 25 m" in err and "fov 7 (175 m)" in err
    # a raster without geo, with --cell-size
    (tmp_path / "m.csv").write_text("\n".join(",".join(["1"] * 6) for _ in range(4)))
    code, out, err = run(capsys, "instance", tmp_path / "m.csv", "--start", "0,0", "--goal", "5,3",
                         "--altitude", "50", "--camera-fov", "60", "--cell-size", "10",
                         "--out", tmp_path / "i.json")
    assert code == 0 and out == "" and "cells 10 x 10 m: fov 5" in err
    assert json.loads((tmp_path / "i.json").read_text())["fov"] == 5


@pytest.mark.parametrize("argv_tail,needle", [
    (["--altitude", "0", "--camera-fov", "60"], "altitude: must be a positive number"),
    (["--altitude", "50", "--camera-fov", "180"], "camera_fov: must be a positive number of deg"),
    (["--altitude", "50", "--camera-fov", "-10"], "camera_fov: must be a positive number of deg"),
    (["--altitude", "1", "--camera-fov", "60"], "camera_fov: the footprint 1.1547 m is smaller"),
    (["--altitude", "50", "--camera-fov", "60", "--fov", "3"], "camera_fov: give --fov or"),
    (["--camera-fov", "60"], "altitude: is required"),
    (["--altitude", "50"], "camera_fov: is required"),
    (["--altitude", "50", "--camera-fov", "60", "--cell-size", "5"], "cell_size: instance"),
])
def test_cbpp_instance_camera_bad_input_exit_2(capsys, tmp_path, argv_tail, needle):
    tif = write_tif(tmp_path / "sq.tif", np.ones((9, 9)), transform=from_origin(5e5, 5e6, 25, 25))
    code, out, err = run(capsys, "instance", tif, "--start", "0,0", "--goal", "8,8", *argv_tail,
                         "--out", tmp_path / "i.json")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and needle in err
    assert not (tmp_path / "i.json").exists()


def test_cbpp_instance_csv_camera_without_cell_size_exit_2(capsys, tmp_path):
    (tmp_path / "m.csv").write_text("1,1,1\n1,1,1\n")
    code, out, err = run(capsys, "instance", tmp_path / "m.csv", "--start", "0,0", "--goal", "2,1",
                         "--altitude", "50", "--camera-fov", "60")
    assert code == 2 and "cell_size: instance 'm' has no geo" in err


def test_exports_recompute_the_figures_of_the_result_file(inst):
    """A result file's own coverage and length (hand-edited here) never reach an export: they are
    the evaluator's, recomputed from the path on the instance (the contract, section 5)."""
    r = solve(inst, "dijkstra")
    forged = {**r.to_dict(with_history=False), "coverage": 999.0, "length": 1.0}
    props = to_geojson(forged, inst)["features"][0]["properties"]
    assert props["coverage"] == r.coverage and props["length_cells"] == r.length
    assert f"coverage {r.coverage:.6g}" in to_kml(forged, inst)


def test_the_highest_altitude_accepted(inst, mission):
    """1e5 m is accepted (MAX_ALTITUDE), and every format writes it as it is."""
    r = mission[0]
    assert to_plan(r, inst, 1e5)["mission"]["items"][0]["Altitude"] == 1e5
    assert "\t100000.0\t" in to_waypoints(r, inst, 1e5)


def _geographic(tmp_path, transform, name="geo"):
    """An instance in EPSG:4326 with the given transform (degrees)."""
    from rasterio.transform import Affine

    tif = write_tif(tmp_path / f"{name}.tif", np.random.default_rng(5).random((4, 6)),
                    transform=Affine(*transform), crs="EPSG:4326")
    return instance_from_raster(tif, start=(0, 0), goal=(5, 3), n_l=1.0, name=name)


def test_longitudes_past_180_are_written_within_180(capsys, tmp_path):
    """A geographic grid whose transform runs past 180 degrees east (170.5 + 1 per cell): every
    format writes the longitude in [-180, 180], GPX read back by gpxpy, WPL by pymavlink."""
    import gpxpy
    from pymavlink import mavwp

    inst = _geographic(tmp_path, [3.0, 0, 170.0, 0, -1.0, 60.0])
    r = solve(inst, "shortest")
    raw = world_points(r.path, inst)[:, 0]
    assert raw.max() > 180  # the transform's own figures
    want = np.where(raw > 180, raw - 360, raw)
    assert np.array_equal(lonlat_points(r.path, inst)[:, 0], want)
    ll = mission_points(r, inst)
    assert (np.abs(ll[:, 0]) <= 180).all() and (ll[:, 0] < 0).any()
    g = gpxpy.parse(to_gpx(r, inst))
    assert all(-180 <= p.longitude <= 180 for p in g.routes[0].points)
    loader = mavwp.MAVWPLoader()
    loader.load(str(cli_export(capsys, tmp_path, r, inst, "waypoints")))
    assert all(-180 <= loader.wp(i).y <= 180 for i in range(loader.count()))
    gj = to_geojson(r, inst)
    assert all(-180 <= f["geometry"]["coordinates"][0] <= 180 for f in gj["features"][1:])


def test_a_zone_across_the_antimeridian_is_fenced_on_both_sides():
    """A zone cell over longitudes 179.5-180.5: its vertices, each written within [-180, 180],
    made a fence polygon from -179.5 round to 179.5, 359 degrees wide, which excluded the whole
    globe but the zone. It is cut at 180 into two exclusion polygons, the zone's two halves."""
    from shapely.geometry import Polygon

    d = {"name": "am", "weights": [[1.0] * 6] * 4, "start": [0, 0], "goal": [5, 0], "fov": 1,
         "eps_length": 20.0, "eps_smoothness": 3.14159, "no_fly": [[3, 2]],
         "geo": {"crs": "EPSG:4326", "transform": [1.0, 0, 176.5, 0, -1.0, 10.0]}}
    inst = instance_from_dict(d)
    fence = to_plan(solve(inst, "shortest"), inst)["geoFence"]["polygons"]
    assert len(fence) == 2 and not any(f["inclusion"] for f in fence)
    polys = [Polygon([(lon, lat) for lat, lon in f["polygon"]]) for f in fence]
    assert all(not p.exterior.is_ccw for p in polys)  # clockwise, as the plan format has them
    assert all(-180 <= lon <= 180 for f in fence for _, lon in f["polygon"])
    assert sorted(round(p.area, 12) for p in polys) == [0.5, 0.5]  # the cell's two halves
    inside = [sum(p.contains(Point(lon, 8.5)) for p in polys) for lon in (179.75, -179.75, 0.0,
                                                                          178.0, -178.0)]
    assert inside == [1, 1, 0, 0, 0]


def test_a_zone_round_a_pole_is_refused_by_the_plan():
    """A zone over the North Pole (polar stereographic grid): its ring's longitudes go round and
    never close, and the fence got no polygon at all, without a word. The plan refuses it, naming
    the field; the formats without a fence still export the flight."""
    d = {"name": "pole", "weights": [[1.0] * 6] * 4, "start": [0, 0], "goal": [5, 0], "fov": 1,
         "eps_length": 20.0, "eps_smoothness": 3.14159, "no_fly": [[2, 1], [3, 1], [2, 2], [3, 2]],
         "geo": {"crs": "EPSG:3413", "transform": [1000.0, 0, -3000.0, 0, -1000.0, 2000.0]}}
    inst = instance_from_dict(d)
    r = solve(inst, "shortest")
    with pytest.raises(InputError) as e:
        to_plan(r, inst)
    assert e.value.field == "instance.no_fly" and "pole" in e.value.message
    assert len(to_gpx(r, inst)) > 0


def test_coordinates_near_zero_have_no_exponent(tmp_path):
    """Within 1e-4 degrees of the equator and the prime meridian repr writes ``4e-05``, which
    GPX's xsd:decimal has no room for: every text format writes plain decimals, read back exactly."""
    import gpxpy
    import xml.etree.ElementTree as ElementTree

    inst = _geographic(tmp_path, [1e-5, 0, -2.5e-5, 0, -1e-5, 3.5e-5], name="zero")
    r = solve(inst, "shortest")
    ll = mission_points(r, inst)
    assert (np.abs(ll) < 1e-4).all()
    texts = {fmt: export_fn(fmt)(r, inst) for fmt in ("waypoints", "kml", "gpx")}
    for fmt, text in texts.items():
        assert "e-" not in text.split("<desc>")[0] and "e-0" not in text, (fmt, text)
    pts = gpxpy.parse(texts["gpx"]).routes[0].points
    assert [[p.longitude, p.latitude] for p in pts] == ll.tolist()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    coords = ElementTree.fromstring(texts["kml"]).find(".//k:LineString/k:coordinates", ns).text
    assert [[float(v) for v in c.split(",")[:2]] for c in coords.split()] == ll.tolist()


@pytest.mark.parametrize("fmt", EVERY_FORMAT)
@pytest.mark.parametrize("mutate,field,needle", [
    ({"status": "error"}, "result.status", "a result of status 'error' has no path"),
    ({"status": "infeasible"}, "result.status", "a result of status 'infeasible' has no path"),
    ({"status": "bogus"}, "result.status", "must be one of optimal, feasible"),
    ({"status": ["x"]}, "result.status", "must be a name"),
    ({"method": 7}, "result.method", "must be a name"),
    ({"method": "ab\u0001c"}, "result.method", "must be a name"),
    ({"method": "two\nlines"}, "result.method", "must be a name"),
    ({"method": "ab\ufffe"}, "result.method", "must be a name"),
    ({"instance": "elsewhere"}, "result.instance", "the result is of instance 'elsewhere', not 'm'"),
])
def test_a_result_s_own_fields_are_checked(inst, mission, fmt, mutate, field, needle):
    """A result whose status carries no path (contract, section 5), that is no status, whose
    method is no printable name (a control character made the KML and GPX ill-formed XML), or that
    names another instance, is refused, naming the field."""
    rec = {**mission[0].to_dict(), **mutate}
    with pytest.raises(InputError) as e:
        export_fn(fmt)(rec, inst)
    assert e.value.field == field and needle in e.value.message, e.value


def test_names_with_other_spaces_and_scripts_are_exported(inst, mission):
    """Only control characters are refused: a no-break space or another script is a name's own
    (``str.isprintable`` refused both), and the XML formats read back with them."""
    import gpxpy
    import xml.etree.ElementTree as ElementTree

    rec = {**mission[0].to_dict(), "method": "abe\u00a0v2 \u00e9t\u00e9 \u822a\u7ebf"}
    kml = to_kml(rec, inst)
    assert rec["method"] in ElementTree.tostring(ElementTree.fromstring(kml), encoding="unicode")
    assert len(gpxpy.parse(to_gpx(rec, inst)).routes[0].points) >= 2
