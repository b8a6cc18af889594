"""``apf``: the modified artificial potential field (paper section 5), any-angle.

The UAV at ``u`` flies a fixed ``step`` along the total force (eq. 22)
``F = (2 - C) F_tg + C F_pw`` with coverage parameter ``C`` in ``[0, 1)``:

- priority-weight force (eq. 16-18): ``f_pw(u) = sum_{p in N} k_p W_p / |d_pu| * d_pu / |d_pu|``
  over the neighbourhood ``N``: the cells ``c + o`` with ``c`` the cell under the UAV and ``o`` in
  ``[-radius, radius]^2 \\ {0}`` (cells outside the area are not in ``N``; the cell under the UAV is
  left out, its direction being undefined when the UAV is at its centre).
- the ``k_p`` rule: the cells ``c + o`` and ``c - o`` are the "opposite" pairs of the paper
  (``angle d_pq = +-pi`` through the UAV); of each pair only the one with the larger ``|f|`` counts
  (``k = 1``, the other ``k = 0``); on an exact tie neither counts, since their forces cancel anyway
  and favouring one would bias the path to an arbitrary side. A cell whose mirror lies outside the
  area is unpaired and counts.
- normalisation (eq. 19): ``F_pw = f_pw / f_pw^max`` with ``f_pw^max`` the value ``sum k_p |f_p|``
  would have if every cell of ``N`` had weight 1, i.e. ``sum`` over pairs of the larger
  ``1 / |d_pu|``. So ``|F_pw| < 1`` (the kept forces are never all parallel), hence
  ``C |F_pw| < (2 - C) |F_tg|`` and every step gets closer to G while ``|u G| > step``
  (section 5.2's proof).
- toward-goal force (eq. 20-21): the unit vector from ``u`` to G.

"Already seen" discounting (the paper does not say how the field changes as the UAV flies): after
every step, the working weights of the cells whose centres lie inside the field of view around the
UAV are multiplied by ``seen_discount`` (default 0: a cell once seen no longer attracts). The
instance's weights are not changed.

The flight stops when G is within one ``step`` (a final segment into G) or after ``max_steps``
steps (then too a final straight segment into G), so the path always ends at G; the loop is also
bounded by the deadline. The path may break ``eps_l`` or ``eps_s``: section 5 ignores both.

Status rule (shared by every heuristic, see :mod:`cbpp_opt.engines.ga`): ``feasible`` when the
returned path meets the constraints (``time_limit`` if the limit stopped the flight); otherwise the
(infeasible) path is still returned, with status ``time_limit`` if the limit stopped it, else
``not_found`` and a message starting "no feasible path found" that gives the path's length and
smoothness against the budget. ``error`` is only a crash. ``rise`` is 1 (section 7.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..evaluate import drop_repeats, is_feasible, path_length, path_smoothness
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..engines.ga import NO_FEASIBLE
from ..status import FEASIBLE, NOT_FOUND, TIME_LIMIT


@dataclass(frozen=True)
class Params(CheckedParams):
    """APF parameters: ``C`` is the paper's only one (Table I); the rest fix what it leaves open."""

    C: float = param(0.5, Interval(0, 1, closed="left"))  #: coverage parameter C in [0, 1) (eq. 22)
    #: neighbourhood N is the (2 radius + 1)^2 square of cells around the UAV
    radius: int = param(3, Interval(1))
    step: float = param(0.5, Interval(0, closed="neither"))  #: fixed step length along the force (cells)
    #: factor applied to the weights of cells the UAV has seen
    seen_discount: float = param(0.0, Interval(0, 1))
    max_steps: int = param(0, Interval(0))  #: bound on the steps; 0 means 4 (width + height) / step


def _half_offsets(radius: int) -> np.ndarray:
    """One offset of each opposite pair ``(o, -o)`` of the neighbourhood square."""
    r = range(-radius, radius + 1)
    return np.array([(i, j) for j in r for i in r if (j > 0 or (j == 0 and i > 0))], dtype=np.int64)


def priority_force(weights: np.ndarray, u: np.ndarray, radius: int) -> np.ndarray:
    """``F_pw(u)`` (eq. 16-19) with the ``k_p`` rule; ``weights[y][x]`` the current weights."""
    h, w = weights.shape
    c = np.floor(u + 0.5).astype(np.int64)
    half = _half_offsets(radius)
    total = np.zeros(2)
    f_max = 0.0
    sides = []
    for sign in (1, -1):
        cells = c + sign * half
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < w) & (cells[:, 1] >= 0) & (cells[:, 1] < h)
        d = cells - u
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
        wt = np.where(ok, weights[np.clip(cells[:, 1], 0, h - 1), np.clip(cells[:, 0], 0, w - 1)], 0.0)
        mag = wt / dist  # |f_p| = W_p / |d_pu| (eq. 17)
        sides.append((ok, d / dist[:, None], mag, np.where(ok, 1.0 / dist, 0.0)))
    (ok1, e1, m1, i1), (ok2, e2, m2, i2) = sides
    k1 = ok1 & (~ok2 | (m1 > m2))
    k2 = ok2 & (~ok1 | (m2 > m1))
    total = (k1 * m1) @ e1 + (k2 * m2) @ e2
    f_max = float(np.sum(np.maximum(i1, i2)))
    if f_max <= 0:
        return np.zeros(2)
    return total / f_max


def fly(instance: Instance, params: Params, deadline: Deadline | None = None) -> tuple[np.ndarray, bool]:
    """The APF path from S to G, and whether the deadline cut the flight short."""
    deadline = Deadline.of(deadline)
    weights = np.array(instance.weights, dtype=np.float64)
    h, w = weights.shape
    goal = np.array(instance.goal, dtype=np.float64)
    u = np.array(instance.start, dtype=np.float64)
    half_fov = instance.fov / 2.0

    def see(p):
        # the cells whose centres lie in the field of view, tested on the window around it only
        x0, x1 = max(int(math.floor(p[0] - half_fov)) - 1, 0), min(int(math.ceil(p[0] + half_fov)) + 2, w)
        y0, y1 = max(int(math.floor(p[1] - half_fov)) - 1, 0), min(int(math.ceil(p[1] + half_fov)) + 2, h)
        if x0 >= x1 or y0 >= y1:
            return
        xs = np.arange(x0, x1)[None, :]
        ys = np.arange(y0, y1)[:, None]
        seen = (np.abs(xs - p[0]) <= half_fov) & (np.abs(ys - p[1]) <= half_fov)
        weights[y0:y1, x0:x1][seen] *= params.seen_discount

    max_steps = params.max_steps or int(math.ceil(4 * (w + h) / params.step))
    pts = [u.copy()]
    see(u)
    stopped = False
    for _ in range(max_steps):
        to_goal = goal - u
        dist = float(np.hypot(*to_goal))
        if dist <= params.step:
            break
        if deadline.expired():
            stopped = True
            break
        f_tg = to_goal / dist  # eq. 20-21
        force = (2.0 - params.C) * f_tg + params.C * priority_force(weights, u, params.radius)  # eq. 22
        u = u + params.step * force / np.hypot(*force)
        u = np.clip(u, [0.0, 0.0], [w - 1.0, h - 1.0])
        pts.append(u.copy())
        see(u)
    pts.append(goal.copy())  # the final segment into G
    return drop_repeats(np.array(pts)), stopped


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    pts, stopped = fly(instance, params, deadline)
    length, smooth = path_length(pts), path_smoothness(pts)
    ok = is_feasible(instance, pts, length, smooth)
    path = pts.tolist()
    if ok:
        return MethodOutput(TIME_LIMIT if stopped else FEASIBLE, path, rise=1.0)
    if stopped:
        return MethodOutput(TIME_LIMIT, path, rise=1.0,
                            message=f"{NO_FEASIBLE} before the time limit; the path given is infeasible")
    return MethodOutput(NOT_FOUND, path, rise=1.0,
                        message=f"{NO_FEASIBLE}: the APF path given has length {length:.4g} "
                                f"(eps_l {instance.eps_length:.4g}), smoothness {smooth:.4g} "
                                f"(eps_s {instance.eps_smoothness:.4g})")
