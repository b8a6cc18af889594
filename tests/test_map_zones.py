"""No-fly zones from maps ([contract, section 8][contract-8],
``cbpp instance RASTER --no-fly ZONES``): a cell is no-fly exactly when a polygon intersects the
closed cell, in any CRS and file format; a mask raster marks its non-zero pixels; every bad zone
file is one line and exit 2."""

import json
import sys

import geopandas as gpd
import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon, box

from cbpp_opt.errors import InputError
from cbpp_opt.instance import load_instance
from cbpp_opt.map_zones import cell_squares, no_fly_cells
from cbpp_opt.maps import instance_from_raster, read_raster
from helpers import ROOT, run_cli
from test_maps import CRS, TRANSFORM, values, write_tif

W, H = 9, 6
X0, Y0, DX, DY = 600123.5, 4999876.25, 20.0, 30.0  # TRANSFORM: the upper-left corner, the cell


def node(col, row):
    """World coordinates of the grid node at raster ``(col, row)`` (exact in binary)."""
    return X0 + DX * col, Y0 - DY * row


def spec(col, row):
    """The cell ``(x, y)`` of raster ``(col, row)``."""
    return col, H - 1 - row


@pytest.fixture
def tif(tmp_path):
    return write_tif(tmp_path / "m.tif", values(H, W))


def save(tmp_path, geoms, name="z.gpkg", crs=CRS, to=None, layer=None):
    frame = gpd.GeoDataFrame({"name": [f"z{i}" for i in range(len(geoms))]}, geometry=geoms,
                             crs=crs)
    if to is not None:
        frame = frame.to_crs(to)
    path = tmp_path / name
    frame.to_file(path, engine="pyogrio", layer=layer)
    return path


def cells(raster_path, zones, cells_=None):
    """The no-fly cells as a set of cells ``(x, y)``, on the grid of ``cells_`` (default the
    raster's)."""
    raster = read_raster(raster_path)
    h0, w0 = raster.shape
    w, h = cells_ or (w0, h0)
    geo = None
    if raster.transform is not None:
        a, b, c, d, e, f = raster.transform
        geo = {"crs": raster.crs,
               "transform": [a * w0 / w, b * h0 / h, c, d * w0 / w, e * h0 / h, f]}
    return {tuple(p) for p in no_fly_cells(zones, raster, w, h, geo)}


def brute_force(transform, width, height, zone):
    """Every cell tested by shapely: the rule itself, without rasterize's candidates."""
    rr, cc = np.mgrid[0:height, 0:width]
    hit = shapely.intersects(zone, cell_squares(transform, rr.ravel(), cc.ravel()))
    return {(int(c), height - 1 - int(r)) for r, c in zip(rr.ravel()[hit], cc.ravel()[hit])}


# --- the rule: a polygon that intersects the closed cell ---------------------------------------------

def test_a_polygon_strictly_inside_one_cell_marks_just_that_cell(tmp_path, tif):
    (x, y), (x1, y1) = node(4, 2), node(5, 3)
    inner = box(x + 3.0, y1 + 4.0, x1 - 5.0, y - 7.0)
    assert cells(tif, save(tmp_path, [inner])) == {spec(4, 2)}


def test_touching_an_edge_or_a_corner_marks_the_cell(tmp_path, tif):
    from affine import Affine
    from rasterio.features import rasterize

    # a square exactly on cell (col 4, row 2): its closed boundary touches the 8 cells around it
    (x, y), (x1, y1) = node(4, 2), node(5, 3)
    square = box(x, y1, x1, y)
    assert cells(tif, save(tmp_path, [square])) == {spec(c, r) for c in (3, 4, 5) for r in (1, 2, 3)}
    # rasterize alone does not see these touches: the exact check is what decides
    burnt = rasterize([square], out_shape=(H, W), transform=Affine(*TRANSFORM[:6]),
                      all_touched=True)
    assert burnt.sum() < 9
    # a small square in cell (2, 4) whose top-right vertex is the grid node (3, 4): the 4 cells
    # that share the node
    cx, cy = node(3, 4)
    corner = box(cx - 5.0, cy - 5.0, cx, cy)
    assert cells(tmp_path / "m.tif", save(tmp_path, [corner], "c.gpkg")) == {
        spec(2, 4), spec(3, 4), spec(2, 3), spec(3, 3)}
    # a thin strip inside cell (1, 1) along its right edge, off its corners: it and the right one
    (x, y), (x1, y1) = node(1, 1), node(2, 2)
    strip = box(x1 - 2.0, y1 + 10.0, x1, y - 10.0)
    assert cells(tif, save(tmp_path, [strip], "s.gpkg")) == {spec(1, 1), spec(2, 1)}
    # a triangle outside the area whose apex is the area's corner node (9, 6): the last cell
    ex, ey = node(9, 6)
    outside = Polygon([(ex, ey), (ex + 30.0, ey - 10.0), (ex + 10.0, ey - 40.0)])
    assert cells(tif, save(tmp_path, [outside], "o.gpkg")) == {spec(8, 5)}


@pytest.mark.parametrize("rotated", [False, True])
def test_the_cells_are_those_every_cell_test_by_shapely_gives(tmp_path, rotated):
    """Random polygons, many with vertices on the grid's nodes and edges (where rasterize's scan
    lines are unreliable), on a north-up and on a rotated grid."""
    t = [20.0, 5.0, X0, 5.0, -20.0, Y0] if rotated else list(TRANSFORM[:6])
    from rasterio.transform import Affine

    tif = write_tif(tmp_path / "m.tif", values(H, W), transform=Affine(*t))
    rng = np.random.default_rng(7)
    for k in range(40):
        n = int(rng.integers(3, 7))
        pts = rng.integers(-2, 12, size=(n, 2)) / (1, 2) if k % 2 else rng.random((n, 2)) * 12 - 2
        if k % 4 == 0:
            pts = pts / 6 + rng.integers(0, 8)  # small ones, within a cell or two
        poly = shapely.make_valid(Polygon([(t[0] * c + t[1] * r + t[2], t[3] * c + t[4] * r + t[5])
                                           for c, r in pts]))
        poly = shapely.union_all([g for g in getattr(poly, "geoms", [poly])
                                  if g.geom_type in ("Polygon", "MultiPolygon")])
        expected = brute_force(t, W, H, poly)
        zones = save(tmp_path, [poly], f"r{k}.gpkg")
        if not expected:
            with pytest.raises(InputError, match="marks no cell"):
                cells(tif, zones)
            continue
        assert cells(tif, zones) == expected, pts.tolist()


def test_polygons_in_another_crs_give_the_same_cells(tmp_path, tif):
    # vertices off the grid's nodes and edges: a reprojection round trip (1e-9 m) decides no cell
    a = Polygon([(X0 + 13.0, Y0 - 17.0), (X0 + 97.0, Y0 - 41.0), (X0 + 61.0, Y0 - 107.0)])
    b = shapely.Point(X0 + 141.0, Y0 - 121.0).buffer(23.0)
    here = cells(tif, save(tmp_path, [a, b]))
    assert 0 < len(here) < W * H
    assert cells(tif, save(tmp_path, [a, b], "ll.geojson", to="EPSG:4326")) == here
    assert cells(tif, save(tmp_path, [a, b], "wm.gpkg", to="EPSG:3857")) == here
    assert cells(tif, save(tmp_path, [a, b], "utm32.shp", to="EPSG:32632")) == here


def test_shapefile_and_geopackage_read_as_the_geojson(tmp_path, tif):
    holed = Polygon(box(X0 + 5, Y0 - 175, X0 + 115, Y0 - 65).exterior.coords,
                    [box(X0 + 25, Y0 - 160, X0 + 95, Y0 - 80).exterior.coords])
    multi = MultiPolygon([box(X0 + 131, Y0 - 29, X0 + 149, Y0 - 11),
                          box(X0 + 165, Y0 - 170, X0 + 171, Y0 - 160)])
    ref = cells(tif, save(tmp_path, [holed, multi], "z.geojson", to="EPSG:4326"))
    (col, row) = (3, 3)  # strictly inside the hole: free
    assert spec(col, row) not in ref and spec(0, 3) in ref and spec(6, 0) in ref
    assert cells(tif, save(tmp_path, [holed, multi], "z.shp", to="EPSG:4326")) == ref
    assert cells(tif, save(tmp_path, [holed, multi], "z.gpkg", to="EPSG:4326")) == ref


def test_resampled_grid_takes_the_polygons_on_its_own_cells(tmp_path, tif):
    a = Polygon([(X0 + 13.0, Y0 - 17.0), (X0 + 97.0, Y0 - 41.0), (X0 + 61.0, Y0 - 107.0)])
    t = [DX * 3, 0.0, X0, 0.0, -DY * 2, Y0]  # 9x6 -> 3x3: cells of 3 x 2 source pixels
    assert cells(tif, save(tmp_path, [a]), (3, 3)) == brute_force(t, 3, 3, a)


# --- a mask raster --------------------------------------------------------------------------------

def test_a_mask_raster_marks_its_non_zero_pixels(tmp_path, tif):
    mask = np.zeros((H, W))
    mask[0, 8] = 1.0  # raster row 0 (top), col 8: cell (8, 5)
    mask[4, 2] = -3.5  # non-zero counts, whatever its sign
    np.save(tmp_path / "mask.npy", mask)
    assert cells(tif, tmp_path / "mask.npy") == {spec(8, 0), spec(2, 4)}
    # the same mask as a GeoTIFF on the raster's grid, a nodata pixel free
    mask[5, 0] = -9999.0
    write_tif(tmp_path / "mask.tif", mask, nodata=-9999.0)
    assert cells(tif, tmp_path / "mask.tif") == {spec(8, 0), spec(2, 4)}


@pytest.mark.parametrize("size", [(3, 3), (4, 4), (2, 5)])
def test_a_resampled_mask_cell_is_no_fly_when_a_source_pixel_in_it_is(tmp_path, tif, size):
    mask = np.zeros((H, W))
    mask[1, 4] = mask[5, 8] = 1
    np.save(tmp_path / "mask.npy", mask)
    w, h = size
    expected = set()
    for r, c in np.argwhere(mask):
        for j in range(w):  # new column j spans [j W / w, (j + 1) W / w] source columns
            for i in range(h):
                if j * W < (c + 1) * w and c * w < (j + 1) * W \
                        and i * H < (r + 1) * h and r * h < (i + 1) * H:
                    expected.add((j, h - 1 - i))
    assert cells(tif, tmp_path / "mask.npy", size) == expected


def test_a_mask_must_be_aligned_with_the_raster(tmp_path, tif):
    from rasterio.transform import from_origin

    np.save(tmp_path / "small.npy", np.ones((H, W - 1)))
    with pytest.raises(InputError, match="8x6 cells, the raster 9x6") as e:
        cells(tif, tmp_path / "small.npy")
    assert e.value.field == "no_fly"
    write_tif(tmp_path / "shifted.tif", np.ones((H, W)), transform=from_origin(X0 + 20, Y0, DX, DY))
    with pytest.raises(InputError, match="transform") as e:
        cells(tif, tmp_path / "shifted.tif")
    write_tif(tmp_path / "other.tif", np.ones((H, W)), crs="EPSG:32632")
    with pytest.raises(InputError, match="EPSG:32632") as e:
        cells(tif, tmp_path / "other.tif")


# --- the command ----------------------------------------------------------------------------------

def test_cbpp_instance_no_fly_writes_the_cells_and_says_how_many(capsys, tmp_path, tif):
    # a triangle (vertices off the grid lines) in WGS84, reprojected by cbpp to the raster's CRS
    zone = Polygon([(X0 + 13.0, Y0 - 17.0), (X0 + 97.0, Y0 - 41.0), (X0 + 61.0, Y0 - 107.0)])
    zones = save(tmp_path, [zone], "z.geojson", to="EPSG:4326")
    expected = brute_force(TRANSFORM[:6], W, H, zone)
    out_file = tmp_path / "i.json"
    code, out, err = run_cli(capsys, "instance", tif, "--start", "0,0", "--goal", "8,5",
                             "--no-fly", zones, "--out", out_file)
    inst = load_instance(out_file)
    assert code == 0 and err == "" and set(inst.no_fly) == expected and len(expected) > 3
    assert out == f"no-fly: {len(expected)} of {W * H} cells ({zones})\n"
    code, out, err = run_cli(capsys, "instance", tif, "--start", "0,0", "--goal", "8,5",
                             "--no-fly", zones)  # the instance on stdout, the count on stderr
    assert code == 0 and json.loads(out)["no_fly"] == [list(c) for c in inst.no_fly]
    assert err == f"no-fly: {len(expected)} of {W * H} cells ({zones})\n"
    # the API gives the same instance
    api = instance_from_raster(tif, start=(0, 0), goal=(8, 5), no_fly=zones)
    assert api.to_dict() == inst.to_dict() | {"name": "m"}


def test_n_l_budget_is_of_the_walk_around_the_zones(capsys, tmp_path):
    np.save(tmp_path / "m.npy", values(H, W))
    wall = np.zeros((H, W))
    wall[1:, 4] = 1  # x = 4 blocked for y = 0..4 (raster rows 1..5): round by the top row
    np.save(tmp_path / "wall.npy", wall)
    inst = instance_from_raster(tmp_path / "m.npy", start=(0, 0), goal=(8, 0),
                                no_fly=tmp_path / "wall.npy", n_l=0.5)
    assert inst.no_fly == tuple((4, y) for y in range(5))
    assert inst.eps_length == 1.5 * (5 + 8 + 5)  # up to y = 5, across, down; 8 without zones
    wall[0, 4] = 1  # the whole column: no walk at all
    np.save(tmp_path / "wall.npy", wall)
    out_file = tmp_path / "i.json"
    code, out, err = run_cli(capsys, "instance", tmp_path / "m.npy", "--start", "0,0", "--goal",
                             "8,0", "--no-fly", tmp_path / "wall.npy", "--out", out_file)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("cbpp: error: n_l: instance 'm': the no-fly zones leave no walk")
    assert not out_file.exists()
    # with its own budget it is a valid instance, whose exact answer is infeasible
    # ([contract, section 8][contract-8])
    inst = instance_from_raster(tmp_path / "m.npy", start=(0, 0), goal=(8, 0),
                                no_fly=tmp_path / "wall.npy", eps_length=20.0)
    assert len(inst.no_fly) == H and inst.eps_length == 20.0
    # the refusal is the budget rule's own (Instance.eps_length_at), word for word
    with pytest.raises(InputError) as own:
        inst.eps_length_at(0.5)
    assert err == f"cbpp: error: {own.value}\n"


def _bad_zones(tmp_path):
    """Bad zone files, by name."""
    (tmp_path / "garbage.geojson").write_text("{not json")
    gpd.GeoDataFrame(geometry=[], crs="EPSG:4326").to_file(tmp_path / "empty.geojson",
                                                           engine="pyogrio")
    save(tmp_path, [LineString([node(1, 1), node(5, 4)])], "line.geojson", to="EPSG:4326")
    with pytest.warns(UserWarning, match="'crs' was not provided"):
        gpd.GeoDataFrame(geometry=[box(*node(1, 4), *node(3, 2))]).to_file(
            tmp_path / "nocrs.shp", engine="pyogrio")
    save(tmp_path, [box(10, 10, 11, 11)], "mars.gpkg", crs="IAU_2015:49900")
    save(tmp_path, [box(*node(20, 10), *node(25, 8))], "far.gpkg")
    save(tmp_path, [box(*node(0, 6), *node(1, 5))], "on_s.gpkg")  # the start cell (0, 0)
    save(tmp_path, [box(*node(8, 1), *node(9, 0))], "on_g.gpkg")  # the goal cell (8, 5)
    for layer in ("quarry", "power"):
        save(tmp_path, [box(*node(1, 4), *node(3, 2))], "layers.gpkg", layer=layer)
    square = box(*node(1, 4), *node(3, 2)).exterior.coords
    feature = {"type": "Feature", "properties": {}, "geometry": None}
    (tmp_path / "null.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {**feature, "geometry": {"type": "Polygon", "coordinates": [list(map(list, square))]}},
        feature]}))
    (tmp_path / "zones.kml").write_text("<kml/>")
    np.save(tmp_path / "mask.npy", np.ones((H + 1, W)))
    np.save(tmp_path / "raster.npy", values(H, W))


@pytest.mark.parametrize("zones,raster,field,needle", [
    ("missing.geojson", "m.tif", "no_fly", "no such file"),
    ("garbage.geojson", "m.tif", "no_fly", "cannot read"),
    ("empty.geojson", "m.tif", "no_fly", "holds no polygon"),
    ("line.geojson", "m.tif", "no_fly", "feature 0 is a LineString, not a polygon"),
    ("null.geojson", "m.tif", "no_fly", "feature 1 has no geometry"),
    ("layers.gpkg", "m.tif", "no_fly", "has 2 layers ('quarry', 'power')"),
    ("zones.kml", "m.tif", "no_fly", "unknown zone format '.kml'"),
    ("nocrs.shp", "m.tif", "no_fly", "has no CRS; the raster is in EPSG:32633"),
    ("on_s.gpkg", "raster.npy", "no_fly", "the raster is not georeferenced"),
    ("mars.gpkg", "m.tif", "no_fly", "cannot reproject"),
    ("far.gpkg", "m.tif", "no_fly", "marks no cell of the 9x6 area"),
    ("mask.npy", "m.tif", "no_fly", "9x7 cells, the raster 9x6"),
    ("on_s.gpkg", "m.tif", "start", "is a no-fly cell"),
    ("on_g.gpkg", "m.tif", "goal", "is a no-fly cell"),
])
def test_cbpp_instance_bad_zones_exit_2_one_line_nothing_written(capsys, tmp_path, tif, zones,
                                                                 raster, field, needle):
    _bad_zones(tmp_path)
    before = sorted(tmp_path.iterdir())
    out_file = tmp_path / "i.json"
    code, out, err = run_cli(capsys, "instance", tmp_path / raster, "--start", "0,0", "--goal",
                             "8,5", "--no-fly", tmp_path / zones, "--out", out_file)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"cbpp: error: {field}: ") and needle in err, err
    assert not out_file.exists() and sorted(tmp_path.iterdir()) == before


# --- the bundled zones ----------------------------------------------------------------------------

def test_bundled_zones_make_the_bundled_instance(capsys, tmp_path):
    maps = ROOT / "data" / "maps"
    out_file = tmp_path / "lost-person-nofly.json"
    # the command of data/maps/README.md
    code, out, err = run_cli(capsys, "instance", maps / "lost-person.tif", "--start-world",
                             "512010,5152440", "--goal", "39,27", "--name", "lost-person-nofly",
                             "--no-fly", maps / "lost-person-zones.geojson", "--out", out_file)
    assert code == 0 and err == "" and out.startswith("no-fly: ")
    committed = json.loads((maps / "lost-person-nofly.json").read_text())
    assert json.loads(out_file.read_text()) == committed
    # the same map and budget as lost-person.json, with the zones
    plain = json.loads((maps / "lost-person.json").read_text())
    assert {k: v for k, v in committed.items() if k not in ("name", "no_fly")} == \
           {k: v for k, v in plain.items() if k != "name"}
    inst = load_instance(maps / "lost-person-nofly.json")
    assert out == f"no-fly: {len(inst.no_fly)} of 1200 cells ({maps / 'lost-person-zones.geojson'})\n"
    assert 40 < len(inst.no_fly) < 200 and inst.start not in inst.no_fly


def test_bundled_zones_are_what_make_zones_writes(tmp_path):
    maps = ROOT / "data" / "maps"
    sys.path.insert(0, str(maps))
    try:
        import make_zones
    finally:
        sys.path.remove(str(maps))
    again = json.loads(make_zones.write(tmp_path / "z.geojson").read_text())
    stored = json.loads((maps / "lost-person-zones.geojson").read_text())
    assert [f["properties"] for f in again["features"]] == \
           [f["properties"] for f in stored["features"]]
    for f, g in zip(again["features"], stored["features"]):  # to 1e-9 degrees (PROJ versions)
        assert np.allclose(f["geometry"]["coordinates"], g["geometry"]["coordinates"], atol=2e-9)
    # lon/lat (RFC 7946): the map is at about 46.53 N, 15.16 E
    lon, lat = stored["features"][0]["geometry"]["coordinates"][0][0]
    assert 15.1 < lon < 15.2 and 46.5 < lat < 46.6
