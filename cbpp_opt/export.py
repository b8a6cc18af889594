"""Flights out: a result's path in world coordinates, as GeoJSON and CSV waypoints
([contract, section 7][contract-7], ``cbpp export``).

A path point ``(px, py)`` of an instance with ``geo`` is raster ``(col, row) = (px + 0.5,
height - 0.5 - py)`` and world ``X = a col + b row + c``, ``Y = d col + e row + f`` (the
rasterio/GDAL affine ``[a, b, c, d, e, f]``): cell ``(x, y)``'s centre is the centre of raster
cell ``col = x``, ``row = height - 1 - y``. Longitude and latitude come from pyproj
(``Transformer.from_crs(crs, "EPSG:4326", always_xy=True)``; a geographic CRS's world coordinates
are longitude, latitude, as rasterio gives them).

Lengths: ``length_cells`` is the path's length in cells (the result's ``length``). ``length_m`` is
its length in metres in the map's own terms: for a projected CRS, the length of the polyline in
the projection's plane (its grid distance, through the transform, times the CRS's unit in metres);
for a geographic CRS, the geodesic length on the WGS84 ellipsoid (``pyproj.Geod``).
``length_geodesic_m`` is always the latter: the ground distance between consecutive waypoints,
which differs from the grid distance by the projection's scale factor (< 0.1% in UTM, but a factor
``1 / cos(latitude)`` in Web Mercator, EPSG:3857).

Missions ([contract, section 9][contract-9]): :func:`to_plan` (a QGroundControl plan),
:func:`to_waypoints` (QGC WPL 110, ArduPilot and Mission Planner), :func:`to_kml` and
:func:`to_gpx`, at ``altitude`` metres above the launch point S. Consecutive collinear waypoints are
merged into one leg (:func:`mission_points`); the plan's geofence has one exclusion polygon per
connected no-fly zone (:func:`zone_polygons`). Every export, GeoJSON and CSV included, refuses a
result whose path is not a feasible S-G path of the instance it is exported on (a flight over the
wrong map).

The camera's footprint: :func:`camera_footprint` and :func:`fov_from_camera` set ``fov`` to the
largest odd number of cells inside ``2 M tan(DEG / 2)`` (``cbpp instance --camera-fov``).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

import numpy as np

from .console import check_writable_file, write_output_file, write_stdout
from . import status
from .errors import InputError, brief
from .evaluate import as_path, evaluate, infeasibility, legs
from .instance import Instance, load_instance, parse_crs, read_json
from .result import Result
from .runtime import is_name

MISSION_FORMATS = ("plan", "waypoints", "kml", "gpx")
FORMATS = ("geojson", "csv") + MISSION_FORMATS
#: the flight height in metres above the launch point S ([contract, section 9][contract-9])
DEFAULT_ALTITUDE = 50.0
#: the highest flight height accepted (metres above S): above any aircraft's ceiling, and well
#: within MAVLink's float32 (1e308 became inf there)
MAX_ALTITUDE = 100_000.0
#: MAVLink: MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL (altitude above mean sea level) and
#: MAV_FRAME_GLOBAL_RELATIVE_ALT (altitude above home)
MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: the plan's vehicle, as in QGroundControl's own plan example: MAV_AUTOPILOT_PX4 and
#: MAV_TYPE_QUADROTOR (QGroundControl takes the connected vehicle's when it uploads the plan)
PLAN_FIRMWARE_TYPE = 12
PLAN_VEHICLE_TYPE = 2
#: QGroundControl's AltitudeMode "Relative" (QGroundControlQmlGlobal::AltitudeModeRelative): frame 3
QGC_ALTITUDE_RELATIVE = 1
#: QGroundControl's default speeds (m/s): fixed wing, multirotor
PLAN_CRUISE_SPEED = 15.0
PLAN_HOVER_SPEED = 5.0
KML_NS = "http://www.opengis.net/kml/2.2"
GPX_NS = "http://www.topografix.com/GPX/1/1"
CSV_COLUMNS = ("seq", "x", "y")
CSV_GEO_COLUMNS = ("world_x", "world_y", "lon", "lat")


def _require_geo(instance: Instance, what: str) -> dict:
    if instance.geo is None:
        raise InputError("instance.geo", f"instance {instance.name!r} has no geo (CRS and "
                                         f"transform, docs/contract.md, section 7): {what} needs world "
                                         "coordinates; build it from a GeoTIFF with 'cbpp instance'")
    return instance.geo


def world_points(path: Any, instance: Instance) -> np.ndarray:
    """World coordinates ``(X, Y)`` in the instance's CRS of the path points, shape ``(n, 2)``.

    ``(px, py)`` is raster ``(col, row) = (px + 0.5, height - 0.5 - py)``
    ([contract, section 7][contract-7]).

    Parameters
    ----------
    path : sequence of [x, y]
        Path points in cells.
    instance : Instance
        An instance with ``geo``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, 2)``: ``X, Y`` in the instance's CRS.
    """
    geo = _require_geo(instance, "world coordinates")
    pts = as_path(path)
    a, b, c, d, e, f = geo["transform"]
    col = pts[:, 0] + 0.5
    row = instance.height - 0.5 - pts[:, 1]
    return np.column_stack([a * col + b * row + c, d * col + e * row + f])


def lonlat_points(path: Any, instance: Instance) -> np.ndarray:
    """WGS84 longitude and latitude (degrees) of the path points.

    Parameters
    ----------
    path : sequence of [x, y]
        Path points in cells.
    instance : Instance
        An instance with ``geo``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, 2)``: longitude, then latitude.
    """
    return _lonlat(world_points(path, instance), instance)


def _lonlat(world: np.ndarray, instance: Instance) -> np.ndarray:
    from pyproj import Transformer

    crs = parse_crs(instance.geo["crs"], "instance.geo.crs")
    tr = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    lon, lat = tr.transform(world[:, 0], world[:, 1])
    out = np.column_stack([np.asarray(lon, float), np.asarray(lat, float)])
    if not np.isfinite(out).all() or (np.abs(out[:, 1]) > 90).any():
        raise InputError("instance.geo", f"the path's world coordinates have no longitude and "
                                         f"latitude in {instance.geo['crs']!r} (outside the CRS's "
                                         "area of use?)")
    # longitudes in [-180, 180] (GPX, RFC 7946 and MAVLink allow no other): a geographic CRS's
    # transform can reach past 180 (a grid across the antimeridian); the others are kept exactly
    wrap = np.abs(out[:, 0]) > 180
    out[wrap, 0] = (out[wrap, 0] + 180.0) % 360.0 - 180.0
    return out


def _geodesic_length(lonlat: np.ndarray) -> float:
    from pyproj import Geod

    if len(lonlat) < 2:
        return 0.0
    return float(Geod(ellps="WGS84").line_length(lonlat[:, 0], lonlat[:, 1]))


def path_length_m(path: Any, instance: Instance) -> float:
    """The path's length in metres (see the module's docstring: grid distance for a projected CRS,
    geodesic for a geographic one).

    Parameters
    ----------
    path : sequence of [x, y]
        Path points in cells.
    instance : Instance
        An instance with ``geo``.

    Returns
    -------
    float
        Metres.
    """
    world = world_points(path, instance)
    crs = parse_crs(instance.geo["crs"], "instance.geo.crs")
    if crs.is_projected:
        unit = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
        return float(np.hypot(*np.diff(world, axis=0).T).sum() * unit)
    return _geodesic_length(_lonlat(world, instance))


def _record(result: Any) -> dict:
    """``result`` as a mapping with its path validated (a :class:`Result` or a result JSON dict)."""
    if isinstance(result, Result):
        rec = result.to_dict(with_history=False)
    elif isinstance(result, Mapping):
        rec = dict(result)
    else:
        raise InputError("result", f"must be a Result or a result JSON object, got "
                                   f"{type(result).__name__}")
    for key in ("status", "method", "instance"):  # text the exports write (XML, JSON)
        v = rec.get(key)
        if v is not None and not is_name(v):
            raise InputError(f"result.{key}", f"must be a name (text without control "
                                              f"characters), got {brief(v)}")
    st = rec.get("status")
    if st is not None and st not in status.ALL:
        raise InputError("result.status", f"must be one of {', '.join(status.ORDER)}, got {st!r}")
    if rec.get("path") is None:
        raise InputError("result.path", f"the result has no path to export (status "
                                        f"{st or 'unknown'!s})")
    if st in status.NO_PATH:  # (contract, section 5)
        raise InputError("result.status", f"a result of status {st!r} has no path: a path beside "
                                          "it is no flight")
    rec["path"] = as_path(rec["path"], "result.path")
    for key in ("coverage", "length"):
        v = rec.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise InputError(f"result.{key}", f"must be a number or null, got {v!r}")
    return rec


def _of(rec: dict) -> str:
    """Which instance the result says it solved, for a message."""
    name = rec.get("instance")
    return " (the result names no instance)" if name is None else f" (the result is of {name!r})"


def _check_fits(pts: np.ndarray, instance: Instance, rec: dict) -> None:
    """A path point off the instance's area means the wrong instance was given."""
    w, h = instance.width, instance.height
    off = np.flatnonzero((pts[:, 0] < -0.5) | (pts[:, 0] > w - 0.5)
                         | (pts[:, 1] < -0.5) | (pts[:, 1] > h - 0.5))
    if off.size:
        i = int(off[0])
        raise InputError(f"result.path[{i}]", f"{pts[i].tolist()} is outside the {w}x{h} area of "
                                              f"instance {instance.name!r}{_of(rec)}: is it the "
                                              "instance this result solved?")


def _check_solves(pts: np.ndarray, instance: Instance, rec: dict) -> None:
    """A path that does not run from S to G, or is infeasible on the instance (its budgets, its
    no-fly zones: the evaluator's one rule, :func:`cbpp_opt.evaluate.infeasibility`), is not a
    flight of this instance: refuse it."""
    of = f"instance {instance.name!r}{_of(rec)}"
    failed = dict(infeasibility(instance, pts))
    for name, word, role, p, q in (("start", "starts", "S", pts[0], instance.start),
                                   ("goal", "ends", "G", pts[-1], instance.goal)):
        if name in failed:
            raise InputError("result.path", f"{word} at {[_plain(v) for v in p]}, but {role} of "
                                            f"{of} is {list(q)}: is it the instance this result "
                                            "solved?")
    if failed:
        raise InputError("result.path", f"is not a feasible path of {of}: "
                                        f"{'; '.join(failed.values())}")


def _checked(result: Any, instance: Instance) -> dict:
    """``result`` as a mapping whose path is a feasible S-G path of ``instance``, with its
    ``coverage``, ``length`` and ``feasible`` the evaluator's, recomputed from the path on the
    instance ([contract, section 5][contract-5]): a result file's own figures (hand-edited, or of
    an older evaluator) never reach an export."""
    rec = _record(result)
    if rec.get("instance") is not None and rec["instance"] != instance.name:
        raise InputError("result.instance", f"the result is of instance {rec['instance']!r}, not "
                                            f"{instance.name!r}: give the instance it solved "
                                            "(a path that fits another map is no flight of it)")
    _check_fits(rec["path"], instance, rec)
    m = evaluate(instance, rec["path"])
    if not m.feasible:  # the evaluator's one rule; _check_solves words what fails
        _check_solves(rec["path"], instance, rec)
    rec.update(coverage=m.coverage, length=m.length, feasible=m.feasible)
    return rec


def _plain(v: float) -> int | float:
    v = float(v)
    return int(v) if v.is_integer() else v


def _num(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def to_geojson(result: Any, instance: Instance) -> dict:
    """The path as a GeoJSON FeatureCollection (RFC 7946: WGS84 longitude, latitude).

    One ``LineString`` feature (the path; properties ``kind = "path"``, ``instance``, ``method``,
    ``status``, ``feasible``, ``coverage``, ``length_cells``, ``length_m``, ``length_geodesic_m``,
    ``crs``, the instance's CRS) and one ``Point`` feature per waypoint (``kind = "waypoint"``,
    ``seq`` from 0 at S, ``role`` start / waypoint / goal, the cell ``x``, ``y`` and the world
    ``world_x``, ``world_y``). A path of one point gives a LineString of that point twice.

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict (as read from ``cbpp solve --out``).
    instance : Instance
        The instance the result solved; it must have ``geo``.

    Returns
    -------
    dict
        The FeatureCollection, ready for ``json.dump``.

    Raises
    ------
    InputError
        ``instance.geo`` when the instance has no ``geo``; ``result.path`` when the result has no
        path or its path is not a feasible S-G path of the instance (off its area, other ends, over
        its budgets or into a no-fly zone).
    """
    geo = _require_geo(instance, "GeoJSON")
    rec = _checked(result, instance)
    pts = rec["path"]
    world = world_points(pts, instance)
    ll = _lonlat(world, instance)
    length_cells = rec.get("length")
    if length_cells is None:
        length_cells = float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
    line = ll if len(ll) > 1 else np.vstack([ll, ll])
    features = [{
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": line.tolist()},
        "properties": {
            "kind": "path", "instance": rec.get("instance", instance.name),
            "method": rec.get("method"), "status": rec.get("status"),
            "feasible": rec.get("feasible"), "coverage": _num(rec.get("coverage")),
            "length_cells": _num(length_cells), "length_m": path_length_m(pts, instance),
            "length_geodesic_m": _geodesic_length(ll), "crs": geo["crs"],
            "n_waypoints": int(len(pts))},
    }]
    n = len(pts)
    for i, (p, wp, q) in enumerate(zip(pts, world, ll)):
        role = "start" if i == 0 else "goal" if i == n - 1 else "waypoint"
        features.append({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": q.tolist()},
            "properties": {"kind": "waypoint", "seq": i, "role": role, "x": _plain(p[0]),
                           "y": _plain(p[1]), "world_x": float(wp[0]), "world_y": float(wp[1])},
        })
    bbox = [float(ll[:, 0].min()), float(ll[:, 1].min()), float(ll[:, 0].max()),
            float(ll[:, 1].max())]
    return {"type": "FeatureCollection", "bbox": bbox, "features": features}


def to_waypoints_csv(result: Any, instance: Instance) -> str:
    """The path's waypoints as CSV: ``seq, x, y`` (cells, ``seq`` from 0 at S) and, when the
    instance has ``geo``, ``world_x, world_y`` (its CRS) and ``lon, lat`` (WGS84 degrees).

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict.
    instance : Instance
        The instance the result solved, with or without ``geo``.

    Returns
    -------
    str
        The CSV text, a header line and one line per path point.

    Raises
    ------
    InputError
        ``result.path`` as :func:`to_geojson` does.
    """
    rec = _checked(result, instance)
    pts = rec["path"]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if instance.geo is None:
        writer.writerow(CSV_COLUMNS)
        for i, p in enumerate(pts):
            writer.writerow([i, _plain(p[0]), _plain(p[1])])
        return buf.getvalue()
    world = world_points(pts, instance)
    ll = _lonlat(world, instance)
    writer.writerow(CSV_COLUMNS + CSV_GEO_COLUMNS)
    for i, (p, wp, q) in enumerate(zip(pts, world, ll)):
        writer.writerow([i, _plain(p[0]), _plain(p[1]), repr(float(wp[0])), repr(float(wp[1])),
                         repr(float(q[0])), repr(float(q[1]))])
    return buf.getvalue()


# --- missions: QGroundControl plan, QGC WPL 110, KML, GPX ([contract, section 9][contract-9]) ----

def _positive(value: Any, field: str, what: str) -> float:
    """``value`` as a positive finite float, else an :class:`InputError` naming ``field``."""
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer,
                                                                       np.floating))
    if not ok or not math.isfinite(float(value)) or float(value) <= 0:
        raise InputError(field, f"must be a positive number of {what}, got {value!r}")
    return float(value)


def check_altitude(altitude: Any) -> float:
    """The flight height in metres above S: a positive number of at most :data:`MAX_ALTITUDE`,
    else an :class:`InputError` naming ``altitude``.

    Parameters
    ----------
    altitude : Any
        The value given (a number; ``--altitude``).

    Returns
    -------
    float
        The height in metres.
    """
    alt = _positive(altitude, "altitude", "metres above the launch point S")
    if alt > MAX_ALTITUDE:
        raise InputError("altitude", f"must be at most {MAX_ALTITUDE:g} metres above the launch "
                                     f"point S, got {altitude!r}")
    return alt


def mission_points(result: Any, instance: Instance) -> np.ndarray:
    """WGS84 longitude and latitude of a mission's waypoints, shape ``(n, 2)``: the result's path
    with consecutive collinear waypoints merged into one leg (:func:`cbpp_opt.evaluate.legs`: the
    same polyline, fewer waypoints: a lattice path's runs of unit steps become single legs; a
    reversal is kept), S first and G last.

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict (as read from ``cbpp solve --out``).
    instance : Instance
        The instance the result solved, with ``geo``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, 2)``: longitude, then latitude, of each waypoint.

    Raises
    ------
    InputError
        As :func:`to_geojson` does.
    """
    return _mission(result, instance, DEFAULT_ALTITUDE)[1]


def _mission(result: Any, instance: Instance, altitude: Any) -> tuple[dict, np.ndarray, float]:
    """The checked result record, :func:`mission_points` and the checked altitude."""
    _require_geo(instance, "a mission")
    alt = check_altitude(altitude)
    rec = _checked(result, instance)
    return rec, lonlat_points(legs(rec["path"]), instance), alt  # a waypoint per leg end


def zone_polygons(instance: Instance) -> list:
    """The instance's connected no-fly zones (``instance.no_fly``,
    [contract, section 8][contract-8]), each the union of its closed cells, as shapely polygons in
    path coordinates (cell ``(x, y)`` is the square ``[x - 0.5, x + 0.5] x [y - 0.5, y + 0.5]``).
    Cells that share an edge are one zone; cells that touch only at a corner are two (two polygons
    that share that corner). Collinear vertices are dropped. An empty list when the instance has no
    zones.

    Parameters
    ----------
    instance : Instance
        The instance whose ``no_fly`` cells are joined.

    Returns
    -------
    list of shapely.Polygon
        One polygon per connected zone, in path coordinates (cells).
    """
    import shapely
    from scipy.ndimage import label

    if not instance.no_fly:
        return []
    mask = instance.blocked
    labels, _ = label(mask)  # scipy's default structure: 4-connectivity
    ys, xs = np.nonzero(mask)
    lab = labels[ys, xs]
    order = np.argsort(lab, kind="stable")
    groups = np.split(order, np.flatnonzero(np.diff(lab[order])) + 1)
    return [shapely.simplify(shapely.union_all(shapely.box(xs[g] - 0.5, ys[g] - 0.5, xs[g] + 0.5,
                                                           ys[g] + 0.5)), 0.0) for g in groups]


def hole_free(polygon) -> list:
    """``polygon`` cut into pieces without holes whose union is ``polygon``: a piece with a hole is
    split by the vertical line through a point inside its first hole, until no piece has one (each
    cut opens at least one hole, so it ends)."""
    from shapely.geometry import LineString, Polygon
    from shapely.ops import split

    todo, out = [polygon], []
    while todo:
        p = todo.pop()
        if not p.interiors:
            out.append(p)
            continue
        x = Polygon(p.interiors[0]).representative_point().x
        _, y0, _, y1 = p.bounds
        todo.extend(g for g in split(p, LineString([(x, y0 - 1.0), (x, y1 + 1.0)])).geoms
                    if g.area > 0)
    return sorted(out, key=lambda g: g.bounds)


def _geofence(instance: Instance) -> dict:
    """The plan's ``geoFence``: one exclusion polygon per zone, ``[lat, lon]`` vertices in clockwise
    order on the map (QGroundControl's plan format), the closing vertex not repeated.

    A plan's polygon has no holes. A zone's holes that the path cannot reach (S is not in them) are
    filled: the zone's outline is its polygon. A zone that encloses S (the flight stays inside one
    of its holes) is cut into hole-free pieces instead (:func:`hole_free`, its other holes filled),
    each its own exclusion polygon: their union is the zone, and S is in none of them.

    A polygon that crosses the antimeridian is cut there into pieces on either side (its
    longitudes written within [-180, 180], each vertex on its own, made a polygon that spans the
    globe's width the other way: the fence excluded everything but the zone). A zone round a
    pole is refused (``instance.no_fly``): a polygon of latitudes and longitudes cannot enclose it.

    Raises
    ------
    InputError
        ``instance.no_fly``, for a zone that encloses a pole."""
    from shapely.affinity import translate
    from shapely.geometry import Point, Polygon, box
    from shapely.geometry.polygon import orient

    polygons = []
    for zone in zone_polygons(instance):
        s = Point(instance.start)
        around = [h for h in zone.interiors if Polygon(h).covers(s)]  # the hole S is in, if any
        pieces = hole_free(Polygon(zone.exterior, around)) if around else [Polygon(zone.exterior)]
        for piece in pieces:
            ll = lonlat_points(np.asarray(piece.exterior.coords), instance)
            ll[:, 0] = np.unwrap(ll[:, 0], period=360.0)  # the ring whole, across 180 if it is
            if abs(ll[-1, 0] - ll[0, 0]) > 1e-9:  # its longitudes go round: it holds a pole
                raise InputError("instance.no_fly", "a zone encloses a pole, which a plan's "
                                                    "fence polygon cannot draw")
            ring = Polygon(ll)
            parts = [ring]
            if ll[:, 0].min() < -180.0 or ll[:, 0].max() > 180.0:
                parts = []
                for shift in (-360.0, 0.0, 360.0):  # the parts west of -180, within, east of 180
                    part = ring.intersection(box(-180.0 - shift, -90.0, 180.0 - shift, 90.0))
                    parts += [translate(g, xoff=shift) for g in getattr(part, "geoms", [part])
                              if g.geom_type == "Polygon" and g.area > 0]
            for g in parts:
                g = orient(g, sign=-1.0)
                polygons.append({"inclusion": False,
                                 "polygon": [[lat, lon] for lon, lat in g.exterior.coords[:-1]],
                                 "version": 1})
    return {"circles": [], "polygons": polygons, "version": 2}


def to_plan(result: Any, instance: Instance, altitude: float = DEFAULT_ALTITUDE) -> dict:
    """A QGroundControl plan (the ``.plan`` JSON) flying the result's path at ``altitude`` metres
    above S.

    ``mission``: one ``SimpleItem`` per waypoint of :func:`mission_points` (S first, G last;
    ``command`` 16 MAV_CMD_NAV_WAYPOINT, ``frame`` 3 relative to home, ``params``
    ``[0, 0, 0, null, lat, lon, altitude]``: no hold, the default acceptance radius, fly through,
    yaw unchanged), ``doJumpId`` 1..n, and ``plannedHomePosition`` ``[lat, lon, 0]`` at S (its
    altitude above sea level is not known; the vehicle's own home replaces it, and the waypoints
    are relative to it). No takeoff or landing items: the ground station adds what the vehicle
    needs. ``geoFence``: one exclusion polygon per connected no-fly zone (:func:`zone_polygons`);
    ``rallyPoints``: none.

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict (as read from ``cbpp solve --out``).
    instance : Instance
        The instance the result solved, with ``geo``.
    altitude : float
        The flight height in metres above S (default 50).

    Returns
    -------
    dict
        The plan, ready for ``json.dump`` (``fileType`` "Plan", ``version`` 1).

    Raises
    ------
    InputError
        Naming ``instance.geo`` (no geo), ``altitude``, ``result.path`` (not a feasible S-G path of
        the instance) or ``instance.no_fly`` (a zone that encloses S: a plan polygon has no holes).

    Examples
    --------
    >>> plan = to_plan(result, inst, altitude=60)  # doctest: +SKIP
    >>> json.dump(plan, open("search.plan", "w"), indent=2)  # doctest: +SKIP
    """
    _, ll, alt = _mission(result, instance, altitude)
    items = [{"AMSLAltAboveTerrain": None, "Altitude": alt, "AltitudeMode": QGC_ALTITUDE_RELATIVE,
              "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT, "doJumpId": i,
              "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
              "params": [0, 0, 0, None, float(lat), float(lon), alt], "type": "SimpleItem"}
             for i, (lon, lat) in enumerate(ll, start=1)]
    return {"fileType": "Plan", "geoFence": _geofence(instance), "groundStation": "cbpp-opt",
            "mission": {"cruiseSpeed": PLAN_CRUISE_SPEED, "firmwareType": PLAN_FIRMWARE_TYPE,
                        "globalPlanAltitudeMode": QGC_ALTITUDE_RELATIVE,
                        "hoverSpeed": PLAN_HOVER_SPEED, "items": items,
                        "plannedHomePosition": [float(ll[0, 1]), float(ll[0, 0]), 0.0],
                        "vehicleType": PLAN_VEHICLE_TYPE, "version": 2},
            "rallyPoints": {"points": [], "version": 2}, "version": 1}


def _decimal(v: Any) -> str:
    """A number as the text formats write it: the shortest digits that read back to the same
    float, without an exponent (``0.00004``, not ``4e-05``: GPX's ``xsd:decimal`` and strict
    readers of KML and WPL take no exponent)."""
    return np.format_float_positional(float(v), unique=True, trim="0")


def _field(v: Any) -> str:
    return str(v) if isinstance(v, int) else _decimal(v)


def to_waypoints(result: Any, instance: Instance, altitude: float = DEFAULT_ALTITUDE) -> str:
    """The QGC WPL 110 waypoint file of ArduPilot and Mission Planner: the line ``QGC WPL 110``,
    then tab-separated rows ``index current frame command p1 p2 p3 p4 lat lon alt autocontinue``.

    Row 0 is the home position at S as Mission Planner writes it (``current`` 1, ``frame`` 0
    absolute, altitude 0: the ground's height above sea level is not known, and ArduPilot replaces
    row 0 with the vehicle's home); rows 1..n are the waypoints of :func:`mission_points`
    (``frame`` 3 relative to home, ``command`` 16, altitude ``altitude``).

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict (as read from ``cbpp solve --out``).
    instance : Instance
        The instance the result solved, with ``geo``.
    altitude : float
        The flight height in metres above S (default 50).

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    InputError
        As :func:`to_plan` does.
    """
    _, ll, alt = _mission(result, instance, altitude)
    rows = [[0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, ll[0, 1], ll[0, 0], 0.0, 1]]
    rows += [[i, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat, lon, alt,
              1] for i, (lon, lat) in enumerate(ll, start=1)]
    return "QGC WPL 110\n" + "".join("\t".join(map(_field, r)) + "\n" for r in rows)


def _xml(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib) -> ET.Element:
    el = ET.SubElement(parent, tag, attrib)
    el.text = text
    return el


def _titles(rec: dict, instance: Instance, alt: float) -> tuple[str, str]:
    """A mission's name and description for KML and GPX."""
    cov = _num(rec.get("coverage"))
    method = rec.get("method") or "path"
    return (f"{instance.name}: {method}",
            f"cbpp-opt {method} ({rec.get('status') or 'no status'}) on {instance.name}: coverage "
            f"{'-' if cov is None else f'{cov:.6g}'}, flown at {alt:g} m above the launch point S")


def to_kml(result: Any, instance: Instance, altitude: float = DEFAULT_ALTITUDE) -> str:
    """KML 2.2: the path as a LineString of ``lon,lat,alt`` (``relativeToGround``: ``altitude``
    metres above the ground under each point, which is the plan's height above S on flat ground)
    of the waypoints of :func:`mission_points`, and S and G as Point Placemarks.

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict (as read from ``cbpp solve --out``).
    instance : Instance
        The instance the result solved, with ``geo``.
    altitude : float
        The flight height in metres above S (default 50).

    Returns
    -------
    str
        The KML document.

    Raises
    ------
    InputError
        As :func:`to_plan` does.
    """
    rec, ll, alt = _mission(result, instance, altitude)
    name, description = _titles(rec, instance, alt)
    kml = ET.Element("kml", xmlns=KML_NS)
    doc = _sub(kml, "Document")
    _sub(doc, "name", name)
    _sub(doc, "description", description)

    def placemark(name: str, kind: str, points: np.ndarray) -> None:
        pm = _sub(doc, "Placemark")
        _sub(pm, "name", name)
        geom = _sub(pm, kind)
        _sub(geom, "altitudeMode", "relativeToGround")
        _sub(geom, "coordinates", " ".join(f"{_decimal(lon)},{_decimal(lat)},{_decimal(alt)}"
                                            for lon, lat in points.tolist()))

    placemark("path", "LineString", ll if len(ll) > 1 else np.vstack([ll, ll]))
    placemark("S", "Point", ll[:1])
    placemark("G", "Point", ll[-1:])
    return _xml(kml)


def to_gpx(result: Any, instance: Instance, altitude: float = DEFAULT_ALTITUDE) -> str:
    """GPX 1.1: one route (``rte``) with one ``rtept`` per waypoint of :func:`mission_points`,
    named S, WP1, ..., G. No ``ele``: GPX's elevation is above sea level, the flight height is
    relative to S (it is in the route's ``desc``).

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict (as read from ``cbpp solve --out``).
    instance : Instance
        The instance the result solved, with ``geo``.
    altitude : float
        The flight height in metres above S (default 50).

    Returns
    -------
    str
        The GPX document.

    Raises
    ------
    InputError
        As :func:`to_plan` does.
    """
    rec, ll, alt = _mission(result, instance, altitude)
    name, description = _titles(rec, instance, alt)
    gpx = ET.Element("gpx", version="1.1", creator="cbpp-opt", xmlns=GPX_NS)
    rte = _sub(gpx, "rte")
    _sub(rte, "name", name)
    _sub(rte, "desc", description)
    n = len(ll)
    for i, (lon, lat) in enumerate(ll.tolist()):
        pt = _sub(rte, "rtept", lat=_decimal(lat), lon=_decimal(lon))
        _sub(pt, "name", "S" if i == 0 else "G" if i == n - 1 else f"WP{i}")
    return _xml(gpx)


def export_text(result: Any, instance: Instance, fmt: str, altitude: float | None = None) -> str:
    """The text of one export format (``FORMATS``) as ``cbpp export`` writes it; ``altitude`` (for
    the mission formats only) defaults to :data:`DEFAULT_ALTITUDE`.

    Parameters
    ----------
    result : Result or dict
        A result, or its JSON as a dict.
    instance : Instance
        The instance the result solved.
    fmt : str
        ``geojson``, ``csv``, ``plan``, ``waypoints``, ``kml`` or ``gpx``.
    altitude : float, optional
        The flight height in metres above S, for the mission formats.

    Returns
    -------
    str
        The file's text.
    """
    if fmt not in FORMATS:
        raise InputError("format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt not in MISSION_FORMATS:
        if altitude is not None:
            raise InputError("altitude", "is a mission's flight height "
                                         f"({', '.join(MISSION_FORMATS)}), not part of {fmt}")
        if fmt == "csv":
            return to_waypoints_csv(result, instance)
        return json.dumps(to_geojson(result, instance), allow_nan=False) + "\n"
    alt = DEFAULT_ALTITUDE if altitude is None else altitude
    if fmt == "plan":
        return json.dumps(to_plan(result, instance, alt), indent=2, allow_nan=False) + "\n"
    return {"waypoints": to_waypoints, "kml": to_kml, "gpx": to_gpx}[fmt](result, instance, alt)


# --- the camera's footprint ([contract, section 9][contract-9], cbpp instance --camera-fov) ------

def camera_footprint(altitude: Any, camera_fov: Any) -> float:
    """The side in metres of a camera's ground footprint, ``2 M tan(DEG / 2)``, at ``altitude``
    ``M`` metres (> 0) with a field of view of ``camera_fov`` ``DEG`` degrees in (0, 180).

    Parameters
    ----------
    altitude : float
        Metres above the ground, > 0.
    camera_fov : float
        The camera's field of view in degrees, in (0, 180).

    Returns
    -------
    float
        The footprint's side in metres.

    Raises
    ------
    InputError
        Naming ``altitude`` or ``camera_fov``.
    """
    alt = check_altitude(altitude)
    deg = _positive(camera_fov, "camera_fov", "degrees below 180")
    if deg >= 180:
        raise InputError("camera_fov", f"must be a positive number of degrees below 180, got "
                                       f"{camera_fov!r}")
    return 2.0 * alt * math.tan(math.radians(deg) / 2.0)


def cell_size_m(instance: Instance) -> tuple[float, float]:
    """The sides in metres of the instance's cells (along a column step, along a row step): through
    the transform and the CRS's unit for a projected CRS; for a geographic one, the geodesic lengths
    of the sides of the middle cell.

    Parameters
    ----------
    instance : Instance
        An instance with ``geo``.

    Returns
    -------
    tuple of float
        The cell's sides in metres: along a column step, along a row step.
    """
    from pyproj import Geod

    geo = _require_geo(instance, "a cell size in metres")
    a, b, c, d, e, f = geo["transform"]
    crs = parse_crs(geo["crs"], "instance.geo.crs")
    if crs.is_projected:
        unit = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
        return math.hypot(a, d) * unit, math.hypot(b, e) * unit
    cx, cy = (instance.width - 1) / 2, (instance.height - 1) / 2
    ll = lonlat_points([[cx - 0.5, cy], [cx + 0.5, cy], [cx, cy - 0.5], [cx, cy + 0.5]], instance)
    geod = Geod(ellps="WGS84")
    return tuple(float(geod.inv(*ll[i], *ll[i + 1])[2]) for i in (0, 2))


def fov_from_camera(instance: Instance, altitude: Any, camera_fov: Any,
                    cell_size: Any = None) -> tuple[Instance, dict]:
    """The instance with ``fov`` the largest odd number of cells whose square lies inside the
    camera's footprint (:func:`camera_footprint`): ``fov * cell <= footprint``, with ``cell`` the
    larger side of a cell (:func:`cell_size_m`), or ``cell_size`` metres when the instance has no
    ``geo``.

    Parameters
    ----------
    instance : Instance
        The instance whose ``fov`` is set.
    altitude : float
        Metres above the ground.
    camera_fov : float
        The camera's field of view in degrees.
    cell_size : float, optional
        The cell's side in metres, for an instance without ``geo`` only.

    Returns
    -------
    (Instance, dict)
        The instance, and ``{"footprint_m", "cell_size_m": [along x, along y], "fov"}``.

    Raises
    ------
    InputError
        Naming ``altitude``, ``camera_fov``, ``cell_size`` (missing without geo, given with it, or
        not a positive number), ``camera_fov`` again when the footprint is smaller than one cell,
        or ``fov`` when it is more than an instance allows.
    """
    footprint = camera_footprint(altitude, camera_fov)
    if instance.geo is not None:
        if cell_size is not None:
            raise InputError("cell_size", f"instance {instance.name!r} has geo: its cells are "
                                          f"{' x '.join(f'{v:.6g}' for v in cell_size_m(instance))}"
                                          " m; leave cell_size out")
        sides = cell_size_m(instance)
    else:
        if cell_size is None:
            raise InputError("cell_size", f"instance {instance.name!r} has no geo: give the cell "
                                          "size in metres")
        side = _positive(cell_size, "cell_size", "metres")
        sides = (side, side)
    # 1e-9: a footprint of exactly 3 cells, 74.99999999999999 m in floating point, is 3 cells
    n = math.floor(footprint / max(sides) * (1 + 1e-9))
    fov = n if n % 2 else n - 1
    if fov < 1:
        raise InputError("camera_fov", f"the footprint {footprint:.6g} m is smaller than one cell "
                                       f"({' x '.join(f'{v:.6g}' for v in sides)} m): fly higher "
                                       "or widen the camera")
    info = {"footprint_m": footprint, "cell_size_m": list(sides), "fov": fov}
    return instance.with_(fov=fov), info


# --- the command: cbpp export ---------------------------------------------------------------------

def add_parsers(subparsers) -> None:
    """Add ``cbpp export`` to the ``cbpp`` sub-command parsers."""
    p = subparsers.add_parser(
        "export", help="a result's path as GeoJSON, CSV or a mission (QGroundControl plan, "
                       "WPL 110, KML, GPX)",
        description="Export a result's path (docs/contract.md, sections 7 and 9): GeoJSON and the missions need "
                    "an instance with geo; CSV carries cells, and world and lon/lat columns when "
                    "the instance has geo. The path must be a feasible S-G path of the instance. "
                    "Prints the document, or writes it to --out.")
    p.add_argument("result", help="result JSON file ('cbpp solve --out')")
    p.add_argument("--instance", required=True, metavar="INST.json",
                   help="the instance the result solved")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument("--altitude", type=float, default=None, metavar="M",
                   help="flight height in metres above the launch point S (plan, waypoints, kml; "
                        "gpx names it in the route's desc, having no relative elevation; "
                        f"default {DEFAULT_ALTITUDE:g})")
    p.add_argument("--out", default=None, metavar="FILE")
    p.set_defaults(handler=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """``cbpp export``: the document on stdout, or at ``--out`` (written atomically; nothing written
    on error)."""
    if args.out is not None:
        check_writable_file(args.out)
    instance = load_instance(args.instance)
    data = read_json(args.result, "result")
    if not isinstance(data, Mapping):
        raise InputError("result", f"{args.result!r} is not a result JSON object")
    text = export_text(data, instance, args.format, args.altitude)
    if args.out is not None:
        write_output_file(args.out, text)
    else:
        write_stdout(text)
    return 0


__all__ = ["world_points", "lonlat_points", "path_length_m", "to_geojson", "to_waypoints_csv",
           "check_altitude", "mission_points", "zone_polygons", "to_plan", "to_waypoints", "to_kml",
           "to_gpx", "export_text", "camera_footprint", "cell_size_m", "fov_from_camera",
           "add_parsers", "cmd_export"]
