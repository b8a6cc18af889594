"""No-fly zones from maps ([contract, section 8][contract-8], last bullet:
``cbpp instance RASTER --no-fly ZONES``).

:func:`no_fly_cells` turns a zone file into the instance's ``no_fly`` cells, on the instance's
grid (after ``--cells`` resampling), in the contract's coordinates (``x = col``, ``y = height - 1 - row``):

- **Polygons**: ``.geojson``/``.json``, ``.gpkg`` or ``.shp``, read with geopandas and pyogrio, in
  any CRS, reprojected to the raster's. A cell is no-fly when a polygon intersects the closed
  cell (its square, or parallelogram for a rotated transform, in world coordinates, boundary
  included): a polygon that only touches a cell at an edge or a corner marks it, as the closed
  no-fly cells of [contract, section 8][contract-8] do for paths.
  ``rasterio.features.rasterize(all_touched=True)`` gives the candidates fast, but it leaves out
  many cells that a polygon only touches at an edge or a corner (and its scan lines are floating
  point), so the candidates (on the grid with a ring of one cell around it), grown by one cell, are
  then decided by shapely's ``intersects`` (GEOS's robust predicates on the reprojected
  coordinates): that test, and nothing else, is the rule. Both the raster and the zones need a CRS
  (GeoJSON always has one: WGS84 by RFC 7946); for a raster without georeferencing give a mask.
  Every feature must be a polygon or multipolygon (buffer a line into a corridor first); a file with
  several layers is refused (which one would be meant?).
- **A mask raster** (any raster format of :mod:`cbpp_opt.maps`): the same rows and columns as
  the raster, and where both are georeferenced the same CRS and transform. A pixel is a zone when
  its value is non-zero (nodata and NaN pixels are free). Resampled with ``--cells``, a new cell is
  no-fly when any source pixel overlapping it with positive area is a zone (a mask says which
  cells, it is not a shape: a pixel next to a new cell, sharing only its edge, does not mark it).

Zones that mark no cell of the area are refused: a ``--no-fly`` that changes nothing is a mistake
(a file for another map, a wrong CRS), not a request.

geopandas, pyogrio and shapely are imported only when a polygon file is read.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from .errors import InputError, one_line
from .maps import CSV_EXT, IMAGE_EXT, NPY_EXT, TIFF_EXT, area_average, read_raster

VECTOR_EXT = (".geojson", ".json", ".gpkg", ".shp")
RASTER_EXT = CSV_EXT + NPY_EXT + IMAGE_EXT + TIFF_EXT
FIELD = "no_fly"
_CHUNK = 100_000  # cells tested at a time (bounds the memory of the shapely squares)


def no_fly_cells(zones: str | os.PathLike, raster, width: int, height: int,
                 geo: dict | None) -> list[list[int]]:
    """The ``no_fly`` cells that ``zones`` marks on an instance's grid.

    Parameters
    ----------
    zones : str or os.PathLike
        A polygon file (``.geojson``, ``.json``, ``.gpkg``, ``.shp``) or a mask raster.
    raster : cbpp_opt.maps.Raster
        The source raster as read (its shape and georeferencing, for a mask's alignment).
    width, height : int
        The instance's grid (after resampling).
    geo : dict or None
        The instance's ``geo`` (CRS and the transform of its grid), None without georeferencing.

    Returns
    -------
    list of [x, y]
        The no-fly cells in the contract's coordinates, sorted by ``y`` then ``x``; never empty.

    Raises
    ------
    InputError
        Naming ``no_fly``: an unreadable or unknown file, a missing CRS, a CRS that cannot be
        reprojected, no polygon, a geometry that is not a polygon, a misaligned mask, or zones that
        mark no cell of the area.
    """
    p = Path(zones)
    if not p.is_file():
        why = "is a folder" if p.is_dir() else "no such file"
        raise InputError(FIELD, f"cannot read {str(p)!r}: {why}")
    ext = p.suffix.lower()
    if ext in VECTOR_EXT:
        rows = polygon_mask(p, width, height, geo)
    elif ext in RASTER_EXT:
        rows = mask_from_raster(p, raster, width, height)
    else:
        raise InputError(FIELD, f"{str(p)!r}: unknown zone format {p.suffix or '(no extension)'!r} "
                                f"(polygons: {', '.join(VECTOR_EXT)}; a mask raster: "
                                f"{', '.join(RASTER_EXT)})")
    if not rows.any():
        raise InputError(FIELD, f"{str(p)!r} marks no cell of the {width}x{height} area "
                                "(zones outside the raster, or in another place)")
    ys, xs = np.nonzero(rows[::-1])  # raster row 0 is the top: y = height - 1 - row
    return [[int(x), int(y)] for y, x in zip(ys, xs)]


# --- polygons -------------------------------------------------------------------------------------

def read_zones(path: Path, crs: str):
    """The zone polygons of ``path`` reprojected to ``crs``, as one shapely geometry."""
    import geopandas
    import pyogrio
    import shapely
    from pyproj.exceptions import CRSError, ProjError

    errors = (pyogrio.errors.DataSourceError, pyogrio.errors.DataLayerError,
              pyogrio.errors.FeatureError, pyogrio.errors.GeometryError, OSError, ValueError)
    try:
        layers = pyogrio.list_layers(path)
        if len(layers) == 1:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # pyogrio's notes on drivers and field types
                frame = geopandas.read_file(path, engine="pyogrio")
    except errors as exc:
        raise InputError(FIELD, f"cannot read {str(path)!r}: "
                                f"{one_line(exc, 200)}") from None
    if len(layers) != 1:
        names = ", ".join(repr(str(n)) for n in layers[:5, 0])
        raise InputError(FIELD, f"{str(path)!r} has {len(layers)} layers ({names}); save the "
                                "zones as a file of one layer")
    if len(frame) == 0:
        raise InputError(FIELD, f"{str(path)!r} holds no polygon")
    for i, g in enumerate(frame.geometry):
        if g is None or g.is_empty:
            raise InputError(FIELD, f"{str(path)!r}: feature {i} has no geometry")
        if g.geom_type not in ("Polygon", "MultiPolygon"):
            raise InputError(FIELD, f"{str(path)!r}: feature {i} is a {g.geom_type}, not a "
                                    "polygon (buffer a line or point into an area first)")
    if frame.crs is None:
        raise InputError(FIELD, f"{str(path)!r} has no CRS; the raster is in {crs} (set the "
                                "zones' CRS, e.g. a .prj beside a shapefile)")
    try:
        frame = frame.to_crs(crs)
    except (CRSError, ProjError, ValueError) as exc:
        epsg = frame.crs.to_epsg()
        src = f"EPSG:{epsg}" if epsg is not None else repr(frame.crs.name)
        raise InputError(FIELD, f"cannot reproject {str(path)!r} from {src} to {crs}: "
                                f"{one_line(exc, 160)}") from None
    geoms = list(frame.geometry)
    if not all(np.isfinite(shapely.get_coordinates(g)).all() for g in geoms):
        raise InputError(FIELD, f"cannot reproject {str(path)!r} from its CRS to {crs}: "
                                "some points fall outside the target projection")
    return shapely.union_all(shapely.make_valid(geoms))


def cell_squares(transform, rows: np.ndarray, cols: np.ndarray):
    """The closed cells ``(rows[i], cols[i])`` of the grid as shapely polygons in world
    coordinates (squares, or parallelograms under a rotated transform)."""
    import shapely

    a, b, c, d, e, f = (float(v) for v in transform)
    corners = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)], dtype=np.float64)
    cc = cols[:, None] + corners[None, :, 0]
    rr = rows[:, None] + corners[None, :, 1]
    xy = np.stack([a * cc + b * rr + c, d * cc + e * rr + f], axis=-1)
    return shapely.polygons(xy)


def polygon_mask(path: Path, width: int, height: int, geo: dict | None) -> np.ndarray:
    """The cells (``height x width``, row 0 on top) that a polygon of ``path`` intersects."""
    if geo is None:
        raise InputError(FIELD, f"{str(path)!r} is a polygon file but the raster is not "
                                "georeferenced (no CRS and transform): give a mask raster")
    import shapely
    from affine import Affine
    from rasterio.features import rasterize

    zone = read_zones(path, geo["crs"])
    transform = geo["transform"]
    a, b, c, d, e, f = (float(v) for v in transform)
    # rasterize on the grid with a ring of one cell around it, so that a polygon just outside the
    # area that touches its border has candidates too
    padded = Affine(a, b, c - a - b, d, e, f - d - e)
    burnt = rasterize([zone], out_shape=(height + 2, width + 2), transform=padded, fill=0,
                      default_value=1, all_touched=True, dtype="uint8") > 0
    # GDAL can miss or add a cell where the boundary runs along a cell's edge: grow the candidates
    # by one cell (a cell the polygon touches lies next to one it enters) and decide exactly
    near = burnt.copy()
    near[1:, :] |= burnt[:-1, :]
    near[:-1, :] |= burnt[1:, :]
    grown = near.copy()
    grown[:, 1:] |= near[:, :-1]
    grown[:, :-1] |= near[:, 1:]
    rows, cols = np.nonzero(grown[1:-1, 1:-1])
    shapely.prepare(zone)
    out = np.zeros((height, width), dtype=bool)
    for k in range(0, len(rows), _CHUNK):
        rs, cs = rows[k:k + _CHUNK], cols[k:k + _CHUNK]
        hit = shapely.intersects(zone, cell_squares(transform, rs, cs))
        out[rs[hit], cs[hit]] = True
    return out


# --- a mask raster --------------------------------------------------------------------------------

def mask_from_raster(path: Path, raster, width: int, height: int) -> np.ndarray:
    """The cells (``height x width``, row 0 on top) of a mask raster aligned with ``raster``."""
    try:
        mask = read_raster(path)
    except InputError as exc:
        raise InputError(FIELD, exc.message) from None
    if mask.shape != raster.shape:
        (h, w), (h0, w0) = mask.shape, raster.shape
        raise InputError(FIELD, f"the mask {str(path)!r} has {w}x{h} cells, the raster {w0}x{h0}; "
                                "a mask must be aligned with the raster, cell for cell")
    if mask.transform is not None and raster.transform is not None:
        from pyproj import CRS

        if CRS.from_user_input(mask.crs) != CRS.from_user_input(raster.crs):
            raise InputError(FIELD, f"the mask {str(path)!r} is in {mask.crs}, the raster in "
                                    f"{raster.crs}; a mask must be aligned with the raster")
        a, b, _, d, e, _ = raster.transform
        tol = 1e-6 * min(np.hypot(a, d), np.hypot(b, e))  # a millionth of a cell
        if max(abs(p - q) for p, q in zip(mask.transform, raster.transform)) > tol:
            raise InputError(FIELD, f"the mask {str(path)!r} has the transform "
                                    f"{list(mask.transform)}, the raster {list(raster.transform)}; "
                                    "a mask must be aligned with the raster")
    zones = (mask.valid & (mask.values != 0)).astype(np.float64)
    if mask.shape != (height, width):
        # an area average is positive exactly where a zone pixel overlaps the new cell
        return area_average(zones, width, height) > 0
    return zones > 0


__all__ = ["no_fly_cells", "read_zones", "polygon_mask", "mask_from_raster", "cell_squares",
           "VECTOR_EXT"]
