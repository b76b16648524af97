import numpy as np
import pytest

from baselines.planner import best_action, heightmap_points, proposals, suppress_near


def test_best_action_scales_primitives():
    s = np.zeros((4, 5))
    s[1, 2] = 0.9
    g = np.zeros((16, 4, 5))
    g[3, 2, 1] = 0.8
    assert best_action({"suction": s, "grasp": g}) == ("suction", (1, 2), 0.9)
    name, idx, v = best_action({"suction": s, "grasp": g}, {"suction": 0.5})
    assert (name, idx) == ("grasp", (3, 2, 1)) and v == pytest.approx(0.8)
    with pytest.raises(ValueError):
        best_action({})


def test_suppression_and_spaced_proposals():
    h = np.zeros((50, 50))
    pts = heightmap_points(h)  # 2 mm pixels
    a = np.zeros((50, 50))
    a[10, 10], a[10, 12], a[10, 30], a[40, 40] = 1.0, 0.95, 0.9, 0.5
    # the second-best is 4 mm from the best: skipped; the next ones are >= 3 cm apart
    got = proposals(a, pts, k=5)
    assert [i for i, _ in got] == [(10, 10), (10, 30), (40, 40)]
    # a failure at the best pixel suppresses everything within 2 cm (10 px) of it
    s = suppress_near(a, pts, [pts[10, 10]])
    assert s[10, 10] == 0 and s[10, 12] == 0 and s[10, 30] == 0.9 and a[10, 10] == 1.0
    assert proposals(s, pts, k=1)[0][0] == (10, 30)
    # rotation stacks share the points
    r = np.zeros((16, 50, 50))
    r[5, 20, 20], r[6, 20, 21] = 0.7, 0.6
    assert [i for i, _ in proposals(r, pts, k=3)] == [(5, 20, 20)]
    assert suppress_near(r, pts, [pts[20, 20]]).max() == 0
