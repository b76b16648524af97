"""Hostile input, third round (the issue's corpus): nothing of the user's deleted, no silent wrong result, no
traceback; every numeric option checked where it enters."""

from __future__ import annotations

import json
import re
import shutil
import struct
import zlib
from pathlib import Path

import pytest

from tests.conftest import SHARED, shared_path
from tests.helpers import run_in_process as run

ROOT = Path(__file__).resolve().parents[1]


def one_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert "Traceback" not in err and lines, err
    return lines[-1]


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- no deletion of the user's inputs ------------------------------------------------------------------------------

def test_convert_overwrite_never_deletes_its_source(tmp_path, capsys):
    src = tmp_path / "ow" / "c1"
    shutil.copytree(shared_path("apc2016", "sample"), src)
    before = snapshot(src)
    for dest in (src, src / "scene-0000", src.parent, src / "scene-0000" / "inside"):
        rc, _, err = run(["convert", "apc2016", src / "scene-0000", dest, "--venue", "competition", "--overwrite"],
                         capsys)
        assert rc == 2 and "would delete" in one_line(err), (dest, err)
        assert snapshot(src) == before


def test_predict_overwrite_never_deletes_its_inputs(tmp_path, capsys):
    d = tmp_path / "ow" / "p2"
    shutil.copytree(shared_path("arc2017", "suction-demo"), d)
    (d / "mine.txt").write_text("the user's other file")
    before = snapshot(d)
    for out in (d, d.parent, d / "test-image.color.png"):
        rc, _, err = run(["predict", "--method", "suction-baseline", "--color", d / "test-image.color.png",
                          "--depth", d / "test-image.depth.png", "--out", out, "--overwrite"], capsys)
        assert rc == 2 and "would delete" in one_line(err), (out, err)
        assert snapshot(d) == before


# --- numbers checked where they enter ------------------------------------------------------------------------------

def test_no_numeric_option_without_a_checking_type():
    """Every `add_argument` with a number takes a type from shelftote.argtypes (a count >= 1, a seed, a finite
    positive rate ...): a new flag with a bare int or float fails here."""
    offenders = []
    for pkg in ("shelftote", "eval", "baselines", "generators", "annotate"):
        for p in (ROOT / pkg).rglob("*.py"):
            for i, line in enumerate(p.read_text().splitlines(), 1):
                if re.search(r"\btype=(int|float)\b", line):
                    offenders.append(f"{p.relative_to(ROOT)}:{i}")
    assert offenders == []


@pytest.mark.parametrize("argv,flag", [
    (["eval", "--task", "push-grasp", "--predictions", "x.csv", "--runs", "0"], "--runs"),
    (["eval", "--task", "push-grasp", "--predictions", "x.csv", "--max-actions", "0"], "--max-actions"),
    (["eval", "--task", "push-grasp", "--predictions", "x.csv", "--max-actions", "-5"], "--max-actions"),
    (["eval", "--task", "throw", "--predictions", "x.csv", "--steps", "0"], "--steps"),
    (["eval", "--task", "throw", "--predictions", "x.csv", "--seed", "-1"], "--seed"),
    (["predict", "--method", "suction-baseline", "--color", "c.png", "--depth", "d.png", "--out", "o",
      "--depth-scale", "0"], "--depth-scale"),
    (["predict", "--method", "suction-baseline", "--color", "c.png", "--depth", "d.png", "--out", "o",
      "--depth-scale", "-1e-4"], "--depth-scale"),
    (["predict", "--method", "suction-baseline", "--color", "c.png", "--depth", "d.png", "--out", "o",
      "--depth-scale", "nan"], "--depth-scale"),
    (["train", "push-grasp", "--method", "vpg", "--steps", "0"], "--steps"),
    (["train", "fcn-seg", "--data", "x", "--fraction", "0"], "--fraction"),
    (["train", "fcn-seg", "--data", "x", "--lr", "inf"], "--lr"),
    (["show", "ds", "-3"], "scene"),
    (["generators", "run", "shelftote", "--scenes", "0", "--seed", "0", "--out", "g"], "--scenes"),
    (["generators", "run", "affordance", "--scenes", "2", "--seed", "0", "--out", "g", "--grasp-trials", "-1"],
     "--grasp-trials"),
])
def test_bad_numbers_are_refused_by_the_parser(argv, flag, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(argv, capsys)
    assert rc == 2 and flag in err and "Traceback" not in err, err
    assert not any(tmp_path.iterdir())  # nothing written


def test_score_help_works(capsys):
    rc, out, err = run(["score", "--help"], capsys)
    assert rc == 0 and "push-grasp" in out, err
    for t in ("pose", "segmentation", "suction", "grasp", "recognition", "push-grasp", "throw"):
        rc, out, err = run(["score", t, "--help"], capsys)
        assert rc == 0, (t, err)


# --- silent wrong results ------------------------------------------------------------------------------------------

def test_a_bin_position_far_away_is_refused(tmp_path, capsys):
    cap = tmp_path / "cap"
    shutil.copytree(shared_path("arc2017", "parallel-jaw-demo"), cap)
    (cap / "bin-position.txt").write_text("1e30 1e30 1e30\n")
    rc, _, err = run(["heightmap", cap, tmp_path / "out"], capsys)
    assert rc == 2 and "bin-position.txt" in one_line(err) and "10 m" in err
    assert not (tmp_path / "out").exists()
    (cap / "bin-position.txt").write_text("5 5 5\n")  # plausible, but no point of the capture near it
    rc, _, err = run(["heightmap", cap, tmp_path / "out"], capsys)
    assert rc == 2 and "no point of the capture" in one_line(err)


def test_a_negative_release_speed_is_refused(tmp_path, capsys):
    from shelftote import tossing as T

    p = tmp_path / "throws.csv"
    T.write_throws_csv(p, [T.ThrowRow("balls", 0, "ball", True, 3, 3, -2.5, 3.0)])
    rc, _, err = run(["score", "throw", "--throws", p], capsys)
    assert rc == 2 and "row 2" in one_line(err) and "(0, 20]" in err


def test_a_nan_score_for_a_pose_is_refused(tmp_path, capsys):
    from shelftote.errors import InputError
    from shelftote.predictions import read_pose_csv

    p = tmp_path / "pred.csv"
    R = "1 0 0 0 1 0 0 0 1"
    p.write_text(f"scene_id,im_id,obj_id,score,R,t,time\n0,-1,8,nan,{R},1 2 3,-1\n")
    with pytest.raises(InputError, match="row 2.*score is NaN for a pose"):
        read_pose_csv(p)
    nan9 = " ".join(["nan"] * 9)
    p.write_text(f"scene_id,im_id,obj_id,score,R,t,time\n0,-1,8,nan,{nan9},nan nan nan,-1\n")
    assert len(read_pose_csv(p)[0].score) == 1  # no pose: NaN allowed, as before


def test_a_journal_run_cut_at_a_line_boundary_is_run_again(tmp_path):
    from eval.task_push_grasp import _journal_run, _journal_write
    from shelftote import vpg

    f = tmp_path / "000-0000.csv"
    rows = [vpg.ActionRow("test-10-obj-00", 0, k, "grasp", 0, 10, 10, True, True) for k in range(4)]
    _journal_write(f, rows, 2)
    kept, outside = _journal_run(f)
    assert [r.step for r in kept] == [0, 1, 2, 3] and outside == 2
    lines = f.read_text().splitlines(keepends=True)
    f.write_text("".join(lines[:-1]))  # one action lost, at a line boundary
    assert _journal_run(f) is None
    f.with_suffix(".sha256").write_text("junk")
    assert _journal_run(f) is None


def test_a_junk_journal_key_starts_afresh(tmp_path):
    from eval.task_push_grasp import open_journal

    d = tmp_path / "runs.partial"
    d.mkdir()
    (d / "key.json").write_text("{not json")
    (d / "000-0000.csv").write_text("stale")
    out = open_journal(tmp_path, {"method": "m"})
    assert json.loads((out / "key.json").read_text()) == {"method": "m"} and not (out / "000-0000.csv").exists()


# --- tracebacks ----------------------------------------------------------------------------------------------------

def _huge_png(path: Path) -> None:
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 100000, 100000, 8, 2, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(b"\x00" * 100)) + chunk(b"IEND", b""))


def test_a_png_claiming_a_huge_size_is_refused(tmp_path, capsys):
    d = tmp_path / "in"
    shutil.copytree(shared_path("arc2017", "suction-demo"), d)
    _huge_png(d / "huge.png")
    for flag in ("--color", "--depth"):
        args = {"--color": d / "test-image.color.png", "--depth": d / "test-image.depth.png", flag: d / "huge.png"}
        rc, _, err = run(["predict", "--method", "suction-baseline", "--color", args["--color"], "--depth",
                          args["--depth"], "--out", tmp_path / "o"], capsys)
        assert rc == 2 and "huge.png" in one_line(err) and "100000 x 100000" in err, err
    assert not (tmp_path / "o").exists()


def test_convert_names_an_unknown_or_undecodable_object(tmp_path, capsys):
    for k, (old, new) in enumerate(((b"creativity_chenille_stems", b"no_such_thing"), (b"creativity", b"creat\xffvity"))):
        src = tmp_path / f"s{k}"
        shutil.copytree(shared_path("apc2016", "sample"), src)
        p = src / "scene-0000" / "cam.info.txt"
        p.write_bytes(p.read_bytes().replace(old, new))
        rc, _, err = run(["convert", "apc2016", src / "scene-0000", tmp_path / f"out{k}", "--venue", "competition"],
                         capsys)
        line = one_line(err)
        assert rc == 2 and "cam.info.txt, row 3: unknown object" in line, err
        assert not (tmp_path / f"out{k}" / "dataset_info.json").exists()


@pytest.mark.parametrize("content,what", [({"config": {}, "state": {}}, "do not fit the network"), ([1, 2, 3], "not a shelftote checkpoint"),
                                          ({"method": "x"}, "not a shelftote checkpoint")])
def test_a_damaged_checkpoint_is_one_line(tmp_path, capsys, content, what):
    torch = pytest.importorskip("torch")
    ck = tmp_path / "model.pt"
    torch.save(content, ck)
    from baselines.affordance_fcn import SuctionFcn
    from shelftote.errors import InputError

    with pytest.raises(InputError, match=what) as e:
        SuctionFcn(ck)._loaded()
    assert "model.pt" in str(e.value)


def test_a_registry_that_is_not_text_is_one_line(tmp_path, capsys, monkeypatch):
    (tmp_path / "reg.json").write_bytes(b"\xff\xfe garbage")
    monkeypatch.setenv("SHELFTOTE_REGISTRY", str(tmp_path / "reg.json"))
    rc, _, err = run(["download", "--list"], capsys)
    assert rc == 2 and "reg.json" in one_line(err)
    (tmp_path / "reg.json").write_text('{"datasets": [{"name": "x"}]}')
    rc, _, err = run(["download", "--list"], capsys)
    assert rc == 2 and "reg.json" in one_line(err) and "missing key" in err


def test_a_generator_config_of_the_wrong_type_is_one_line(tmp_path, capsys):
    (tmp_path / "c.yaml").write_text("clutter: 5\n")
    rc, _, err = run(["generators", "run", "shelftote", "--scenes", "1", "--seed", "0", "--out", tmp_path / "g",
                      "--config", tmp_path / "c.yaml"], capsys)
    assert rc == 2 and "c.yaml" in one_line(err) and "clutter" in err


@pytest.mark.parametrize("damage,what", [("inf", "must be finite"), ("nonint", "not a non-negative integer"),
                                         ("ply", "not a readable mesh"), ("noenv", "environment"),
                                         ("noobjects", "objects")])
def test_a_damaged_dataset_through_show_and_eval_is_one_line(tmp_path, capsys, damage, what):
    from tests.test_eval_harness import _tiny_dataset

    ds = _tiny_dataset(tmp_path)
    scene = ds / "test" / "000000"
    cams = json.loads((scene / "scene_camera.json").read_text())
    info = json.loads((scene / "scene_info.json").read_text())
    if damage == "inf":
        cams["0"]["cam_K"][0] = float("inf")
    elif damage == "nonint":
        cams["x"] = cams.pop("0")
    elif damage == "ply":
        sorted((ds / "models").glob("obj_*.ply"))[0].write_bytes(b"ply\nformat garbage\n" + b"\0" * 50)
    elif damage == "noenv":
        info.pop("environment")
    else:
        info.pop("objects")
    (scene / "scene_camera.json").write_text(json.dumps(cams))
    (scene / "scene_info.json").write_text(json.dumps(info))
    for argv in (["show", ds, 0, "--out", tmp_path / "s.png"],
                 ["eval", "--task", "pose", "--dataset", ds, "--method", "pose-icp-gtseg", "--no-bop"]):
        rc, _, err = run(argv, capsys)
        assert rc == 2 and what in one_line(err), (argv[0], err)
    assert not (tmp_path / "s.png").exists()


@pytest.mark.parametrize("task", ["pose", "segmentation"])
def test_a_method_that_raises_is_named_with_its_scene(tmp_path, capsys, task):
    from tests.test_eval_harness import _tiny_dataset

    ds = _tiny_dataset(tmp_path)
    (tmp_path / "m.py").write_text(f"class Boom:\n    task = {task!r}\n    name = 'boom'\n"
                                   "    def predict(self, *a):\n        raise RuntimeError('kaput')\n")
    rc, _, err = run(["eval", "--task", task, "--dataset", ds, "--method", tmp_path / "m.py"], capsys)
    assert rc == 2 and one_line(err) == "shelftote: method 'boom', scene 0: predict failed: RuntimeError: kaput", err


def test_the_config_is_checked_before_the_render_probe(tmp_path, capsys, monkeypatch):
    import shelftote.doctor

    monkeypatch.setattr(shelftote.doctor, "vulkan_status", lambda: (False, "no device here"))
    (tmp_path / "c.yaml").write_text("no_such_key: 1\n")
    rc, _, err = run(["generators", "run", "shelftote", "--scenes", "1", "--seed", "0", "--out", tmp_path / "g",
                      "--config", tmp_path / "c.yaml"], capsys)
    assert rc == 2 and "no_such_key" in one_line(err) and "Vulkan" not in err
    (tmp_path / "c.yaml").write_text("scenes: 1\n")
    rc, _, err = run(["generators", "run", "shelftote", "--seed", "0", "--out", tmp_path / "g",
                      "--config", tmp_path / "c.yaml"], capsys)
    assert rc == 2 and "Vulkan" in one_line(err)  # a valid config: then the probe speaks


def test_the_front_end_is_served_only_as_pinned(tmp_path):
    from annotate import frontend

    version, integrity = frontend.pinned()
    assert version in frontend.FILE_SHA256  # a new pin needs its files' hashes too
    copy = tmp_path / "three"
    shutil.copytree(frontend.find(), copy)
    assert frontend.installed(copy) == version
    js = copy / "build" / "three.module.js"
    js.write_bytes(js.read_bytes() + b"\n// edited after installation\n")
    assert frontend.installed(copy) is None
    with pytest.raises(ValueError, match="must be sha512"):
        frontend._check(b"data", "md5-" + integrity.split("-", 1)[1])


def test_a_full_disk_is_one_line_and_leaves_no_part(tmp_path, capsys, monkeypatch):
    import errno
    import os

    from tests.test_eval_harness import METHOD_FILE, _tiny_dataset

    ds = _tiny_dataset(tmp_path)
    (tmp_path / "m.py").write_text(METHOD_FILE)
    monkeypatch.setenv("SHIFTED_GT_DATASET", str(ds))
    real = os.fdopen

    class Full:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.f.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    def fdopen(fd, *a, **k):
        f = real(fd, *a, **k)
        return Full(f) if ".predictions.csv." in os.readlink(f"/proc/self/fd/{fd}") else f

    monkeypatch.setattr(os, "fdopen", fdopen)
    rc, _, err = run(["eval", "--task", "pose", "--dataset", ds, "--method", tmp_path / "m.py", "--no-bop",
                      "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "no space left on device" in one_line(err), err
    assert not (tmp_path / "o" / "predictions.csv").exists()
    assert not [p for p in (tmp_path / "o").glob(".*partial*")] if (tmp_path / "o").exists() else True


def test_a_scene_mid_save_is_refused_by_its_readers(tmp_path, capsys):
    from tests.test_eval_harness import _tiny_dataset

    ds = _tiny_dataset(tmp_path)
    j = ds / "test" / "000000" / "annotations" / "journal.json"
    j.parent.mkdir()
    info = (ds / "test" / "000000" / "scene_info.json").read_text()
    j.write_text(json.dumps({"scene_info.json": info.replace('"objects"', '"saved": true, "objects"', 1)}))
    for argv in (["info", ds], ["show", ds, 0, "--out", tmp_path / "s.png"],
                 ["eval", "--task", "pose", "--dataset", ds, "--method", "pose-icp-gtseg", "--no-bop"]):
        rc, _, err = run(argv, capsys)
        assert rc == 2 and "annotation save of this scene is unfinished" in one_line(err), (argv[0], err)
    from annotate.server import App

    App(ds)  # the annotator finishes the save at its start, and the scene reads again
    rc, _, err = run(["info", ds], capsys)
    assert rc == 0 and not j.exists(), err
    assert json.loads((ds / "test" / "000000" / "scene_info.json").read_text())["saved"] is True


def test_push_grasp_takes_the_download_folder_and_leaves_nothing_when_it_fails(tmp_path, capsys):
    dl = tmp_path / "vpg2018"
    shutil.copytree(shared_path("vpg2018"), dl / "raw")
    from eval.task_push_grasp import vpg_data

    assert vpg_data(dl) == dl / "raw" and vpg_data(dl / "raw") == dl / "raw"
    (tmp_path / "m.py").write_text("class Bad:\n    task = 'push-grasp'\n    def reset(self, c): pass\n"
                                   "    def act(self, o): raise RuntimeError('no')\n    def observe(self, t): pass\n")
    rc, _, err = run(["eval", "--task", "push-grasp", "--dataset", dl, "--method", tmp_path / "m.py", "--runs", 1,
                      "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "act failed: RuntimeError: no" in one_line(err)
    assert not (tmp_path / "o").exists()  # no runs.partial left behind, and the folder made for it removed
    rc, _, err = run(["eval", "--task", "push-grasp", "--dataset", tmp_path, "--method", tmp_path / "m.py"], capsys)
    assert rc == 2 and "holds no vpg2018 data" in one_line(err)


def test_predictions_for_a_folder_converted_on_its_own_name_the_download_route(tmp_path, capsys):
    rc, _, err = run(["convert", "apc2016", shared_path("apc2016", "sample", "scene-0000"), tmp_path / "ds",
                      "--venue", "competition"], capsys)
    assert rc == 0, err
    rc, _, err = run(["convert", "apc2016-predictions", shared_path("apc2016", "evaluation", "predictions.mat"),
                      tmp_path / "p.csv", "--dataset", tmp_path / "ds"], capsys)
    assert rc == 2 and "shelftote download apc2016-sample" in one_line(err)


# --- the options the flag matrix listed as gaps (tests/test_flag_matrix.py) ----------------------------------------

GAP_CASES = {  # option -> (argv with {file} = an existing file, {tmp} = the test's folder; what the line says)
    **{f"generators run {g} --out": (["generators", "run", g, "--out", "{file}", *extra], "is a file, not a folder")
       for g, extra in (("products", ["--objects", "1"]), ("affordance", ["--scenes", "1"]),
                        ("selfsup", ["--scenes", "1"]), ("shelftote", ["--scenes", "1"]))},
    **{f"generators run {g} --ray-address": (["generators", "run", g, "--out", "{tmp}/o", "--backend", "ray",
                                              "--ray-address", "127.0.0.1:1", *extra],
                                             "--ray-address 127.0.0.1:1: no Ray cluster answers there")
       for g, extra in (("products", ["--objects", "1"]), ("affordance", ["--scenes", "1"]),
                        ("selfsup", ["--scenes", "1"]), ("shelftote", ["--scenes", "1"]))},
    "generators run products --episodes": (["generators", "run", "products", "--out", "{tmp}/o", "--episodes", "1,2"],
                                           "--episodes must be three counts"),
    "generators run products --objects": (["generators", "run", "products", "--out", "{tmp}/o", "--objects", "x"],
                                          "--objects integers"),
    **{f"generators run {g} --split": (["generators", "run", g, "--out", "{tmp}/o", "--scenes", "1", "--split", "../x"],
                                       "a split is a plain name") for g in ("shelftote", "selfsup")},
    "eval[*] --split": (["eval", "--task", "segmentation", "--method", "fcn-seg-color", "--split", "../x"],
                        "a split is a plain name"),
    "train fcn-seg --split": (["train", "fcn-seg", "--data", "{tmp}", "--split", "a/b"], "a split is a plain name"),
    "train recognition --variants": (["train", "recognition", "--data", "{tmp}", "--variants", ",,", "--out", "{tmp}/m"],
                                     "--variants names none"),
    "train recognition --data": (["train", "recognition", "--data", "{tmp}", "--out", "{tmp}/m"], "objects.json"),
    "train push-grasp --out": (["train", "push-grasp", "--method", "vpg", "--steps", "1", "--out", "{file}"],
                               "{file}: is a file, not a folder"),
    "train throw --out": (["train", "throw", "--method", "physics-only", "--steps", "1", "--out", "{file}"],
                          "{file}: is a file, not a folder"),
    "train fcn-seg --data": (["train", "fcn-seg", "--data", "{tmp}", "--out", "{tmp}/m"], "not a shelftote dataset"),
    "train suction-fcn --data": (["train", "suction-fcn", "--data", "{tmp}", "--out", "{tmp}/m"], "{tmp}"),
    "train grasp-fcn --data": (["train", "grasp-fcn", "--data", "{tmp}", "--out", "{tmp}/m"], "{tmp}"),
    "eval[throw] --objects": (["eval", "--task", "throw", "--method", "physics-only", "--objects", "nosuch",
                               "--out", "{tmp}/e"], "--objects takes balls, cubes"),
    # a training folder that cannot be made is said before any data is read or step trained
    **{f"train {w} --out": (["train", w, "--data", "{tmp}", "--out", "{file}/sub"], "{file}: is a file, not a folder")
       for w in ("fcn-seg", "suction-fcn", "grasp-fcn", "recognition")},
    "generators run affordance --config": (["generators", "run", "affordance", "--out", "{tmp}/o", "--config", "{file}"],
                                           "expected a mapping of config keys"),
    "generators run selfsup --objects": (["generators", "run", "selfsup", "--out", "{tmp}/o", "--objects", "99"],
                                         "unknown object id 99"),
    **{f"predict --background-{k}": (["predict", "--method", "suction-baseline", "--color", "{arc}/test-image.color.png",
                                      "--depth", "{arc}/test-image.depth.png", "--background-color",
                                      "{file}" if k == "color" else "{arc}/test-background.color.png",
                                      "--background-depth", "{file}" if k == "depth" else "{arc}/test-background.depth.png",
                                      "--out", "{tmp}/p"], "{file}: not a readable image") for k in ("color", "depth")},
    **{f"predict --heightmap-{k}": (["predict", "--method", "grasp-baseline", "--heightmap-color", "{file}",
                                     "--heightmap-depth", "{file}", "--out", "{tmp}/p"], "{file}: not a readable image")
       for k in ("color", "depth")},
    "predict --query": (["predict", "--method", "recog-nn", "--query", "{file}", "--products", "{tmp}",
                         "--out", "{tmp}/p"], "no product folders with images"),
    "predict --products": (["predict", "--method", "recog-nn", "--query", "{arc}/test-image.color.png",
                            "--products", "{file}", "--out", "{tmp}/p"], "{file}: products folder not found"),
    "score segmentation --dataset": (["score", "segmentation", "--dataset", "{file}", "--pred", "{tmp}"],
                                     "{file}: dataset folder not found"),
    "shelftote convert --models": (["convert", "apc2016", "{apc}", "{tmp}/c", "--models", "{file}"],
                                   "{file}: models folder not found"),
    **{f"shelftote convert --{k}": (["convert", "apc2016", "{apc}", "{tmp}/c", f"--{k}", "{file}"],
                                    "{file}: not a readable MATLAB .mat file") for k in ("labels", "objects")},
    "shelftote convert --calibration": (["convert", "apc2016", "{apc}", "{tmp}/c", "--calibration", "{file}"],
                                        "{file}, row 1: non-numeric value"),
    "shelftote convert --dataset": (["convert", "apc2016-predictions", "{apc}/../evaluation/predictions.mat",
                                     "{tmp}/p.csv", "--dataset", "{file}"], "{file}: dataset folder not found"),
    "annotate --host": (["annotate", "{dataset}", "--host", "999.999.1.1"], "cannot listen on 999.999.1.1"),
}


@pytest.mark.parametrize("option", sorted(GAP_CASES))
def test_a_hostile_value_of_each_former_gap_is_one_line(option, tmp_path, capsys):
    if option.startswith("generators") or "throw" in option or "push-grasp" in option:
        pytest.importorskip("sapien")
    if "--ray-address" in option:
        pytest.importorskip("ray")
    (tmp_path / "afile").write_text("not a folder")
    argv, what = GAP_CASES[option]
    if any("{apc}" in a for a in argv):
        shared_path("apc2016", "sample")
    if any("{arc}" in a for a in argv):
        shared_path("arc2017", "suction-demo")
    if any("{dataset}" in a for a in argv):  # a small canonical dataset
        from shelftote import bop
        from shelftote.atomic import atomic_dir
        from shelftote.catalog import Catalog
        from shelftote.convert import write_models
        from tests.helpers import tiny_scene

        with atomic_dir(tmp_path / "ds") as t:
            bop.write_scene(t / "test" / "000000", tiny_scene())
            write_models(t / "models", Catalog(), [8, 22, 29])
            bop.write_dataset_info(t, "tiny", ["test"])

    def fill(text: str) -> str:
        return (text.replace("{file}", str(tmp_path / "afile")).replace("{tmp}", str(tmp_path))
                .replace("{apc}", str(SHARED / "apc2016" / "sample")).replace("{arc}", str(SHARED / "arc2017" / "suction-demo"))
                .replace("{dataset}", str(tmp_path / "ds")))

    before = snapshot(tmp_path)
    rc, _, err = run([fill(a) for a in argv], capsys)
    assert rc == 2 and fill(what) in one_line(err), (option, err)
    assert (tmp_path / "afile").read_text() == "not a folder"  # what was there is untouched
    if "--out" in option or "--data" in option:
        assert {k: v for k, v in snapshot(tmp_path).items() if k in before} == before


def _tiny_pose_dataset(tmp_path):
    from shelftote import bop
    from shelftote.atomic import atomic_dir
    from shelftote.catalog import Catalog
    from shelftote.convert import write_models
    from tests.helpers import tiny_scene

    with atomic_dir(tmp_path / "ds") as t:
        bop.write_scene(t / "test" / "000000", tiny_scene())
        write_models(t / "models", Catalog(), [8, 22, 29])
        bop.write_dataset_info(t, "tiny", ["test"])
    (tmp_path / "p.csv").write_text("scene_id,im_id,obj_id,score,R,t,time\n0,-1,8,0.9,1 0 0 0 1 0 0 0 1,0 0 500,-1\n")
    return tmp_path / "ds", tmp_path / "p.csv"


def test_export_bop_results_names_stay_inside_out_and_are_said(tmp_path, capsys):
    """--method ../x and --dataset-name x-y cannot put the file outside --out or break bop_toolkit's parser: the
    names are made safe and a note says what bop_toolkit will read; a file as --out is one line."""
    ds, pred = _tiny_pose_dataset(tmp_path)
    rc, out, err = run(["export-bop-results", pred, "--dataset", ds, "--method", "../x", "--dataset-name", "x-y",
                        "--out", tmp_path / "o"], capsys)
    assert rc == 0 and out.strip() == str(tmp_path / "o" / "x_xy-test.csv")
    assert "method is named 'x'" in err and "dataset as 'xy'" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "o", "p.csv"]
    (tmp_path / "afile").write_text("keep")
    rc, _, err = run(["export-bop-results", pred, "--dataset", ds, "--out", tmp_path / "afile"], capsys)
    assert rc == 2 and "afile: is a file, not a folder" in one_line(err)
    assert (tmp_path / "afile").read_text() == "keep"


def test_score_pose_refuses_intrinsics_that_are_no_camera_matrix(tmp_path, capsys):
    """An all-zero (or NaN) --intrinsics gave MSPD recall 0 with exit 0; it is now one line."""
    ds, _ = _tiny_pose_dataset(tmp_path)
    gt = tmp_path / "g.csv"
    gt.write_text("scene_id,im_id,obj_id,score,R,t,time\n0,0,8,0.9,1 0 0 0 1 0 0 0 1,0 0 500,-1\n")
    for text, what in (("0 0 0\n0 0 0\n0 0 0\n", "not a camera matrix"), ("1 0 0\n0 1 0\n0 0 nan\n", "finite")):
        (tmp_path / "k.txt").write_text(text)
        rc, _, err = run(["score", "pose", "--gt", gt, "--pred", gt, "--models-info", ds / "models" / "models_info.json",
                          "--metric", "bop", "--intrinsics", tmp_path / "k.txt"], capsys)
        assert rc == 2 and what in one_line(err)


def test_score_segmentation_names_a_prediction_folder_without_thresholds(tmp_path, capsys):
    ds, _ = _tiny_pose_dataset(tmp_path)
    (tmp_path / "afile").write_text("x")
    for pred in (tmp_path / "afile", tmp_path):
        rc, _, err = run(["score", "segmentation", "--dataset", ds, "--pred", pred], capsys)
        assert rc == 2 and "thresholds.json: file not found" in one_line(err)
