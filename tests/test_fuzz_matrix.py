"""Every file a CLI entry point reads, damaged in each generic way (issue 17's fuzz suite, the systematic half;
tests/test_fuzz.py has the format-specific cases): missing, empty, garbage bytes (not UTF-8), a folder where a
file is expected, and, for binary formats, the first half of a valid file. For each: exit code 2, one line on
stderr that names the file, no traceback, and nothing written where the output was to go.

Each entry is set up with valid inputs first, and the valid run is itself checked to succeed, so that a case
fails for its damage and not for its set-up."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from shelftote.cli import main
from tests.conftest import shared_path
from tests.helpers import run_in_process as run

BINARY = {".png", ".mat", ".npy", ".ply"}
DAMAGES = ["missing", "empty", "garbage", "folder", "half"]
GARBAGE = b"\xff\xfe\x00\x80garbage\x81\x82" * 7


def damage(path: Path, how: str) -> None:
    data = path.read_bytes() if path.is_file() else b""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    if how == "empty":
        path.write_bytes(b"")
    elif how == "garbage":
        path.write_bytes(GARBAGE)
    elif how == "folder":
        path.mkdir()
    elif how == "half":
        path.write_bytes(data[: len(data) // 2])


# --- the entry points, each with valid inputs: (argv, {slot: file}, output path) ---------------------------------

def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def predict_suction(tmp: Path):
    d = _copy(shared_path("arc2017", "suction-demo"), tmp / "in")
    files = {"color": d / "test-image.color.png", "depth": d / "test-image.depth.png",
             "intrinsics": d / "test-camera-intrinsics.txt"}
    argv = ["predict", "--method", "suction-baseline", "--color", files["color"], "--depth", files["depth"],
            "--intrinsics", files["intrinsics"], "--out", tmp / "out"]
    return argv, files, tmp / "out"


def heightmap(tmp: Path):
    cap = _copy(shared_path("arc2017", "parallel-jaw-demo"), tmp / "cap")
    names = ["input-0.color.png", "input-1.depth.png", "background-0.depth.png", "camera-0.intrinsics.txt",
             "camera-1.pose.txt", "bin-position.txt"]
    return ["heightmap", cap, tmp / "out"], {n: cap / n for n in names}, tmp / "out"


def predict_grasp(tmp: Path):
    cap = _copy(shared_path("arc2017", "parallel-jaw-demo"), tmp / "cap")
    names = ["input-0.color.png", "input-0.depth.png", "camera-1.intrinsics.txt"]
    return (["predict", "--method", "grasp-baseline", "--capture", cap, "--out", tmp / "out"],
            {n: cap / n for n in names}, tmp / "out")


def _models_info(tmp: Path) -> Path:
    from shelftote.catalog import Catalog
    from shelftote.convert import write_models

    write_models(tmp / "models", Catalog(), [8])
    return tmp / "models" / "models_info.json"


POSE_ROW = "0,-1,8,0.9,1 0 0 0 1 0 0 0 1,100 0 500,-1"


def score_pose(tmp: Path):
    mi = _models_info(tmp)
    gt, pred = tmp / "gt.csv", tmp / "pred.csv"
    for p in (gt, pred):
        p.write_text("scene_id,im_id,obj_id,score,R,t,time\n" + POSE_ROW + "\n")
    errors = tmp / "errors.csv"
    argv = ["score", "pose", "--gt", gt, "--pred", pred, "--models-info", mi, "--errors", errors]
    return argv, {"gt": gt, "pred": pred, "models_info": mi}, errors


def score_recognition(tmp: Path):
    ep, pred = tmp / "episodes.json", tmp / "pred.csv"
    ep.write_text(json.dumps({"episodes": [{"id": 0, "split": "test", "candidates": [1, 2], "answer_index": 0,
                                            "query_known": True}]}))
    pred.write_text("episode_id,scores,novelty\n0,0.9 0.1,0.2\n")
    return ["score", "recognition", "--episodes", ep, "--pred", pred], {"episodes": ep, "pred": pred}, None


def score_suction(tmp: Path):
    from shelftote import images

    labels, pred = tmp / "labels", tmp / "pred"
    labels.mkdir()
    pred.mkdir()
    lab = np.full((8, 8), 255, np.uint8)
    lab[2:4, 2:4] = 128
    images.write_png(labels / "000000.png", lab)
    np.save(pred / "000000.npy", np.linspace(0, 1, 64).reshape(8, 8))
    return (["score", "suction", "--labels", labels, "--pred", pred],
            {"label": labels / "000000.png", "pred": pred / "000000.npy"}, None)


def score_push_grasp(tmp: Path):
    p = tmp / "actions.csv"
    p.write_text("case,run,step,primitive,rotation,y,x,grasp_success,changed\n"
                 "test-10-obj-02,0,0,grasp,3,100,100,1,1\n")
    return ["score", "push-grasp", "--actions", p, "--cases", "challenging"], {"actions": p}, None


def score_throw(tmp: Path):
    from shelftote import tossing

    p = tmp / "throws.csv"
    tossing.write_throws_csv(p, [tossing.ThrowRow("balls", 0, "ball", True, 3, 3, 3.1, 3.0)])
    return ["score", "throw", "--throws", p], {"throws": p}, None


def convert_predictions(tmp: Path):
    src = tmp / "predictions.mat"
    shutil.copy(shared_path("apc2016", "evaluation", "predictions.mat"), src)
    return ["convert", "apc2016-predictions", src, tmp / "out.csv"], {"mat": src}, tmp / "out.csv"


def _dataset(tmp: Path) -> Path:
    from shelftote import bop
    from shelftote.catalog import Catalog
    from shelftote.convert import write_models
    from tests.helpers import tiny_scene

    root = tmp / "ds"
    bop.write_scene(root / "test" / "000000", tiny_scene(0))
    bop.write_dataset_info(root, "tiny", ["test"])
    write_models(root / "models", Catalog(), [8, 22, 29])
    return root


def eval_pose_file(tmp: Path):
    root = _dataset(tmp)
    pred = tmp / "pred.csv"
    pred.write_text("scene_id,im_id,obj_id,score,R,t,time\n" + POSE_ROW + "\n")
    scene = root / "test" / "000000"
    files = {"predictions": pred, "scene_camera": scene / "scene_camera.json",
             "scene_info": scene / "scene_info.json", "dataset_info": root / "dataset_info.json",
             "models_info": root / "models" / "models_info.json"}
    argv = ["eval", "--task", "pose", "--dataset", root, "--predictions", pred, "--no-bop", "--out", tmp / "out"]
    return argv, files, tmp / "out"


def show(tmp: Path):
    root = _dataset(tmp)
    scene = root / "test" / "000000"
    pred = tmp / "pred.csv"
    pred.write_text("scene_id,im_id,obj_id,score,R,t,time\n" + POSE_ROW + "\n")
    rgbs = sorted((scene / "rgb").glob("*.png"))
    files = {"predictions": pred, "rgb": rgbs[len(rgbs) // 2], "scene_info": scene / "scene_info.json"}  # the frame drawn
    return ["show", root, "0", "--predictions", pred, "--out", tmp / "out.png"], files, tmp / "out.png"


def info(tmp: Path):
    root = _dataset(tmp)
    scene = root / "test" / "000000"
    files = {"dataset_info": root / "dataset_info.json", "scene_camera": scene / "scene_camera.json",
             "scene_info": scene / "scene_info.json"}
    return ["info", root], files, None


def convert_apc2016(tmp: Path):
    src = tmp / "src"
    scene = _copy(shared_path("apc2016", "sample", "scene-0000"), src / "scene-0000")
    names = ["cam.info.txt", "frame-000003.color.png", "frame-000003.depth.png", "segm/frame-000003.segm.png",
             "masks/creativity_chenille_stems.thresh.txt", "masks/frame-000003.creativity_chenille_stems.mask.png"]
    return (["convert", "apc2016", src, tmp / "out", "--venue", "competition"], {n: scene / n for n in names},
            tmp / "out" / "dataset_info.json")


def verify(tmp: Path):
    mirror = tmp / "mirror" / "vpg2018"
    _copy(shared_path("vpg2018"), mirror)
    assert main(["download", "vpg2018", "--dest", str(tmp / "d"), "--mirror", str(mirror.parent)]) == 0
    root = tmp / "d" / "vpg2018"
    return ["verify", "vpg2018", "--dest", tmp / "d"], {"manifest": root / "manifest.json"}, None


def generator_config(tmp: Path):
    pytest.importorskip("sapien")
    cfg = tmp / "config.yaml"
    cfg.write_text("scenes: 1\nseed: 0\nuse_scans: false\n")
    return ["generators", "run", "shelftote", "--config", cfg, "--out", tmp / "out"], {"config": cfg}, tmp / "out"


def score_grasp(tmp: Path):
    from shelftote import images

    labels, pred = tmp / "labels", tmp / "pred"
    labels.mkdir()
    pred.mkdir()
    for r in range(16):
        lab = np.full((8, 8), 255, np.uint8)
        lab[2:4, 2:4] = 128 if r == 0 else 0
        images.write_png(labels / f"000000-{r:02d}.png", lab)
    np.save(pred / "000000.npy", np.linspace(0, 1, 16 * 64).reshape(16, 8, 8))
    return (["score", "grasp", "--labels", labels, "--pred", pred],
            {"label": labels / "000000-00.png", "pred": pred / "000000.npy"}, None)


def eval_throw_file(tmp: Path):
    from shelftote import tossing

    p = tmp / "throws.csv"
    tossing.write_throws_csv(p, [tossing.ThrowRow("balls", 0, "ball", True, 3, 3, 3.1, 3.0)])
    return ["eval", "--task", "throw", "--predictions", p, "--out", tmp / "out"], {"throws": p}, tmp / "out"


def eval_push_grasp_file(tmp: Path):
    data = _copy(shared_path("vpg2018"), tmp / "vpg2018")
    p = tmp / "actions.csv"
    p.write_text("case,run,step,primitive,rotation,y,x,grasp_success,changed\n"
                 "test-10-obj-02,0,0,grasp,3,100,100,1,1\n")
    return (["eval", "--task", "push-grasp", "--dataset", data, "--predictions", p, "--out", tmp / "out"],
            {"actions": p}, tmp / "out")


def export_bop_results(tmp: Path):
    root = _dataset(tmp)
    pred = tmp / "pred.csv"
    pred.write_text("scene_id,im_id,obj_id,score,R,t,time\n" + POSE_ROW + "\n")
    scene = root / "test" / "000000"
    return (["export-bop-results", pred, "--dataset", root, "--out", tmp / "out"],
            {"predictions": pred, "scene_camera": scene / "scene_camera.json"}, tmp / "out")


ENTRIES = {f.__name__: f for f in (predict_suction, heightmap, predict_grasp, score_pose, score_recognition,
                                   score_suction, score_grasp, score_push_grasp, score_throw, convert_predictions,
                                   eval_pose_file, eval_throw_file, eval_push_grasp_file, export_bop_results, show,
                                   info, convert_apc2016, verify, generator_config)}

# Every command that reads a file the user names, and where its damaged-input cases are. A new subcommand must be
# added to ENTRIES above or here, with the reason.
ELSEWHERE = {
    "eval": "eval_pose_file, eval_throw_file, eval_push_grasp_file; the other tasks' readers are the score entries",
    "score": "score_*",
    "convert": "convert_apc2016, convert_predictions; arc2017-image-matching in tests/test_image_matching.py",
    "predict": "predict_suction, predict_grasp; recognition's --query in tests/test_hostile_input.py",
    "train": "its --data readers are the datasets' (tests/test_torchdata.py, test_fcn_seg.py, test_affordance_fcn.py)",
    "download": "archives and servers in tests/test_download.py; --mirror in verify",
    "annotate": "the served dataset's files in tests/test_annotate.py",
    "methods": "reads no user file", "doctor": "reads no user file",
}


def test_every_command_is_in_the_matrix():
    from shelftote.cli import _plugins, build_parser

    sub = next(a for a in build_parser()._actions if a.choices and isinstance(a.choices, dict))
    commands = set(sub.choices) | {ep.name for ep in _plugins()}
    covered = {e.split("_")[0] if not e.startswith("export") else "export-bop-results" for e in ENTRIES}
    covered |= {"heightmap", "show", "info", "verify", "convert"}
    assert sorted(commands - covered - set(ELSEWHERE)) == []


@pytest.mark.parametrize("entry", sorted(ENTRIES))
def test_valid_inputs_run(entry, tmp_path, capsys):
    argv, _, _ = ENTRIES[entry](tmp_path)
    rc, _, err = run(argv, capsys)
    assert rc == 0, err


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.parametrize("entry", sorted(ENTRIES))
def test_damaged_input_is_one_line_and_exit_2(entry, how, tmp_path, capsys):
    setup = ENTRIES[entry]
    (tmp_path / "ref").mkdir()
    _, files, _ = setup(tmp_path / "ref")
    failures = []
    for slot, path in files.items():
        if how == "half" and path.suffix not in BINARY:
            continue
        case = tmp_path / slot.replace("/", "_")
        case.mkdir()
        case_argv, case_files, case_out = setup(case)
        capsys.readouterr()  # what the set-up printed
        damage(case_files[slot], how)
        rc, _, err = run(case_argv, capsys)
        lines = [x for x in err.strip().splitlines() if x.strip()]
        name = case_files[slot].name
        problem = None
        if rc != 2:
            problem = f"exit {rc}"
        elif "Traceback" in err:
            problem = "traceback"
        elif len(lines) != 1:
            problem = f"{len(lines)} lines"
        elif name not in lines[0] and not (how == "missing" and case_files[slot].parent.name in lines[0]):
            problem = "the file is not named"
        elif case_out is not None and case_out.exists():
            problem = f"wrote {case_out.name}"
        if problem:
            failures.append(f"{slot} ({name}): {problem}: {err.strip()[-300:]!r}")
    assert not failures, "\n".join(failures)
