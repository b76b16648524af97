"""The real ARC 2017 affordance layouts read as they are: parallel-jaw grasp endpoints (.good.txt / .bad.txt)
turned into labels as processLabels.m does, and scored as evaluate.m does, on its 40x40 grid."""

import json

import numpy as np
import pytest

from shelftote import arc2017, heightmap
from tests.arc_fixtures import parallel_jaw_tree
from tests.helpers import shelftote_cli


def test_grid_labels_by_hand():
    # fingers at (100, 50) and (140, 50), 1-based: direction finger1 - finger2 = (-1, 0), 180 degrees -> rotation
    # index round(180 / 22.5 + 1) = 9 (1-based) and the opposite, 1; centre (120, 50 + 48 of padding) -> cell
    # round((120 - 1) / 8 + 1) = 16, round((98 - 1) / 8 + 1) = 13 (1-based)
    g = arc2017.grasp_label_grid(np.array([[100, 50, 140, 50]]), np.zeros((0, 4)))
    assert g.shape == (16, 40, 40)
    assert g[0, 12, 15] == 128 and (g[0] == 128).sum() == 1  # rotation 1 is unrotated
    assert g[8, 40 - 13, 40 - 16] == 128 and (g[8] == 128).sum() == 1  # rotation 9: turned by 180 degrees
    assert all((g[k] == 128).sum() == 0 for k in range(16) if k not in (0, 8))
    assert (g[3] == 255).all()
    # a bad grasp at the same place loses to the good one; a vertical one (90 degrees: rotations 5 and 13,
    # 1-based) is 0 there
    b = arc2017.grasp_label_grid(np.array([[100, 50, 140, 50]]), np.array([[100, 50, 140, 50], [10, 100, 10, 130]]))
    assert b[0, 12, 15] == 128 and (b[0] == 0).sum() == 0
    assert (b[4] == 0).sum() == 1 and (b[12] == 0).sum() == 1
    # 350 degrees: rotation index 17 (1-based), which the original's 16 rotations never read: only the opposite
    d = np.array([np.cos(np.deg2rad(350)), -np.sin(np.deg2rad(350))]) * 20
    g = arc2017.grasp_label_grid(np.array([[160 + d[0], 100 + d[1], 160 - d[0], 100 - d[1]]]), np.zeros((0, 4)))
    assert [k for k in range(16) if (g[k] == 128).any()] == [8]


def test_imrotate_nearest_crop_matches_the_quarter_turns():
    img = np.arange(36, dtype=np.uint8).reshape(6, 6)
    assert np.array_equal(arc2017.imrotate_nearest_crop(img, 90), np.rot90(img))
    # 45 degrees about the centre: the centre pixel's neighbourhood turns; corners fall outside (0)
    r = arc2017.imrotate_nearest_crop(np.ones((9, 9), np.uint8), 45)
    assert r[4, 4] == 1 and r[0, 0] == 0 and r[4, 0] == 1


def test_rotation_conventions_agree():
    """The original's rotation k (clockwise k x 22.5 degrees of the padded map) is shelftote's rotation
    (16 - k) mod 16 (heightmap.rotate, counter-clockwise), about the same centre: a label cell put back on the
    heightmap and turned by shelftote's rotation lands where the grid says."""
    # finger 1 - finger 2 = (-40, -40): 135 degrees (y down) -> 0-based k = 6 and 14 -> shelftote's 10 and 2
    g = arc2017.grasp_label_grid(np.array([[150, 90, 190, 130]]), np.zeros((0, 4)))
    assert [k for k in range(16) if (g[k] == 128).any()] == [6, 14]
    maps = arc2017.grid_to_maps(g)
    assert [r for r in range(16) if (maps[r] == 128).any()] == [2, 10]
    assert heightmap.rotation_of(135.0) == 2  # shelftote's own rule for that closing direction agrees
    for r in (2, 10):
        ys, xs = np.nonzero(maps[r] == 128)
        # the grasp centre (170, 110) 1-based -> 0-based (169, 109), turned into rotation r's frame
        u, v = heightmap.rotate_point(169, 109, r, (224, 320))
        assert abs(xs.mean() - u) < 8 and abs(ys.mean() - v) < 8
    # cells inside the heightmap's rows survive the round trip to full resolution and back
    back = arc2017.maps_to_grid(maps.astype(np.float64))
    assert np.array_equal(back[:, 6:34], g[:, 6:34].astype(np.float64))


def test_real_layout_reads_and_scores_as_evaluate_m(tmp_path):
    root = tmp_path / "parallel-jaw"
    facts = parallel_jaw_tree(root)
    assert arc2017.split_names(root, "grasp", "test") == facts["test"]
    assert arc2017.split_names(root, "grasp", "train") == [n for n in facts["names"] if n not in facts["test"]]
    name, sample, labels = next(iter(arc2017.grasp_samples(root, "test")))
    assert sample["height_m"].shape == (224, 320) and labels.endpoints
    good, bad = facts["grasps"][name]
    assert np.array_equal(labels.grid(), arc2017.grasp_label_grid(np.array(good), np.array(bad)))
    # an oracle that scores each rotation's good cells 1, everything else 0
    pred = (labels.maps() == 128).astype(np.float32)
    out = tmp_path / "pred"
    out.mkdir()
    for nm, _, lab in arc2017.grasp_samples(root, "test"):
        np.save(out / f"{nm}.npy", (lab.maps() == 128).astype(np.float32))
    p = shelftote_cli("score", "grasp", "--labels", root, "--pred", out)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["protocol"] == "arc2017-grid"
    # evaluate.m by hand: per labelled rotation, threshold = max - 1e-4; where the oracle has a good cell, exactly
    # its good cells pass (TP); where a rotation has only bad labels the oracle is 0 everywhere, so every cell
    # passes and its bad cells are FP
    tp = fp = n = 0
    for _, _, lab in arc2017.grasp_samples(root, "test"):
        for grid in lab.grid():
            if not (grid < 255).any():
                continue
            n += 1
            if (grid == 128).any():
                tp += int((grid == 128).sum())
            else:
                fp += int((grid == 0).sum())
    assert r["n_scored"] == n and r["counts"]["top1"] == {"tp": tp, "fp": fp}
    assert r["top1"] == pytest.approx(100 * tp / (tp + fp))
    assert pred.shape == (16, 224, 320)


def test_train_on_the_real_layout(tmp_path):
    root = tmp_path / "parallel-jaw"
    parallel_jaw_tree(root)
    p = shelftote_cli("train", "grasp-fcn", "--data", root, "--epochs", "1", "--width", "8", "--out", tmp_path / "m")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["images"] == 4


@pytest.mark.parametrize("text, message", [("1 2 3\n", "expected 4 numbers"), ("1 2 a 4\n", "non-numeric"),
                                           ("5 5 5 5\n", "coincide")])
def test_bad_endpoint_files(tmp_path, text, message):
    (tmp_path / "x.good.txt").write_text(text)
    with pytest.raises(Exception, match=message):
        arc2017.read_grasp_endpoints(tmp_path / "x.good.txt")
