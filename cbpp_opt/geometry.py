"""The lattice of SPEC section 3: moves, headings and the turns the smoothness limit allows.

A lattice walk goes from cell centre to cell centre by 4-neighbour (``moves=4``) or 8-neighbour
(``moves=8``) steps. Headings are indexed counter-clockwise from +x in steps of 45 degrees, so the
turning angle between headings ``a`` and ``b`` is ``45 * min(|a-b|, 8-|a-b|)`` degrees; the walk is
``eps_s``-smooth when every turn is at most ``eps_s`` (paper eq. 7).
"""

from __future__ import annotations

import math

import numpy as np

from .instance import TOL

#: the eight unit steps, counter-clockwise from +x (index = heading)
DIRECTIONS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]])
STEP_LENGTH = np.hypot(DIRECTIONS[:, 0], DIRECTIONS[:, 1])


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
