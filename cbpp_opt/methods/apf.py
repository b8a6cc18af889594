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

No-fly zones ([contract, section 8][contract-8]; the paper has none). The classic potential field's
repulsive term (Khatib 1986) is added to eq. 22: with ``d`` the distance from the UAV to the nearest
closed no-fly cell and ``n`` the unit vector from that cell's nearest point to the UAV,
``F_rep = zone_gain (1 / d - 1 / zone_radius) / d^2 n`` while ``d < zone_radius``, else 0. A
repulsion alone has an equilibrium in front of every zone that lies across the way to G (the classic
local minimum: ``F_tg`` and ``F_rep`` cancel), so it comes with a vortex term (De Luca and Oriolo
1994), ``zone_vortex`` times ``F_rep`` turned by 90 degrees to the side the UAV is heading (its last
step; the side of G when that is square to it, the left on an exact tie), which makes the UAV slide
along the zone's edge, always the same way round, instead of stopping before it. Every step is
checked with :func:`cbpp_opt.zones.segments_blocked`: a step that would touch a zone is turned by
``ZONE_TURNS`` (the smallest turn first, left before right), then halved, until one is free; if none
is, the flight stops. The flight ends at G only through a free final segment (when G is within one
``step`` but the segment into it is blocked, the UAV flies on). A flight that cannot end at G so
(stopped, or ``max_steps`` with a blocked last segment) gives no path and ``not_found``: a path
never touches a zone. Instances without zones fly exactly as before.

The shortest leg ``min_leg`` (the paper has none): the flight's legs, steps of ``step`` cells
along a curving field, are mostly shorter, so the flight is flown first and then its short legs
are merged into chords (:func:`fit_min_leg`): each waypoint closer than ``min_leg`` to the last
one kept is dropped, and so are the last ones closer than that to G. The chords are never longer
than what they replace, so ``eps_l`` still holds; the turns change and are checked like the rest.
A merged path that would touch a zone is not used (the flight is then returned, infeasible).
With ``min_leg = 0`` nothing of this runs.

Status rule (shared by every heuristic, see :mod:`cbpp_opt.engines.ga`): ``feasible`` when the
returned path meets the constraints (``time_limit`` if the limit stopped the flight); otherwise the
(infeasible, zone-free) path is still returned, with status ``time_limit`` if the limit stopped it, else
``not_found`` and a message starting "no feasible path found" that gives the path's length and
smoothness against the budget. ``error`` is only a crash. ``rise`` is 1 (section 7.1), null
without a path (docs/decisions.md, "Results").
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..evaluate import (drop_repeats, is_feasible, merge_short_legs, path_length,
                        path_smoothness, shortest_leg)
from ..zones import segments_blocked
from ..instance import Instance
from ..runtime import CheckedParams, Deadline, Interval, MethodOutput, param
from ..status import NO_FEASIBLE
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
    #: eta, gain of the zones' repulsive (and vortex) force; with d0 = 1 it balances the
    #: toward-goal force of C = 0.5 at about 0.63 cells from a zone
    zone_gain: float = param(1.0, Interval(0, closed="neither"))
    #: d0, the repulsion's influence radius (cells): zones farther away exert no force. 1 lets the
    #: UAV through a gap one cell wide (2 holds it off at the gap's mouth) and reached G most
    #: often on small random zones (tried: 1, 1.5, 2)
    zone_radius: float = param(1.0, Interval(0, closed="neither"))
    #: size of the vortex term relative to F_rep; 3 carries the UAV along a wall across the way
    #: to G where 1 lets the pull of G turn it back (tried: 1 to 4 on walls, gaps and random zones)
    zone_vortex: float = param(3.0, Interval(0))


#: turns (radians) tried, smallest first, for a step that would touch a zone; each also to the right
ZONE_TURNS = np.radians([0, 15, 30, 45, 60, 75, 90, 105, 120, 135, 150, 165, 180])
#: halvings of a step tried after every turn failed at the full length
ZONE_HALVINGS = 4


@functools.lru_cache(maxsize=8)
def _half_offsets(radius: int) -> np.ndarray:
    """One offset of each opposite pair ``(o, -o)`` of the neighbourhood square (rows of ``j``,
    then ``i``, as the paper's sums run), made once per radius."""
    r = np.arange(-radius, radius + 1, dtype=np.int64)
    i, j = np.meshgrid(r, r)
    keep = (j > 0) | ((j == 0) & (i > 0))
    out = np.stack([i[keep], j[keep]], axis=1)
    out.setflags(write=False)
    return out


def priority_force(weights: np.ndarray, u: np.ndarray, radius: int) -> np.ndarray:
    """``F_pw(u)`` (eq. 16-19) with the ``k_p`` rule; ``weights[y][x]`` the current weights."""
    h, w = weights.shape
    c = np.floor(u + 0.5).astype(np.int64)
    # offsets beyond the area's extent reach no cell from any cell of it: a radius past it is the
    # same neighbourhood (a radius of 3000 took 12.6 s a step to list)
    half = _half_offsets(min(radius, max(w, h) - 1))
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


def zone_force(blocked: np.ndarray, u: np.ndarray, gain: float, radius: float) -> np.ndarray:
    """The zones' repulsive force ``F_rep`` (module docstring) at ``u``; ``blocked[y, x]``.

    Only the cells within ``radius`` (per axis) of ``u`` are looked at. Zero when no zone is
    within ``radius``; the nearest one decides (the gradient of the distance to the zones' union).
    """
    h, w = blocked.shape
    x0, y0 = max(int(math.floor(u[0] - radius - 0.5)), 0), max(int(math.floor(u[1] - radius - 0.5)), 0)
    x1 = min(int(math.ceil(u[0] + radius + 0.5)) + 1, w)
    y1 = min(int(math.ceil(u[1] + radius + 0.5)) + 1, h)
    ys, xs = np.nonzero(blocked[y0:y1, x0:x1])
    if not len(xs):
        return np.zeros(2)
    cells = np.stack([xs + x0, ys + y0], axis=1).astype(np.float64)
    away = u - np.clip(u, cells - 0.5, cells + 0.5)  # from each cell's nearest point to u
    dist = np.hypot(away[:, 0], away[:, 1])
    k = int(np.argmin(dist))
    d = max(float(dist[k]), 1e-9)  # the flight never touches a zone; guard the division anyway
    if d >= radius:
        return np.zeros(2)
    n = away[k] / d
    rep = gain * (1.0 / d - 1.0 / radius) / d ** 2
    return rep * n


def _vortex(rep: np.ndarray, heading: np.ndarray, to_goal: np.ndarray) -> np.ndarray:
    """``rep`` turned by 90 degrees to the side of ``heading``, else of ``to_goal``, else left.
    Following the heading keeps the UAV going round a zone the way it started; choosing the side
    of G at every step would flip it whenever G lies straight behind the zone."""
    left = np.array([-rep[1], rep[0]])
    tie = 1e-9 * float(np.hypot(*left))
    for ref in (heading, to_goal):
        side = float(left @ ref)
        if abs(side) > tie * float(np.hypot(*ref)):
            return left if side > 0 else -left
    return left


def _free_step(blocked: np.ndarray, u: np.ndarray, direction: np.ndarray, step: float,
               top: np.ndarray) -> np.ndarray | None:
    """The first step from ``u`` touching no zone: along ``direction`` (a unit vector) turned by
    :data:`ZONE_TURNS` (left, then right), at ``step``, then halved; clipped to the area. None
    if none is free."""
    tries = []
    for length in step * 0.5 ** np.arange(ZONE_HALVINGS + 1):
        for a in ZONE_TURNS:
            for t in ((a, -a) if 0 < a < math.pi else (a,)):
                c, s = math.cos(t), math.sin(t)
                d = np.array([c * direction[0] - s * direction[1], s * direction[0] + c * direction[1]])
                tries.append(np.clip(u + length * d, 0.0, top))
    tries = np.array(tries)
    # one batch per length keeps the common case (the first try is free) cheap
    per = len(tries) // (ZONE_HALVINGS + 1)
    for i in range(0, len(tries), per):
        batch = tries[i: i + per]
        free = ~segments_blocked(np.broadcast_to(u, batch.shape), batch, blocked)
        free &= np.any(batch != u, axis=1)
        if free.any():
            return batch[int(np.argmax(free))]
    return None


def fly(instance: Instance, params: Params, deadline: Deadline | None = None
        ) -> tuple[np.ndarray | None, bool]:
    """The APF path from S to G, and whether the deadline cut the flight short; the path is None
    when the zones kept the flight from ending at G (module docstring)."""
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
    zones = instance.blocked if instance.no_fly else None
    top = np.array([w - 1.0, h - 1.0])
    pts = [u.copy()]
    see(u)
    stopped = False
    heading = goal - u
    for _ in range(max_steps):
        to_goal = goal - u
        dist = float(np.hypot(*to_goal))
        if dist <= params.step and (zones is None or not segments_blocked([u], [goal], zones)[0]):
            break
        if deadline.expired():
            stopped = True
            break
        f_tg = to_goal / dist  # eq. 20-21
        force = (2.0 - params.C) * f_tg + params.C * priority_force(weights, u, params.radius)  # eq. 22
        if zones is None:
            u = u + params.step * force / np.hypot(*force)
            u = np.clip(u, [0.0, 0.0], top)
        else:
            rep = zone_force(zones, u, params.zone_gain, params.zone_radius)
            if rep.any():
                force = force + rep + params.zone_vortex * _vortex(rep, heading, to_goal)
            norm = float(np.hypot(*force))
            # a vanishing total force (a measure-zero balance): go the way of G
            v = _free_step(zones, u, force / norm if norm > 1e-12 else f_tg, params.step, top)
            if v is None:  # walled in: no step is free
                return None, stopped
            heading, u = v - u, v
        pts.append(u.copy())
        see(u)
    if zones is not None and segments_blocked([u], [goal], zones)[0]:
        return None, stopped  # the final segment into G would touch a zone
    pts.append(goal.copy())  # the final segment into G
    return drop_repeats(np.array(pts)), stopped


def fit_min_leg(instance: Instance, pts: np.ndarray) -> np.ndarray:
    """The flight with its short legs merged into chords (:func:`cbpp_opt.evaluate.merge_short_legs`:
    every leg at least ``min_leg`` long, the length not longer), or the flight itself when a chord
    would touch a no-fly zone (a path never does; it is then infeasible, and said so)."""
    merged = merge_short_legs(pts, instance.min_leg)
    if (instance.no_fly and len(merged) > 1
            and segments_blocked(merged[:-1], merged[1:], instance.blocked).any()):
        return pts
    return merged


def run(instance: Instance, params: Params, rng: np.random.Generator, deadline: Deadline) -> MethodOutput:
    pts, stopped = fly(instance, params, deadline)
    if pts is None:
        return MethodOutput(TIME_LIMIT if stopped else NOT_FOUND, None,  # no path: no rise
                            message=f"{NO_FEASIBLE}: the no-fly zones kept the APF flight from "
                                    f"reaching G" + (" before the time limit" if stopped else ""))
    if instance.min_leg:
        pts = fit_min_leg(instance, pts)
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
                                f"(eps_s {instance.eps_smoothness:.4g})"
                                + (f", shortest leg {shortest_leg(pts[None])[0]:.4g} (min_leg "
                                   f"{instance.min_leg:.4g})" if instance.min_leg else ""))
