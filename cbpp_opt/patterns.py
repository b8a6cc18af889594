"""Prior coverage patterns and the priority weights they leave ([contract, section 1][contract-1],
paper eq. 1).

A prior UAV with a square field of view of side ``fov`` flew a `back_and_forth` or `squarel`
pattern (paper Fig. 1b) over lane centres ``X x Y``; the weight of a cell is
``W = (t_c - t_v) / t_c`` with ``t_v`` the last time step (<= ``t_c``) at which the cell was in the
prior UAV's field of view, and ``W = 1`` for a cell not seen up to ``t_c``.

Time steps: the first pattern point is step 1 and every unit step adds one, so the pattern's
length is its number of unit-step points; ``t_c`` defaults to half of it, rounded down.
"""

from __future__ import annotations

import numpy as np

PATTERN_KINDS = ("back_and_forth", "squarel")


def lane_centres(size: int, fov: int) -> list[int]:
    """Lane-centre coordinates along one axis: ``m, m+fov, ... (<= size-1-m)`` plus ``size-1-m``.

    Where the area is narrower than the field of view the single lane is the middle cell.
    """
    m = (fov - 1) // 2
    last = size - 1 - m
    if last < m:  # field of view wider than the area: one lane, in the middle
        return [(size - 1) // 2]
    centres = list(range(m, last + 1, fov))
    if centres[-1] != last:
        centres.append(last)
    return centres


def _back_and_forth_corners(xs: list[int], ys: list[int]) -> list[tuple[int, int]]:
    corners = []
    for row, y in enumerate(ys):
        for x in xs if row % 2 == 0 else xs[::-1]:
            corners.append((x, y))
    return corners


def _squarel_corners(xs: list[int], ys: list[int]) -> list[tuple[int, int]]:
    """Inward rectangular spiral over the lane lattice: +x, +y, -x, -y, ring by ring."""
    i0, i1, j0, j1 = 0, len(xs) - 1, 0, len(ys) - 1
    order: list[tuple[int, int]] = []
    while i0 <= i1 and j0 <= j1:
        order += [(i, j0) for i in range(i0, i1 + 1)]
        order += [(i1, j) for j in range(j0 + 1, j1 + 1)]
        if j1 > j0:
            order += [(i, j1) for i in range(i1 - 1, i0 - 1, -1)]
        if i1 > i0:
            order += [(i0, j) for j in range(j1 - 1, j0, -1)]
        i0, i1, j0, j1 = i0 + 1, i1 - 1, j0 + 1, j1 - 1
    return [(xs[i], ys[j]) for i, j in order]


def pattern_points(kind: str, width: int, height: int, fov: int) -> np.ndarray:
    """The prior UAV's positions, one per time step (row ``t-1`` is time step ``t``), shape (T, 2)."""
    xs, ys = lane_centres(width, fov), lane_centres(height, fov)
    if kind == "back_and_forth":
        corners = _back_and_forth_corners(xs, ys)
    elif kind == "squarel":
        corners = _squarel_corners(xs, ys)
    else:
        raise ValueError(f"unknown pattern kind {kind!r}")
    pts = [corners[0]]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:]):
        # consecutive corners differ in one coordinate: walk it in unit steps
        n = abs(x1 - x0) + abs(y1 - y0)
        sx, sy = np.sign(x1 - x0), np.sign(y1 - y0)
        pts += [(x0 + sx * k, y0 + sy * k) for k in range(1, n + 1)]
    return np.asarray(pts, dtype=np.int64)


def default_t_c(kind: str, width: int, height: int, fov: int) -> int:
    """Half the pattern's length (number of time steps), rounded down
    ([contract, section 1][contract-1]): 0 for a pattern of one point (an area no wider and no
    taller than the field of view), whose prior UAV then has seen nothing yet."""
    return len(pattern_points(kind, width, height, fov)) // 2


def pattern_weights(kind: str, width: int, height: int, fov: int, t_c: int | None = None) -> np.ndarray:
    """Priority weights ``weights[y][x]`` left by the prior pattern at time ``t_c`` (paper eq. 1):
    every cell 1 at ``t_c = 0`` (nothing seen yet; the default of a one-point pattern)."""
    pts = pattern_points(kind, width, height, fov)
    if t_c is None:
        t_c = default_t_c(kind, width, height, fov)
    if t_c == 0:
        return np.ones((height, width))
    m = (fov - 1) // 2
    t_v = np.zeros((height, width), dtype=np.int64)  # 0 = never seen
    for t, (x, y) in enumerate(pts[:t_c], start=1):
        t_v[max(0, y - m): y + m + 1, max(0, x - m): x + m + 1] = t
    return np.where(t_v == 0, 1.0, (t_c - t_v) / t_c)
