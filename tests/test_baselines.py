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


def test_suction_baseline_prefers_flat_tops():
    from baselines.affordance_heuristics import suction_affordance
    from shelftote.camera import Intrinsics

    intr = Intrinsics(500.0, 500.0, 79.5, 59.5, 160, 120)
    bg_depth = np.full((120, 160), 1.0, np.float32)
    depth = bg_depth.copy()
    depth[30:90, 40:120] = 0.9  # a box top 10 cm above the floor
    color = np.full((120, 160, 3), 100, np.uint8)
    aff = suction_affordance(color, depth, color, bg_depth, intr, knn=20, window=9)
    assert aff[60, 80] > 0.9  # the middle of the flat top
    assert aff[30, 80] < aff[60, 80] - 0.3  # its edge, where normals turn
    assert aff[5, 5] == 0  # background: no affordance


def test_grasp_baseline_finds_a_grasp_across_a_bar():
    from baselines.affordance_heuristics import grasp_maps, hill_grasps, rotation_of

    h = np.zeros((120, 200), np.float32)
    h[50:70, 20:180] = 0.05  # a 4 cm wide, 5 cm high bar along x
    grasps = hill_grasps(h)
    assert grasps, "no grasp found across the bar"
    assert all(50 <= y < 70 for _, y, _, _ in grasps)
    # the jaws close across the bar: vertical grasps (visual angle +-90 degrees) are found, and none is more than
    # 45 degrees off (oblique grasps also straddle a 4 cm bar and the heuristic keeps them, as the original does)
    assert any(abs(abs(a) - 90) < 1e-6 for _, _, a, _ in grasps)
    assert all(abs(abs(a) - 90) <= 45 for _, _, a, _ in grasps)
    assert rotation_of(90.0) == 4 and rotation_of(45.0) == 6 and rotation_of(0.0) == 0
    maps = grasp_maps(h, grasps)
    assert maps.shape == (16, 120, 200)
    assert maps[4].max() > 0 and maps[12].max() > 0 and maps[0].max() == 0


def test_pose_icp_gtseg_on_the_real_sample_scene(sample_scene, models_dir, tmp_path):
    """On the real scene (warehouse/competition/shelf/scene-0006) the fitted scan of creativity_chenille_stems
    lands within 3 cm and 15 degrees of the original system's own estimate in predictions.mat; the pose CSV
    written by eval draws with `shelftote show --predictions`."""
    import subprocess
    import sys

    from eval.pose import apc16_rotation_error_deg
    from shelftote.apc2016 import read_predictions_mat
    from shelftote.convert import convert_apc2016
    from shelftote.predictions import read_pose_csv
    from tests.conftest import shared_path

    ds = tmp_path / "ds"
    convert_apc2016(sample_scene, ds, models_dir=models_dir, venue="competition")
    # the pre-scanned bin travels with the dataset, and the harness hands its world points to the method
    import json as _json

    info = _json.loads((ds / "test" / "000000" / "scene_info.json").read_text())
    assert info["background_model"] == "models/bins/binB.ply" and (ds / "models" / "bins" / "binB.ply").is_file()
    out = tmp_path / "o"
    # the sample has no ground-truth poses, so eval has nothing to score: run the method through the harness
    from eval.task_pose import run_pose_method
    from eval.methods import load
    from shelftote.bop import Dataset

    rows = run_pose_method(Dataset(ds), "test", load("pose-icp-gtseg", "pose"))
    out.mkdir()
    from shelftote.predictions import write_pose_csv

    write_pose_csv(out / "predictions.csv", rows)
    rows, _ = read_pose_csv(out / "predictions.csv")
    i = int(np.flatnonzero(rows.obj_id == 8)[0])
    orig = [e for e in read_predictions_mat(shared_path("apc2016", "evaluation", "predictions.mat"), Catalog())
            if e["scene"] == "warehouse/competition/shelf/scene-0006" and e["obj_id"] == 8][0]["obj_to_world"]
    assert np.linalg.norm(rows.t_m[i] - orig[:3, 3]) < 0.03
    assert apc16_rotation_error_deg(rows.R[i], orig[:3, :3], Catalog().by_id(8).symmetry)[0] < 15
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "show", str(ds), "0", "--frame", "7", "--predictions",
                        str(out / "predictions.csv"), "--out", str(tmp_path / "fit.png")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_voxel_carving_finds_an_object_without_depth():
    from baselines.pose_icp import carve, pose_from_hull
    from generators.cameras import look_at
    from shelftote.camera import Intrinsics
    from shelftote.scene import Frame
    from shelftote.show import silhouette
    from shelftote.transforms import make

    obj = Catalog().by_name("dasani_water_bottle")
    mesh = object_mesh(obj)
    T_true = make(Rotation.from_euler("x", 90, degrees=True).as_matrix(), [0.2, 0.02, 0.05])
    intr = Intrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
    views = []
    for eye in ([-0.3, -0.2, 0.3], [-0.3, 0.2, 0.3], [0.2, 0.0, 0.6], [-0.35, 0.0, 0.1]):
        cam = look_at(eye, T_true[:3, 3])
        fr = Frame(0, intr, cam)
        views.append((fr, silhouette(mesh.vertices, mesh.faces, np.linalg.inv(cam) @ T_true, fr)))
    hull = carve(views, np.array([0.0, -0.2, -0.05]), np.array([0.4, 0.2, 0.2]))
    assert len(hull) > 100
    T = pose_from_hull(hull, trimesh.sample.sample_surface(mesh, 2000, seed=0)[0])
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.015
    # the bottle's long axis (model z) is recovered up to sign
    assert abs(T[:3, :3][:, 2] @ T_true[:3, :3][:, 2]) > 0.95


def test_camera_refinement_on_the_real_scene(sample_scene):
    """Bundle adjustment on the real sample scene from its recorded (kinematic) poses: the pivot view (7) does not
    move, the others by at most a few centimetres, the reprojection error falls, and the poses approach the
    original system's calibration."""
    from baselines.camera_refine import refine_poses
    from shelftote import apc2016

    sc = apc2016.read_scene(sample_scene, 0, Catalog(), venue="competition", calibration=False)
    refined, rep = refine_poses(sc.frames, "shelf")
    assert rep["tracks"] > 50 and rep["error_after_px"] < rep["error_before_px"]
    assert np.allclose(refined[7], sc.frames[7].cam_to_world)
    moves = [np.linalg.norm(T[:3, 3] - fr.cam_to_world[:3, 3]) for T, fr in zip(refined, sc.frames)]
    assert max(moves) < 0.08
    # the original system's own calibration (cam.poses.B.txt) is the best reference there is for this scene:
    # the refined poses lie closer to it than the recorded ones (measured 9.5 -> 8.8 mm on average)
    cal = apc2016.read_scene(sample_scene, 0, Catalog(), venue="competition")
    d_rec = np.mean([np.linalg.norm(a.cam_to_world[:3, 3] - b.cam_to_world[:3, 3]) for a, b in zip(sc.frames, cal.frames)])
    d_ref = np.mean([np.linalg.norm(T[:3, 3] - b.cam_to_world[:3, 3]) for T, b in zip(refined, cal.frames)])
    assert d_ref < d_rec


def test_background_scan_removal_keeps_only_points_away_from_it():
    from baselines.pose_icp import _far_from

    wall = np.stack(np.meshgrid(np.linspace(0, 0.3, 61), np.linspace(0, 0.3, 61), [0.0]), -1).reshape(-1, 3)
    pts = np.array([[0.1, 0.1, 0.003], [0.1, 0.1, 0.02], [0.5, 0.5, 0.0]])
    assert _far_from(pts, wall, 0.005).tolist() == [False, True, True]


def test_harness_attaches_background_points_in_the_world_frame(tmp_path):
    import trimesh

    from eval.task_pose import attach_background
    from shelftote.scene import Scene
    from shelftote.transforms import make

    (tmp_path / "models" / "bins").mkdir(parents=True)
    trimesh.PointCloud(np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])).export(tmp_path / "models" / "bins" / "binA.ply")
    T = make(np.eye(3), [1.0, 2.0, 3.0])
    sc = Scene(scene_id=0, environment="shelf", bin_id="A", venue="office", objects=[], frames=[], name="x",
               split="test", extra={"background_model": "models/bins/binA.ply", "bin_to_world": T.tolist()})
    attach_background(sc, tmp_path)
    assert np.allclose(sc.extra["background_points"], [[1.0, 2.0, 3.0], [1.1, 2.0, 3.0]])


def test_trimmed_icp_recovers_a_pose_despite_outliers():
    from baselines.pose_icp import icp_trimmed, kabsch
    from shelftote.transforms import apply, make

    rng = np.random.default_rng(0)
    box = trimesh.creation.box((0.12, 0.08, 0.05))
    model = np.asarray(trimesh.sample.sample_surface(box, 3000, seed=1)[0])
    T_true = make(Rotation.from_euler("xyz", [4, -3, 6], degrees=True).as_matrix(), [0.01, -0.008, 0.005])
    assert np.allclose(kabsch(model, apply(T_true, model)), T_true, atol=1e-9)
    seen = apply(T_true, model[model[:, 2] > -0.02])  # the cameras see the top and sides only
    cloud = np.concatenate([seen, rng.uniform(-0.15, 0.15, (len(seen) // 5, 3))])  # and 20 % clutter
    T = icp_trimmed(model, cloud, np.eye(4))
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.003
    assert Rotation.from_matrix(T[:3, :3].T @ T_true[:3, :3]).magnitude() < np.deg2rad(1.5)


def test_pose_icp_pretrained_fits_the_pretrained_trunks_segmentation():
    from baselines.pose_icp import PoseIcp, PoseIcpPretrained

    assert PoseIcpPretrained().weights()[0].parent.name == "fcn-seg-color-pretrained"
    assert PoseIcp().weights()[0].parent.name == "fcn-seg-color"
