"""Small instances (5x5 to 7x7) on which the exact solvers are checked against the enumeration.

Every eps_s level (pi/4, pi/2, pi) on both lattices; weights from the two prior patterns or random
(seeded, so optimum values are distinct and an error in one cell's coverage shows).
"""

import math

import numpy as np

from cbpp_opt.instance import eps_length_for, instance_from_dict

P4, P2, P1 = math.pi / 4, math.pi / 2, math.pi

# (width, height, pattern kind or weight seed, start, goal, moves, eps_s, N_l)
CASES = [
    (5, 5, "squarel", (0, 0), (4, 4), 4, P2, 0.5),
    (5, 5, 11, (0, 2), (4, 2), 4, P4, 0.5),
    (5, 5, 12, (1, 0), (3, 4), 4, P1, 0.5),
    (6, 6, "back_and_forth", (0, 0), (5, 5), 4, P2, 0.4),
    (6, 6, 22, (0, 1), (5, 4), 4, P1, 0.6),
    (7, 7, "squarel", (0, 0), (6, 6), 4, P2, 0.34),
    (7, 7, 14, (0, 3), (6, 3), 4, P4, 1.0),
    (7, 7, "back_and_forth", (1, 1), (5, 6), 4, P1, 0.4),
    (5, 5, 15, (0, 0), (4, 4), 8, P4, 0.5),
    (5, 5, "squarel", (0, 1), (4, 3), 8, P2, 0.4),
    (6, 6, 21, (0, 0), (5, 5), 8, P1, 0.45),
    (6, 6, "back_and_forth", (0, 2), (5, 4), 8, P4, 0.5),
    (7, 7, "squarel", (0, 0), (6, 6), 8, P2, 0.5),
    (7, 7, "squarel", (0, 6), (6, 0), 8, P1, 0.12),
    (7, 7, 18, (0, 0), (6, 3), 8, P2, 0.3),
    (7, 7, 23, (0, 0), (6, 6), 8, P4, 0.6),
]


def case_id(c) -> str:
    w, h, kind, s, g, moves, eps_s, n_l = c
    src = kind[:2] if isinstance(kind, str) else f"r{kind}"
    return f"{src}-{w}x{h}-m{moves}-s{round(math.degrees(eps_s))}-nl{n_l}"


def make_case(c, name=None):
    w, h, kind, s, g, moves, eps_s, n_l = c
    d = {"name": name or case_id(c), "start": list(s), "goal": list(g), "fov": 3,
         "eps_length": eps_length_for(s, g, moves, n_l), "eps_smoothness": eps_s, "moves": moves}
    if isinstance(kind, str):
        d["pattern"] = {"kind": kind, "width": w, "height": h}
    else:
        d["weights"] = np.random.default_rng(kind).random((h, w)).round(3).tolist()
    return instance_from_dict(d)


# No-fly zones (the contract's section 8): (width, height, weight seed, start, goal, moves, eps_s,
# N_l, no_fly). N_l is on d_min around the zones. Corner cutting: a diagonal wall that an 8-move
# walk could slip through at the corners; an enclosed start (no feasible walk: infeasible); a
# corridor; a wall with one gap.
ZONE_CASES = [
    (5, 5, 31, (0, 0), (4, 4), 8, P2, 0.4, [(1, 3), (2, 2), (3, 1)]),
    (5, 5, 32, (0, 0), (4, 4), 8, P1, 0.3, [(1, 1), (2, 2), (3, 3), (1, 2)]),
    (6, 5, 33, (0, 2), (5, 2), 4, P2, 0.5, [(2, 0), (2, 1), (2, 3), (2, 4), (3, 1), (3, 3)]),
    (6, 5, 34, (0, 2), (5, 2), 8, P4, 0.5, [(2, 0), (2, 1), (2, 3), (2, 4), (3, 1), (3, 3)]),
    (5, 5, 35, (2, 2), (4, 4), 4, P1, 0.5, [(1, 2), (3, 2), (2, 1), (2, 3)]),
    (5, 5, 36, (2, 2), (4, 4), 8, P1, 0.5, [(1, 1), (1, 2), (1, 3), (2, 1), (2, 3), (3, 1), (3, 2),
                                            (3, 3)]),
    (6, 6, 37, (0, 0), (5, 5), 4, P2, 0.6, [(1, 1), (2, 2), (3, 3), (4, 4), (1, 4)]),
    (6, 6, 38, (0, 5), (5, 0), 8, P2, 0.35, [(2, 2), (3, 3), (2, 3), (4, 1)]),
    (7, 5, 39, (0, 0), (6, 4), 4, P1, 0.3, [(3, 0), (3, 1), (3, 2), (3, 3)]),
]


def zone_case_id(c) -> str:
    w, h, seed, s, g, moves, eps_s, n_l, zones = c
    return f"z{seed}-{w}x{h}-m{moves}-s{round(math.degrees(eps_s))}-nl{n_l}"


def make_zone_case(c, name=None):
    """The instance of a ZONE_CASES row; an enclosed start gets the free-area budget (a valid
    instance with no feasible walk)."""
    from cbpp_opt.zones import blocked_mask

    w, h, seed, s, g, moves, eps_s, n_l, zones = c
    eps_l = eps_length_for(s, g, moves, n_l, blocked_mask(zones, w, h))
    if not math.isfinite(eps_l):
        eps_l = eps_length_for(s, g, moves, n_l)
    d = {"name": name or zone_case_id(c), "start": list(s), "goal": list(g), "fov": 3,
         "eps_length": eps_l, "eps_smoothness": eps_s, "moves": moves,
         "weights": np.random.default_rng(seed).random((h, w)).round(3).tolist(),
         "no_fly": [list(z) for z in zones]}
    return instance_from_dict(d)
