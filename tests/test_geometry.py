import numpy as np
import pytest

from shelftote.camera import Intrinsics
from shelftote.geometry import depth_to_points, points_to_depth, project, fuse_views
from shelftote.scene import Frame
from shelftote.transforms import apply, inv, make, rigid_problem, orthonormalize
from tests.helpers import rot_z


def test_backproject_by_hand():
    intr = Intrinsics(100.0, 200.0, 1.0, 2.0, 4, 5)
    depth = np.zeros((5, 4), np.float32)
    depth[4, 3] = 2.0  # u=3, v=4
    pts, uv = depth_to_points(depth, intr)
    # x = (3 - 1) * 2 / 100 = 0.04, y = (4 - 2) * 2 / 200 = 0.02
    assert np.allclose(pts, [[0.04, 0.02, 2.0]])
    assert uv.tolist() == [[3, 4]]


def test_project_inverts_backprojection_and_zbuffer():
    intr = Intrinsics(500.0, 500.0, 31.5, 23.5, 64, 48)
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 2.0, (48, 64)).astype(np.float32)
    pts, uv = depth_to_points(depth, intr)
    back, z = project(pts, intr)
    assert np.allclose(back, uv, atol=1e-9)
    assert np.allclose(points_to_depth(pts, intr), depth, atol=1e-6)
    # a nearer point at the same pixel wins
    near = np.concatenate([pts, pts[:1] * 0.5])
    d = points_to_depth(near, intr)
    assert d[0, 0] == pytest.approx(depth[0, 0] * 0.5, rel=1e-6)


def test_transforms():
    T = make(rot_z(30), [1, 2, 3])
    assert rigid_problem(T) is None
    assert np.allclose(inv(T) @ T, np.eye(4))
    assert np.allclose(apply(T, [[1, 0, 0]]), [[1 + np.cos(np.pi / 6), 2 + np.sin(np.pi / 6), 3]])
    bad = T.copy(); bad[0, 0] *= 1.1
    assert "orthonormal" in rigid_problem(bad)
    refl = make(np.diag([1, 1, -1.0]), [0, 0, 0])
    assert "determinant" in rigid_problem(refl)
    assert rigid_problem(np.eye(3)).startswith("expected a 4x4")
    assert rigid_problem(make(orthonormalize(bad[:3, :3]), [0, 0, 0])) is None


def test_fuse_two_views_of_one_point():
    p_world = np.array([0.1, 0.0, 1.0])
    frames = []
    for T in (np.eye(4), make(rot_z(20), [0.05, 0.01, -0.2])):
        pc = apply(inv(T), p_world[None])[0]
        # principal point chosen so that the point projects exactly onto pixel (2, 2)
        intr = Intrinsics(100.0, 100.0, 2.0 - 100.0 * pc[0] / pc[2], 2.0 - 100.0 * pc[1] / pc[2], 5, 5)
        depth = np.zeros((5, 5), np.float32)
        depth[2, 2] = pc[2]
        frames.append(Frame(0, intr, T, np.zeros((5, 5, 3), np.uint8), depth))
    pts, cols = fuse_views(frames)
    assert pts.shape == (2, 3)
    assert np.allclose(pts, p_world, atol=1e-6)


@pytest.mark.parametrize("convex,closed", [(False, False), (False, True), (True, False)])
def test_silhouette_of_a_box_fills_its_projection(convex, closed):
    # seen head-on, a box's front and back faces project onto the same rectangle: each triangle must be
    # filled on its own (one even-odd fill of all twelve left little more than the edges)
    import trimesh

    from shelftote.show import silhouette

    box = trimesh.creation.box([0.2, 0.1, 0.05])
    intr = Intrinsics(500.0, 500.0, 319.5, 239.5, 640, 480)
    fr = Frame(0, intr, np.eye(4))
    m = silhouette(box.vertices, box.faces, make(np.eye(3), [0.0, 0.0, 0.5]), fr, convex=convex, closed=closed)
    # the front face (at 0.475 m) spans 0.2 x 0.1 m -> 210.5 x 105.3 px; the back face is smaller, inside it
    assert m.dtype == bool
    assert abs(int(m.sum()) - 210.5 * 105.3) < 0.02 * 210.5 * 105.3
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    assert abs(cols[-1] - cols[0] + 1 - 210.5) <= 2 and abs(rows[-1] - rows[0] + 1 - 105.3) <= 2
    # a box behind the camera has no silhouette
    assert not silhouette(box.vertices, box.faces, make(np.eye(3), [0.0, 0.0, -0.5]), fr, convex, closed).any()
