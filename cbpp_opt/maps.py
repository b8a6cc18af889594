"""Real maps in: an instance from a raster ([contract, section 7][contract-7], ``cbpp instance``).

:func:`instance_from_raster` reads a priority map and builds an :class:`~cbpp_opt.instance.Instance`:

- ``.csv``: rows top to bottom as written (the first line is the top, north, of the area); commas,
  semicolons, tabs or blanks between values. An empty field, ``nan``, ``na``, ``null`` or
  ``nodata`` is a nodata cell. No header line.
- ``.npy``: a 2-d numeric array, row 0 on top.
- ``.png``, ``.jpg``, ``.jpeg``, ``.bmp``, ``.gif``: an image read with Pillow, its grey levels as
  stored (0..255, or 0..65535 for 16-bit grey); colour is converted to grey with Pillow's ITU-R
  601-2 luma (``L = 0.299 R + 0.587 G + 0.114 B``); a fully transparent pixel (alpha 0) is nodata.
- ``.tif``, ``.tiff``: read with rasterio (GDAL). A georeferenced one (a CRS and a transform) is a
  GeoTIFF: its transform and CRS become the instance's ``geo``, its nodata value and mask mark
  nodata cells. A plain TIFF is an image (one band, or RGB(A) converted to grey as above).

The raster's row ``r`` (from the top) becomes the instance's ``y = height - 1 - r`` and its column
``c`` the instance's ``x = c`` ([contract, section 7][contract-7]), so ``weights[height - 1]`` is
the raster's top row.

The pipeline, in this order:

1. read the values and the valid mask (nodata, NaN and alpha-0 cells are not valid);
2. normalise the valid values to [0, 1] (``normalise``): ``"max"`` divides by the largest value
   (values must be >= 0), ``"minmax"`` maps ``[min, max]`` to ``[0, 1]``, ``"none"`` takes them as
   they are (they must already lie in [0, 1]). A constant raster becomes all 1 under both ``"max"``
   and ``"minmax"``; an all-zero raster under ``"max"`` is an error (nothing to scale by);
3. nodata cells get weight 0;
4. ``cells = (W, H)`` resamples by exact area averaging (:func:`area_average`, the same as GDAL's
   ``average`` resampling, for integer and non-integer factors): each new cell is the area-weighted
   mean of the source cells it overlaps, so a cell half over a lake gets half the weight of the
   land in it. The transform is scaled to the new cells.

No-fly zones (``no_fly``, [contract, section 8][contract-8]) come from a polygon file or a mask
raster, marked on the final grid after step 4 (:func:`cbpp_opt.map_zones.no_fly_cells`).

Start and goal are cells ``(x, y)`` of the final grid, or world coordinates (``start_world``,
``goal_world``, in the raster's CRS) turned into the cell that contains them through the inverse
transform: a point on an edge shared by two cells goes to the one to its right (larger column)
and below (larger row, smaller ``y``), a point on the raster's far right or bottom edge to the
last cell; a point outside the raster is an error. A start or goal on a nodata cell is allowed
(a cell of weight 0, e.g. a launch site on a lake shore's edge).

The budget is ``eps_length`` or ``eps_l = (1 + N_l) d_min`` (:meth:`cbpp_opt.instance.Instance.eps_length_at`),
``N_l = 0.5`` when neither is given; ``eps_smoothness`` defaults to ``pi/2`` (right-angle turns, no
reversals: the paper's scenarios).

rasterio, pyproj and Pillow are imported only when a raster needs them.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .console import check_writable_file, write_output_file, write_stdout
from .errors import InputError, one_line
from .instance import MAX_CELLS, Instance, eps_length_for, instance_from_dict

#: the default length slack: eps_l = (1 + N_l) d_min
DEFAULT_N_L = 0.5
#: the default smoothness limit: right-angle turns, no reversals (the paper's scenarios)
DEFAULT_EPS_SMOOTHNESS = math.pi / 2
NORMALISE = ("max", "minmax", "none")
CSV_EXT = (".csv",)
NPY_EXT = (".npy",)
IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".gif")
TIFF_EXT = (".tif", ".tiff")
#: the largest raster read at full resolution (the largest instance built from it: instance.MAX_CELLS)
MAX_SOURCE_CELLS = 50_000_000
_NODATA_WORDS = {"", "nan", "na", "n/a", "null", "none", "nodata"}


@dataclass(frozen=True)
class Raster:
    """A raster as read by :func:`read_raster`.

    Attributes
    ----------
    values : numpy.ndarray
        float64, shape ``(rows, columns)``, row 0 on top.
    valid : numpy.ndarray
        bool, the same shape: False on nodata and NaN.
    transform : tuple of float or None
        The affine's 6 numbers ``a, b, c, d, e, f`` (rasterio/GDAL order), None without
        georeferencing.
    crs : str or None
        The CRS as text, None without georeferencing.
    """

    values: np.ndarray
    valid: np.ndarray
    transform: tuple[float, ...] | None = None
    crs: str | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape


# --- reading --------------------------------------------------------------------------------------

def read_raster(path: str | os.PathLike) -> Raster:
    """Read a raster file (see the module's docstring for the formats).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.csv``, ``.npy``, image (``.png``, ``.jpg``) or TIFF/GeoTIFF file.

    Returns
    -------
    Raster
        The values, their validity mask and, for a GeoTIFF, its transform and CRS.

    Raises
    ------
    InputError
        ``raster`` for an unknown format, a missing or unreadable file, a bad CSV field, ...
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in CSV_EXT + NPY_EXT + IMAGE_EXT + TIFF_EXT:
        raise InputError("raster", f"{str(p)!r}: unknown raster format {p.suffix or '(no extension)'!r} "
                                   f"(expected {', '.join(CSV_EXT + NPY_EXT + IMAGE_EXT + TIFF_EXT)})")
    if not p.is_file():
        why = "is a folder" if p.is_dir() else "no such file"
        raise InputError("raster", f"cannot read {str(p)!r}: {why}")
    if ext in CSV_EXT:
        raster = _read_csv(p)
    elif ext in NPY_EXT:
        raster = _read_npy(p)
    elif ext in IMAGE_EXT:
        raster = _read_image(p)
    else:
        raster = _read_tiff(p)
    h, w = raster.shape
    if h == 0 or w == 0:
        raise InputError("raster", f"{str(p)!r} holds no cells")
    if h * w > MAX_SOURCE_CELLS:
        raise InputError("raster", f"{str(p)!r} has {w}x{h} cells, more than the "
                                   f"{MAX_SOURCE_CELLS:,} read at full resolution; crop it first")
    if not raster.valid.any():
        raise InputError("raster", f"{str(p)!r}: every cell is nodata")
    bad = raster.valid & ~np.isfinite(raster.values)
    if bad.any():
        r, c = map(int, np.argwhere(bad)[0])
        raise InputError("raster", f"{str(p)!r}: row {r}, col {c} (row 0 on top) is "
                                   f"{float(raster.values[r, c])!r}, not a finite number")
    return raster


def _read_csv(p: Path) -> Raster:
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError("raster", f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError("raster", f"{str(p)!r} is not UTF-8 text (byte {exc.start})") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    if not lines:
        raise InputError("raster", f"{str(p)!r} holds no rows")
    sample = "\n".join(line for _, line in lines[:5])
    delim = next((d for d in (",", ";", "\t") if d in sample), None)
    rows: list[list[float]] = []
    width = None
    for n, line in lines:
        fields = next(csv.reader(io.StringIO(line), delimiter=delim)) if delim else line.split()
        if width is None:
            width = len(fields)
        elif len(fields) != width:
            raise InputError("raster", f"{str(p)!r} line {n} has {len(fields)} values, "
                                       f"the first row has {width}")
        row = []
        for k, f in enumerate(fields, start=1):
            word = f.strip()
            if word.lower() in _NODATA_WORDS:
                row.append(math.nan)
                continue
            try:
                v = float(word)
            except ValueError:
                hint = " (no header line is allowed)" if not rows else ""
                raise InputError("raster", f"{str(p)!r} line {n}, column {k}: {word[:30]!r} is not "
                                           f"a number{hint}") from None
            if not math.isfinite(v):
                raise InputError("raster", f"{str(p)!r} line {n}, column {k}: {word[:30]!r} is not "
                                           "a finite number")
            row.append(v)
        rows.append(row)
    values = np.asarray(rows, dtype=np.float64)
    return Raster(values, ~np.isnan(values))


def _read_npy(p: Path) -> Raster:
    try:
        arr = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError("raster", f"cannot read {str(p)!r} as a .npy array: {exc}") from None
    if not isinstance(arr, np.ndarray):
        raise InputError("raster", f"{str(p)!r} is not a single .npy array")
    if arr.ndim != 2:
        raise InputError("raster", f"{str(p)!r} holds an array of shape {arr.shape}; "
                                   "expected 2-d (rows, columns)")
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_) \
            or np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError("raster", f"{str(p)!r} holds {arr.dtype} values, not real numbers")
    values = arr.astype(np.float64)
    return Raster(values, ~np.isnan(values))


def _grey_from_bands(bands: np.ndarray, p: Path) -> tuple[np.ndarray, np.ndarray]:
    """Grey levels and valid mask from 1 (grey), 2 (grey, alpha), 3 (RGB) or 4 (RGBA) bands."""
    n = bands.shape[0]
    valid = np.ones(bands.shape[1:], dtype=bool)
    if n in (2, 4):
        valid = bands[-1] > 0
        bands = bands[:-1]
    if bands.shape[0] == 1:
        return bands[0].astype(np.float64), valid
    if bands.shape[0] == 3:
        r, g, b = (bands[i].astype(np.float64) for i in range(3))
        return 0.299 * r + 0.587 * g + 0.114 * b, valid
    raise InputError("raster", f"{str(p)!r} has {n} bands; cbpp reads one band, grey and alpha, "
                               "RGB or RGBA")


def _read_image(p: Path) -> Raster:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(p) as img:
            img.load()
            mode = img.mode
            if mode in ("I", "I;16", "I;16B", "I;16L", "F"):
                grey = np.asarray(img, dtype=np.float64)
                valid = np.ones(grey.shape, dtype=bool)
            else:
                has_alpha = mode in ("LA", "La", "RGBA", "RGBa", "PA") or (
                    mode == "P" and "transparency" in img.info)
                if has_alpha:
                    rgba = img.convert("RGBA")
                    valid = np.asarray(rgba)[..., 3] > 0
                    grey = np.asarray(rgba.convert("RGB").convert("L"), dtype=np.float64)
                else:
                    grey = np.asarray(img.convert("L"), dtype=np.float64)
                    valid = np.ones(grey.shape, dtype=bool)
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise InputError("raster", f"cannot read {str(p)!r} as an image: {exc}") from None
    return Raster(grey, valid)


def _read_tiff(p: Path) -> Raster:
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(p) as src:
                transform, crs = src.transform, src.crs
                if src.count == 1:
                    data = src.read(1, masked=True)
                    values = np.asarray(data.filled(np.nan) if data.dtype.kind == "f"
                                        else data.data, dtype=np.float64)
                    valid = ~np.ma.getmaskarray(data)
                else:
                    values, valid = _grey_from_bands(src.read(), p)
                    valid &= src.dataset_mask() > 0
    except (RasterioError, OSError) as exc:
        raise InputError("raster", f"cannot read {str(p)!r}: {one_line(exc, 200)}") from None
    valid &= ~np.isnan(values)
    georeferenced = crs is not None and not transform.is_identity
    if not georeferenced:
        return Raster(values, valid)
    crs_text = crs.to_string() if crs.to_epsg() is not None else crs.to_wkt()
    return Raster(values, valid, tuple(float(v) for v in transform[:6]), crs_text)


# --- resampling and normalisation -----------------------------------------------------------------

def _overlap_matrix(n_out: int, n_in: int):
    """The sparse ``n_out x n_in`` matrix of area weights along one axis: entry ``(i, j)`` is the
    share of new cell ``i`` that old cell ``j`` covers (rows sum to 1). Boundaries are exact in
    integer arithmetic: new cell ``i`` spans ``[i n_in, (i + 1) n_in]`` and old cell ``j`` spans
    ``[j n_out, (j + 1) n_out]``, in units of ``1 / (n_in n_out)`` of the axis."""
    from scipy.sparse import csr_matrix

    rows, cols, vals = [], [], []
    for i in range(n_out):
        lo, hi = i * n_in, (i + 1) * n_in
        for j in range(lo // n_out, min(n_in, -(-hi // n_out))):
            ov = min(hi, (j + 1) * n_out) - max(lo, j * n_out)
            if ov > 0:
                rows.append(i)
                cols.append(j)
                vals.append(ov / n_in)
    return csr_matrix((vals, (rows, cols)), shape=(n_out, n_in))


def area_average(values: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resample ``values`` (rows, columns) to ``height x width`` cells by exact area averaging:
    each new cell is the area-weighted mean of the old cells it overlaps, for integer and
    non-integer factors alike (GDAL's ``average`` resampling). The total ``sum * cell area`` is
    kept: ``area_average(v, W, H).sum() == v.sum() * (W * H) / v.size``.

    Parameters
    ----------
    values : numpy.ndarray
        Shape ``(rows, columns)``.
    width, height : int
        The new number of columns and rows.

    Returns
    -------
    numpy.ndarray
        float64, shape ``(height, width)``.
    """
    h, w = values.shape
    if (width, height) == (w, h):
        return np.array(values, dtype=np.float64)
    ry = _overlap_matrix(height, h)
    rx = _overlap_matrix(width, w)
    out = ry @ np.asarray(values, dtype=np.float64)  # (height, w)
    out = (rx @ out.T).T  # (height, width)
    return np.asarray(out)


def normalise_values(values: np.ndarray, valid: np.ndarray, how: str) -> np.ndarray:
    """The valid values mapped to [0, 1] as ``how`` says; nodata cells get 0.

    Parameters
    ----------
    values : numpy.ndarray
        The raster's values.
    valid : numpy.ndarray
        bool, the same shape: False on nodata and NaN, which play no part in the scaling.
    how : str
        ``"max"`` (divide by the largest value; values must be >= 0), ``"minmax"`` or ``"none"``
        (values already in [0, 1]).

    Returns
    -------
    numpy.ndarray
        The weights, float64 in [0, 1].

    Raises
    ------
    InputError
        ``normalise`` for an unknown ``how``, or values that ``how`` cannot map.
    """
    if how not in NORMALISE:
        raise InputError("normalise", f"must be one of {', '.join(NORMALISE)}, got {how!r}")
    v = values[valid]
    lo, hi = float(v.min()), float(v.max())
    out = np.zeros(values.shape, dtype=np.float64)
    if how == "max":
        if lo < 0:
            r, c = map(int, np.argwhere(valid & (values < 0))[0])
            raise InputError("normalise", f"'max' needs values >= 0; row {r}, col {c} (row 0 on "
                                          f"top) is {float(values[r, c])!r} (use 'minmax')")
        if hi == 0:
            raise InputError("normalise", "'max': every valid cell is 0, nothing to scale by "
                                          "(an all-zero map has nothing to cover)")
        out[valid] = v / hi
    elif how == "minmax":
        out[valid] = 1.0 if hi == lo else (v - lo) / (hi - lo)
    else:
        if lo < 0 or hi > 1:
            r, c = map(int, np.argwhere(valid & ((values < 0) | (values > 1)))[0])
            raise InputError("normalise", f"'none' needs values in [0, 1]; row {r}, col {c} (row 0 "
                                          f"on top) is {float(values[r, c])!r} (use 'max' or 'minmax')")
        out[valid] = v
    return np.clip(out, 0.0, 1.0)


# --- coordinates ----------------------------------------------------------------------------------

def _pair(value: Any, name: str, integer: bool) -> tuple:
    if isinstance(value, str):
        parts = value.replace(";", ",").split(",")
        if len(parts) != 2:
            raise InputError(name, f"must be X,Y, got {value!r}")
        try:
            value = [float(x) for x in parts]
        except ValueError:
            raise InputError(name, f"must be X,Y with numbers, got {value!r}") from None
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(name, f"must be a pair X,Y, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(v)):
            raise InputError(name, f"must be a pair of finite numbers, got {value!r}")
        if integer and float(v) != int(v):
            raise InputError(name, f"must be a cell X,Y (integers), got {value!r}; world "
                                   f"coordinates go in {name}_world")
        out.append(int(v) if integer else float(v))
    return tuple(out)


def _apply(t, col: float, row: float) -> tuple[float, float]:
    """World ``(X, Y)`` of raster ``(col, row)`` under the affine ``t = [a, b, c, d, e, f]``."""
    a, b, c, d, e, f = t
    return a * col + b * row + c, d * col + e * row + f


def world_to_cell(point, transform, width: int, height: int, name: str = "start_world") -> tuple[int, int]:
    """The cell ``(x, y)`` ([contract, section 1][contract-1]) containing the world point, through
    the inverse of the affine ``transform`` (6 numbers); an :class:`InputError` naming ``name``
    outside the raster.

    Parameters
    ----------
    point : sequence of float
        The world point ``(X, Y)`` in the raster's CRS.
    transform : sequence of float
        The affine's 6 numbers ``a, b, c, d, e, f``.
    width, height : int
        The raster's columns and rows.
    name : str
        The field an error names.

    Returns
    -------
    tuple of int
        The cell ``(x, y)``, ``y`` upwards; a point on an edge shared by two cells goes to the
        cell to its right and below (the larger raster column and row).
    """
    a, b, c, d, e, f = (float(v) for v in transform)
    det = a * e - b * d
    dx, dy = float(point[0]) - c, float(point[1]) - f
    col = (e * dx - b * dy) / det
    row = (-d * dx + a * dy) / det
    eps = 1e-9 * max(width, height)
    if not (-eps <= col <= width + eps and -eps <= row <= height + eps):
        xs, ys = zip(*(_apply(transform, *cr) for cr in ((0, 0), (width, 0), (0, height),
                                                          (width, height))))
        raise InputError(name, f"{tuple(point)} is outside the raster (col {col:.6g}, row "
                               f"{row:.6g} of {width}x{height}; X in {min(xs):.10g}..{max(xs):.10g}, "
                               f"Y in {min(ys):.10g}..{max(ys):.10g})")
    col_i = min(max(int(math.floor(col + eps)), 0), width - 1)
    row_i = min(max(int(math.floor(row + eps)), 0), height - 1)
    return col_i, height - 1 - row_i


def _cells(value: Any) -> tuple[int, int] | None:
    if value is None:
        return None
    if isinstance(value, str):
        parts = value.lower().split("x")
        try:
            if len(parts) != 2:
                raise ValueError
            value = (int(parts[0]), int(parts[1]))
        except ValueError:
            raise InputError("cells", f"must be WxH, e.g. 40x30, got {value!r}") from None
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(
            isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in value):
        raise InputError("cells", f"must be (width, height) integers or 'WxH', got {value!r}")
    w, h = int(value[0]), int(value[1])
    if w < 1 or h < 1:
        raise InputError("cells", f"must be at least 1x1, got {w}x{h}")
    if w * h > MAX_CELLS:
        raise InputError("cells", f"{w}x{h} is more than {MAX_CELLS:,} cells")
    return w, h


# --- the instance ---------------------------------------------------------------------------------

def instance_from_raster(path: str | os.PathLike, *, start=None, goal=None, start_world=None,
                         goal_world=None, fov: int = 3, n_l: float | None = None,
                         eps_length: float | None = None,
                         eps_smoothness: float = DEFAULT_EPS_SMOOTHNESS, moves: int = 4,
                         cells=None, normalise: str = "max", name: str | None = None,
                         no_fly: str | os.PathLike | None = None, min_leg: float = 0.0) -> Instance:
    """An instance from a raster file ([contract, section 7][contract-7]; the formats and steps are
    in this module's docstring).

    Parameters
    ----------
    path : str or os.PathLike
        ``.csv``, ``.npy``, ``.png``/``.jpg`` (or another Pillow image), ``.tif`` (GeoTIFF or image).
    start, goal : (x, y) or "X,Y", optional
        Cells of the final grid (after ``cells``), ``y`` upwards
        ([contract, section 1][contract-1]).
    start_world, goal_world : (X, Y) or "X,Y", optional
        Instead of ``start``/``goal``: world coordinates in the raster's CRS (georeferenced rasters
        only), mapped to the cell that contains them.
    fov, moves, eps_smoothness :
        As in the instance file ([contract, section 4][contract-4]); ``eps_smoothness`` defaults to
        pi/2.
    n_l, eps_length : float, optional
        The budget: ``eps_l = (1 + n_l) d_min``, or ``eps_length`` itself; at most one of them;
        neither means ``n_l = 0.5``.
    cells : (W, H) or "WxH", optional
        Resample to ``W x H`` cells by exact area averaging.
    normalise : {"max", "minmax", "none"}
        How the values become weights in [0, 1].
    name : str, optional
        The instance's name; default the file's stem.
    no_fly : str or os.PathLike, optional
        A zone file: polygons (GeoJSON, GeoPackage, shapefile; any CRS) or a mask raster aligned
        with ``path``; the cells it marks on the final grid become ``no_fly``
        (:func:`cbpp_opt.map_zones.no_fly_cells`).
    min_leg : float, default 0
        The shortest leg a path may fly, in cells (0: any); written into the instance when set.

    Returns
    -------
    Instance
        With ``geo`` set when the raster is georeferenced.

    Raises
    ------
    InputError
        Naming the field at fault: ``raster`` (unreadable, empty, all nodata, non-numeric),
        ``start``/``goal``/``start_world``/``goal_world``, ``cells``, ``normalise``, ``n_l``,
        ``eps_length``, ``no_fly`` (the zone file), or a field of the instance
        ([contract, sections 4][contract-4] and [8][contract-8]: ``start``/``goal`` in a zone).
    """
    if normalise not in NORMALISE:
        raise InputError("normalise", f"must be one of {', '.join(NORMALISE)}, got {normalise!r}")
    size = _cells(cells)
    if n_l is not None and eps_length is not None:
        raise InputError("eps_length", "give n_l or eps_length, not both")
    if n_l is not None:
        if isinstance(n_l, bool) or not isinstance(n_l, (int, float)) or not math.isfinite(n_l) \
                or n_l < 0:
            raise InputError("n_l", f"must be a finite number >= 0, got {n_l!r}")
    for key, cell, world in (("start", start, start_world), ("goal", goal, goal_world)):
        if cell is not None and world is not None:
            raise InputError(f"{key}_world", f"give {key} or {key}_world, not both")
        if cell is None and world is None:
            raise InputError(key, f"is required (a cell X,Y, or {key}_world in world coordinates)")
    raster = read_raster(path)
    weights = normalise_values(raster.values, raster.valid, normalise)
    h0, w0 = raster.shape
    width, height = size if size is not None else (w0, h0)
    if size is None and w0 * h0 > MAX_CELLS:
        raise InputError("cells", f"the raster has {w0}x{h0} cells, more than {MAX_CELLS:,}; "
                                  "give cells=WxH to resample it")
    if (width, height) != (w0, h0):
        weights = area_average(weights, width, height)
        weights = np.clip(weights, 0.0, 1.0)  # rounding only: averages of [0, 1] stay there
    geo = None
    if raster.transform is not None:
        a, b, c, d, e, f = raster.transform
        sx, sy = w0 / width, h0 / height  # new cells in old ones: the transform times scale(sx, sy)
        geo = {"crs": raster.crs, "transform": [a * sx, b * sy, c, d * sx, e * sy, f]}
    ends = {}
    for key, cell, world in (("start", start, start_world), ("goal", goal, goal_world)):
        if cell is not None:
            ends[key] = list(_pair(cell, key, integer=True))
        else:
            wp = _pair(world, f"{key}_world", integer=False)
            if geo is None:
                raise InputError(f"{key}_world", f"{str(path)!r} is not georeferenced (no CRS and "
                                                 f"transform): give {key} as a cell X,Y")
            ends[key] = list(world_to_cell(wp, geo["transform"], width, height, f"{key}_world"))
    zones = None
    if no_fly is not None:
        from .map_zones import no_fly_cells

        zones = no_fly_cells(no_fly, raster, width, height, geo)
    if eps_length is None:
        n_l = DEFAULT_N_L if n_l is None else float(n_l)
        # a stand-in the validation accepts (the budget without the zones); the budget itself is of
        # the walk around them ([contract, section 8][contract-8]), from the instance below
        eps_length = eps_length_for(ends["start"], ends["goal"], moves, n_l)
    else:
        n_l = None
    data = {"name": name if name is not None else Path(path).stem,
            "weights": weights[::-1],  # raster row 0 is the top: y = height - 1 - row
            "start": ends["start"], "goal": ends["goal"], "fov": fov,
            "eps_length": eps_length, "eps_smoothness": eps_smoothness, "moves": moves}
    if geo is not None:
        data["geo"] = geo
    if zones is not None:
        data["no_fly"] = zones
    if min_leg:
        data["min_leg"] = min_leg
    inst = instance_from_dict(data)
    if n_l is not None:
        # the budget is at least the stand-in, so the instance stays valid
        inst = dataclasses.replace(inst, eps_length=round(inst.eps_length_at(n_l), 12))
    return inst


# --- the command: cbpp instance -------------------------------------------------------------------

def add_parsers(subparsers) -> None:
    """Add ``cbpp instance`` to the ``cbpp`` sub-command parsers."""
    p = subparsers.add_parser(
        "instance", help="build an instance from a raster (CSV, .npy, image, GeoTIFF)",
        description="Build an instance (docs/contract.md, section 4) from a raster (docs/contract.md, section 7). Prints "
                    "the instance JSON, or writes it to --out. Negative world coordinates go as "
                    "--start-world=-3.5,40.2.")
    p.add_argument("raster", help=".csv (rows top to bottom), .npy (row 0 on top), .png/.jpg "
                                  "(grey levels) or .tif (GeoTIFF: its CRS and transform become geo)")
    p.add_argument("--start", default=None, metavar="X,Y", help="start cell (y upwards)")
    p.add_argument("--goal", default=None, metavar="X,Y", help="goal cell (y upwards)")
    p.add_argument("--start-world", default=None, metavar="X,Y",
                   help="start in the raster's world coordinates (georeferenced rasters)")
    p.add_argument("--goal-world", default=None, metavar="X,Y",
                   help="goal in the raster's world coordinates (georeferenced rasters)")
    p.add_argument("--fov", type=int, default=None, metavar="N",
                   help="field of view, odd (default 3)")
    p.add_argument("--altitude", type=float, default=None, metavar="M",
                   help="with --camera-fov: the flight height in metres")
    p.add_argument("--camera-fov", type=float, default=None, metavar="DEG",
                   help="instead of --fov: the camera's field of view in degrees; fov is the "
                        "largest odd number of cells inside the footprint 2 M tan(DEG/2)")
    p.add_argument("--cell-size", type=float, default=None, metavar="M",
                   help="with --camera-fov, for a raster without geo: the cell size in metres")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--n-l", type=float, default=None, metavar="F",
                        help=f"eps_l = (1 + F) d_min (default {DEFAULT_N_L})")
    budget.add_argument("--eps-length", type=float, default=None, metavar="L",
                        help="the length budget in cells")
    p.add_argument("--eps-smoothness", type=float, default=DEFAULT_EPS_SMOOTHNESS, metavar="A",
                   help="largest turn in radians (default pi/2)")
    p.add_argument("--moves", type=int, default=4, choices=(4, 8))
    p.add_argument("--cells", default=None, metavar="WxH",
                   help="resample to W x H cells by area averaging")
    p.add_argument("--normalise", "--normalize", default="max", choices=NORMALISE,
                   help="values to [0, 1]: divide by the max (default), min-max, or none "
                        "(values already in [0, 1])")
    p.add_argument("--name", default=None, help="instance name (default: the raster's stem)")
    p.add_argument("--no-fly", default=None, metavar="ZONES",
                   help="no-fly zones: polygons (.geojson, .gpkg, .shp; any CRS, reprojected to "
                        "the raster's; a cell touched by a polygon is no-fly) or a mask raster "
                        "aligned with RASTER (non-zero pixels)")
    p.add_argument("--min-leg", type=float, default=0.0, metavar="L",
                   help="the shortest leg a path may fly, in cells (default 0: any)")
    p.add_argument("--out", default=None, metavar="INST.json")
    p.set_defaults(handler=cmd_instance)


def cmd_instance(args: argparse.Namespace) -> int:
    """``cbpp instance``: the instance JSON on stdout, or at ``--out`` (written atomically; nothing
    written on error)."""
    from . import export

    camera = (args.altitude, args.camera_fov, args.cell_size) != (None, None, None)
    if camera:  # before the raster is read: the camera's own figures
        if args.fov is not None:
            raise InputError("camera_fov", "give --fov or --camera-fov, not both")
        for key, value in (("camera_fov", args.camera_fov), ("altitude", args.altitude)):
            if value is None:
                raise InputError(key, "is required with --altitude, --camera-fov and --cell-size")
        export.camera_footprint(args.altitude, args.camera_fov)
    if args.out is not None:
        check_writable_file(args.out)
    inst = instance_from_raster(
        args.raster, start=args.start, goal=args.goal, start_world=args.start_world,
        goal_world=args.goal_world, fov=3 if args.fov is None else args.fov, n_l=args.n_l,
        eps_length=args.eps_length, eps_smoothness=args.eps_smoothness, moves=args.moves,
        cells=args.cells, normalise=args.normalise, name=args.name, no_fly=args.no_fly,
        min_leg=args.min_leg)
    if camera:
        inst, info = export.fov_from_camera(inst, args.altitude, args.camera_fov, args.cell_size)
        side = max(info["cell_size_m"])
        print(f"cbpp: camera footprint {info['footprint_m']:.6g} m (altitude {args.altitude:g} m, "
              f"field of view {args.camera_fov:g} deg); cells "
              f"{' x '.join(f'{v:.6g}' for v in info['cell_size_m'])} m: fov {info['fov']} "
              f"({info['fov'] * side:.6g} m)", file=sys.stderr)
    text = json.dumps(inst.to_dict(), indent=1) + "\n"
    if args.out is not None:
        write_output_file(args.out, text)
    else:
        write_stdout(text)
    if args.no_fly is not None:  # stdout is the instance's when there is no --out
        n = len(inst.to_dict()["no_fly"])
        line = f"no-fly: {n} of {inst.width * inst.height} cells ({args.no_fly})"
        if args.out is not None:
            write_stdout(line + "\n")
        else:
            print(line, file=sys.stderr)
    return 0


__all__ = ["Raster", "read_raster", "area_average", "normalise_values", "world_to_cell",
           "instance_from_raster", "add_parsers", "cmd_instance", "DEFAULT_N_L",
           "DEFAULT_EPS_SMOOTHNESS"]
