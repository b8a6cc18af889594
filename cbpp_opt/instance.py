"""Problem instances: load, validate and save the JSON of SPEC section 4.

An :class:`Instance` knows nothing of methods. Coordinates follow SPEC section 1: cell ``(x, y)`` is
the unit square centred on ``(x, y)``, ``weights[y][x]``, ``y`` upwards.

Where SPEC is silent this module decides (documented in the README):

- ``start`` and ``goal`` must be cell centres (integers): the lattice methods and the exact solvers
  need them there, and every method of a comparison must solve the same instance.
- The shortest S-G path that ``eps_length`` is checked against is the lattice one of the instance's
  ``moves``: Manhattan distance for 4 moves, octile distance for 8 moves (paper eq. 10).
- ``eps_smoothness`` must lie in ``[0, pi]`` (``f_s`` never exceeds pi).
- ``name`` defaults to the file's stem when the file has none.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .patterns import PATTERN_KINDS, pattern_weights

TOL = 1e-9
INSTANCE_KEYS = {"name", "weights", "pattern", "start", "goal", "fov", "eps_length",
                 "eps_smoothness", "moves"}
PATTERN_KEYS = {"kind", "width", "height", "t_c"}


@dataclass(frozen=True, eq=False)
class Instance:
    """One CBPP instance (paper eq. 11): weights, S, G, field of view and the two epsilons."""

    name: str
    weights: np.ndarray  # shape (height, width), float64 in [0, 1], read-only
    start: tuple[int, int]
    goal: tuple[int, int]
    fov: int = 3
    eps_length: float = math.inf
    eps_smoothness: float = math.pi
    moves: int = 4
    pattern: dict | None = field(default=None)  # kept so that a saved file stays in pattern form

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

    @property
    def d_min(self) -> float:
        """Length of the shortest S-G lattice path for ``moves`` (paper eq. 10 / 26)."""
        return lattice_distance(self.start, self.goal, self.moves)

    def with_(self, **changes: Any) -> "Instance":
        """A copy with some fields changed, validated again."""
        data = self.to_dict()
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
        return d


def lattice_distance(a, b, moves: int) -> float:
    dx, dy = abs(b[0] - a[0]), abs(b[1] - a[1])
    if moves == 4:
        return float(dx + dy)
    return float(max(dx, dy) + (math.sqrt(2.0) - 1.0) * min(dx, dy))


def eps_length_for(start, goal, moves: int, n_l: float) -> float:
    """``eps_l = (1 + N_l) * d_min`` (paper eq. 25)."""
    return (1.0 + n_l) * lattice_distance(start, goal, moves)


# --- validation helpers: each raises InputError naming the field --------------------------------

def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(name, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(name, f"must be finite, got {value!r}")
    return float(value)


def _integer(value: Any, name: str) -> int:
    v = _number(value, name)
    if v != int(v):
        raise InputError(name, f"must be an integer, got {value!r}")
    return int(v)


def _point(value: Any, name: str, width: int, height: int) -> tuple[int, int]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(name, f"must be a pair [x, y], got {value!r}")
    x, y = (_integer(v, f"{name}[{i}]") for i, v in enumerate(value))
    if not (0 <= x < width and 0 <= y < height):
        raise InputError(name, f"{[x, y]} is outside the {width}x{height} area "
                               f"(x in 0..{width - 1}, y in 0..{height - 1})")
    return x, y


def _weights(value: Any) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise InputError("weights", "must be a non-empty list of rows")
    width = None
    for j, row in enumerate(value):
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
    if width * height > 4_000_000:
        raise InputError("pattern.width", "area larger than 4,000,000 cells")
    spec: dict[str, Any] = {"kind": kind, "width": width, "height": height}
    t_c = None
    if value.get("t_c") is not None:
        t_c = _integer(value["t_c"], "pattern.t_c")
        if t_c < 1:
            raise InputError("pattern.t_c", f"must be at least 1, got {t_c}")
        spec["t_c"] = t_c
    return spec, pattern_weights(kind, width, height, fov, t_c)


def instance_from_dict(data: Any, default_name: str = "instance") -> Instance:
    """Validate a decoded instance JSON object and build the :class:`Instance`."""
    if not isinstance(data, dict):
        raise InputError("instance", "must be a JSON object")
    unknown = sorted(set(data) - INSTANCE_KEYS)
    if unknown:
        raise InputError(unknown[0], f"unknown key (allowed: {', '.join(sorted(INSTANCE_KEYS))})")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise InputError("name", f"must be a non-empty string, got {name!r}")
    fov = _integer(data.get("fov", 3), "fov")
    if fov < 1 or fov % 2 == 0:
        raise InputError("fov", f"must be an odd integer >= 1, got {fov}")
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
    return Instance(name=name.strip(), weights=weights, start=start, goal=goal, fov=fov,
                    eps_length=eps_l, eps_smoothness=eps_s, moves=moves, pattern=pattern)


def read_json(path: str | os.PathLike, what: str) -> Any:
    """Read a JSON file, turning a missing file or bad JSON into an :class:`InputError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(what, f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    try:
        return json.loads(text, parse_constant=lambda c: math.nan)
    except json.JSONDecodeError as exc:
        raise InputError(what, f"{str(p)!r} is not valid JSON (line {exc.lineno}: {exc.msg})") from None


def load_instance(path: str | os.PathLike) -> Instance:
    """Load and validate an instance file (SPEC section 4)."""
    return instance_from_dict(read_json(path, "instance"), default_name=Path(path).stem)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` so that ``path`` is either untouched or complete, never half-written."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_instance(instance: Instance, path: str | os.PathLike) -> None:
    atomic_write_text(path, json.dumps(instance.to_dict(), indent=1) + "\n")
