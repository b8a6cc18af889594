"""Flights out: a result's path in world coordinates, as GeoJSON and CSV waypoints (SPEC section 7,
``cbpp export``).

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
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .console import check_writable_file, write_output_file
from .errors import InputError
from .evaluate import as_path
from .instance import Instance, load_instance, parse_crs, read_json
from .result import Result

FORMATS = ("geojson", "csv")
CSV_COLUMNS = ("seq", "x", "y")
CSV_GEO_COLUMNS = ("world_x", "world_y", "lon", "lat")


def _require_geo(instance: Instance, what: str) -> dict:
    if instance.geo is None:
        raise InputError("instance.geo", f"instance {instance.name!r} has no geo (CRS and "
                                         f"transform, SPEC section 7): {what} needs world "
                                         "coordinates; build it from a GeoTIFF with 'cbpp instance'")
    return instance.geo


def world_points(path: Any, instance: Instance) -> np.ndarray:
    """World coordinates ``(X, Y)`` in the instance's CRS of the path points, shape ``(n, 2)``.

    ``(px, py)`` is raster ``(col, row) = (px + 0.5, height - 0.5 - py)`` (SPEC section 7)."""
    geo = _require_geo(instance, "world coordinates")
    pts = as_path(path)
    a, b, c, d, e, f = geo["transform"]
    col = pts[:, 0] + 0.5
    row = instance.height - 0.5 - pts[:, 1]
    return np.column_stack([a * col + b * row + c, d * col + e * row + f])


def lonlat_points(path: Any, instance: Instance) -> np.ndarray:
    """WGS84 longitude and latitude (degrees) of the path points, shape ``(n, 2)``."""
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
    return out


def _geodesic_length(lonlat: np.ndarray) -> float:
    from pyproj import Geod

    if len(lonlat) < 2:
        return 0.0
    return float(Geod(ellps="WGS84").line_length(lonlat[:, 0], lonlat[:, 1]))


def path_length_m(path: Any, instance: Instance) -> float:
    """The path's length in metres (see the module's docstring: grid distance for a projected CRS,
    geodesic for a geographic one)."""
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
    if rec.get("path") is None:
        raise InputError("result.path", f"the result has no path to export (status "
                                        f"{rec.get('status') or 'unknown'!s})")
    rec["path"] = as_path(rec["path"], "result.path")
    for key in ("coverage", "length"):
        v = rec.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise InputError(f"result.{key}", f"must be a number or null, got {v!r}")
    return rec


def _check_fits(pts: np.ndarray, instance: Instance, rec: dict) -> None:
    """A path point off the instance's area means the wrong instance was given."""
    w, h = instance.width, instance.height
    off = np.flatnonzero((pts[:, 0] < -0.5) | (pts[:, 0] > w - 0.5)
                         | (pts[:, 1] < -0.5) | (pts[:, 1] > h - 0.5))
    if off.size:
        i = int(off[0])
        raise InputError(f"result.path[{i}]", f"{pts[i].tolist()} is outside the {w}x{h} area of "
                                              f"instance {instance.name!r} (the result is of "
                                              f"{rec.get('instance')!r}): is it the instance this "
                                              "result solved?")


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

    Raises :class:`InputError` naming ``instance.geo`` when the instance has no ``geo``, and
    ``result.path`` when the result has no path or its path is off the instance's area."""
    geo = _require_geo(instance, "GeoJSON")
    rec = _record(result)
    pts = rec["path"]
    _check_fits(pts, instance, rec)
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
    instance has ``geo``, ``world_x, world_y`` (its CRS) and ``lon, lat`` (WGS84 degrees)."""
    rec = _record(result)
    pts = rec["path"]
    _check_fits(pts, instance, rec)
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


# --- the command: cbpp export ---------------------------------------------------------------------

def add_parsers(subparsers) -> None:
    """Add ``cbpp export`` to the ``cbpp`` sub-command parsers."""
    p = subparsers.add_parser(
        "export", help="a result's path as GeoJSON (WGS84) or CSV waypoints",
        description="Export a result's path (SPEC section 7): GeoJSON needs an instance with geo; "
                    "CSV carries cells, and world and lon/lat columns when the instance has geo. "
                    "Prints the document, or writes it to --out.")
    p.add_argument("result", help="result JSON file ('cbpp solve --out')")
    p.add_argument("--instance", required=True, metavar="INST.json",
                   help="the instance the result solved")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument("--out", default=None, metavar="FILE")
    p.set_defaults(handler=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """``cbpp export``: the GeoJSON or CSV on stdout, or at ``--out`` (written atomically; nothing
    written on error)."""
    if args.out:
        check_writable_file(args.out)
    instance = load_instance(args.instance)
    data = read_json(args.result, "result")
    if not isinstance(data, Mapping):
        raise InputError("result", f"{args.result!r} is not a result JSON object")
    if args.format == "geojson":
        text = json.dumps(to_geojson(data, instance), allow_nan=False) + "\n"
    else:
        text = to_waypoints_csv(data, instance)
    if args.out:
        write_output_file(args.out, text)
    else:
        print(text, end="")
    return 0


__all__ = ["world_points", "lonlat_points", "path_length_m", "to_geojson", "to_waypoints_csv",
           "add_parsers", "cmd_export"]
