"""The lattice geometry of [contract, sections 2-3][contract-2]: moves, headings, turns, blocks,
half cells, shifts.

A lattice walk goes from cell centre to cell centre by 4-neighbour (``moves=4``) or 8-neighbour
(``moves=8``) steps. Headings are indexed counter-clockwise from +x in steps of 45 degrees, so the
turning angle between headings ``a`` and ``b`` is ``45 * min(|a-b|, 8-|a-b|)`` degrees; the walk is
``eps_s``-smooth when every turn is at most ``eps_s`` (paper eq. 7).

What a step sweeps ([contract, section 2][contract-2], paper eq. 3 and Fig. 2), with
``m = (fov - 1) // 2``:

- standing on ``p``, the field of view covers in full the *block* ``B(p)``: the cells within
  Chebyshev distance ``m`` of ``p`` (:func:`block_cells`, :func:`in_block`, :func:`block_rect`);
- a step ``u -> v = u + d`` newly covers in full ``B(v) \\ B(u)``, ``B(v)`` less the rectangle
  ``B(v) ∩ B(u)`` (:func:`block_rect` with ``d``): one row or column of ``fov`` cells on an axis
  step, an L of ``2 fov - 1`` cells on a diagonal;
- a diagonal step also sweeps one half of each of two *half cells* (:func:`half_cells`), the half
  on the step's side of the cell diagonal parallel to it. The two diagonals of a cell cut it into
  four quarter triangles, indexed ``k`` = :data:`Q_TOP`, :data:`Q_RIGHT`, :data:`Q_BOTTOM`,
  :data:`Q_LEFT` (0..3); a set of quarters is the 4-bit mask of bits ``1 << k``, and
  :data:`POPCOUNT4` counts its quarters, so ``H = POPCOUNT4[mask] / 4`` of a cell not covered in
  full is exact for any union of steps;
- so every cell a step sweeps lies within Chebyshev :func:`sweep_reach` of its ends.
"""

from __future__ import annotations

import math

import numpy as np

from .instance import TOL

#: the eight unit steps, counter-clockwise from +x (index = heading)
DIRECTIONS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]])
STEP_LENGTH = np.hypot(DIRECTIONS[:, 0], DIRECTIONS[:, 1])

#: quarter indices ``k`` of a cell's four quarter triangles (bit ``1 << k`` in a quarter mask)
Q_TOP, Q_RIGHT, Q_BOTTOM, Q_LEFT = 0, 1, 2, 3
#: ``POPCOUNT4[mask]``: the number of quarters in a 4-bit quarter mask
POPCOUNT4 = np.array([bin(i).count("1") for i in range(16)], dtype=np.int64)


def headings(moves: int) -> list[int]:
    """Heading indices available on the lattice: 0, 2, 4, 6 for 4 moves, all eight for 8."""
    if moves not in (4, 8):
        raise ValueError(f"moves must be 4 or 8, got {moves}")
    return list(range(0, 8, 8 // moves))


def turn_angle(a: int, b: int) -> float:
    d = abs(a - b) % 8
    return math.pi / 4 * min(d, 8 - d)


def allowed_turns(moves: int, eps_s: float) -> dict[int, list[int]]:
    """For each heading, the headings that may follow it within the smoothness limit ``eps_s``."""
    hs = headings(moves)
    return {a: [b for b in hs if turn_angle(a, b) <= eps_s + TOL] for a in hs}


def in_area(x: int, y: int, width: int, height: int) -> bool:
    return 0 <= x < width and 0 <= y < height


def block_cells(x, y, m: int):
    """The cells of the blocks ``B(x, y)`` ([contract, section 2][contract-2]: the cells a position
    covers in full).

    Parameters
    ----------
    x, y : array_like of int
        Positions, any shape ``S``.
    m : int
        ``(fov - 1) // 2``.

    Returns
    -------
    cx, cy : ndarray of int, shape ``S + ((2m+1)**2,)``
        The cells within Chebyshev distance ``m``, row by row (``dy`` outer, ``dx`` inner, both
        from ``-m`` to ``m``). Cells outside the area are included; callers clip.
    """
    o = np.arange(-m, m + 1)
    ox, oy = np.tile(o, 2 * m + 1), np.repeat(o, 2 * m + 1)
    return np.asarray(x)[..., None] + ox, np.asarray(y)[..., None] + oy


def listed_radius(m: int, width: int, height: int) -> int:
    """The block radius worth listing (:func:`block_cells`) on a ``width`` x ``height`` area:
    ``m``, but no more than ``max(width, height) - 1``, since every cell of the area lies within
    that of any other. A field of view larger than the area (``fov`` may be up to 4001) would
    otherwise list ``fov^2`` cells per position, all but a few outside."""
    return min(m, max(width, height) - 1)


def in_block(cx, cy, x, y, m: int) -> np.ndarray:
    """Whether cell ``(cx, cy)`` lies in the block ``B(x, y)`` (Chebyshev distance at most ``m``).

    Parameters
    ----------
    cx, cy, x, y : array_like of int
        Cells and positions, broadcast together.
    m : int
        ``(fov - 1) // 2``.

    Returns
    -------
    ndarray of bool
    """
    return np.maximum(np.abs(cx - x), np.abs(cy - y)) <= m


def block_rect(x, y, m: int, dx=0, dy=0):
    """The rectangle ``B(x, y) ∩ B(x - dx, y - dy)``: with the default ``d = 0`` the block itself.

    A unit step ``u -> v = u + d`` newly covers in full ``B(v) \\ B(u)``
    ([contract, section 2][contract-2], paper eq. 3), ``B(v)`` less this rectangle (paper eq. 23's
    ``W^dir`` on 4 moves).

    Parameters
    ----------
    x, y : array_like of int
        Positions ``v``.
    m : int
        ``(fov - 1) // 2``.
    dx, dy : array_like of int
        Unit steps ``d`` (each in -1, 0, 1), broadcast with ``x, y``.

    Returns
    -------
    x0, x1, y0, y1 : ndarray of int
        Inclusive bounds of the rectangle, not clipped to the area.
    """
    return (x - m + np.maximum(0, -dx), x + m - np.maximum(0, dx),
            y - m + np.maximum(0, -dy), y + m - np.maximum(0, dy))


def half_cells(x, y, dx, dy, m: int):
    """The two half cells swept by diagonal steps from ``(x, y)`` by ``(dx, dy)``, and their quarters.

    The area a step sweeps is the convex hull of the fov squares at its two ends
    ([contract, section 2][contract-2], paper Fig. 2). On a diagonal step it covers the two blocks
    in full and, besides, the half of the cells ``(x + dx (m+1), y - dy m)`` and
    ``(x - dx m, y + dy (m+1))`` on the step's side of their diagonal parallel to it: two of their
    four quarter triangles each.

    Parameters
    ----------
    x, y : array_like of int
        Start positions of the steps.
    dx, dy : array_like of int
        The steps, each ``+1`` or ``-1`` (diagonal steps only), broadcast with ``x, y``.
    m : int
        ``(fov - 1) // 2``.

    Returns
    -------
    tuple of two ``(cx, cy, ka, kb)``
        For each half cell: its cell and the indices (:data:`Q_TOP` ...) of its two quarters swept,
        the one above or below its centre (``ka``) and the one beside it (``kb``). Cells outside
        the area are included; callers clip.
    """
    up, right = np.asarray(dy) > 0, np.asarray(dx) > 0
    return ((x + dx * (m + 1), y - dy * m,
             np.where(up, Q_TOP, Q_BOTTOM), np.where(right, Q_LEFT, Q_RIGHT)),
            (x - dx * m, y + dy * (m + 1),
             np.where(up, Q_BOTTOM, Q_TOP), np.where(right, Q_RIGHT, Q_LEFT)))


def sweep_reach(m: int, moves: int) -> int:
    """The Chebyshev distance from a step's ends within which every cell it sweeps lies.

    ``m`` for the blocks; on 8 moves ``m + 1``, for the half cells of a diagonal step
    (:func:`half_cells`; [contract, section 2][contract-2], paper Fig. 2).
    """
    return m + 1 if moves == 8 else m


def shift(arr: np.ndarray, dx: int, dy: int, fill) -> np.ndarray:
    """Move the values of a grid by ``(dx, dy)`` cells: ``out[..., y, x] = arr[..., y - dy, x - dx]``.

    Cells no value arrives at get ``fill``. ``shift(a, *d)`` carries a value from a cell to its
    neighbour along heading ``d``; ``shift(a, -dx, -dy)`` brings each cell its neighbour's value.

    Parameters
    ----------
    arr : ndarray, shape ``(..., height, width)``
    dx, dy : int
    fill : scalar

    Returns
    -------
    ndarray, like ``arr``
    """
    out = np.full_like(arr, fill)
    h, w = arr.shape[-2:]
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[..., yd, xd] = arr[..., ys, xs]
    return out
