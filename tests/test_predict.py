"""`shelftote predict` on the real ARC 2017 demo data."""

import json

import cv2
import numpy as np

from conftest import shared_path
from helpers import shelftote_cli


def test_suction_heat_map_on_the_real_demo_image(tmp_path):
    d = shared_path("arc2017", "suction-demo")
    out = tmp_path / "s"
    r = shelftote_cli("predict", "--method", "suction-baseline", "--color", d / "test-image.color.png",
                      "--depth", d / "test-image.depth.png", "--background-color", d / "test-background.color.png",
                      "--background-depth", d / "test-background.depth.png", "--intrinsics",
                      d / "test-camera-intrinsics.txt", "--out", out)
    assert r.returncode == 0, r.stderr
    aff = np.load(out / "affordance.npy")
    img = cv2.imread(str(d / "test-image.color.png"))
    assert aff.shape == img.shape[:2] and 0 <= aff.min() and aff.max() <= 1 and aff.max() > 0.5
    heat = cv2.imread(str(out / "heatmap.png"))
    assert heat.shape == img.shape and not np.array_equal(heat, img)
    best = json.loads((out / "best.json").read_text())
    assert aff[best["y"], best["x"]] == aff.max()
    # again into the same folder: refused without --overwrite
    r = shelftote_cli("predict", "--method", "suction-baseline", "--color", d / "test-image.color.png",
                      "--depth", d / "test-image.depth.png", "--out", out)
    assert r.returncode == 2 and "--overwrite" in r.stderr


def test_grasp_from_a_capture_and_bad_input(tmp_path):
    d = shared_path("arc2017", "parallel-jaw-demo")
    out = tmp_path / "g"
    r = shelftote_cli("predict", "--method", "grasp-baseline", "--capture", d, "--out", out)
    assert r.returncode == 0, r.stderr
    aff = np.load(out / "affordance.npy")
    assert aff.shape == (16, 224, 320) and aff.max() > 0
    best = json.loads((out / "best.json").read_text())
    assert 0 <= best["rotation"] < 16 and 0 <= best["x"] < 320 and 0 <= best["y"] < 224
    for args, msg in ((["--method", "suction-baseline", "--color", d / "input-0.color.png"], "--depth"),
                      (["--method", "grasp-baseline"], "--capture"),
                      (["--method", "pose-icp"], "not a suction, grasp or recognition method"),
                      (["--method", "suction-baseline", "--color", d / "input-0.color.png", "--depth",
                        d / "input-0.color.png"], "input-0.color.png")):
        r = shelftote_cli("predict", *args, "--out", tmp_path / "x")
        assert r.returncode == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
        assert not (tmp_path / "x").exists()
