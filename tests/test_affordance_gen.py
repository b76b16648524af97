"""The affordance generator: physics trials (a lone cube, heavy and porous objects) and generated ARC-layout sets."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from generators import affordance_gen as G
from generators.affordance_trials import SuctionConfig, seal_check
from tests.helpers import skip_without_vulkan

# physics runs in a child process: SAPIEN may crash in interpreter teardown, and the test process stays clean
_TRIALS = textwrap.dedent("""
    import json, os, sys
    import numpy as np, sapien
    from generators import affordance_gen as G
    from generators.affordance_trials import (DT, GripperConfig, SuctionConfig, World, grasp_physics,
                                              suction_physics)

    def world(size, mass, xy=(0.0, 0.0)):
        sc = sapien.Scene()
        sc.set_timestep(DT)
        b = sc.create_actor_builder()
        b.add_box_collision(half_size=[0.3, 0.3, 0.03])
        b.build_static(name="floor").set_pose(sapien.Pose([0, 0, -0.03]))
        b = sc.create_actor_builder()
        b.add_box_collision(half_size=[size / 2] * 3, density=mass / size ** 3)
        e = b.build(name="cube")
        e.set_pose(sapien.Pose([xy[0], xy[1], size / 2 + 0.001]))
        for _ in range(240):
            sc.step()
        return World(sc, [(e, 1)])

    out = {}
    # a lone 5 cm cube under heightmap pixel (row, col), grasped there across a face: rotations 0 and 4
    spec = G.HM_SPEC
    row, col = spec.shape[0] // 2, spec.shape[1] // 2
    xy = G.hm_pixel_to_world(row, col)
    w = world(0.05, 0.2, xy)
    height = np.zeros(spec.shape, np.float32)
    height[row - 12:row + 13, col - 12:col + 13] = 0.05
    g = GripperConfig()
    for r in (0, 4, 8):
        tip = G.fingertip_height(height, row, col, r, g)
        out[f"grasp_r{r}"] = grasp_physics(w, xy, G.rotation_angle_world(r), tip, g)
    far = G.hm_pixel_to_world(row, col + 50)  # 10 cm beside it: nothing between the fingers
    out["grasp_beside"] = grasp_physics(w, far, 0.0, 0.005, g)
    s = SuctionConfig()
    out["suction_top"] = suction_physics(w, 0, np.array([xy[0], xy[1], 0.05]), np.array([0, 0, 1.0]), s)
    heavy = world(0.2, 0.9)  # a 20 cm, 0.9 kg box: held at its centre, lost when held 9 cm off it
    out["heavy_center"] = suction_physics(heavy, 0, np.array([0, 0, 0.2]), np.array([0, 0, 1.0]), s)
    out["heavy_far"] = suction_physics(heavy, 0, np.array([0.09, 0, 0.2]), np.array([0, 0, 1.0]), s)
    too_heavy = world(0.08, 6.0)
    out["too_heavy"] = suction_physics(too_heavy, 0, np.array([0, 0, 0.08]), np.array([0, 0, 1.0]), s)
    print(json.dumps(out))
    sys.stdout.flush()
    os._exit(0)
""")


@pytest.fixture(scope="module")
def trials():
    pytest.importorskip("sapien")
    p = subprocess.run([sys.executable, "-c", _TRIALS], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_lone_cube_grasped_at_its_centre_across_a_face_succeeds(trials):
    for r in (0, 4, 8):
        assert trials[f"grasp_r{r}"]["success"], trials[f"grasp_r{r}"]
        assert trials[f"grasp_r{r}"]["gap_m"] == pytest.approx(0.05, abs=0.004)  # the fingers rest on its faces
    assert not trials["grasp_beside"]["success"]


def test_suction_holds_against_force_and_torque_as_configured(trials):
    assert trials["suction_top"]["success"]
    assert trials["heavy_center"]["success"], trials["heavy_center"]
    # 0.9 kg x 9.81 x 0.09 m = 0.79 Nm > the seal's F x r = 0.84 Nm less the shake: lost on torque
    assert not trials["heavy_far"]["success"] and trials["heavy_far"]["reason"] == "torque"
    assert not trials["too_heavy"]["success"] and trials["too_heavy"]["reason"] == "force"


def test_seal_check():
    cfg = SuctionConfig()
    g = np.stack(np.meshgrid(np.linspace(-0.04, 0.04, 41), np.linspace(-0.04, 0.04, 41)), -1).reshape(-1, 2)
    flat = np.c_[g, np.zeros(len(g))]
    owner = np.zeros(len(g), int)
    c, n = np.zeros(3), np.array([0, 0, 1.0])
    assert seal_check(flat, owner, c, n, 0, False, cfg)[:2] == (True, "sealed")
    assert seal_check(flat, owner, c, n, 0, True, cfg)[:2] == (False, "porous")
    assert seal_check(flat, owner, c, n, -1, False, cfg)[:2] == (False, "background")
    bumpy = flat.copy()
    bumpy[:, 2] = 0.4 * np.abs(bumpy[:, 0])  # a ridge: 7 mm up at the cup's rim
    assert seal_check(bumpy, owner, c, n, 0, False, cfg)[1] == "not flat"
    edge = owner.copy()
    edge[g[:, 0] > 0.01] = 1  # another object under part of the cup
    assert seal_check(flat, edge, c, n, 0, False, cfg)[1] == "edge"
    hole = np.linalg.norm(g - [0.009, 0], axis=1) > 0.006  # a 12 mm hole under the cup
    assert seal_check(flat[hole], owner[hole], c, n, 0, False, cfg)[1] == "not covered"


def test_heightmap_pixels_and_rotations_round_trip():
    spec = G.HM_SPEC
    # a world point goes to the pixel that maps back to it (shelftote.heightmap's grid, flipped and padded)
    from shelftote.heightmap import grid_cell

    xy = G.hm_pixel_to_world(100, 150)
    hm = G.HM_FROM_WORLD @ np.array([xy[0], xy[1], 0.0, 1.0])
    r, c, ok = grid_cell(hm[None, :3], spec)
    assert ok[0] and (spec.ny - 1 - r[0] + spec.pad_rows, c[0] + spec.pad_cols) == (100, 150)
    # rotation 4 closes along the map's vertical; in the map rotated by 4 x 22.5 degrees that is horizontal
    assert abs(np.cos(G.rotation_angle_world(0) - G.rotation_angle_world(4))) < 1e-9
    blob = np.zeros((50, 50), bool)
    blob[20:30, 5:45] = True  # long along columns: close across rows, i.e. vertically -> rotation 4
    assert G.narrow_rotation(blob) == 4
    assert G.narrow_rotation(blob.T) == 0


def test_bad_config(tmp_path):
    bad = tmp_path / "c.yaml"
    bad.write_text("suction: {cup_radius: 0.01}\n")
    p = subprocess.run(["generators", "run", "affordance", "--out", str(tmp_path / "o"), "--config", str(bad)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "unknown keys ['cup_radius']" in p.stderr and "Traceback" not in p.stderr


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    skip_without_vulkan()
    out = tmp_path_factory.mktemp("aff") / "set"
    p = subprocess.run(["generators", "run", "affordance", "--scenes", "5", "--seed", "3", "--suction-trials", "30",
                        "--grasp-trials", "24", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return out


def test_generated_labels_follow_the_trials(generated):
    from shelftote import images
    from shelftote.catalog import Catalog
    from shelftote.heightmap import rotate_point

    cat = Catalog()
    names = [f"{i:06d}" for i in range(5)]
    assert (generated / "suction" / "test-split.txt").read_text().split() == ["000004"]
    n_pos = {"suction": 0, "grasp": 0}
    for name in names:
        st = json.loads((generated / "suction" / "trials" / f"{name}.json").read_text())
        lab = images.read_uint8(generated / "suction" / "label" / f"{name}.png")
        assert len(st["trials"]) == 30 and set(np.unique(lab)) <= {0, 128, 255}
        for t in st["trials"]:
            u, v = t["pixel"]
            if t["success"]:
                n_pos["suction"] += 1
                # a suction positive never lies on background, nor on a porous product
                assert t["object"] > 0 and not cat.by_id(t["object"]).is_("porous") and t["seal"] == "sealed"
            if t["object"] == 0 or (t["object"] and cat.by_id(t["object"]).is_("porous")):
                assert not t["success"]
        last = st["trials"][-1]
        assert lab[last["pixel"][1], last["pixel"][0]] == (128 if last["success"] else 0)
        gt = json.loads((generated / "parallel-jaw" / "trials" / f"{name}.json").read_text())
        assert len(gt["trials"]) == 24 and gt["gripper"]["max_opening_m"] == pytest.approx(0.11)
        n_pos["grasp"] += sum(t["success"] for t in gt["trials"])
        labs = [images.read_uint8(generated / "parallel-jaw" / "label" / f"{name}-{r:02d}.png") for r in range(16)]
        for t in gt["trials"]:
            assert not t["success"] or t["lifted"]
            # labelled in its rotation's frame and in the half turn's
            for rr in (t["rotation"] % 8, t["rotation"] % 8 + 8):
                u, v = (int(round(x)) for x in rotate_point(t["pixel"][0], t["pixel"][1], rr, labs[rr].shape))
                if 0 <= v < labs[rr].shape[0] and 0 <= u < labs[rr].shape[1]:  # corners turn out of the map
                    assert labs[rr][v, u] in (0, 128)
        h = images.read_depth_deci_mm(generated / "parallel-jaw" / "heightmap-depth" / f"{name}.png")
        assert h.shape == (224, 320) and 0.01 < h.max() <= 0.3  # capped at 30 cm as the original
    assert n_pos["suction"] >= 10 and n_pos["grasp"] >= 1


def test_eval_reads_the_generated_sets(generated, tmp_path):
    for task, sub, method in (("suction", "suction", "suction-baseline"), ("grasp", "parallel-jaw", "grasp-baseline")):
        p = subprocess.run([sys.executable, "-m", "shelftote.cli", "eval", "--task", task, "--method", method,
                            "--dataset", str(generated / sub), "--out", str(tmp_path / task)],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-1500:]
        r = json.loads((tmp_path / task / "results.json").read_text())["result"]
        assert r["task"] == task


def test_same_seed_same_bytes_and_resume(generated, tmp_path):
    out = tmp_path / "again"
    args = ["generators", "run", "affordance", "--scenes", "2", "--seed", "3", "--suction-trials", "30",
            "--grasp-trials", "24", "--out", str(out)]

    def same():
        for i in range(2):
            a = json.loads((generated / "manifest" / f"{i:06d}.json").read_text())["files"]
            b = json.loads((out / "manifest" / f"{i:06d}.json").read_text())["files"]
            assert a == b

    assert subprocess.run(args, capture_output=True).returncode == 0
    same()  # scenes are the same whatever the count
    # an interrupted scene (no manifest, a missing label) is redone on resume; a finished one is kept
    (out / "manifest" / "000001.json").unlink()
    (out / "suction" / "label" / "000001.png").unlink()
    kept = (out / "suction" / "color-input" / "000000.png").stat().st_mtime_ns
    p = subprocess.run(args, capture_output=True, text=True)
    assert p.returncode == 0 and json.loads(p.stdout)["generated"] == 1
    assert (out / "suction" / "color-input" / "000000.png").stat().st_mtime_ns == kept
    same()
