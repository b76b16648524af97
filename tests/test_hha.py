"""HHA (getHHA.m) and fillHoles.m, worked out by hand on planes."""

import numpy as np

from shelftote.camera import Intrinsics
from shelftote.hha import fill_holes, hha, surface_normals

INTR = Intrinsics(300.0, 300.0, 40.0, 30.0, 80, 60)


def _looking_down(height_m):
    """camera height_m above the world's z = 0 plane, looking straight down (camera z = world -z)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[2, 3] = height_m
    return T


def test_floor_seen_from_above():
    depth = np.full((60, 80), 0.5, np.float32)
    depth[10, 10] = 0
    out = hha(depth, INTR, _looking_down(0.5), np.eye(4), "shelf")
    # disparity: (1/0.5 - 1/0.8) / (1/0.3 - 1/0.8) = 0.36 -> 91.8 -> 92; height of z = 0 in [-0.05, 0.20]:
    # 0.2 -> 51; the normal (pointing away from the camera, as the original orients it) along gravity: 0 degrees
    # -> 0 + 38
    assert out[30, 40].tolist() == [92, 51, 38]
    assert out[10, 10].tolist() == [0, 0, 38]  # missing depth: the angle is zeroed before the + 38
    assert (out[20:40, 20:60] == [92, 51, 38]).all()
    tote = hha(depth, INTR, _looking_down(0.5), np.eye(4), "tote")
    assert tote[30, 40, 0] == round(255 * (2 - 1 / 0.6) / (1 / 0.2 - 1 / 0.6))  # 0.1 -> 25.5 -> 26 (half up)


def test_wall_seen_level_is_at_90_degrees():
    depth = np.full((60, 80), 0.4, np.float32)  # a wall facing a level camera: camera z horizontal
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # camera y = world -z (image down = gravity)
    out = hha(depth, INTR, T, np.eye(4), "shelf")
    assert out[30, 40, 2] == 128  # 90 + 38


def test_tilted_plane_normals():
    # z = 0.5 + 0.1 x (x in meters, camera frame): normal along (-0.1, 0, 1) up to sign
    u, v = np.meshgrid(np.arange(1, 81, dtype=float), np.arange(1, 61, dtype=float))
    a = (u - INTR.cx) / INTR.fx
    z = 0.5 / (1 - 0.1 * a)  # on the plane z = 0.5 + 0.1 X with X = a z
    n = surface_normals(z.astype(np.float64), INTR)
    want = np.array([-0.1, 0.0, 1.0]) / np.linalg.norm([0.1, 0, 1])  # pointing away from the camera
    assert np.allclose(n[30, 40], want, atol=1e-6)


def test_fill_holes_takes_the_first_valid_pair_in_the_originals_order():
    """fillHoles.m searches horizontal, vertical, then the two diagonals, each only on the pixels still empty:
    a hole takes its first valid pair, never an average over pairs."""
    d = np.ones((5, 5))
    d[2, 2] = 0
    d[2, 1], d[2, 3] = 2.0, 4.0  # horizontal pair: 3
    d[1, 2], d[3, 2] = 8.0, 8.0  # vertical pair: 8, not used
    assert fill_holes(d)[2, 2] == 3.0
    d[2, 1] = 0  # no horizontal pair: the vertical one
    out = fill_holes(d)
    assert out[2, 2] == 8.0
    assert out[2, 1] == 1.0  # (2, 1)'s own horizontal pair is (2, 0) and the hole (2, 2): empty; vertical: 1
    d[1, 2] = 0  # neither: the first diagonal (1, 1)-(3, 3)
    d[1, 1], d[3, 3] = 5.0, 7.0
    assert fill_holes(d)[2, 2] == 6.0
    d[1, 1] = 0  # only the second diagonal (3, 1)-(1, 3)
    d[3, 1], d[1, 3] = 9.0, 11.0
    assert fill_holes(d)[2, 2] == 10.0


def test_fill_holes_reads_the_input_not_what_it_filled():
    d = np.ones((3, 6))
    d[1, 2:4] = 0  # two pixels wide: no horizontal pair; the vertical ones fill both
    d[0, 3], d[2, 3] = 3.0, 5.0
    out = fill_holes(d)
    assert out[1, 2] == 1.0 and out[1, 3] == 4.0
    big = np.ones((7, 7))
    big[2:5, 2:5] = 0
    assert fill_holes(big)[3, 3] == 0  # the centre of a 3x3 hole has no valid pair
    edge = np.ones((5, 5))
    edge[0, 2], edge[2, 0] = 0, 0  # edge pixels from their neighbours along the edge
    edge[0, 1], edge[1, 0] = 3.0, 5.0
    out = fill_holes(edge)
    assert out[0, 2] == 2.0 and out[2, 0] == 3.0
    assert out.dtype == np.float64  # in double, as MATLAB
