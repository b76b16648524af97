import numpy as np
import pytest

from shelftote import apc2016, images
from shelftote.bop import Dataset
from shelftote.catalog import Catalog, read_object_names_mat
from shelftote.convert import convert_apc2016, convert_apc2016_predictions
from shelftote.errors import InputError
from shelftote.predictions import read_pose_csv
from tests.helpers import shelftote_cli


def _cam_info_mats(path):
    rows = [np.array(l.split(), float) for l in open(path) if l.strip() and not l.startswith("#")]
    return np.array(rows[0:3]), np.array(rows[14:]).reshape(-1, 4, 4)


def test_catalog_order_matches_original():
    from tests.conftest import shared_path

    names = read_object_names_mat(shared_path("apc2016", "evaluation", "objectNames.mat"))
    assert Catalog().names() == names
    assert len(names) == 39


def test_depth_decoding_formula_by_hand():
    # 1 m = 10000 deci-mm = 0b0010011100010000; rotated left by 3 bits on disk: 0b0011100010000001 = 14465,
    # which the formula ((d << 13) | (d >> 3)) & 0xFFFF turns back: (1 << 13) | (14465 >> 3) = 8192 + 1808
    stored = np.array([[14465]], dtype=np.uint16)
    assert images.decode_apc2016_depth(stored)[0, 0] == pytest.approx(1.0)
    d = np.array([[0.0, 0.09, 1.8, 6.5535]], np.float32)
    assert np.allclose(images.decode_apc2016_depth(images.encode_apc2016_depth(d)), d, atol=1e-4)


def test_real_scene_import(sample_scene):
    scene = apc2016.read_scene(sample_scene, 0, Catalog(), venue="office", calibration=False)
    assert len(scene.frames) == 15
    assert [o.name for o in scene.objects] == ["creativity_chenille_stems", "i_am_a_bunny_book",
                                               "kleenex_tissue_box", "laugh_out_loud_joke_book"]
    assert scene.environment == "shelf" and scene.bin_id == "B"
    K, poses = _cam_info_mats(sample_scene / "cam.info.txt")
    for fr in scene.frames:
        assert np.allclose(fr.intrinsics.K, K)
        assert np.allclose(fr.cam_to_world, poses[fr.im_id])
    raw = images.read_uint16(sample_scene / "frame-000007.depth.png").astype(np.uint32)
    expected = (((raw << 13) | (raw >> 3)) & 0xFFFF) / 10000.0
    depth = scene.frames[7].depth
    assert depth.dtype == np.float32
    assert np.allclose(depth, expected, atol=1e-6)
    assert depth[depth > 0].min() == pytest.approx(0.0899, abs=1e-4) and depth.max() == pytest.approx(1.7999, abs=1e-4)
    label = scene.frames[7].label
    assert set(np.unique(label)) == {0, 8, 19, 22, 24}


def test_calibrated_poses_follow_loadcalib(sample_scene):
    scene = apc2016.read_scene(sample_scene, 0, Catalog(), venue="office")
    assert scene.extra["camera_poses"] == "calibrated" and scene.extra["calibration_pivot"] == 7
    _, recorded = _cam_info_mats(sample_scene / "cam.info.txt")
    _, cam_to_pivot = apc2016.parse_calibration(sample_scene.parent / "calibration" / "shelf" / "cam.poses.B.txt")
    for fr in scene.frames:
        assert np.allclose(fr.cam_to_world, recorded[7] @ cam_to_pivot[fr.im_id])
    # the kinematic poses are within a few cm of the calibrated ones
    gaps = [np.linalg.norm(fr.cam_to_world[:3, 3] - recorded[fr.im_id][:3, 3]) for fr in scene.frames]
    assert max(gaps) < 0.05 and gaps[7] == 0


def test_convert_real_scene_reads_back(sample_scene, models_dir, tmp_path):
    dest = tmp_path / "ds"
    r = convert_apc2016(sample_scene, dest, models_dir=models_dir, venue="office")
    assert r["frames"] == 15
    ds = Dataset(dest)
    s = ds.summary()
    assert (s["scenes"], s["frames"], s["objects"]) == (1, 15, 4)
    scene = ds.scene("test", 0)
    orig = apc2016.read_scene(sample_scene, 0, Catalog(), venue="office")
    for a, b in zip(scene.frames, orig.frames):
        assert np.allclose(a.cam_to_world, b.cam_to_world, atol=1e-9)
        assert np.allclose(a.intrinsics.K, b.intrinsics.K)
    assert np.array_equal(scene.frames[3].depth, orig.frames[3].depth)
    assert np.array_equal(scene.frames[3].color, orig.frames[3].color)
    assert np.array_equal(scene.frames[3].label, orig.frames[3].label)
    info = ds.models_info
    assert info[8]["source"] == "scan" and info[22]["source"] == "procedural"
    assert info[8]["apc16_symmetry"] == [0, 0, 0]
    # the original system's confidence maps travel as a prediction folder
    conf = dest / "predictions" / "apc2016-fcn" / "test" / "000000" / "000007_000022.png"
    assert np.array_equal(images.read_uint16(conf),
                          images.read_uint16(sample_scene / "masks" / "frame-000007.kleenex_tissue_box.mask.png"))


def test_predictions_mat_to_csv(tmp_path):
    from tests.conftest import shared_path

    mat = shared_path("apc2016", "evaluation", "predictions.mat")
    out = tmp_path / "pred.csv"
    r = convert_apc2016_predictions(mat, out)
    assert (r["predictions"], r["scenes"]) == (2178, 452)
    rows, problems = read_pose_csv(out)
    assert len(rows) == 2178 and not problems
    assert (rows.im_id == -1).all()
    entries = apc2016.read_predictions_mat(mat, Catalog())
    T = entries[0]["obj_to_world"]
    assert np.allclose(rows.R[0], T[:3, :3], atol=1e-12) and np.allclose(rows.t_m[0], T[:3, 3], atol=1e-12)
    assert rows.score[0] == pytest.approx(0.97485421)


# --- bad input: one line, exit 2 --------------------------------------------------------------------------

def _copy_scene(src, dst, n_frames=15):
    import shutil

    dst.mkdir()
    shutil.copy(src / "cam.info.txt", dst / "cam.info.txt")
    for k in range(n_frames):
        for kind in ("color", "depth"):
            shutil.copy(src / f"frame-{k:06d}.{kind}.png", dst / f"frame-{k:06d}.{kind}.png")
    return dst


@pytest.mark.parametrize("mutate, message", [
    (lambda lines: lines[:-3], "4 rows per frame"),
    (lambda lines: [l.replace("6.15195190e+02", "abc") for l in lines], "non-numeric"),
    (lambda lines: [l.replace(" 4.35946526e-01", " 9.35946526e-01", 1) for l in lines], "not a rigid transform"),
])
def test_bad_cam_info(sample_scene, tmp_path, mutate, message):
    d = _copy_scene(sample_scene, tmp_path / "s")
    lines = (d / "cam.info.txt").read_text().splitlines()
    (d / "cam.info.txt").write_text("\n".join(mutate(lines)) + "\n")
    with pytest.raises(InputError, match=message):
        apc2016.parse_cam_info(d / "cam.info.txt")
    p = shelftote_cli("convert", "apc2016", d, tmp_path / "out", "--venue", "office")
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "cam.info.txt" in p.stderr and message in p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out*"))


def test_bad_depth_png(sample_scene, tmp_path):
    import cv2

    d = _copy_scene(sample_scene, tmp_path / "s")
    cv2.imwrite(str(d / "frame-000004.depth.png"), np.zeros((10, 10), np.uint16))
    p = shelftote_cli("convert", "apc2016", d, tmp_path / "out", "--venue", "office", "--no-calibration")
    assert p.returncode == 2 and "frame-000004.depth.png" in p.stderr and "10x10" in p.stderr
    cv2.imwrite(str(d / "frame-000004.depth.png"), np.zeros((480, 640), np.uint8))
    p = shelftote_cli("convert", "apc2016", d, tmp_path / "out", "--venue", "office", "--no-calibration")
    assert p.returncode == 2 and "16-bit" in p.stderr
    assert not (tmp_path / "out").exists()
    import shutil

    shutil.copy(sample_scene / "frame-000004.depth.png", d / "frame-000004.depth.png")
    (d / "frame-000009.color.png").unlink()
    p = shelftote_cli("convert", "apc2016", d, tmp_path / "out", "--venue", "office", "--no-calibration")
    assert p.returncode == 2 and "frame-000009.color.png: file not found" in p.stderr


def test_cli_convert_info_show(sample_scene, tmp_path):
    p = shelftote_cli("convert", "apc2016", sample_scene, tmp_path / "ds", "--venue", "office")
    assert p.returncode == 0, p.stderr
    p = shelftote_cli("info", tmp_path / "ds", "--json")
    import json

    s = json.loads(p.stdout)
    assert (s["scenes"], s["frames"], s["objects"]) == (1, 15, 4)
    p = shelftote_cli("show", tmp_path / "ds", 0, "--frame", 7, "--out", tmp_path / "f.png")
    assert p.returncode == 0, p.stderr
    img = images.read_color(tmp_path / "f.png")
    assert img.shape == (480, 640, 3)


def test_a_copy_of_the_registered_sample_converts_under_its_benchmark_name(sample_scene, tmp_path):
    """The shared sample folder (or its one scene) converted directly gets the venue and benchmark scene name the
    download route gives it, so the original system's predictions.mat rows match it."""
    from tests.conftest import shared_path

    for src, dest in ((sample_scene.parent, tmp_path / "a"), (sample_scene, tmp_path / "b")):
        p = shelftote_cli("convert", "apc2016", src, dest)
        assert p.returncode == 0, p.stderr
        assert "registered dataset apc2016-sample" in p.stderr
        sc = Dataset(dest).scene("test", 0)
        assert sc.name == "warehouse/competition/shelf/scene-0006" and sc.venue == "competition"
    p = shelftote_cli("convert", "apc2016-predictions", shared_path("apc2016", "evaluation", "predictions.mat"),
                      tmp_path / "pred.csv", "--dataset", tmp_path / "a")
    assert p.returncode == 0, p.stderr
    est, _ = read_pose_csv(tmp_path / "pred.csv")
    assert len(est) == 4  # the scene's four objects
