"""Every registered method on random no-fly zones: no returned path touches a zone.

The contract's section 8 says a feasible path has no point in a closed no-fly cell, and issue 20
asks that no method ever return a path through one. Each method's own zone tests live beside it
(``test_zones_exact``, ``test_zones_ga``, ``test_zones_anyangle``, ``test_zones_anyangle_bound``);
this module runs all of them on the same random instances and checks each returned path twice:
with the evaluator, and with shapely, independently of ``cbpp_opt.zones``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from cbpp_opt import solve
from cbpp_opt.evaluate import evaluate
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.registry import methods
from cbpp_opt.status import FEASIBLE, INFEASIBLE, OPTIMAL
from cbpp_opt.zones import blocked_mask

METHODS = [m.name for m in methods()]
#: seconds per run; every method honours its limit, so these keep the module short
LIMIT = {"refine": 4.0, "anyangle": 4.0, "anyangle-bound": 3.0, "lns": 2.0, "exact": 5.0,
         "milp": 5.0, "milp-casadi": 5.0, "bound": 2.0}


def touches_zone(path, zones) -> bool:
    """Whether the polyline ``path`` meets a closed no-fly cell (shapely, boundary included)."""
    pts = [tuple(map(float, p)) for p in path]
    geom = shapely.Point(pts[0]) if len(set(pts)) == 1 else shapely.LineString(pts)
    return any(shapely.intersects(geom, shapely.box(x - 0.5, y - 0.5, x + 0.5, y + 0.5))
               for x, y in zones)


@st.composite
def zone_instances(draw):
    w, h = draw(st.integers(4, 7)), draw(st.integers(4, 7))
    moves = draw(st.sampled_from([4, 8]))
    cells = [(x, y) for y in range(h) for x in range(w)]
    s = draw(st.sampled_from(cells))
    g = draw(st.sampled_from([c for c in cells if c != s]))
    free = [c for c in cells if c not in (s, g)]
    zones = draw(st.lists(st.sampled_from(free), unique=True, min_size=1,
                          max_size=max(1, len(free) // 4)))
    eps_s = draw(st.sampled_from([math.pi / 2, math.pi]))
    n_l = draw(st.sampled_from([0.3, 0.8]))
    eps_l = eps_length_for(s, g, moves, n_l, blocked_mask(zones, w, h))
    if not math.isfinite(eps_l):  # the zones cut S off: a valid instance without a feasible path
        eps_l = eps_length_for(s, g, moves, n_l)
    seed = draw(st.integers(0, 2 ** 16))
    return instance_from_dict({
        "name": "zones", "start": list(s), "goal": list(g), "fov": 3, "moves": moves,
        "eps_length": eps_l, "eps_smoothness": eps_s,
        "weights": np.random.default_rng(seed).random((h, w)).round(3).tolist(),
        "no_fly": [list(z) for z in zones]})


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(inst=zone_instances())
def test_no_method_returns_a_path_through_a_zone(method, inst):
    spec = next(m for m in methods() if m.name == method)
    assume(spec.problem != "lattice" or inst.moves in spec.moves)
    r = solve(inst, method, seed=0, time_limit=LIMIT.get(method, 3.0))
    assert r.status != "error", r.message
    if r.path is not None:
        assert not touches_zone(r.path, inst.no_fly), (method, r.status, r.path)
        assert evaluate(inst, r.path).feasible == r.feasible
    if r.status in (FEASIBLE, OPTIMAL):
        assert r.feasible
    if r.status == INFEASIBLE:
        assert r.path is None
