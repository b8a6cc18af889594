"""An independent exact computation of the swept fraction H, for the tests only.

Written without shapely and without the project's kernels: rational arithmetic (``Fraction``),
the swept area of each segment as the convex hull of its two end squares (monotone chain),
convex clipping (Sutherland-Hodgman) against each cell, and the union inside a cell by
inclusion-exclusion over the segments that touch it (intersections of convex sets are convex).
For rational input points the result is exact.
"""

from __future__ import annotations

from fractions import Fraction
from itertools import combinations

Point = tuple[Fraction, Fraction]


def _cross(o: Point, a: Point, b: Point) -> Fraction:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: list[Point]) -> list[Point]:
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]  # counter-clockwise


def clip(poly: list[Point], a: Point, b: Point) -> list[Point]:
    """Keep the part of ``poly`` left of the directed line a->b."""
    out: list[Point] = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        sp, sq = _cross(a, b, p), _cross(a, b, q)
        if sp >= 0:
            out.append(p)
        if (sp > 0 > sq) or (sp < 0 < sq):
            t = sp / (sp - sq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def intersect(poly: list[Point], convex: list[Point]) -> list[Point]:
    for i in range(len(convex)):
        if len(poly) < 3:
            return []
        poly = clip(poly, convex[i], convex[(i + 1) % len(convex)])
    return poly if len(poly) >= 3 else []


def area(poly: list[Point]) -> Fraction:
    s = Fraction(0)
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
        s += x0 * y1 - x1 * y0
    return abs(s) / 2


def swept_hulls(path, fov: int) -> list[list[Point]]:
    h = Fraction(fov, 2)
    corners = [(-h, -h), (h, -h), (h, h), (-h, h)]
    pts = [(Fraction(x), Fraction(y)) for x, y in path]
    if len(pts) == 1:
        pts = pts * 2
    hulls = []
    for p, q in zip(pts, pts[1:]):
        hulls.append(convex_hull([(c[0] + e[0], c[1] + e[1]) for e in (p, q) for c in corners]))
    return hulls


def reference_H(path, width: int, height: int, fov: int) -> list[list[Fraction]]:
    """H[y][x] by exact inclusion-exclusion."""
    hulls = swept_hulls(path, fov)
    H = [[Fraction(0)] * width for _ in range(height)]
    for y in range(height):
        for x in range(width):
            cell = [(Fraction(2 * x - 1, 2), Fraction(2 * y - 1, 2)), (Fraction(2 * x + 1, 2), Fraction(2 * y - 1, 2)),
                    (Fraction(2 * x + 1, 2), Fraction(2 * y + 1, 2)), (Fraction(2 * x - 1, 2), Fraction(2 * y + 1, 2))]
            pieces = [p for p in (intersect(cell, hl) for hl in hulls) if p and area(p) > 0]
            if any(area(p) == 1 for p in pieces):
                H[y][x] = Fraction(1)
                continue
            total = Fraction(0)
            # inclusion-exclusion, pruning subsets whose intersection is already empty
            frontier = [((i,), pieces[i]) for i in range(len(pieces))]
            sign = 1
            while frontier:
                total += sign * sum(area(poly) for _, poly in frontier)
                nxt = []
                for idx, poly in frontier:
                    for j in range(idx[-1] + 1, len(pieces)):
                        inter = intersect(poly, pieces[j])
                        if inter and area(inter) > 0:
                            nxt.append((idx + (j,), inter))
                frontier, sign = nxt, -sign
            H[y][x] = total
    return H


__all__ = ["reference_H", "convex_hull", "area", "intersect", "combinations"]
