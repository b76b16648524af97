import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from baselines.pose_icp import fit_model
from shelftote.catalog import Catalog
from shelftote.procedural import object_mesh


@pytest.mark.parametrize("name", ["kleenex_tissue_box", "rawlings_baseball", "dasani_water_bottle"])
def test_fit_model_recovers_a_pose_from_the_visible_half(name):
    obj = Catalog().by_name(name)
    mesh = object_mesh(obj)
    pts, faces = trimesh.sample.sample_surface(mesh, 6000, seed=1)
    normals = mesh.face_normals[faces]
    R = Rotation.from_euler("zyx", [35, 10, -5], degrees=True).as_matrix()
    t = np.array([0.2, -0.05, 0.6])
    world = pts @ R.T + t
    view = np.array([0.0, 0.0, 1.0])  # camera looks along +z from the origin
    seen = (normals @ R.T) @ view < -0.1  # faces turned towards the camera
    T, fitness = fit_model(world[seen], pts, view)
    assert fitness > 0.8
    assert np.linalg.norm(T[:3, 3] - t) < 0.02
    from eval.pose import apc16_rotation_error_deg

    assert apc16_rotation_error_deg(T[:3, :3], R, obj.symmetry)[0] < 15
