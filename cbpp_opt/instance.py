"""Problem instances: load, validate and save the JSON of [contract, section 4][contract-4].

An :class:`Instance` knows nothing of methods. Coordinates follow [contract, section 1][contract-1]:
cell ``(x, y)`` is the unit square centred on ``(x, y)``, ``weights[y][x]``, ``y`` upwards.

Where the contract is silent this module decides (documented in docs/decisions.md):

- ``start`` and ``goal`` must be cell centres (integers): the lattice methods and the exact solvers
  need them there, and every method of a comparison must solve the same instance.
- The shortest S-G path that ``eps_length`` is checked against is the lattice one of the instance's
  ``moves``: Manhattan distance for 4 moves, octile distance for 8 moves (paper eq. 10).
- ``eps_smoothness`` must lie in ``[0, pi]`` (``f_s`` never exceeds pi).
- ``name`` defaults to the file's stem when the file has none.
- ``geo`` ([contract, section 7][contract-7]) is optional:
  ``{"crs": str, "transform": [a, b, c, d, e, f]}``. The CRS must be one pyproj reads
  (``pyproj.CRS.from_user_input``; pyproj is imported only when an instance has ``geo``) and the
  transform six finite numbers with ``a e - b d != 0``. It changes nothing in the problem: the
  weights, S, G and budgets stay in cells. It is part of the instance's content all the same
  (:func:`cbpp_opt.study.store.content_hash` includes it), so a study runs a map placed elsewhere as
  another instance.
- ``no_fly`` ([contract, section 8][contract-8]) is optional: a list of cells ``[x, y]`` inside the
  area, without repeats, with ``start`` and ``goal`` free. It is kept sorted (the cells are a set)
  and omitted from :meth:`Instance.to_dict` when empty, so an instance without zones reads, writes
  and hashes exactly as before. The section 4 budget check stays the free-area distance
  (:func:`lattice_distance`); :attr:`Instance.d_min`, the ``d_min`` of ``N_l``, is the shortest
  walk around the zones (:func:`cbpp_opt.zones.walk_distance`). The geometry of the zones is
  :mod:`cbpp_opt.zones`.
- ``min_leg`` is optional: the shortest leg a path may fly, in cells (a finite number >= 0;
  default 0, the paper's model, where any leg is allowed). A leg is a maximal straight run of a
  path (:func:`cbpp_opt.evaluate.legs`); the rule itself is the evaluator's
  (:func:`cbpp_opt.evaluate.feasible_batch`). It is omitted from :meth:`Instance.to_dict` when 0,
  so an instance without it reads, writes and hashes exactly as before.
"""

from __future__ import annotations

import functools
import itertools
import json
import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomicio import atomic_write
from .errors import InputError, brief, one_line
from .patterns import PATTERN_KINDS, pattern_weights
from .runtime import is_name

TOL = 1e-9
INSTANCE_KEYS = {"name", "weights", "pattern", "start", "goal", "fov", "eps_length",
                 "eps_smoothness", "moves", "geo", "no_fly", "min_leg"}
PATTERN_KEYS = {"kind", "width", "height", "t_c"}
GEO_KEYS = {"crs", "transform"}
#: the largest field of view accepted: a square of side 2 n - 1 centred on any cell of an n x n area
#: already sees all of it, so larger values only cost memory
MAX_FOV = 4001
#: the largest area accepted, ``weights`` or ``pattern`` (2000 x 2000): every method keeps to its
#: deadline and under 2 GiB of memory up to it (docs/decisions.md, "Instances")
MAX_CELLS = 4_000_000
#: the largest instance or path file read (a 4,000,000-cell instance takes 30-90 MB)
MAX_FILE_BYTES = 256 * 2 ** 20


@dataclass(frozen=True, eq=False)
class Instance:
    """One CBPP instance (paper eq. 11): weights, S, G, field of view and the two epsilons.

    Built and validated by :func:`instance_from_dict` or :func:`load_instance`; frozen, and
    :meth:`with_` gives a changed copy, validated again.

    Attributes
    ----------
    name : str
        A label; the file name's stem when the file has none.
    weights : numpy.ndarray
        Shape ``(height, width)``, float64 in ``[0, 1]``, read-only; ``weights[y][x]``, ``y``
        upwards (row 0 is the bottom of the area).
    start, goal : tuple of int
        The cells ``(x, y)`` of S and G.
    fov : int
        Side of the field-of-view square, odd, in cells.
    eps_length : float
        The length budget ``eps_l``, absolute, in cells.
    eps_smoothness : float
        The smoothness limit ``eps_s`` in radians, in ``[0, pi]``.
    moves : int
        4 or 8, the lattice moves of lattice methods.
    pattern : dict or None
        The prior pattern the weights were generated from, kept so that a saved file stays in
        pattern form.
    geo : dict or None
        ``{"crs": str, "transform": [a, b, c, d, e, f]}``, the placement on the Earth, or None.
    no_fly : tuple of (int, int)
        The no-fly cells ``(x, y)``, sorted, without repeats; empty without zones.
    min_leg : float
        The shortest leg a feasible path may have, in cells (:func:`cbpp_opt.evaluate.legs`);
        0, the paper's model, allows any.
    """

    name: str
    weights: np.ndarray  # shape (height, width), float64 in [0, 1], read-only
    start: tuple[int, int]
    goal: tuple[int, int]
    fov: int = 3
    eps_length: float = math.inf
    eps_smoothness: float = math.pi
    moves: int = 4
    pattern: dict | None = field(default=None)  # kept so that a saved file stays in pattern form
    #: [contract, section 7][contract-7]: ``{"crs": str, "transform": [a, b, c, d, e, f]}``
    #: (rasterio/GDAL order), or None when the instance is in cells only
    geo: dict | None = field(default=None)
    #: [contract, section 8][contract-8]: the no-fly cells ``(x, y)``, sorted, without repeats;
    #: empty without zones
    no_fly: tuple[tuple[int, int], ...] = ()
    #: the shortest leg a feasible path may fly, in cells; 0 (the paper's model) allows any
    min_leg: float = 0.0

    @property
    def width(self) -> int:
        return int(self.weights.shape[1])

    @property
    def height(self) -> int:
        return int(self.weights.shape[0])

    @property
    def m(self) -> int:
        """Half the field of view, ``m = (fov - 1) / 2`` (paper section 6)."""
        return (self.fov - 1) // 2

    @functools.cached_property
    def blocked(self) -> np.ndarray:
        """The zones as a read-only mask ``blocked[y, x]`` (:func:`cbpp_opt.zones.blocked_mask`)."""
        from .zones import blocked_mask  # zones uses geometry, which uses this module

        return blocked_mask(self.no_fly, self.width, self.height)

    @functools.cached_property
    def d_min(self) -> float:
        """Length of the shortest S-G lattice walk for ``moves`` (paper eq. 10 / 26), around the
        zones where there are any ([contract, section 8][contract-8]; ``math.inf`` when they leave
        no walk)."""
        return eps_length_for(self.start, self.goal, self.moves, 0.0,
                              self.blocked if self.no_fly else None)

    def unit_scaled(self) -> tuple["Instance", int]:
        """This instance with its weights times ``2**k``, and ``k``: the smallest ``k >= 0`` that
        puts the largest weight above 1/2 (``k = 0``, the instance itself, when it is already there
        or every weight is 0).

        Scaling by a power of two is exact in floating point, so every path's coverage is exactly
        ``2**k`` times its coverage on the instance, and the same paths are optimal. The exact
        solvers' and bounds' tolerances are absolute (about 1e-6: HiGHS's gaps, the branch and
        bound's), and so are the thresholds of the scale-free searches (``lns``'s improvement
        margin of 1e-9, ``anyangle``'s temperatures), all made for weights of order 1;
        :func:`cbpp_opt.registry.solve` runs these methods on this copy
        (:attr:`cbpp_opt.registry.MethodSpec.unit_weights`), so that weights of 1e-8 get proofs as
        sound, and searches as good, as weights of 1. The copy has no ``pattern``
        (its weights are no longer the pattern's)."""
        top = float(self.weights.max()) if self.weights.size else 0.0
        if not 0.0 < top <= 0.5:
            return self, 0
        m, e = math.frexp(top)  # top = m 2**e with m in [1/2, 1): top 2**-e = m
        k = -e + (1 if m == 0.5 else 0)  # a power of two goes to 1, not to 1/2
        w = np.ldexp(self.weights, k)
        w.setflags(write=False)
        return dataclasses.replace(self, weights=w, pattern=None), k

    def eps_length_at(self, n_l: float) -> float:
        """The budget ``eps_l = (1 + N_l) d_min`` (paper eq. 25) of this instance, ``d_min`` around
        its zones (studies' ``n_l`` sweeps, ``cbpp instance --n-l``). Raises
        :class:`~cbpp_opt.errors.InputError` naming ``n_l`` and the instance when the zones leave no
        walk from S to G (``d_min`` is infinite, so no budget is a multiple of it), or when S is G
        (``d_min`` is 0, so every ``N_l`` gives the budget 0 and a sweep would lose its variants):
        the one statement of these refusals."""
        if self.d_min == 0:
            raise InputError("n_l", f"instance {self.name!r}: start and goal are the same cell (d_min "
                                    "is 0), so (1 + N_l) d_min is 0 for every N_l; give it an "
                                    "eps_length for a round trip")
        if math.isinf(self.d_min):
            raise InputError("n_l", f"instance {self.name!r}: the no-fly zones leave no walk from start "
                                    "to goal (d_min is infinite), so it has no budget (1 + N_l) d_min; "
                                    "give it eps_length, not n_l")
        return _budget(self.d_min, n_l)

    def __getstate__(self) -> dict:
        # the cached mask and d_min are rebuilt where they are used: a read-only mask again there
        return {k: v for k, v in self.__dict__.items() if k not in ("blocked", "d_min")}

    def with_(self, **changes: Any) -> "Instance":
        """A copy with some fields changed, validated again. New ``weights`` replace the
        instance's ``pattern`` (and a new ``pattern`` its weights): a file holds one of the two."""
        data = self.to_dict()
        if "weights" in changes and "pattern" not in changes:
            data.pop("pattern", None)
        if "pattern" in changes and "weights" not in changes:
            data.pop("weights", None)
        data.update(changes)
        return instance_from_dict(data)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"name": self.name}
        if self.pattern is not None:
            d["pattern"] = dict(self.pattern)
        else:
            d["weights"] = self.weights.tolist()
        d.update(start=list(self.start), goal=list(self.goal), fov=self.fov,
                 eps_length=self.eps_length, eps_smoothness=self.eps_smoothness, moves=self.moves)
        if self.no_fly:
            d["no_fly"] = [list(c) for c in self.no_fly]
        if self.min_leg:  # written only when set: files without it stay byte-identical
            d["min_leg"] = self.min_leg
        if self.geo is not None:
            d["geo"] = {"crs": self.geo["crs"], "transform": list(self.geo["transform"])}
        return d


def require_instance(value: Any, field: str = "instance") -> "Instance":
    """``value`` itself if it is an :class:`Instance`, else :class:`InputError` naming ``field``:
    the one check of every entry point that takes an instance (``solve``, the evaluator)."""
    if not isinstance(value, Instance):
        raise InputError(field, "must be an Instance (cbpp_opt.load_instance or "
                                f"instance_from_dict), got {type(value).__name__}")
    return value


def lattice_distance(a, b, moves: int) -> float:
    dx, dy = abs(b[0] - a[0]), abs(b[1] - a[1])
    if moves == 4:
        return float(dx + dy)
    return float(max(dx, dy) + (math.sqrt(2.0) - 1.0) * min(dx, dy))


def eps_length_for(start, goal, moves: int, n_l: float, blocked: np.ndarray | None = None) -> float:
    """The length budget ``eps_l = (1 + N_l) * d_min`` (paper eq. 25).

    Parameters
    ----------
    start, goal : sequence of int
        The cells ``(x, y)`` of S and G.
    moves : int
        4 (``d_min`` is the Manhattan distance) or 8 (the octile distance).
    n_l : float
        The budget's slack ``N_l`` over the shortest S-G path.
    blocked : numpy.ndarray, optional
        The no-fly zones as ``blocked[y, x]``: ``d_min`` is then the shortest walk around them
        ([contract, section 8][contract-8], :func:`cbpp_opt.zones.walk_distance`).

    Returns
    -------
    float
        ``eps_l`` in cells; ``math.inf`` when the zones leave no walk.
    """
    if blocked is None or not blocked.any():
        d = lattice_distance(start, goal, moves)
    else:
        from .zones import walk_distance

        d = walk_distance(start, goal, moves, blocked)
    return _budget(d, n_l)


def _budget(d_min: float, n_l: float) -> float:
    """``eps_l = (1 + N_l) d_min`` (paper eq. 25), the one statement of the rule."""
    return (1.0 + n_l) * d_min


# --- validation helpers: each raises InputError naming the field --------------------------------

def _number(value: Any, name: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, f"must be a number, got {brief(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise InputError(name, f"must be finite, got an integer of {len(str(abs(int(value))))} digits") from None
    if not math.isfinite(v):
        raise InputError(name, f"must be finite, got {value!r}")
    return v


def _integer(value: Any, name: str) -> int:
    v = _number(value, name)
    if v != int(v):
        raise InputError(name, f"must be an integer, got {brief(value)}")
    return int(v)


def _point(value: Any, name: str, width: int, height: int) -> tuple[int, int]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(name, f"must be a pair [x, y], got {value!r}")
    x, y = (_integer(v, f"{name}[{i}]") for i, v in enumerate(value))
    if not (0 <= x < width and 0 <= y < height):
        raise InputError(name, f"{[x, y]} is outside the {width}x{height} area "
                               f"(x in 0..{width - 1}, y in 0..{height - 1})")
    return x, y


def _weights(value: Any) -> np.ndarray:
    if isinstance(value, np.ndarray):  # the Python API takes arrays as well as lists of rows
        if value.ndim != 2:
            raise InputError("weights", f"must be a 2-d array of rows, got shape {value.shape}")
        value = value.tolist()
    if isinstance(value, tuple):
        value = list(value)
    if not isinstance(value, list) or not value:
        raise InputError("weights", "must be a non-empty list of rows")
    first = value[0]
    if isinstance(first, (list, tuple)) and len(value) * max(len(first), 1) > MAX_CELLS:
        raise InputError("weights", f"area larger than {MAX_CELLS:,} cells ({len(first)} x "
                                    f"{len(value)}); resample it (cbpp instance --cells)")
    fast = _weights_fast(value)
    if fast is not None:
        return fast
    width = None
    for j, row in enumerate(value):
        if isinstance(row, tuple):
            row = list(row)
        if not isinstance(row, list) or not row:
            raise InputError(f"weights[{j}]", "must be a non-empty list of numbers")
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise InputError(f"weights[{j}]", f"has {len(row)} entries, row 0 has {width}")
        for i, w in enumerate(row):
            v = _number(w, f"weights[{j}][{i}]")
            if not 0.0 <= v <= 1.0:
                raise InputError(f"weights[{j}][{i}]", f"must lie in [0, 1], got {w!r}")
    return np.asarray(value, dtype=np.float64)


def _weights_fast(rows: list) -> np.ndarray | None:
    """The weights array when every row is a list of one length holding only Python floats and
    ints, all finite and in [0, 1] (checked at C speed: a 2000 x 2000 grid in a fraction of a
    second); None otherwise, and the cell-by-cell check then names the first bad entry."""
    import itertools

    if not all(type(r) is list for r in rows):
        return None
    width = len(rows[0])
    if width == 0 or any(len(r) != width for r in rows):
        return None
    if not set(map(type, itertools.chain.from_iterable(rows))) <= {float, int}:
        return None
    try:
        arr = np.array(rows, dtype=np.float64)
    except (OverflowError, ValueError, TypeError):
        return None
    if arr.shape != (len(rows), width) or not (np.isfinite(arr).all() and (arr >= 0).all()
                                                and (arr <= 1).all()):
        return None
    return arr


def _pattern(value: Any, fov: int) -> tuple[dict, np.ndarray]:
    if not isinstance(value, dict):
        raise InputError("pattern", "must be an object with kind, width, height and optional t_c")
    unknown = sorted(set(value) - PATTERN_KEYS)
    if unknown:
        raise InputError(f"pattern.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(PATTERN_KEYS))})")
    for key in ("kind", "width", "height"):
        if key not in value:
            raise InputError(f"pattern.{key}", "is required")
    kind = value["kind"]
    if kind not in PATTERN_KINDS:
        raise InputError("pattern.kind", f"must be one of {', '.join(PATTERN_KINDS)}, got {kind!r}")
    width = _integer(value["width"], "pattern.width")
    height = _integer(value["height"], "pattern.height")
    if width < 1 or height < 1:
        raise InputError("pattern.width" if width < 1 else "pattern.height", "must be at least 1")
    if width * height > MAX_CELLS:
        raise InputError("pattern.width", f"area larger than {MAX_CELLS:,} cells ({width} x {height})")
    spec: dict[str, Any] = {"kind": kind, "width": width, "height": height}
    t_c = None
    if value.get("t_c") is not None:
        t_c = _integer(value["t_c"], "pattern.t_c")
        if t_c < 0:
            raise InputError("pattern.t_c", f"must be at least 0, got {t_c}")
        spec["t_c"] = t_c
    return spec, pattern_weights(kind, width, height, fov, t_c)


def _geo(value: Any) -> dict:
    """Validate [contract, section 7][contract-7]'s ``geo``: a CRS pyproj reads and a non-degenerate
    affine."""
    if not isinstance(value, dict):
        raise InputError("geo", 'must be an object {"crs": "EPSG:...", "transform": [a, b, c, d, e, f]}')
    unknown = sorted(set(value) - GEO_KEYS)
    if unknown:
        raise InputError(f"geo.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(GEO_KEYS))})")
    for key in ("crs", "transform"):
        if key not in value:
            raise InputError(f"geo.{key}", "is required")
    crs = value["crs"]
    if not isinstance(crs, str) or not crs.strip():
        raise InputError("geo.crs", f"must be a non-empty string such as 'EPSG:32633', got {brief(crs)}")
    parse_crs(crs)
    t = value["transform"]
    if isinstance(t, (tuple, np.ndarray)):
        t = list(t)
    if not isinstance(t, list) or len(t) != 6:
        raise InputError("geo.transform", f"must be a list of 6 numbers [a, b, c, d, e, f], got {brief(t)}")
    t = [_number(v, f"geo.transform[{i}]") for i, v in enumerate(t)]
    a, b, _, d, e, _ = t
    det = a * e - b * d
    if not math.isfinite(det) or det == 0.0:
        raise InputError("geo.transform", f"is degenerate (a*e - b*d = {det!r}): cells have no area")
    return {"crs": crs.strip(), "transform": t}


def _no_fly(value: Any, width: int, height: int, start, goal) -> tuple[tuple[int, int], ...]:
    """Validate [contract, section 8][contract-8]'s ``no_fly``: cells in the area, no repeats, S and
    G free."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise InputError("no_fly", f"must be a list of cells [x, y], got {brief(value)}")
    cells = None
    if (set(map(type, value)) <= {list} and set(map(len, value)) <= {2}
            and set(map(type, itertools.chain.from_iterable(value))) <= {int}):
        # the common case (pairs of Python ints), checked at C speed: a zone may hold 1e6 cells
        try:
            cells = np.array(value, dtype=np.int64).reshape(-1, 2)
        except OverflowError:  # an integer beyond int64: the cell-by-cell check names it
            pass
    if cells is not None:
        outside = ~((cells[:, 0] >= 0) & (cells[:, 0] < width)
                    & (cells[:, 1] >= 0) & (cells[:, 1] < height))
        if outside.any():
            i = int(np.argmax(outside))
            _point(value[i], f"no_fly[{i}]", width, height)  # raises, naming the cell
    else:
        cells = np.array([_point(c, f"no_fly[{i}]", width, height) for i, c in enumerate(value)],
                         dtype=np.int64).reshape(-1, 2)
    flat = cells[:, 1] * width + cells[:, 0]
    order = np.argsort(flat, kind="stable")
    repeat = np.flatnonzero(flat[order][1:] == flat[order][:-1])
    if repeat.size:  # the first cell (in file order) that repeats an earlier one
        i = int(order[repeat + 1].min())
        j = int(np.flatnonzero(flat == flat[i])[0])
        raise InputError(f"no_fly[{i}]", f"{cells[i].tolist()} repeats no_fly[{j}]")
    for key, p in (("start", start), ("goal", goal)):
        hit = np.flatnonzero(flat == p[1] * width + p[0])
        if hit.size:
            raise InputError(key, f"{list(p)} is a no-fly cell (no_fly[{int(hit[0])}]): S and G "
                                  f"must be free")
    return tuple(map(tuple, cells[np.lexsort((cells[:, 1], cells[:, 0]))].tolist()))


def parse_crs(crs: str, field_name: str = "geo.crs"):
    """``pyproj.CRS.from_user_input(crs)``, an :class:`InputError` naming ``field_name`` if pyproj
    cannot read it or it is neither projected nor geographic (a geocentric or engineering CRS has
    no longitude and latitude for a map)."""
    got = _crs_cached(crs)
    if isinstance(got, str):
        raise InputError(field_name, got)
    return got


@functools.lru_cache(maxsize=64)
def _crs_cached(crs: str):
    """The parsed CRS, or the error message (a study validates the same CRS many times)."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        parsed = CRS.from_user_input(crs)
    except CRSError as exc:
        return f"pyproj cannot read the CRS {brief(crs)}: {one_line(exc, 200)}"
    if not (parsed.is_projected or parsed.is_geographic):
        return (f"must be a projected or geographic CRS, got a {parsed.type_name} "
                f"({brief(parsed.name)})")
    return parsed


def instance_from_dict(data: Any, default_name: str = "instance") -> Instance:
    """Validate a decoded instance JSON object and build the :class:`Instance`.

    Parameters
    ----------
    data : dict
        The instance's keys (the file format of [contract, section 4][contract-4]).
    default_name : str
        The name when ``data`` has none.

    Returns
    -------
    Instance

    Raises
    ------
    InputError
        Naming the field at fault: an unknown key, a value out of range, a start or goal outside
        the area, a weight outside ``[0, 1]``, an even ``fov``, a budget below the shortest S-G
        path, ...
    """
    if not isinstance(data, dict):
        raise InputError("instance", "must be a JSON object")
    unknown = sorted(set(data) - INSTANCE_KEYS)
    if unknown:
        raise InputError(unknown[0], f"unknown key (allowed: {', '.join(sorted(INSTANCE_KEYS))})")
    name = data.get("name", default_name)
    if not is_name(name) or not name.strip():
        raise InputError("name", f"must be a non-empty string without control characters, "
                                 f"got {name!r}")
    fov = _integer(data.get("fov", 3), "fov")
    if fov < 1 or fov % 2 == 0:
        raise InputError("fov", f"must be an odd integer >= 1, got {fov}")
    if fov > MAX_FOV:
        raise InputError("fov", f"must be at most {MAX_FOV}, got {fov}")
    moves = _integer(data.get("moves", 4), "moves")
    if moves not in (4, 8):
        raise InputError("moves", f"must be 4 or 8, got {moves}")
    if ("weights" in data) == ("pattern" in data):
        raise InputError("weights", "give exactly one of 'weights' and 'pattern'")
    if "weights" in data:
        pattern, weights = None, _weights(data["weights"])
    else:
        pattern, weights = _pattern(data["pattern"], fov)
    weights.setflags(write=False)
    height, width = weights.shape
    for key in ("start", "goal", "eps_length", "eps_smoothness"):
        if key not in data:
            raise InputError(key, "is required")
    start = _point(data["start"], "start", width, height)
    goal = _point(data["goal"], "goal", width, height)
    eps_l = _number(data["eps_length"], "eps_length")
    eps_s = _number(data["eps_smoothness"], "eps_smoothness")
    if not 0.0 <= eps_s <= math.pi + TOL:
        raise InputError("eps_smoothness", f"must lie in [0, pi], got {eps_s!r}")
    d_min = lattice_distance(start, goal, moves)
    if eps_l < d_min - TOL:
        raise InputError("eps_length", f"{eps_l!r} is shorter than the shortest S-G path "
                                       f"({d_min:.6g} with {moves} moves)")
    geo = _geo(data["geo"]) if data.get("geo") is not None else None
    no_fly = (_no_fly(data["no_fly"], width, height, start, goal)
              if data.get("no_fly") is not None else ())
    min_leg = _number(data.get("min_leg", 0.0), "min_leg")
    if min_leg < 0:
        raise InputError("min_leg", f"must be a number of cells >= 0, got {data['min_leg']!r}")
    return Instance(name=name.strip(), weights=weights, start=start, goal=goal, fov=fov,
                    eps_length=eps_l, eps_smoothness=eps_s, moves=moves, pattern=pattern, geo=geo,
                    no_fly=no_fly, min_leg=min_leg + 0.0)


def read_json(path: str | os.PathLike, what: str) -> Any:
    """Read a JSON file, turning a missing file or bad JSON into an :class:`InputError`."""
    p = Path(path)
    try:
        size = p.stat().st_size if p.is_file() else 0
    except OSError:
        size = 0
    if size > MAX_FILE_BYTES:
        raise InputError(what, f"{str(p)!r} is {size / 2 ** 20:.0f} MiB, more than the "
                               f"{MAX_FILE_BYTES // 2 ** 20} MiB read (an area of at most "
                               f"{MAX_CELLS:,} cells needs far less)")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(what, f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError(what, f"{str(p)!r} is not UTF-8 text (byte {exc.start}: "
                               f"{exc.object[exc.start:exc.start + 1]!r}); save it as UTF-8 JSON") from None
    try:
        # NaN, Infinity and -Infinity (not JSON, but Python writes them) as the floats they
        # name, so that the field's check quotes what the file says
        return json.loads(text, parse_constant=float)
    except json.JSONDecodeError as exc:
        raise InputError(what, f"{str(p)!r} is not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except RecursionError:
        raise InputError(what, f"{str(p)!r} nests arrays or objects too deeply") from None
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit for conversion
        raise InputError(what, f"{str(p)!r} holds a number that cannot be read: {exc}") from None


def load_instance(path: str | os.PathLike) -> Instance:
    """Load and validate an instance file ([contract, section 4][contract-4]).

    Parameters
    ----------
    path : str or os.PathLike
        A JSON instance file; its stem is the name when the file gives none.

    Returns
    -------
    Instance

    Raises
    ------
    InputError
        ``instance`` when the file is missing, too large or not JSON, else naming the field at
        fault (see :func:`instance_from_dict`).
    """
    return instance_from_dict(read_json(path, "instance"), default_name=Path(path).stem)


def save_instance(instance: Instance, path: str | os.PathLike) -> None:
    """Write an instance as JSON, whole or not at all (a ``pattern`` stays a pattern).

    Parameters
    ----------
    instance : Instance
        The instance to write.
    path : str or os.PathLike
        The file; its folder is created if needed.
    """
    atomic_write(path, json.dumps(instance.to_dict(), indent=1) + "\n")
