"""Generate ``lost-person.tif``: a synthetic lost-person probability map (a search-and-rescue
probability-of-area raster) around a last-known point, written with rasterio.

    python data/maps/make_map.py            # writes data/maps/lost-person.tif

Deterministic (no randomness): the same file, byte for byte, on every run with the same rasterio.
Licence: generated data, CC0 1.0 (public domain dedication). It models no real place or incident.

The model, in metres on a 40 x 30 grid of 25 m cells (1000 m x 750 m), EPSG:32633 (WGS 84 / UTM
zone 33N), upper-left corner at easting 512000, northing 5153000 (about 46.5 N, 15.2 E). Local
coordinates ``(u, v)`` run east and north from the lower-left corner.

- Last-known point (LKP): ``(u, v) = (350, 450)``.
- Distance travelled (the ring): the distance ``r`` from the LKP is log-normal with median 300 m
  and log-sd 0.5, so the density per unit area is ``lognormal(r) / (2 pi r)``, a ring that peaks
  near 200-300 m from the LKP.
- A trail (lost people follow linear features): the polyline (0, 200), (300, 420), (600, 520),
  (1000, 700); density ``exp(-d^2 / (2 * 25^2)) * exp(-r / 600)`` in the distance ``d`` to the
  trail.
- A stream (people follow drainage downhill): ``v = 150 + 60 sin(u / 130)``; density
  ``exp(-d^2 / (2 * 20^2)) * exp(-r / 500)``.
- A lake: the ellipse centred at (760, 260), semi-axes 140 m x 85 m, rotated 20 degrees
  counter-clockwise; its cells are nodata (-9999): nobody is searched for in it.
- The mixture ``0.60 ring + 0.25 trail + 0.15 stream``, each component scaled to mass 1 over the
  land, integrated over each cell on a 5 x 5 grid of sample points (a sample in the lake counts 0).
  A cell whose centre is in the lake is nodata; every other cell keeps the probability of its
  land part, scaled so that these cells sum to 1.

Float32, one band, LZW-compressed GeoTIFF; nodata -9999.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

WIDTH, HEIGHT, CELL = 40, 30, 25.0
CRS = "EPSG:32633"
ORIGIN = (512000.0, 5153000.0)  # upper-left corner: easting, northing
NODATA = -9999.0
LKP = (350.0, 450.0)
TRAIL = np.array([(0, 200), (300, 420), (600, 520), (1000, 700)], dtype=float)
LAKE = {"centre": (760.0, 260.0), "axes": (140.0, 85.0), "angle_deg": 20.0}
MIXTURE = {"ring": 0.60, "trail": 0.25, "stream": 0.15}
SAMPLES = 5  # per cell and axis


def _dist_to_polyline(u, v, line):
    best = np.full(u.shape, np.inf)
    for (x0, y0), (x1, y1) in zip(line[:-1], line[1:]):
        dx, dy = x1 - x0, y1 - y0
        t = np.clip(((u - x0) * dx + (v - y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        best = np.minimum(best, np.hypot(u - (x0 + t * dx), v - (y0 + t * dy)))
    return best


def _in_lake(u, v):
    (cu, cv), (a, b) = LAKE["centre"], LAKE["axes"]
    th = np.radians(LAKE["angle_deg"])
    du, dv = u - cu, v - cv
    p = du * np.cos(th) + dv * np.sin(th)
    q = -du * np.sin(th) + dv * np.cos(th)
    return (p / a) ** 2 + (q / b) ** 2 <= 1.0


def components(u, v):
    """The three densities (unnormalised) at the points ``(u, v)``."""
    r = np.hypot(u - LKP[0], v - LKP[1])
    rr = np.maximum(r, 1.0)
    median, sd = 300.0, 0.5
    lognormal = np.exp(-((np.log(rr) - np.log(median)) ** 2) / (2 * sd * sd)) / (rr * sd * np.sqrt(2 * np.pi))
    ring = lognormal / (2 * np.pi * rr)
    trail = np.exp(-_dist_to_polyline(u, v, TRAIL) ** 2 / (2 * 35.0 ** 2)) * np.exp(-r / 600.0)
    # distance to the stream, sampled densely (the curve is gentle, so this is accurate to < 1 m)
    su = np.linspace(0.0, WIDTH * CELL, 2001)
    sline = np.column_stack([su, 150.0 + 60.0 * np.sin(su / 130.0)])
    stream = np.exp(-_dist_to_polyline(u, v, sline) ** 2 / (2 * 20.0 ** 2)) * np.exp(-r / 500.0)
    return {"ring": ring, "trail": trail, "stream": stream}


def probability_map() -> np.ndarray:
    """The map, rows top (north) to bottom, with NODATA in the lake."""
    k = SAMPLES
    offs = (np.arange(k) + 0.5) / k  # sample points inside a cell, fractions of its side
    cols = (np.arange(WIDTH)[:, None] + offs[None, :]).ravel() * CELL  # u of every sample
    rows = (np.arange(HEIGHT)[:, None] + offs[None, :]).ravel() * CELL  # from the top
    uu, dd = np.meshgrid(cols, rows)  # dd: metres down from the top
    vv = HEIGHT * CELL - dd
    land = ~_in_lake(uu, vv)
    comps = components(uu, vv)
    total = np.zeros_like(uu)
    for name, c in comps.items():
        c = np.where(land, c, 0.0)
        total += MIXTURE[name] * c / c.sum()
    cellsum = total.reshape(HEIGHT, k, WIDTH, k).sum(axis=(1, 3))
    centre_u = (np.arange(WIDTH) + 0.5) * CELL
    centre_v = HEIGHT * CELL - (np.arange(HEIGHT) + 0.5) * CELL
    lake = _in_lake(*np.meshgrid(centre_u, centre_v))
    cellsum /= cellsum[~lake].sum()
    return np.where(lake, NODATA, cellsum).astype(np.float32)


def write(path: str | Path) -> Path:
    import rasterio
    from rasterio.transform import from_origin

    path = Path(path)
    data = probability_map()
    profile = {"driver": "GTiff", "width": WIDTH, "height": HEIGHT, "count": 1,
               "dtype": "float32", "crs": CRS, "nodata": NODATA, "compress": "lzw",
               "transform": from_origin(ORIGIN[0], ORIGIN[1], CELL, CELL)}
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(data, 1)
        dst.update_tags(DESCRIPTION="synthetic lost-person probability of area (generated; CC0)",
                        MODEL="see data/maps/make_map.py", LKP_EASTING=str(ORIGIN[0] + LKP[0]),
                        LKP_NORTHING=str(ORIGIN[1] - HEIGHT * CELL + LKP[1]))
    return path


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("lost-person.tif")
    print(write(out))
