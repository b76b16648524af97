"""A table-driven corpus of hostile inputs over the file readers and CLI entry points (issue 17): for each, exit
code 2 with one line on stderr that names the file, no traceback, nothing written outside the output folder
and no output that looks complete. Commands run in-process (shelftote.cli.main) for speed."""

import json
from pathlib import Path

import numpy as np
import pytest

from shelftote.cli import main

from tests.conftest import shared_path

NON_UTF8 = b"\xff\xfe\x00garbage\x80\x81"
POSE_HEADER = "scene_id,im_id,obj_id,score,R,t,time"
EYE = "1 0 0 0 1 0 0 0 1"


def run(argv, capsys):
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:  # argparse: usage errors
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line(err: str, name: str) -> bool:
    lines = [x for x in err.strip().splitlines() if x.strip()]
    return len(lines) == 1 and name in lines[0] and "Traceback" not in err


def pose_csv(rows):
    return POSE_HEADER + "\n" + "\n".join(rows) + "\n"


GOOD_POSE = f"0,-1,8,0.9,{EYE},100 0 500,-1"
POSE_CASES = {
    "empty": b"",
    "non-utf8": NON_UTF8,
    "header": b"a,b,c\n",
    "columns": pose_csv(["0,-1,8,0.9"]).encode(),
    "partly-nan-R": pose_csv(["0,-1,8,0.9,nan 0 0 0 1 0 0 0 1,100 0 500,-1"]).encode(),
    "R-not-rotation": pose_csv(["0,-1,8,0.9,2 0 0 0 2 0 0 0 2,100 0 500,-1"]).encode(),
    "R-8-numbers": pose_csv(["0,-1,8,0.9,1 0 0 0 1 0 0 0,100 0 500,-1"]).encode(),
    "huge-id": pose_csv([f"0,-1,{10 ** 30},0.9,{EYE},100 0 500,-1"]).encode(),
    "negative-scene": pose_csv([f"-3,-1,8,0.9,{EYE},100 0 500,-1"]).encode(),
    "text-score": pose_csv([f"0,-1,8,high,{EYE},100 0 500,-1"]).encode(),
    "inf-t": pose_csv([f"0,-1,8,0.9,{EYE},inf 0 500,-1"]).encode(),
}


@pytest.fixture(scope="module")
def models_info(tmp_path_factory):
    from shelftote.catalog import Catalog
    from shelftote.convert import write_models

    d = tmp_path_factory.mktemp("models") / "models"
    write_models(d, Catalog(), [8])
    return d / "models_info.json"


@pytest.mark.parametrize("case", sorted(POSE_CASES))
def test_score_pose_predictions(case, models_info, tmp_path, capsys):
    gt = tmp_path / "gt.csv"
    gt.write_text(pose_csv([GOOD_POSE]))
    pred = tmp_path / f"{case}.csv"
    pred.write_bytes(POSE_CASES[case])
    common = ["--metric", "apc16", "--models-info", models_info]
    rc, _, err = run(["score", "pose", "--gt", gt, "--pred", pred, *common], capsys)
    assert rc == 2 and one_line(err, str(pred)), err
    # the same bytes as ground truth: refused, naming one of the two files (a prediction for a scene that the
    # broken ground truth lacks is the prediction file's fault)
    rc, _, err = run(["score", "pose", "--gt", pred, "--pred", gt, *common], capsys)
    assert rc == 2 and (one_line(err, str(pred)) or one_line(err, str(gt))), err


def test_nan_pose_is_a_methods_no_pose(models_info, tmp_path, capsys):
    gt = tmp_path / "gt.csv"
    gt.write_text(pose_csv([GOOD_POSE]))
    pred = tmp_path / "p.csv"
    pred.write_text(pose_csv([f"0,-1,8,0.9,{' '.join(['nan'] * 9)},nan nan nan,-1"]))
    rc, out, err = run(["score", "pose", "--gt", gt, "--pred", pred, "--metric", "apc16", "--models-info",
                        models_info], capsys)
    assert rc == 0, err
    assert json.loads(out)["rot_acc_strict"] == 0.0


JSON_CASES = {"non-utf8": NON_UTF8, "list": b"[]", "string": b'"x"', "number": b"1", "empty": b"",
              "truncated": b'{"episodes": [', "missing": b"{}", "wrong-type": b'{"episodes": 5}',
              "bad-episode": b'{"episodes": [{"id": "zero"}]}',
              "huge-id": json.dumps({"episodes": [{"id": 10 ** 30, "split": "test", "candidates": [1],
                                                   "answer_index": 0, "query_known": True}]}).encode()}


@pytest.mark.parametrize("case", sorted(JSON_CASES))
def test_score_recognition_episodes(case, tmp_path, capsys):
    ep = tmp_path / f"{case}.json"
    ep.write_bytes(JSON_CASES[case])
    pred = tmp_path / "p.csv"
    pred.write_text("episode_id,scores,novelty\n0,1,0\n")
    rc, _, err = run(["score", "recognition", "--episodes", ep, "--pred", pred], capsys)
    assert rc == 2 and one_line(err, str(ep)), err


NPY_CASES = {"empty": lambda p: np.save(p, np.zeros(0)), "complex": lambda p: np.save(p, np.ones((8, 8), complex)),
             "wrong-shape": lambda p: np.save(p, np.ones((3, 3))), "not-npy": lambda p: p.write_bytes(b"garbage"),
             "nan": lambda p: np.save(p, np.full((8, 8), np.nan)), "object": lambda p: np.save(p, np.array([{}, 1]),
                                                                                             allow_pickle=True)}


@pytest.mark.parametrize("case", sorted(NPY_CASES))
def test_score_suction_predictions(case, tmp_path, capsys):
    from shelftote import images

    labels, pred = tmp_path / "labels", tmp_path / "pred"
    labels.mkdir()
    pred.mkdir()
    lab = np.full((8, 8), 255, np.uint8)
    lab[2:4, 2:4] = 128
    images.write_png(labels / "000000.png", lab)
    NPY_CASES[case](pred / "000000.npy")
    rc, _, err = run(["score", "suction", "--labels", labels, "--pred", pred], capsys)
    assert rc == 2 and one_line(err, "000000.npy"), err


GARBAGE_FILES = {"empty": b"", "garbage": b"\x00\x01garbage" * 10, "non-utf8": NON_UTF8}


@pytest.mark.parametrize("case", sorted(GARBAGE_FILES))
def test_convert_predictions_mat(case, tmp_path, capsys):
    src = tmp_path / "predictions.mat"
    src.write_bytes(GARBAGE_FILES[case])
    out = tmp_path / "out.csv"
    rc, _, err = run(["convert", "apc2016-predictions", src, out], capsys)
    assert rc == 2 and one_line(err, str(src)), err
    assert not out.exists()


def test_convert_truncated_real_mat(tmp_path, capsys):
    data = shared_path("apc2016", "evaluation", "predictions.mat").read_bytes()
    src = tmp_path / "predictions.mat"
    src.write_bytes(data[: len(data) // 3])
    rc, _, err = run(["convert", "apc2016-predictions", src, tmp_path / "out.csv"], capsys)
    assert rc == 2 and one_line(err, str(src)), err


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from shelftote import bop
    from shelftote.atomic import atomic_dir
    from tests.helpers import tiny_scene

    root = tmp_path_factory.mktemp("ds") / "ds"
    with atomic_dir(root) as tmp:
        bop.write_scene(tmp / "test" / "000000", tiny_scene(0))
        bop.write_dataset_info(tmp, "tiny", ["test"])
    return root


@pytest.mark.parametrize("case", ["non-utf8", "list", "truncated", "missing-keys"])
def test_info_on_broken_dataset_files(case, dataset, tmp_path, capsys):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset, root)
    bad = {"non-utf8": NON_UTF8, "list": b"[]", "truncated": b'{"objects": [', "missing-keys": b"{}"}[case]
    (root / "test" / "000000" / "scene_info.json").write_bytes(bad)
    rc, _, err = run(["info", root], capsys)
    assert rc == 2 and one_line(err, "scene_info.json"), err
    (root / "dataset_info.json").write_bytes(bad)
    rc, _, err = run(["info", root], capsys)
    assert rc == 2 and one_line(err, "dataset_info.json"), err


def test_unusable_output_paths(dataset, models_info, tmp_path, capsys):
    gt = tmp_path / "gt.csv"
    gt.write_text(pose_csv([GOOD_POSE]))
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for argv, name in (
            (["score", "pose", "--gt", gt, "--pred", gt, "--metric", "apc16", "--models-info", models_info,
              "--errors", a_file / "e.csv"], "e.csv"),
            (["show", dataset, "0", "--out", a_file / "x.png"], "x.png"),
            (["download", "apc2016-sample", "--dest", a_file], str(a_file))):
        rc, _, err = run(argv, capsys)
        assert rc == 2 and one_line(err, name), (argv, err)
    assert a_file.read_text() == "x"


def test_bad_numbers_on_the_command_line(capsys):
    for argv in (["download", "apc2016-sample", "--timeout", "-5"], ["annotate", ".", "--port", "99999"]):
        rc, _, err = run(argv, capsys)
        assert rc == 2 and "Traceback" not in err, (argv, err)


def test_generator_out_that_is_a_file(tmp_path, capsys):
    pytest.importorskip("sapien")
    from generators.cli import main as generators_main

    a_file = tmp_path / "file"
    a_file.write_text("x")
    for argv in (["run", "affordance", "--scenes", "1", "--seed", "0", "--out", a_file],
                 ["run", "shelftote", "--scenes", "1", "--seed", "0", "--out", a_file / "sub"]):
        try:
            rc = generators_main([str(x) for x in argv])
        except SystemExit as e:
            rc = e.code
        err = capsys.readouterr().err
        assert rc == 2 and one_line(err, str(a_file)), (argv, err)
    assert a_file.read_text() == "x"


def test_eval_on_an_empty_split_says_so(dataset, tmp_path, capsys):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset, root)
    shutil.rmtree(root / "test" / "000000")
    rc, _, err = run(["eval", "--task", "pose", "--dataset", root, "--method", "pose-icp-gtseg"], capsys)
    assert rc == 2 and one_line(err, str(root)) and "no scenes" in err, err


def test_capture_files_misnamed_and_plain_folder_mirror(tmp_path, capsys):
    import shutil

    cap = tmp_path / "cap"
    shutil.copytree(shared_path("arc2017", "parallel-jaw-demo"), cap)
    shutil.copy(cap / "input-0.color.png", cap / "input-x.color.png")
    rc, _, err = run(["heightmap", cap, tmp_path / "hm"], capsys)
    assert rc == 2 and one_line(err, "input-x.color.png"), err
    for mirror, msg in ((tmp_path / "nowhere", "mirror folder not found"), ("ftp://host/x", "only http")):
        rc, _, err = run(["download", "apc2016-sample", "--dest", tmp_path / "d", "--mirror", mirror], capsys)
        assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1, err


def test_plain_folder_mirror_downloads(tmp_path, capsys):
    mirror = tmp_path / "mirror"
    (mirror / "vpg2018").mkdir(parents=True)
    import shutil

    src = shared_path("vpg2018")
    for p in src.rglob("*"):
        if p.is_file():
            q = mirror / "vpg2018" / p.relative_to(src)
            q.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(p, q)
    rc, out, err = run(["download", "vpg2018", "--dest", tmp_path / "d", "--mirror", mirror], capsys)
    assert rc == 0, err
    assert Path(out.strip()) == tmp_path / "d" / "vpg2018" / "raw"
    assert len(list((tmp_path / "d" / "vpg2018" / "raw" / "test-cases").glob("*.txt"))) == 11


@pytest.mark.parametrize("case", ["garbage", "truncated"])
def test_convert_with_damaged_scans(case, tmp_path, capsys):
    import shutil

    models = tmp_path / "models"
    shutil.copytree(shared_path("apc2016", "models"), models)
    for p in (models / "objects").glob("*.ply"):
        data = p.read_bytes()
        p.write_bytes(b"ply\ngarbage\x00\x01" if case == "garbage" else data[: len(data) // 50])
    src = tmp_path / "src"
    shutil.copytree(shared_path("apc2016", "sample", "scene-0000"), src / "scene-0000")
    rc, _, err = run(["convert", "apc2016", src, tmp_path / "out", "--models", models, "--venue", "competition"],
                     capsys)
    assert rc == 2 and one_line(err, ".ply"), err
    assert not (tmp_path / "out" / "dataset_info.json").exists()
