"""The bundled instances: the paper's scenarios (``data/paper/``) and the small exact suite
(``data/suite/``). ``python -m cbpp_opt.datasets DIR`` writes them; the tests check that the
committed files equal what this module builds.

Paper scenarios (section 7, Fig. 6, 9, 11, 14): 11x11 Back and Forth and Squarel priority maps,
``fov = 3``, ``eps_l = 28``, ``eps_s = pi/2``, 4 moves. The paper's text gives no S and G for these
figures, so S = (0, 0) and G = (10, 10) (``d_min = 20``, ``N_l = 0.4``). The Fig. 4 start and goal,
S = (6, 3) and G = (4, 13), need a taller area: the ``fig4`` scenarios use an 11 x 15 grid with the
same budget (``d_min = 12``).

The suite: 18 lattice instances of 5x5 to 10x10, both patterns, 4 and 8 moves,
``eps_s`` in {pi/4, pi/2, pi} (pi/4 only with 8 moves: on a 4-lattice it forbids every turn) and
``N_l`` in {0.2, 0.5, 1.0}, with ``eps_l = (1 + N_l) d_min`` (paper eq. 25) and corner-to-corner
or edge-to-edge starts and goals.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .instance import Instance, eps_length_for, instance_from_dict, save_instance

PI = math.pi


def paper_instances() -> list[Instance]:
    out = []
    for kind, tag in (("back_and_forth", "bf"), ("squarel", "sq")):
        out.append(instance_from_dict({
            "name": f"paper-{tag}-11x11", "pattern": {"kind": kind, "width": 11, "height": 11},
            "start": [0, 0], "goal": [10, 10], "fov": 3, "eps_length": 28.0,
            "eps_smoothness": PI / 2, "moves": 4}))
        out.append(instance_from_dict({
            "name": f"paper-{tag}-fig4", "pattern": {"kind": kind, "width": 11, "height": 15},
            "start": [6, 3], "goal": [4, 13], "fov": 3, "eps_length": 28.0,
            "eps_smoothness": PI / 2, "moves": 4}))
    return out


# (size, pattern, moves, eps_s, N_l, start, goal)
_SUITE = [
    (5, "back_and_forth", 4, PI / 2, 0.5, "corner"),
    (5, "squarel", 8, PI / 4, 0.5, "corner"),
    (5, "back_and_forth", 8, PI, 1.0, "edge"),
    (6, "squarel", 4, PI, 0.5, "corner"),
    (6, "back_and_forth", 8, PI / 2, 0.2, "anti"),
    (6, "squarel", 4, PI / 2, 1.0, "edge"),
    (7, "back_and_forth", 4, PI, 0.2, "anti"),
    (7, "squarel", 8, PI / 2, 0.5, "corner"),
    (7, "back_and_forth", 8, PI / 4, 1.0, "corner"),
    (8, "squarel", 4, PI / 2, 0.5, "corner"),
    (8, "back_and_forth", 8, PI, 0.2, "edge"),
    (8, "squarel", 8, PI / 4, 0.2, "anti"),
    (9, "back_and_forth", 4, PI / 2, 0.2, "corner"),
    (9, "squarel", 4, PI, 0.2, "anti"),
    (9, "back_and_forth", 8, PI / 2, 0.2, "corner"),
    (10, "squarel", 4, PI / 2, 0.2, "corner"),
    (10, "back_and_forth", 8, PI / 4, 0.2, "edge"),
    (10, "squarel", 8, PI, 0.2, "corner"),
]
_EPS_TAG = {PI / 4: "s45", PI / 2: "s90", PI: "s180"}


def _ends(kind: str, n: int) -> tuple[list[int], list[int]]:
    if kind == "corner":
        return [0, 0], [n - 1, n - 1]
    if kind == "anti":
        return [0, n - 1], [n - 1, 0]
    return [0, n // 2], [n - 1, n // 2]  # edge to edge, across the middle


def suite_instances() -> list[Instance]:
    out = []
    for n, kind, moves, eps_s, n_l, ends in _SUITE:
        start, goal = _ends(ends, n)
        tag = "bf" if kind == "back_and_forth" else "sq"
        name = f"suite-{tag}-{n}x{n}-m{moves}-{_EPS_TAG[eps_s]}-nl{n_l:g}"
        out.append(instance_from_dict({
            "name": name, "pattern": {"kind": kind, "width": n, "height": n},
            "start": start, "goal": goal, "fov": 3,
            "eps_length": round(eps_length_for(start, goal, moves, n_l), 12),
            "eps_smoothness": eps_s, "moves": moves}))
    return out


def write_all(root: str | Path) -> list[Path]:
    root = Path(root)
    written = []
    for sub, insts in (("paper", paper_instances()), ("suite", suite_instances())):
        for inst in insts:
            p = root / sub / f"{inst.name}.json"
            save_instance(inst, p)
            written.append(p)
    return written


if __name__ == "__main__":  # pragma: no cover
    for p in write_all(sys.argv[1] if len(sys.argv) > 1 else "data"):
        print(p)
