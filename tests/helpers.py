"""Shared test helpers (pytest's default import mode puts tests/ on sys.path)."""

import math
from pathlib import Path

from cbpp_opt.instance import instance_from_dict

ROOT = Path(__file__).resolve().parents[1]


def make_instance(width=7, height=7, weights=None, pattern=None, start=(0, 0), goal=None, fov=3,
                  eps_length=None, eps_smoothness=math.pi, moves=4, name="t"):
    goal = goal if goal is not None else (width - 1, height - 1)
    d = {"name": name, "start": list(start), "goal": list(goal), "fov": fov,
         "eps_smoothness": eps_smoothness, "moves": moves,
         "eps_length": eps_length if eps_length is not None else 4.0 * (width + height)}
    if pattern is not None:
        d["pattern"] = {"kind": pattern, "width": width, "height": height}
    else:
        d["weights"] = weights if weights is not None else [[1.0] * width for _ in range(height)]
    return instance_from_dict(d)
