"""The real Shelf&Tote benchmark end to end: scene names, ground truth from labels.mat / objects.mat, masks
rendered from the scans, resumable conversion, and the original evaluator's numbers on a fixture benchmark."""

import json

import numpy as np
import pytest

from shelftote import apc2016, bop, images
from shelftote.catalog import Catalog
from shelftote.convert import convert_apc2016, convert_apc2016_predictions
from shelftote.errors import InputError
from shelftote.transforms import inv
from tests.apc_fixtures import DUP_NAME, SAMPLE_NAME, benchmark_tree, cells
from tests.conftest import SHARED, shared_path
from tests.helpers import shelftote_cli


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    shared_path("apc2016", "sample")
    root = tmp_path_factory.mktemp("bench") / "benchmark"
    facts = benchmark_tree(root, SHARED)
    return root, facts


@pytest.fixture(scope="module")
def converted(bench, tmp_path_factory):
    root, facts = bench
    dest = tmp_path_factory.mktemp("conv") / "ds"
    r = convert_apc2016(root, dest, models_dir=SHARED / "apc2016" / "models")
    return dest, r, facts


def test_sample_download_is_named_as_in_the_benchmark_and_its_predictions_convert(tmp_path):
    """`download apc2016-sample` gives the scene its benchmark name, so the original system's 4 predictions for it
    in predictions.mat convert (the other 2,174 are left out and counted), and `show --predictions` draws them."""
    import shutil

    mirror = tmp_path / "mirror"
    shutil.copytree(shared_path("apc2016", "sample"), mirror / "apc2016-sample")
    p = shelftote_cli("download", "apc2016-sample", "--dest", tmp_path / "data", "--mirror", f"file://{mirror}")
    assert p.returncode == 0, p.stderr
    ds_root = tmp_path / "data" / "apc2016-sample" / "canonical"
    scene = bop.Dataset(ds_root).scene("test", 0)
    assert scene.name == SAMPLE_NAME
    p = shelftote_cli("convert", "apc2016-predictions", shared_path("apc2016", "evaluation", "predictions.mat"),
                      tmp_path / "pred.csv", "--dataset", ds_root)
    assert p.returncode == 0, p.stderr
    assert "converted 4 predictions over 1 scenes" in p.stdout and "left out 2174 predictions of 451 scenes" in p.stdout
    rows = (tmp_path / "pred.csv").read_text().splitlines()
    assert len(rows) == 5 and all(r.startswith("0,-1,") for r in rows[1:])
    p = shelftote_cli("show", ds_root, 0, "--frame", 7, "--predictions", tmp_path / "pred.csv", "--out", tmp_path / "s.png")
    assert p.returncode == 0, p.stderr
    assert images.read_color(tmp_path / "s.png").shape == (480, 640, 3)


def test_predicted_chenille_stems_scan_lands_on_the_object_in_view_7(sample_scene, models_dir):
    """The original system's pose for the chenille stems, applied to their pre-scanned point cloud and projected
    with the calibrated pose of view 7, lands on the stems as the scene's segmentation labels draw them."""
    from shelftote.geometry import project
    from shelftote.meshing import read_scan
    from shelftote.transforms import apply
    from tests.apc_fixtures import sample_predictions

    scene = apc2016.read_scene(sample_scene, 0, Catalog(), venue="competition")
    fr = scene.frames[7]
    T = next(e["obj_to_world"] for e in sample_predictions(SHARED) if e["obj_id"] == 8)
    pts, _ = read_scan(models_dir / "objects" / "creativity_chenille_stems.ply")
    uv, z = project(apply(inv(fr.cam_to_world) @ T, pts), fr.intrinsics)
    u, v = np.round(uv).astype(int).T
    inside = (z > 0) & (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
    assert inside.mean() > 0.95
    on_stems = fr.label[v[inside], u[inside]] == 8
    assert on_stems.mean() > 0.7, on_stems.mean()


def test_ground_truth_reads_back_as_the_fixture(converted):
    dest, r, facts = converted
    assert (r["scenes"], r["posed"]) == (2, 9) and not r["label_scenes_not_found"]
    ds = bop.Dataset(dest)
    by_name = {sc.name: sc for sc in ds.scenes("test")}
    assert set(by_name) == {SAMPLE_NAME, DUP_NAME}
    for name, labels in facts["gt"].items():
        sc = by_name[name]
        posed = [inst for _, inst in sc.posed_objects()]
        # instances in the cam.info.txt list's order; duplicates take their labels in labels.mat order
        left = list(labels)
        expected = [left.pop(next(i for i, lab in enumerate(left) if lab[0] == o.name)) for o in posed]
        assert not left and len(posed) == len(sc.objects)
        for inst, (_, T, occ) in zip(posed, expected):
            assert np.allclose(inst.obj_to_world, T, atol=1e-12)
            assert inst.occlusion == pytest.approx(np.nanmean(occ) / 100.0)
        gt = bop.read_scene_gt(ds.scene_dir("test", sc.scene_id))
        for fr in sc.frames:
            for g, (_, T, _) in enumerate(expected):
                assert np.allclose(gt[fr.im_id][g]["obj_to_cam"], inv(fr.cam_to_world) @ T, atol=1e-6)
    bunny = by_name[SAMPLE_NAME].objects[1]
    assert bunny.name == "i_am_a_bunny_book" and bunny.occlusion == pytest.approx(0.15)  # nanmean of [10, NaN, 20]
    info = ds.models_info
    assert info[24]["apc16_symmetry"] == [0, 0, 0] and "symmetries_discrete" not in info[24]  # objects.mat's
    assert info[22]["apc16_symmetry"] == [180, 180, 180] and len(info[22]["symmetries_discrete"]) == 3
    assert info[19]["deformable"] is True and info[19]["properties_source"] == "objects.mat"
    assert json.loads((dest / "dataset_info.json").read_text())["ground_truth"]["labels"] == "labels.mat"


def test_masks_rendered_from_the_scans(converted):
    """Only the chenille stems have a scan among the four: they get a full mask (the posed model) and a
    visible one (where the view's segm label shows them, inside the full mask), and scene_gt_info counts the same
    visible pixels as that mask; the others, one of each object, get a visible mask from the labels alone and no
    full one, recorded in scene_gt_info as nothing rendered; scene_info says which each got."""
    dest, _, _ = converted
    ds = bop.Dataset(dest)
    sc = next(s for s in ds.scenes("test") if s.name == SAMPLE_NAME)
    d = ds.scene_dir("test", sc.scene_id)
    infos = json.loads((d / "scene_gt_info.json").read_text())
    assert sc.extra["mask_sources"] == {"0": "scan", "1": "segm", "2": "segm", "3": "segm"}
    ids = [o.obj_id for o in sc.objects if o.obj_to_world is not None]
    n_vis = 0
    for fr in sc.frames:
        full = images.read_uint8(d / "mask" / f"{fr.im_id:06d}_000000.png") > 0
        vis = images.read_uint8(d / "mask_visib" / f"{fr.im_id:06d}_000000.png") > 0
        assert np.array_equal(vis, full & (fr.label == 8))
        n_vis += vis.sum()
        e = infos[str(fr.im_id)][0]  # BOP's definitions: the whole model, also where it leaves the image
        assert e["px_count_all"] >= full.sum() and e["px_count_all"] > 0
        assert e["px_count_visib"] == vis.sum() and e["visib_fract"] == pytest.approx(vis.sum() / e["px_count_all"])
        assert e["bbox_visib"] == (bop.bbox(vis) if vis.any() else [-1, -1, -1, -1])
        for g in (1, 2, 3):
            assert infos[str(fr.im_id)][g]["px_count_all"] == 0  # no scan: not rendered
            assert not (d / "mask" / f"{fr.im_id:06d}_{g:06d}.png").exists()
            seen = images.read_uint8(d / "mask_visib" / f"{fr.im_id:06d}_{g:06d}.png") > 0
            assert np.array_equal(seen, fr.label == ids[g])
    assert n_vis > 15 * 3000  # the stems are seen in every view
    dup = next(s for s in ds.scenes("test") if s.name == DUP_NAME)  # two tissue boxes, no scan: the labels
    kleenex = [g for g, o in dup.posed_objects() if o.name == "kleenex_tissue_box"]  # cannot tell them apart
    assert len(kleenex) == 2 and all(dup.extra["mask_sources"][str(g)] == "none" for g in kleenex)


def test_rescoring_gives_the_hand_computed_accuracies(converted, bench, tmp_path):
    """getError.m's rules by hand on the fixture (errors: mean of the three absolute ZYX Euler angles of
    R_pred^T R_gt after the per-axis symmetry rule; < 15 degrees, < 5 cm):
      sample scene: chenille 10 deg about z (3.3) and 3 cm: both right; bunny book 50 deg about x (16.7) and
      6 cm: both wrong; tissue box 170 deg about z, z symmetric (10 -> 3.3): right, 0 cm: right; joke book
      170 deg about z, objects.mat removes its symmetry (56.7): wrong, 4.9 cm: right.
      duplicate scene: chenille exact: right/right; bunny no pose and joke book confidence 0: skipped; the
      tissue box estimate at the sample's pose matches the nearer label (1 cm, 30 deg about x, x symmetric:
      mean 10): right/right; the second estimate sits on the other label: right/right.
    Rotation 5/7, translation 6/7; strict (skipped rows as failures) 5/9 and 6/9."""
    dest, _, _ = converted
    root, _ = bench
    pred = tmp_path / "pred.csv"
    r = convert_apc2016_predictions(root / "predictions.mat", pred, dataset=dest)
    assert r["predictions"] == 9 and r["left_out"] == {"predictions": 0, "scenes": 0}
    p = shelftote_cli("score", "pose", "--gt", dest, "--pred", pred, "--metric", "apc16")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert (s["n_scored"], s["n_no_pose"], s["n_low_confidence"]) == (7, 1, 1)
    assert s["rot_acc"] == pytest.approx(100 * 5 / 7) and s["trans_acc"] == pytest.approx(100 * 6 / 7)
    assert s["rot_acc_strict"] == pytest.approx(100 * 5 / 9) and s["trans_acc_strict"] == pytest.approx(100 * 6 / 9)
    p = shelftote_cli("eval", "--task", "pose", "--dataset", dest, "--predictions", pred, "--out", tmp_path / "ev")
    assert p.returncode == 0, p.stderr
    t = json.loads((tmp_path / "ev" / "results.json").read_text())["result"]["table"]
    assert t["all"]["rot_acc"] == pytest.approx(100 * 5 / 7)
    assert (t["cptn"]["rot_acc"], t["cptn"]["trans_acc"]) == (50.0, 75.0)
    assert (t["office"]["rot_acc"], t["office"]["trans_acc"]) == (100.0, 100.0)
    # occlusion of the matched label: < 5 %: chenille x2, joke book, tissue box at 1 %; 5-30 %: the bunny book
    # (15 %); >= 30 %: the tissue boxes at 45 % and 35 %
    assert (t["occl_lt5"]["rot_acc"], t["occl_lt5"]["trans_acc"]) == (75.0, 100.0)
    assert (t["occl_5_30"]["n_scored"], t["occl_5_30"]["rot_acc"]) == (1, 0.0)
    assert (t["occl_gt30"]["n_scored"], t["occl_gt30"]["rot_acc"]) == (2, 100.0)
    # deformable: the chenille stems (catalogue) and the bunny book (objects.mat's flag)
    assert t["deformable"]["n_scored"] == 3 and t["deformable"]["rot_acc"] == pytest.approx(200 / 3)


def test_interrupted_conversion_resumes_scene_by_scene(bench, tmp_path, monkeypatch):
    root, _ = bench
    full = tmp_path / "full"
    convert_apc2016(root, full)
    calls = []
    real = bop.write_scene

    def dies_on_second(scene_dir, scene, threads=2, renderer=None):
        calls.append(scene.scene_id)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real(scene_dir, scene, threads, renderer)

    monkeypatch.setattr(bop, "write_scene", dies_on_second)
    dest = tmp_path / "ds"
    with pytest.raises(KeyboardInterrupt):
        convert_apc2016(root, dest)
    assert (dest / "test" / "000000" / "scene_info.json").is_file() and not (dest / "test" / "000001").exists()
    assert not (dest / "dataset_info.json").exists()
    monkeypatch.setattr(bop, "write_scene", real)
    p = shelftote_cli("info", dest)
    assert p.returncode == 2 and "interrupted conversion" in p.stderr
    first = (dest / "test" / "000000" / "scene_gt.json").stat().st_mtime_ns
    calls.clear()
    p = shelftote_cli("convert", "apc2016", root, dest)  # the same command again: resumes
    assert p.returncode == 0, p.stderr
    assert (dest / "test" / "000000" / "scene_gt.json").stat().st_mtime_ns == first
    assert not list(dest.rglob("*.partial")) and not (dest / ".convert.json").exists()
    for f in sorted(full.rglob("*")):
        if f.is_file() and f.name != "dataset_info.json":  # which names the folder
            assert f.read_bytes() == (dest / f.relative_to(full)).read_bytes(), f
    p = shelftote_cli("convert", "apc2016", root, dest)
    assert p.returncode == 2 and "already exists" in p.stderr


def test_without_labels_the_scenes_import_without_ground_truth(sample_scene, tmp_path):
    p = shelftote_cli("convert", "apc2016", sample_scene, tmp_path / "ds", "--venue", "office")
    assert p.returncode == 0 and "no labels.mat found" in p.stdout
    p = shelftote_cli("info", tmp_path / "ds")
    assert p.returncode == 0 and "ground truth: none (converted without labels.mat)" in p.stdout


@pytest.mark.parametrize("kind, mutate, message", [
    ("labels", lambda e: {"labels_wrong": cells(e)}, "holds no variable 'labels'"),
    ("labels", lambda e: {"labels": cells([{k: v for k, v in x.items() if k != "objectPose"} for x in e])},
     "labels{1} has no field 'objectPose'"),
    ("labels", lambda e: {"labels": cells([{**x, "objectPose": np.eye(3)} for x in e])},
     "labels{1} field 'objectPose' must be a 4x4 numeric matrix, got float64 with shape 3x3"),
    ("labels", lambda e: {"labels": cells(e[:2] + [{**e[2], "objectName": "unicorn"}])},
     "labels{3} names an unknown object 'unicorn'"),
    ("labels", lambda e: {"labels": cells(e[:1] + [{**e[1], "occlusion": 150.0}])},
     "labels{2} occlusion must be a percentage"),
    ("objects", lambda e: {"objects": cells(e[:5])}, "'objects' has 5 cells, expected 39"),
    ("objects", lambda e: {"objects": cells(e[:3] + [{**e[3], "ySymmetry": 45.0}] + e[4:])},
     "objects{4} symmetries must be 0, 90, 180 or 360"),
])
def test_bad_mat_files_get_one_line_and_exit_2(bench, tmp_path, kind, mutate, message):
    import shutil

    import scipy.io

    root, _ = bench
    tree = tmp_path / "benchmark"
    shutil.copytree(root, tree)
    m = scipy.io.loadmat(str(tree / f"{kind}.mat"), simplify_cells=True)
    entries = list(m[kind])
    scipy.io.savemat(str(tree / f"{kind}.mat"), mutate(entries))
    p = shelftote_cli("convert", "apc2016", tree, tmp_path / "out")
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and f"{kind}.mat" in p.stderr and message in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "out").exists()


def test_garbage_mat_file(bench, tmp_path):
    (tmp_path / "labels.mat").write_bytes(b"MATLAB 5.0 MAT-file, truncated")
    with pytest.raises(InputError, match="not a readable MATLAB .mat file"):
        apc2016.read_labels_mat(tmp_path / "labels.mat", Catalog())
