"""Benchmark (issue 6): seconds per shelf bin and per tote of the APC 2016 pose pipeline on 2 cores, split into
segmentation, denoising (projection, outlier removal, clustering) and model fitting (PCA starts + ICP).

    python benchmarks/pose_pipeline.py [--dataset DIR] [--method pose-icp-gtseg|pose-icp]

The original took 3-5 s per bin and 8-15 s per tote on a GTX 1080; the target here is <= 2 s and <= 5 s.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    from eval.task_pose import attach_background, without_ground_truth
    from eval.methods import load
    from shelftote.bop import Dataset
    from shelftote.minibench import mini_benchmark
    from shelftote.show import load_models

    ap = argparse.ArgumentParser()
    ap.add_argument("--dataset")
    ap.add_argument("--method", default="pose-icp-gtseg")
    ap.add_argument("--readme", action="store_true", help="write the numbers into README.md")
    a = ap.parse_args()
    ds = Dataset(a.dataset or mini_benchmark("pose"))
    method = load(a.method, "pose")
    models = load_models(ds, list(ds.models_info))
    rows = {"shelf": [], "tote": []}
    for split in ds.splits():
        for sid in ds.scene_ids(split):
            sc = ds.scene(split, sid)
            blind = without_ground_truth(sc, keep_labels=getattr(method, "oracle_segmentation", False))
            attach_background(blind, ds.root)
            method.predict(blind, models)
            rows[sc.environment].append(method.last_timing)
    lines = []
    for env, target in (("shelf", 2.0), ("tote", 5.0)):
        if not rows[env]:
            continue
        m = {k: float(np.mean([r[k] for r in rows[env]])) for k in rows[env][0]}
        lines.append(f"{a.method} per {env if env == 'tote' else 'shelf bin'} ({len(rows[env])} scenes): "
                     f"{m['total']:.2f} s (segmentation {m['segmentation']:.2f}, denoising {m['denoise']:.2f}, model "
                     f"fitting {m['fit']:.2f}); target <= {target:.0f} s")
        print(lines[-1])
    if a.readme:
        import sys
        from pathlib import Path

        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update(f"pose-pipeline-{a.method}", "Pose pipeline time on the mini benchmark (`python "
                      f"benchmarks/pose_pipeline.py --method {a.method} --readme`): " + "; ".join(lines) + ".")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
