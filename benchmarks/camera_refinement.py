"""Benchmark (issue 6): how much of the pose accuracy lost to camera-pose error the pycolmap refinement recovers.

Generates shelf scenes with a per-view camera-pose error (0.5 degrees, 5 mm), then runs pose-icp-gtseg with the
true camera poses, with the recorded (perturbed) ones, and with the refined ones, and prints the accuracies, the
views' position error relative to the pivot, and the share of the lost accuracy recovered.

    python benchmarks/camera_refinement.py [--scenes 6] [--out /tmp/shelftote-camera-bench]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--out", default="/tmp/shelftote-camera-bench")
    a = ap.parse_args()
    out = Path(a.out)
    cfg = out.with_suffix(".yaml")
    cfg.write_text("shelf_fraction: 1.0\nclutter: ['4-5']\nsensor:\n  calib_rot_deg: 0.0\n  calib_trans_m: 0.0\n"
                   "  view_rot_deg: 0.5\n  view_trans_m: 0.005\n")
    import shelftote

    shelftote.generate("shelftote", scenes=a.scenes, seed=77, out=out, config=cfg)
    from baselines.camera_refine import PIVOT, refine_poses
    from baselines.pose_icp import PoseIcpGtSeg
    from eval.task_pose import evaluate_pose, without_ground_truth
    from shelftote.bop import Dataset
    from shelftote.predictions import PoseRows
    from shelftote.show import load_models
    from shelftote.transforms import inv

    ds = Dataset(out)
    models = load_models(ds, list(ds.models_info))
    method = PoseIcpGtSeg()
    rows = {"true": [], "recorded": [], "refined": []}
    view_err = {"recorded": [], "refined": []}
    for sid in ds.scene_ids("test"):
        sc = ds.scene("test", sid)
        piv = [fr.im_id for fr in sc.frames].index(PIVOT[sc.environment])
        refined, _ = refine_poses(sc.frames, sc.environment)
        variants = {"true": [fr.cam_to_world_true for fr in sc.frames],
                    "recorded": [fr.cam_to_world for fr in sc.frames], "refined": refined}
        for name, poses in variants.items():
            # every variant expressed in the true frame of the pivot view (the refinement's gauge)
            fix = sc.frames[piv].cam_to_world_true @ inv(poses[piv])
            frames = [dataclasses.replace(fr, cam_to_world=fix @ T) for fr, T in zip(sc.frames, poses)]
            view = without_ground_truth(dataclasses.replace(sc, frames=frames), keep_labels=True)
            for oid, T, conf in method.predict(view, models):
                rows[name].append((sid, oid, conf, T))
            if name != "true":
                view_err[name] += [np.linalg.norm((fix @ T)[:3, 3] - fr.cam_to_world_true[:3, 3]) * 1000
                                   for fr, T in zip(sc.frames, poses)]
    acc = {}
    for name, r in rows.items():
        n = len(r)
        est = PoseRows(np.array([x[0] for x in r]), np.full(n, -1), np.array([x[1] for x in r]), np.array([x[2] for x in r]),
                       np.array([x[3][:3, :3] for x in r]), np.array([x[3][:3, 3] for x in r]), np.full(n, -1.0), np.arange(n))
        t = evaluate_pose(ds, "test", est, with_bop=False)["table"]["all"]
        acc[name] = (t["rot_acc"], t["trans_acc"])
        print(f"{name:>8} camera poses: rotation {t['rot_acc']:.1f} %, translation {t['trans_acc']:.1f} % "
              f"({t['n_scored']} objects)")
    for name, e in view_err.items():
        print(f"{name:>8}: mean camera position error {np.mean(e):.2f} mm")
    for k, what in ((0, "rotation"), (1, "translation")):
        lost = acc["true"][k] - acc["recorded"][k]
        if lost > 0:
            print(f"{what}: lost {lost:.1f} points to the pose error, refinement recovers "
                  f"{acc['refined'][k] - acc['recorded'][k]:.1f} ({100 * (acc['refined'][k] - acc['recorded'][k]) / lost:.0f} %)")
        else:
            print(f"{what}: the pose error cost no accuracy here ({acc['recorded'][k]:.1f} vs {acc['true'][k]:.1f} %)")
    sys.stdout.flush()
    import os

    os._exit(0)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import run_main

    run_main(main, hard_exit=True)
