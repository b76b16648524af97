import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from shelftote.catalog import Catalog
from shelftote.convert import write_models
from shelftote.errors import InputError
from shelftote.predictions import PoseRows, read_pose_csv, write_pose_csv
from tests.helpers import shelftote_cli


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("m") / "models"
    write_models(d, Catalog(), list(range(1, 40)))
    return d


@pytest.fixture(scope="module")
def real_rows(tmp_path_factory):
    from tests.conftest import shared_path
    from shelftote.convert import convert_apc2016_predictions

    out = tmp_path_factory.mktemp("p") / "pred.csv"
    convert_apc2016_predictions(shared_path("apc2016", "evaluation", "predictions.mat"), out)
    rows, _ = read_pose_csv(out)
    return rows


def _subset(rows, keep):
    return PoseRows(*(getattr(rows, f)[keep] for f in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")))


def test_real_predictions_scored_against_perturbed_copy(real_rows, models, tmp_path):
    """GT = the original system's own estimates; estimates = GT moved by known amounts, so the accuracies
    are known exactly: every third estimate 6 cm off (translation fails), every fifth rotated 50 degrees
    about its x axis (rotation fails unless that axis is symmetric)."""
    gt = _subset(real_rows, real_rows.has_pose())
    n = len(gt)
    est_R, est_t = gt.R.copy(), gt.t_m.copy()
    moved = np.arange(n) % 3 == 0
    est_t[moved] += np.array([0.06, 0, 0])
    turned = np.arange(n) % 5 == 0
    est_R[turned] = est_R[turned] @ Rotation.from_euler("x", 50, degrees=True).as_matrix()
    est = PoseRows(gt.scene_id, gt.im_id, gt.obj_id, np.ones(n), est_R, est_t, gt.time, gt.row)
    write_pose_csv(tmp_path / "gt.csv", gt)
    write_pose_csv(tmp_path / "est.csv", est)
    p = shelftote_cli("score", "pose", "--gt", tmp_path / "gt.csv", "--pred", tmp_path / "est.csv",
             "--models-info", models / "models_info.json", "--metric", "apc16", "--errors", tmp_path / "err.csv")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    cat = Catalog()
    # duplicates of an object in a scene can swap matches when moved 6 cm; count what the rule implies
    x_sym = np.array([cat.by_id(int(o)).symmetry[0] for o in gt.obj_id])
    expect_rot = 100 * np.mean(~turned | (x_sym == 360))
    assert r["n_scored"] == n
    assert r["trans_acc"] == pytest.approx(100 * np.mean(~moved), abs=100 * 6 / n)
    assert r["rot_acc"] == pytest.approx(expect_rot, abs=100 * 6 / n)
    lines = (tmp_path / "err.csv").read_text().splitlines()
    assert lines[0] == "scene_id,im_id,obj_id,gt_index,rot_err_deg,trans_err_mm" and len(lines) == n + 1


def test_original_predictions_skip_counts(real_rows, models, tmp_path):
    gt = _subset(real_rows, real_rows.has_pose())
    write_pose_csv(tmp_path / "gt.csv", gt)
    write_pose_csv(tmp_path / "est.csv", real_rows)
    p = shelftote_cli("score", "pose", "--gt", tmp_path / "gt.csv", "--pred", tmp_path / "est.csv",
             "--models-info", models / "models_info.json")
    r = json.loads(p.stdout)
    n_nan = int((~real_rows.has_pose()).sum())
    n_low = int((real_rows.has_pose() & ~(real_rows.score > 0)).sum())
    assert r["n_no_pose"] == n_nan and r["n_low_confidence"] == n_low
    assert r["rot_acc"] == 100.0 and r["trans_acc"] == 100.0
    assert r["rot_acc_strict"] == pytest.approx(100 * r["n_scored"] / (r["n_scored"] + r["n_skipped"]))


def test_bop_score(models, tmp_path):
    I = np.eye(3)
    Rz180 = Rotation.from_euler("z", 180, degrees=True).as_matrix()
    # obj 22 (box, 180 symmetric): a flipped estimate is correct under MSSD; obj 8 (no symmetry) is not
    gt = PoseRows(np.array([0, 0]), np.array([-1, -1]), np.array([22, 8]), np.ones(2), np.stack([I, I]),
                  np.array([[0, 0, 1.0], [0.3, 0, 1.0]]), -np.ones(2), np.arange(2))
    est = PoseRows(np.array([0, 0]), np.array([-1, -1]), np.array([22, 8]), np.ones(2), np.stack([Rz180, Rz180]),
                   np.array([[0, 0, 1.0], [0.3, 0, 1.0]]), -np.ones(2), np.arange(2))
    write_pose_csv(tmp_path / "gt.csv", gt)
    write_pose_csv(tmp_path / "est.csv", est)
    p = shelftote_cli("score", "pose", "--gt", tmp_path / "gt.csv", "--pred", tmp_path / "est.csv",
             "--models-info", models / "models_info.json", "--metric", "bop", "--errors", tmp_path / "e.csv")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["ar_mssd"] == pytest.approx(0.5)
    # ADD-S looks only at shape: both stand-ins (a box, a pillow-shaped bag) are flip-symmetric; ADD is not
    assert r["add_s_recall"] == pytest.approx(1.0) and r["add_recall"] == 0.0
    # world-frame poses without images: MSSD only, so no AR; what is there says what it is of
    assert r["ar"] is None and r["ar_mspd"] is None and r["ar_vsd"] is None
    assert r["ar_of"] == ["mssd"] and r["ar_available"] == pytest.approx(0.5)
    assert "mssd_mm" in (tmp_path / "e.csv").read_text().splitlines()[0]


@pytest.mark.parametrize("line, message", [
    ("0,-1,8,1.0,1 0 0 0 1 0 0 0 1,0 0 0", "expected 7 columns"),
    ("0,-1,8,1.0,1 0 0 0 1 0 0 0,0 0 0,-1", "R must have 9 numbers"),
    ("0,-1,8,x,1 0 0 0 1 0 0 0 1,0 0 0,-1", "score has a non-numeric"),
    ("0,-1,8,1.0,2 0 0 0 1 0 0 0 1,0 0 0,-1", "not a rotation"),
    ("0,-1,99,1.0,1 0 0 0 1 0 0 0 1,0 0 0,-1", "unknown object id 99"),
    ("7,-1,8,1.0,1 0 0 0 1 0 0 0 1,0 0 0,-1", "unknown scene id 7"),
])
def test_bad_pose_rows(models, tmp_path, line, message):
    header = "scene_id,im_id,obj_id,score,R,t,time\n"
    good = "0,-1,8,1.0,1 0 0 0 1 0 0 0 1,0 0 0,-1\n"
    (tmp_path / "gt.csv").write_text(header + good)
    (tmp_path / "est.csv").write_text(header + good + line + "\n")
    args = ["score", "pose", "--gt", tmp_path / "gt.csv", "--pred", tmp_path / "est.csv",
            "--models-info", models / "models_info.json"]
    p = shelftote_cli(*args)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [p.stderr.strip()] and "est.csv, row 3" in p.stderr and message in p.stderr
    p = shelftote_cli(*args, "--lenient")
    assert p.returncode == 0 and json.loads(p.stdout)["n_bad_rows"] == 1


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="0123456789-.,e naNif\n", max_size=200))
def test_fuzz_pose_csv(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("fz") / "f.csv"
    p.write_text("scene_id,im_id,obj_id,score,R,t,time\n" + text)
    try:
        rows, _ = read_pose_csv(p)
    except InputError as e:
        assert e.row is not None and e.message
        return
    assert rows.R.shape == (len(rows), 3, 3)
    rows, problems = read_pose_csv(p, lenient=True)


def _write_png(path, a):
    import cv2

    cv2.imwrite(str(path), a)


def test_score_suction_and_grasp(tmp_path):
    lab, pred = tmp_path / "lab", tmp_path / "pred"
    lab.mkdir(); pred.mkdir()
    label = np.full((60, 80), 255, np.uint8); label[30, 40] = 128; label[5, 5] = 0
    _write_png(lab / "a.png", label)
    p = np.zeros((60, 80)); p[28:33, 38:43] = 1.0
    np.save(pred / "a.npy", p)
    r = json.loads(shelftote_cli("score", "suction", "--labels", lab, "--pred", pred).stdout)
    assert r["top1"] == 100.0 and r["counts"]["top1"] == {"tp": 1, "fp": 0}
    # grasp: 16 rotations, only rotation 3 labelled
    glab, gpred = tmp_path / "glab", tmp_path / "gpred"
    glab.mkdir(); gpred.mkdir()
    for k in range(16):
        _write_png(glab / f"h-{k:02d}.png", label if k == 3 else np.full((60, 80), 255, np.uint8))
    g = np.zeros((16, 60, 80)); g[3, 5, 5] = 1.0
    np.save(gpred / "h.npy", g)
    r = json.loads(shelftote_cli("score", "grasp", "--labels", glab, "--pred", gpred).stdout)
    assert r["top1"] == 0.0 and r["n_scored"] == 1 and r["n_skipped"] == 15
    # bad shapes / values: one line, exit 2
    np.save(pred / "a.npy", np.zeros((10, 10)))
    q = shelftote_cli("score", "suction", "--labels", lab, "--pred", pred)
    assert q.returncode == 2 and "a.npy" in q.stderr and "its label 80x60" in q.stderr and "Traceback" not in q.stderr
    np.save(pred / "a.npy", np.full((60, 80), 2.0))
    q = shelftote_cli("score", "suction", "--labels", lab, "--pred", pred)
    assert q.returncode == 2 and "[0, 1]" in q.stderr
    np.save(gpred / "h.npy", np.zeros((8, 60, 80)))
    q = shelftote_cli("score", "grasp", "--labels", glab, "--pred", gpred)
    assert q.returncode == 2 and "16xHxW" in q.stderr


def test_score_recognition(tmp_path):
    eps = [{"id": i, "split": "val" if i < 4 else "test", "candidates": list(range(1, 21)),
            "answer_index": i % 20, "query_known": i % 2 == 0} for i in range(12)]
    (tmp_path / "ep.json").write_text(json.dumps({"episodes": eps}))
    lines = ["episode_id,scores,novelty"]
    for e in eps:
        s = np.zeros(20); s[e["answer_index"] if e["id"] != 5 else 0] = 1
        lines.append(f"{e['id']},{' '.join(map(str, s))},{0.0 if e['query_known'] else 1.0}")
    (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
    p = shelftote_cli("score", "recognition", "--episodes", tmp_path / "ep.json", "--pred", tmp_path / "p.csv")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    # test episodes 4..11: episode 5 (novel) wrong -> known 4/4, novel 3/4
    assert (r["known"], r["novel"], r["mixed"]) == (100.0, 75.0, 87.5)
    assert r["kvn"] == 100.0 and r["kvn_optimistic"] == 100.0
    (tmp_path / "p.csv").write_text("episode_id,scores,novelty\n4,1 2,0\n")
    p = shelftote_cli("score", "recognition", "--episodes", tmp_path / "ep.json", "--pred", tmp_path / "p.csv")
    assert p.returncode == 2 and "row 2" in p.stderr and "expected 20 scores" in p.stderr
    # a repeated episode is refused, not silently replacing the first answer
    (tmp_path / "p.csv").write_text("\n".join(lines + [lines[6]]) + "\n")
    p = shelftote_cli("score", "recognition", "--episodes", tmp_path / "ep.json", "--pred", tmp_path / "p.csv")
    assert p.returncode == 2 and f"row {len(lines) + 1}" in p.stderr and "second row" in p.stderr, p.stderr


def test_repeated_pose_row_counted_as_getError_and_flagged(real_rows, models, tmp_path):
    """getError.m scores every prediction row against its object's nearest instance, so a repeated row counts
    twice; the original's own predictions.mat has such a pair (scene-0072's two water bottles, one pose), so
    repeats are scored, not refused, and flagged: n_beyond_instances and one note on stderr."""
    gt = _subset(real_rows, np.flatnonzero(real_rows.has_pose())[:2])
    gt = PoseRows(np.array([1, 2]), np.array([-1, -1]), gt.obj_id, np.ones(2), gt.R, gt.t_m, gt.time, gt.row)
    est_t = gt.t_m.copy()
    est_t[1] += np.array([0.06, 0, 0])  # the second estimate misses by 6 cm
    est = PoseRows(gt.scene_id, gt.im_id, gt.obj_id, np.ones(2), gt.R, est_t, gt.time, gt.row)
    write_pose_csv(tmp_path / "gt.csv", gt)
    args = ["score", "pose", "--gt", tmp_path / "gt.csv", "--models-info", models / "models_info.json"]
    write_pose_csv(tmp_path / "est.csv", est)
    once = shelftote_cli(*args, "--pred", tmp_path / "est.csv")
    assert once.returncode == 0, once.stderr
    r1 = json.loads(once.stdout)
    assert r1["trans_acc"] == 50.0 and r1["n_beyond_instances"] == 0 and "note:" not in once.stderr
    twice = est.take(np.array([0, 0, 1]))
    write_pose_csv(tmp_path / "est2.csv", twice)
    p = shelftote_cli(*args, "--pred", tmp_path / "est2.csv")
    assert p.returncode == 0, p.stderr
    r2 = json.loads(p.stdout)
    assert r2["n_scored"] == 3 and r2["trans_acc"] == pytest.approx(200 / 3)  # as getError.m counts it
    assert r2["n_beyond_instances"] == 1
    assert p.stderr.count("note:") == 1 and "est2.csv" in p.stderr and "getError.m" in p.stderr
