"""Benchmark (issue 34): the pose pipeline on the real sample scene (warehouse/competition/shelf/scene-0006, 15
views, 4 objects) with the shipped segmentation networks, from scratch and on the pretrained trunk, and on its
ground-truth labels. The sample has no ground-truth poses, so each estimate is compared with the original APC 2016
system's own estimate of the object in `predictions.mat` (rotation error by the object's symmetry as getError.m
measures it, translation error): agreement with another system, not accuracy.

    python benchmarks/pose_real_sample.py [--methods pose-icp,pose-icp-pretrained,pose-icp-gtseg] [--readme]

Writes the block `pose-real-sample` (docs/generators.md), naming the sample's content sha256 and the weights'."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "apc2016"
SCENE = "warehouse/competition/shelf/scene-0006"


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from eval.methods import load
    from eval.pose import apc16_rotation_error_deg
    from eval.task_pose import run_pose_method
    from shelftote.apc2016 import read_predictions_mat
    from shelftote.bop import Dataset
    from shelftote.catalog import Catalog
    from shelftote.convert import convert_apc2016
    from shelftote.hashing import file_sha256, tree_sha256

    ap = argparse.ArgumentParser()
    ap.add_argument("--methods", default="pose-icp,pose-icp-pretrained,pose-icp-gtseg")
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    cat = Catalog()
    orig = {e["obj_id"]: e["obj_to_world"] for e in read_predictions_mat(SHARED / "evaluation" / "predictions.mat", cat)
            if e["scene"] == SCENE}
    sample = SHARED / "sample" / "scene-0000"
    res, weights = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        ds_root = Path(tmp) / "ds"
        convert_apc2016(sample, ds_root, models_dir=SHARED / "models", venue="competition")
        ds = Dataset(ds_root)
        for name in a.methods.split(","):
            method = load(name, "pose")
            rows = run_pose_method(ds, "test", method)
            weights[name] = [file_sha256(w)[:12] for w in method.weights() if Path(w).is_file()]
            per = {}
            for oid, T in sorted(orig.items()):
                hit = np.flatnonzero(rows.obj_id == oid)
                if not hit.size:
                    per[oid] = None
                    continue
                i = int(hit[0])
                rot = float(apc16_rotation_error_deg(rows.R[i], T[:3, :3], cat.by_id(oid).symmetry)[0])
                per[oid] = (rot, 100 * float(np.linalg.norm(rows.t_m[i] - T[:3, 3])))
            res[name] = per
            print(name, json.dumps(per), file=sys.stderr)
    content = tree_sha256(sample)["sha256"]
    names = {oid: cat.by_id(oid).name for oid in orig}
    rows = ["| method | " + " | ".join(names[o] for o in sorted(orig)) + " | within 15 deg and 5 cm |",
            "|---" * (len(orig) + 2) + "|"]
    for name, per in res.items():
        cells = ["—" if v is None else f"{v[0]:.1f}° / {v[1]:.1f} cm" for v in per.values()]
        near = sum(v is not None and v[0] < 15 and v[1] < 5 for v in per.values())
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {near} of {len(per)} |")
    w = "; ".join(f"{n} {', '.join(h) or 'none'}" for n, h in weights.items())
    text = (f"Pose on the real sample scene ({SCENE}, 15 views, content sha256 {content[:12]}; `python benchmarks/"
            "pose_real_sample.py --readme`): each method's estimate of each object against the original APC 2016 "
            "system's own estimate in `predictions.mat` (rotation error by the object's symmetry, as getError.m; "
            "translation error). The sample has no ground-truth poses, so this is agreement with the original "
            f"system, not accuracy. Segmentation weights sha256: {w}.\n\n" + "\n".join(rows))
    print(text)
    if a.readme:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import readme

        readme.update("pose-real-sample", text)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import run_main

    run_main(main, hard_exit=True)
