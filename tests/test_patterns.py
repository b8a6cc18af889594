import numpy as np
import pytest

from cbpp_opt.patterns import default_t_c, lane_centres, pattern_points, pattern_weights


def test_lane_centres_as_spec():
    assert lane_centres(11, 3) == [1, 4, 7, 9]
    assert lane_centres(9, 3) == [1, 4, 7]
    assert lane_centres(5, 1) == [0, 1, 2, 3, 4]
    assert lane_centres(5, 5) == [2]
    assert lane_centres(2, 3) == [0]  # narrower than the field of view: one lane


@pytest.mark.parametrize("kind", ["back_and_forth", "squarel"])
@pytest.mark.parametrize("w,h,fov", [(11, 11, 3), (7, 5, 3), (10, 6, 1), (9, 12, 5)])
def test_unit_steps_visiting_every_lane_point_once(kind, w, h, fov):
    pts = pattern_points(kind, w, h, fov)
    steps = np.abs(np.diff(pts, axis=0)).sum(axis=1)
    assert np.all(steps == 1)
    lanes = {(x, y) for x in lane_centres(w, fov) for y in lane_centres(h, fov)}
    seen = [tuple(p) for p in pts if tuple(p) in lanes]
    assert set(seen) == lanes
    assert pts[0].tolist() == [lane_centres(w, fov)[0], lane_centres(h, fov)[0]]


def test_back_and_forth_order():
    pts = pattern_points("back_and_forth", 11, 11, 3).tolist()
    assert pts[:10] == [[1, 1], [2, 1], [3, 1], [4, 1], [5, 1], [6, 1], [7, 1], [8, 1], [9, 1], [9, 2]]
    assert [9, 4] in pts and pts.index([1, 4]) > pts.index([9, 4])  # row 1 runs -x


def test_squarel_spiral_order():
    pts = pattern_points("squarel", 11, 11, 3).tolist()
    corners = [[9, 1], [9, 9], [1, 9], [1, 4], [7, 4], [7, 7], [4, 7]]
    idx = [pts.index(c) for c in corners]
    assert idx == sorted(idx)  # +x, +y, -x, -y, then the inner ring
    assert pts[-1] == [4, 7] and len(pts) == 42


def test_weights_formula():
    w = pattern_weights("back_and_forth", 11, 11, 3, t_c=10)
    # the prior UAV was at (1,1)..(9,1),(9,2) at steps 1..10: cells it saw last at step t weigh (10-t)/10
    assert w[1, 9] == pytest.approx(0.0)  # (9, 2) at step 10 covers (8..10, 1..3)
    assert w[0, 0] == pytest.approx((10 - 1) / 10)  # seen only at step 1
    assert w[10, 0] == 1.0  # never seen
    assert w.min() >= 0 and w.max() <= 1
    assert default_t_c("back_and_forth", 11, 11, 3) == len(pattern_points("back_and_forth", 11, 11, 3)) // 2


@pytest.mark.parametrize("kind", ["back_and_forth", "squarel"])
def test_a_one_point_pattern_has_seen_nothing_by_default(kind):
    """An area no wider and no taller than the field of view: the pattern is one point, half its
    length rounded down is 0 (the contract's default t_c), so every cell is still unseen (weight 1;
    t_c was raised to 1 and every weight was 0). An explicit t_c = 1 still sees the area."""
    assert len(pattern_points(kind, 3, 2, 3)) == 1 and default_t_c(kind, 3, 2, 3) == 0
    assert pattern_weights(kind, 3, 2, 3).tolist() == [[1.0] * 3] * 2
    assert pattern_weights(kind, 3, 2, 3, t_c=1).tolist() == [[0.0] * 3] * 2
