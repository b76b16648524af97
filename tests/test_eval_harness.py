import json

import pytest

from shelftote import bop
from shelftote.atomic import atomic_dir
from shelftote.catalog import Catalog
from shelftote.convert import convert_apc2016, write_models
from tests.helpers import shelftote_cli, tiny_scene


def test_segmentation_reproduces_the_original_evaluator(sample_scene, tmp_path):
    """The sample scene is warehouse/competition/shelf/scene-0006 of the benchmark; the original runEval.m
    stored its per-object segmentation precision and recall in predictions.mat. Scoring the original system's
    own confidence maps against the scene's labels with our protocol must give the same numbers."""
    from tests.conftest import shared_path
    from shelftote.apc2016 import read_predictions_mat

    ds = tmp_path / "ds"
    convert_apc2016(sample_scene, ds, venue="competition")
    p = shelftote_cli("eval", "--task", "segmentation", "--dataset", ds, "--predictions", ds / "predictions" / "apc2016-fcn",
             "--out", tmp_path / "ev")
    assert p.returncode == 0, p.stderr
    res = json.loads((tmp_path / "ev" / "results.json").read_text())["result"]
    entries = read_predictions_mat(shared_path("apc2016", "evaluation", "predictions.mat"), Catalog())
    orig = {e["obj_id"]: e for e in entries if e["scene"] == "warehouse/competition/shelf/scene-0006"}
    assert sorted(orig) == sorted(int(k) for k in res["per_object"])
    for oid, e in orig.items():
        ours = res["per_object"][str(oid)]
        assert ours["precision"] / 100 == pytest.approx(e["segm_precision"], abs=2e-4)
        assert ours["recall"] / 100 == pytest.approx(e["segm_recall"], abs=2e-4)
    assert res["table"]["cptn"]["f_score"] == pytest.approx(res["table"]["all"]["f_score"])
    assert res["table"]["office"]["n_objects"] == 0
    html = (tmp_path / "ev" / "report.html").read_text()
    assert "data:image/png;base64," in html and "thesis: color" in html


def _tiny_dataset(tmp_path):
    root = tmp_path / "tiny"
    scenes = [tiny_scene(0, environment="shelf", venue="office"), tiny_scene(1, environment="tote", venue="warehouse", seed=1)]
    with atomic_dir(root) as tmp:
        for sc in scenes:
            bop.write_scene(tmp / "test" / f"{sc.scene_id:06d}", sc)
        write_models(tmp / "models", Catalog(), [8, 22, 29])
        bop.write_dataset_info(tmp, "tiny", ["test"])
    return root


METHOD_FILE = '''
import os
import numpy as np
from shelftote.bop import Dataset

class Shifted:
    """Test method: the ground-truth pose of each posed object (read from the dataset on disk: the harness
    hides it from methods), shifted along x by 3 cm for object 22 and by 8 cm for object 8."""
    task = "pose"
    name = "shifted-gt"

    def predict(self, scene, models):
        assert all(o.obj_to_world is None for o in scene.objects), "the harness must hide ground truth"
        truth = Dataset(os.environ["SHIFTED_GT_DATASET"]).scene(scene.split, scene.scene_id)
        out = []
        for o in truth.objects:
            if o.obj_to_world is None:
                continue
            T = o.obj_to_world.copy()
            T[0, 3] += 0.03 if o.obj_id == 22 else 0.08
            out.append((o.obj_id, T, 0.9))
        return out
'''


def test_pose_eval_with_a_method_file(tmp_path):
    ds = _tiny_dataset(tmp_path)
    import os

    (tmp_path / "m.py").write_text(METHOD_FILE)
    env = dict(os.environ, SHIFTED_GT_DATASET=str(ds))
    p = shelftote_cli("eval", "--task", "pose", "--dataset", ds, "--method", tmp_path / "m.py", "--out", tmp_path / "o", env=env)
    assert p.returncode == 0, p.stderr
    assert "shifted-gt (rot.)" in p.stdout and "thesis: Full (rot.)" in p.stdout
    r = json.loads((tmp_path / "o" / "results.json").read_text())["result"]
    t = r["table"]
    assert t["all"]["rot_acc"] == 100.0 and t["all"]["trans_acc"] == 50.0
    assert t["office"]["n_scored"] == 2 and t["warehouse"]["n_scored"] == 2 and t["tote"]["n_scored"] == 2
    # occlusion: obj 22 is 10 % occluded, obj 8 30 %
    assert t["occl_5_30"]["trans_acc"] == 100.0 and t["occl_gt30"]["trans_acc"] == 0.0
    assert r["per_object"]["22"]["trans_acc"] == 100.0
    assert r["bop"]["ar_mssd"] > 0
    # the written predictions re-score to the same numbers
    p2 = shelftote_cli("eval", "--task", "pose", "--dataset", ds, "--predictions", tmp_path / "o" / "predictions.csv", "--no-bop")
    assert p2.returncode == 0 and "predictions.csv (trans.)" in p2.stdout


def test_eval_bad_method(tmp_path):
    ds = _tiny_dataset(tmp_path)
    (tmp_path / "bad.py").write_text("raise RuntimeError('nope')\n")
    p = shelftote_cli("eval", "--task", "pose", "--dataset", ds, "--method", tmp_path / "bad.py")
    assert p.returncode == 2 and "importing it failed: RuntimeError: nope" in p.stderr
    p = shelftote_cli("eval", "--task", "segmentation", "--dataset", ds, "--method", tmp_path / "nothere.py")
    assert p.returncode == 2
    p = shelftote_cli("eval", "--task", "pose", "--dataset", ds, "--method", "no-such-method")
    assert p.returncode == 2 and "unknown method" in p.stderr


SEG_METHOD = '''
import numpy as np

class FromLabels:
    """Test method: confidence 1 on the label image, except the top row of every object, which it misses."""
    task = "segmentation"

    def predict(self, scene):
        conf = {}
        for fr in scene.frames:
            lab = fr.label
            conf[fr.im_id] = {}
            for o in scene.objects:
                m = (lab == o.obj_id).astype(float)
                rows = np.nonzero(m.any(axis=1))[0]
                if len(rows):
                    m[rows[0]] = 0
                conf[fr.im_id][o.obj_id] = m
        return conf, {o.obj_id: 0.5 for o in scene.objects}
'''


def test_segmentation_eval_with_a_method(tmp_path):
    ds = _tiny_dataset(tmp_path)
    (tmp_path / "s.py").write_text(SEG_METHOD)
    p = shelftote_cli("eval", "--task", "segmentation", "--dataset", ds, "--method", tmp_path / "s.py", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    r = json.loads((tmp_path / "o" / "results.json").read_text())["result"]
    # label blocks are 10 rows high (150 px for obj 22, 100 px for obj 8): tp < 200 -> undefined everywhere
    assert r["table"]["all"]["n_defined"] == 0
    assert r["pixel"]["precision"] == 100.0 and r["pixel"]["recall"] == pytest.approx(90.0)
    assert (tmp_path / "o" / "predictions" / "thresholds.json").is_file()
    assert r["coco"]["ap"] > 0


def test_pycocotools_on_the_exported_coco_files_gives_evals_ap(tmp_path):
    """coco_gt.json and coco_results.json are what eval scored: COCOeval on them alone gives its AP."""
    import contextlib
    import io

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    ds = _tiny_dataset(tmp_path)
    (tmp_path / "s.py").write_text(SEG_METHOD)
    p = shelftote_cli("eval", "--task", "segmentation", "--dataset", ds, "--method", tmp_path / "s.py", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    r = json.loads((tmp_path / "o" / "results.json").read_text())["result"]["coco"]
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(tmp_path / "o" / "coco_gt.json"))
        ev = COCOeval(gt, gt.loadRes(str(tmp_path / "o" / "coco_results.json")), "segm")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    assert 100 * ev.stats[0] == pytest.approx(r["ap"], abs=1e-9) and 0 < r["ap"] < 100
    assert 100 * ev.stats[8] == pytest.approx(r["ar100"], abs=1e-9)
    assert {(im["scene_id"], im["im_id"]) for im in gt.dataset["images"]} == {(0, 0), (0, 1), (1, 0), (1, 1)}


SUCTION_METHOD = '''
import numpy as np

class Brightness:
    """Test method: suction affordance = normalised brightness."""
    task = "suction"

    def predict(self, sample):
        g = sample["color"].mean(axis=2)
        return g / 255.0
'''


def test_suction_and_grasp_eval_on_arc_layout(tmp_path):
    from tests.arc_fixtures import tiny_suction_tree

    root = tiny_suction_tree(tmp_path / "suction")
    (tmp_path / "m.py").write_text(SUCTION_METHOD)
    p = shelftote_cli("eval", "--task", "suction", "--dataset", root, "--method", tmp_path / "m.py", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    r = json.loads((tmp_path / "o" / "results.json").read_text())["result"]
    # smoothed square peaks at its centre pixel (24, 34) in both images: Top-1 = 1 TP + 1 FP
    assert r["top1"] == 50.0 and r["counts"]["top1"] == {"tp": 1, "fp": 1}
    assert sorted(p.name for p in (tmp_path / "o" / "predictions").iterdir()) == ["s0.npy", "s1.npy"]
    p = shelftote_cli("eval", "--task", "suction", "--dataset", root, "--predictions", tmp_path / "o" / "predictions")
    assert p.returncode == 0 and "thesis: ConvNet" in p.stdout


def test_several_methods_share_one_table(tmp_path):
    import os

    ds = _tiny_dataset(tmp_path)
    (tmp_path / "m.py").write_text(METHOD_FILE)
    env = dict(os.environ, SHIFTED_GT_DATASET=str(ds))
    p = shelftote_cli("eval", "--task", "pose", "--dataset", ds, "--method", f"{tmp_path / 'm.py'},pose-icp-gtseg", "--no-bop",
             "--out", tmp_path / "o", env=env)
    assert p.returncode == 0, p.stderr
    assert "shifted-gt (rot.)" in p.stdout and "pose-icp-gtseg (rot.)" in p.stdout
    assert p.stdout.count("thesis: Full (rot.)") == 1
    assert (tmp_path / "o" / "shifted-gt" / "results.json").is_file()
    assert (tmp_path / "o" / "pose-icp-gtseg" / "predictions.csv").is_file()


def test_methods_see_no_ground_truth():
    from eval.task_pose import without_ground_truth

    sc = tiny_scene()
    sc.extra.update(workspace={"min": [0, 0, 0], "max": [1, 1, 1]}, object_visibility=[1, 2, 3])
    for fr in sc.frames:
        fr.cam_to_world_true = fr.cam_to_world.copy()
    v = without_ground_truth(sc)
    assert all(o.obj_to_world is None and o.occlusion is None for o in v.objects)
    assert [o.obj_id for o in v.objects] == [o.obj_id for o in sc.objects]  # the task lists the objects
    assert all(fr.label is None and not fr.mask_sources and fr.cam_to_world_true is None for fr in v.frames)
    assert v.extra == {"workspace": {"min": [0, 0, 0], "max": [1, 1, 1]}}
    assert all(fr.label is not None for fr in without_ground_truth(sc, keep_labels=True).frames)
    assert sc.objects[0].obj_to_world is not None  # the original is untouched
