"""Generator tests. Rendering runs in child processes (`generators run ...`): SAPIEN on lavapipe can crash in
interpreter teardown, which must not take pytest down with it. Pure parts run in-process with or without Vulkan."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shelftote.bop import Dataset
from shelftote.catalog import Catalog
from tests.helpers import skip_without_vulkan, vulkan


VULKAN = vulkan()
needs_vulkan = pytest.mark.skipif(not VULKAN[0], reason=f"no usable Vulkan device for SAPIEN: {VULKAN[1]}")


def _gen(out, *args, env=None):
    return subprocess.run(["generators", "run", "shelftote", "--out", str(out), *map(str, args)],
                          capture_output=True, text=True, env=env)


def _tree_bytes(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "generator_run.json"}


# --- pure parts (no Vulkan needed) ----------------------------------------------------------------------------

def test_layouts_are_pure_and_cover_the_scenarios():
    from generators.shelf_scene import sample_layout

    cat = Catalog()
    a = sample_layout(3, 7, "shelf", "6+", cat)
    b = sample_layout(3, 7, "shelf", "6+", cat)
    assert a.bin_id == b.bin_id and all(np.array_equal(p.pose, q.pose) for p, q in zip(a.placements, b.placements))
    assert 6 <= len(a.placements) <= 8
    lays = [sample_layout(i, 0, "shelf", "4-5", cat) for i in range(60)]
    assert any(any(p.leaning for p in l.placements) for l in lays)  # books leaning on walls
    assert any(len({p.obj_id for p in l.placements}) < len(l.placements) for l in lays)  # duplicates
    assert {l.bin_id for l in lays} <= set("ABCDEFGHIJKL")
    assert sample_layout(0, 0, "tote", "1-3", cat).bin_id == "tote"


def test_camera_grids_match_the_apc_system():
    from generators.cameras import shelf_views, tote_views
    from shelftote.transforms import rigid_problem

    sv, tv = shelf_views(), tote_views()
    assert len(sv) == 15 and len(tv) == 18
    assert all(rigid_problem(T) is None for T in sv + tv)
    # the sample scene's frame 0 sits ~0.33 m in front of the bin, 0.12 m up, yawed ~25 degrees
    assert np.allclose(sv[0][:3, 3], [-0.299, -0.139, 0.12], atol=0.01)
    assert all(T[2, 2] < 0 for T in tv)  # tote views look down


def test_sensor_model():
    from generators.sensor import SensorConfig, apply_depth_model, recorded_poses, sigma_z
    from generators.cameras import REALSENSE

    rng = np.random.default_rng(0)
    depth = np.full((480, 640), 0.8, np.float32)
    depth[:, :100] = 0
    d = apply_depth_model(depth, REALSENSE, None, rng, SensorConfig(missing_depth=False))
    assert np.all(d[:, :100] == 0)
    assert np.std(d[:, 100:] - 0.8) == pytest.approx(sigma_z(0.8), rel=0.05)
    nd = np.zeros_like(depth, bool); nd[200:210, 300:310] = True
    d = apply_depth_model(depth, REALSENSE, nd, rng, SensorConfig())
    assert np.all(d[nd] == 0) and 0.9 < (d[:, 101:] > 0).mean() < 1.0
    T = [np.eye(4)] * 3
    rec = recorded_poses(T, rng, SensorConfig())
    assert all(0 < np.linalg.norm(R[:3, 3]) < 0.02 for R in rec)
    assert all(np.array_equal(R, np.eye(4)) for R in recorded_poses(T, rng, SensorConfig(pose_error=False)))


def test_bad_config(tmp_path):
    (tmp_path / "c.yaml").write_text("scenes: 2\nwobble: 3\n")
    p = _gen(tmp_path / "o", "--config", tmp_path / "c.yaml")
    assert p.returncode == 2 and "unknown config key 'wobble'" in p.stderr and "Traceback" not in p.stderr


def test_no_vulkan_stops_at_once(tmp_path):
    env = dict(os.environ, VK_ICD_FILENAMES="/nonexistent.json", VK_DRIVER_FILES="/nonexistent.json")
    t = time.time()
    p = _gen(tmp_path / "o", "--scenes", 1, env=env)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "no usable Vulkan device" in lines[0] and "mesa-vulkan-drivers" in lines[0]
    assert not (tmp_path / "o").exists() and time.time() - t < 60


# --- rendering --------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def two_scenes(tmp_path_factory):
    skip_without_vulkan()
    out = tmp_path_factory.mktemp("gen") / "ds"
    p = _gen(out, "--scenes", 2, "--seed", 5)
    assert p.returncode == 0, p.stderr
    return out


@needs_vulkan
def test_generated_scene_reads_back_and_is_consistent(two_scenes):
    ds = Dataset(two_scenes)
    s = ds.summary()
    assert s["scenes"] == 2 and s["frames"] in (30, 33, 36)
    for sc in ds.scenes():
        info = sc.extra["object_visibility"]
        assert len(info) == len(sc.objects)
        for vis in info:  # every object is seen somewhere, or flagged
            assert vis["visible_views"] > 0 or vis["fully_occluded"]
        assert len(sc.frames) == (15 if sc.environment == "shelf" else 18)
        fr = sc.frames[len(sc.frames) // 2]
        assert fr.color.shape == (480, 640, 3) and fr.depth.dtype == np.float32
        assert fr.cam_to_world_true is not None and not np.allclose(fr.cam_to_world, fr.cam_to_world_true)
        ws = sc.extra["workspace"]
        for _, inst in sc.posed_objects():  # the objects rest inside the recorded workspace box
            assert np.all(inst.obj_to_world[:3, 3] >= np.array(ws["min"]) - 0.01)
            assert np.all(inst.obj_to_world[:3, 3] <= np.array(ws["max"]) + 0.01)
        for g, inst in sc.posed_objects():
            vis, full = fr.mask(g), fr.mask(g, visible=False)
            assert not (vis & ~full).any()
            assert 0.0 <= inst.occlusion <= 1.0


@needs_vulkan
def test_full_masks_are_whole_silhouettes_hidden_only_by_nearer_surfaces(two_scenes):
    """Where a full mask is not visible, something nearer than the object hides it (a too-large full mask would
    reach the bin walls behind), and the scenes hold occluded objects. Pixels at the mask's edge are left out:
    non-convex objects' triangle fills include a half-pixel outline. (That full masks are complete is
    test_geometry's silhouette test.)"""
    import cv2

    import trimesh

    from shelftote.transforms import apply, inv

    ds = Dataset(two_scenes)
    occlusions = []
    for sc in ds.scenes():
        verts = {oid: np.asarray(trimesh.load(ds.model_path(oid), process=False, force="mesh").vertices) / 1000.0
                 for oid in {o.obj_id for o in sc.objects}}
        for fr in sc.frames[::3]:
            for g, inst in sc.posed_objects():
                full = fr.mask(g, visible=False)
                hidden = cv2.erode(full.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~fr.mask(g)
                if hidden.sum() < 20:
                    continue
                z_far = apply(inv(fr.cam_to_world_true) @ inst.obj_to_world, verts[inst.obj_id])[:, 2].max()
                d = fr.depth_clean[hidden]
                assert (d > 0).mean() > 0.99 and (d < z_far + 0.005).mean() > 0.98, (sc.scene_id, fr.im_id, inst.name)
        occlusions += [o.occlusion for o in sc.objects]
    assert max(occlusions) > 0.3


@needs_vulkan
def test_depth_lies_on_the_posed_model_surface(two_scenes):
    """Clean depth under each visible mask, back-projected with the true camera pose, within 1 cm of the posed
    model surface for >= 95 % of its pixels; the sensor-model depth within 1 cm for most of them."""
    import trimesh

    from shelftote.geometry import depth_to_points
    from shelftote.transforms import apply, inv

    ds = Dataset(two_scenes)
    for sc in ds.scenes():
        models = {oid: trimesh.load(ds.model_path(oid), process=False, force="mesh") for oid in {o.obj_id for o in sc.objects}}
        for fr in sc.frames[::5]:
            for g, inst in sc.posed_objects():
                m = fr.mask(g)
                if m.sum() < 50:
                    continue
                for depth, need in ((fr.depth_clean, 0.95), (fr.depth, 0.80)):
                    pts, _ = depth_to_points(depth, fr.intrinsics, m)
                    if len(pts) < 30:
                        continue
                    in_obj = apply(inv(inst.obj_to_world) @ fr.cam_to_world_true, pts) * 1000.0
                    mesh = models[inst.obj_id]
                    d = np.abs(trimesh.proximity.signed_distance(mesh, in_obj[:: max(1, len(in_obj) // 300)]))
                    assert (d < 10.0).mean() >= need, (sc.scene_id, fr.im_id, inst.name, float((d < 10).mean()))


@needs_vulkan
def test_same_seed_same_bytes_and_resume(two_scenes, tmp_path):
    # an interrupted run (killed after its first scene), resumed, equals the uninterrupted one
    out = tmp_path / "resumed"
    proc = subprocess.Popen(["generators", "run", "shelftote", "--out", str(out), "--scenes", "2", "--seed", "5"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not (out / "manifest" / "000000.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "manifest" / "000001.json").exists(), "the run finished before it could be interrupted"
    p = _gen(out, "--scenes", 2, "--seed", 5)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["skipped"] == 1 and r["generated"] == 1
    assert not list(out.glob(".tmp-*"))
    assert _tree_bytes(out) == _tree_bytes(two_scenes)
    # a flipped byte in a finished scene: that scene is made again, not kept
    f = sorted((out / "test" / "000000" / "rgb").glob("*.png"))[0]
    b = bytearray(f.read_bytes())
    b[len(b) // 2] ^= 1
    f.write_bytes(bytes(b))
    p = _gen(out, "--scenes", 2, "--seed", 5)
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["skipped"] == 1 and r["generated"] == 1
    assert _tree_bytes(out) == _tree_bytes(two_scenes)
    # a different config in the same folder is refused
    p = _gen(out, "--scenes", 2, "--seed", 6)
    assert p.returncode == 2 and "another config" in p.stderr


@needs_vulkan
def test_workers_and_ray_give_the_same_bytes(two_scenes, tmp_path):
    p = _gen(tmp_path / "w2", "--scenes", 2, "--seed", 5, "--workers", 2)
    assert p.returncode == 0, p.stderr
    assert _tree_bytes(tmp_path / "w2") == _tree_bytes(two_scenes)
    pytest.importorskip("ray")
    p = _gen(tmp_path / "ray", "--scenes", 2, "--seed", 5, "--workers", 2, "--backend", "ray")
    assert p.returncode == 0, p.stderr
    assert _tree_bytes(tmp_path / "ray") == _tree_bytes(two_scenes)


@needs_vulkan
def test_show_draws_a_generated_scene(two_scenes, tmp_path):
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "show", str(two_scenes), "0", "--out",
                        str(tmp_path / "s.png")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    from shelftote import images

    assert images.read_color(tmp_path / "s.png").shape == (480, 640, 3)


@needs_vulkan
def test_real_scans_as_objects(tmp_path):
    from tests.conftest import shared_path

    models = shared_path("apc2016", "models")
    (tmp_path / "c.yaml").write_text(f"use_scans: true\nmodels_dir: {models}\nplan: [[tote, '6+']]\n")
    p = _gen(tmp_path / "o", "--scenes", 1, "--seed", 3, "--config", tmp_path / "c.yaml")
    assert p.returncode == 0, p.stderr
    ds = Dataset(tmp_path / "o")
    info = ds.models_info
    assert sum(v["source"] == "scan" for v in info.values()) == 24
    sc = ds.scene("test", 0)
    scanned = [o for o in sc.objects if info[o.obj_id]["source"] == "scan"]
    assert scanned, "the scene should hold some of the 24 scanned products"
    fr = sc.frames[4]
    for g, inst in sc.posed_objects():
        if info[inst.obj_id]["source"] == "scan":
            assert fr.mask(g, visible=False).sum() > 0 or any(f.mask(g).sum() > 0 for f in sc.frames)


@needs_vulkan
def test_selfsup_labels_reach_f_08_on_easy_scenes(tmp_path):
    """Self-supervised labels (2D + 3D background subtraction) against the true masks, scored by the APC protocol
    through `shelftote eval`: F >= 0.8 on single boxes and bags, one shelf and one tote scene."""
    import subprocess
    import sys

    out = tmp_path / "ss"
    p = subprocess.run(["generators", "run", "selfsup", "--scenes", "2", "--seed", "1", "--split", "test",
                        "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "eval", "--task", "segmentation", "--dataset", str(out),
                        "--predictions", str(out / "predictions" / "selfsup"), "--out", str(tmp_path / "ev")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    r = json.loads((tmp_path / "ev" / "results.json").read_text())["result"]
    assert r["table"]["all"]["f_score"] >= 80.0
    assert r["table"]["shelf"]["n_objects"] == 1 and r["table"]["tote"]["n_objects"] == 1
    ds = Dataset(out)
    assert [o.obj_id for o in ds.scene("test", 0).objects] == [1] and [o.obj_id for o in ds.scene("test", 1).objects] == [1]


def test_view_cosine_and_box_muller_normals():
    from generators.cameras import REALSENSE
    from generators.sensor import standard_normal, view_cosine

    h, w = REALSENSE.height, REALSENSE.width
    facing = np.zeros((h, w, 3), np.float32)
    facing[..., 2] = -1.0  # a wall facing the camera (OpenCV axes: normal towards -z)
    c = view_cosine(facing, REALSENSE)
    # |cos| = the ray's z component: 1 at the principal point, fx / sqrt(fx^2 + dx^2 + dy^2) at a corner
    assert c[240, 320] == pytest.approx(1.0, abs=1e-5)
    assert c[0, 0] == pytest.approx(615 / np.sqrt(615 ** 2 + 319.5 ** 2 + 239.5 ** 2), abs=1e-5)
    tilted = np.zeros((h, w, 3), np.float32)
    tilted[...] = (0.36, 0.48, -0.8)
    gl = np.zeros((h, w, 4), np.float32)
    gl[...] = (0.36, -0.48, 0.8, 0.0)  # the same normal in OpenGL axes (y up, z backwards), 4 channels as SAPIEN's
    ct = view_cosine(tilted, REALSENSE)
    assert ct[240, 320] == pytest.approx(0.8, abs=2e-3)  # half a pixel off the principal point
    assert np.allclose(view_cosine(gl, REALSENSE, opengl=True), ct, atol=1e-6)
    assert not np.allclose(view_cosine(gl, REALSENSE), ct, atol=1e-3)
    z = standard_normal(np.random.default_rng(3), (480, 640))
    assert z.dtype == np.float32 and abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01
    assert abs(float(((z > 1) & (z < 2)).mean()) - 0.1359) < 0.003  # the normal's mass between 1 and 2 sigma
    assert np.array_equal(z, standard_normal(np.random.default_rng(3), (480, 640)))
