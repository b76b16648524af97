"""Benchmark (issue 3): pose scoring of 2,178 estimates (the real benchmark's size: the original system's
predictions.mat, against synthetic GT = those poses perturbed) in both modes, and APC segmentation scoring of
7,713 frames of 640x480; each against a straightforward per-row Python loop run in the same process.

    python benchmarks/scoring.py [--shared ../shared/data] [--frames 7713]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from eval import pose as pe
from eval import pose_scoring, segmentation
from eval.models_io import model_points
from shelftote.catalog import Catalog
from shelftote.convert import convert_apc2016_predictions, write_models
from shelftote.predictions import PoseRows, read_pose_csv


def loop_apc16(gt: PoseRows, est: PoseRows, sym) -> tuple[int, int, int]:
    """The straightforward version: one estimate at a time, as getError.m."""
    good_r = good_t = n = 0
    for i in range(len(est)):
        best, bd = None, np.inf
        for g in range(len(gt)):
            if gt.scene_id[g] == est.scene_id[i] and gt.obj_id[g] == est.obj_id[i]:
                d = np.linalg.norm(est.t_m[i] - gt.t_m[g])
                if d < bd:
                    best, bd = g, d
        if best is None or not np.isfinite(est.R[i]).all() or not est.score[i] > 0:
            continue
        e = pe.apc16_rotation_error_deg(est.R[i][None], gt.R[best][None], sym[int(est.obj_id[i])])[0]
        n += 1
        good_r += e < 15
        good_t += bd < 0.05
    return good_r, good_t, n


def loop_bop(gt, est, pts, info):
    """Per pair: the reference error functions of eval/pose.py, one call each (a KD-tree per ADD-S call,
    a Python loop over symmetries for MSSD)."""
    syms = {o: pe.symmetry_transformations(info[o]) for o in info}
    out = []
    for i in range(len(est)):
        if not np.isfinite(est.R[i]).all():
            continue
        for g in range(len(gt)):
            if gt.scene_id[g] != est.scene_id[i] or gt.obj_id[g] != est.obj_id[i]:
                continue
            o = int(est.obj_id[i])
            a = (est.R[i], est.t_m[i] * 1000, gt.R[g], gt.t_m[g] * 1000, pts[o])
            out.append((pe.add(*a), pe.adi(*a), pe.mssd(*a, syms[o])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--frames", type=int, default=7713)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        convert_apc2016_predictions(Path(a.shared) / "apc2016" / "evaluation" / "predictions.mat", tmp / "p.csv")
        rows, _ = read_pose_csv(tmp / "p.csv")
        write_models(tmp / "models", Catalog(), list(range(1, 40)))
        from eval.models_io import read_models_info

        info = read_models_info(tmp / "models" / "models_info.json")
        pts = model_points(tmp / "models", range(1, 40))
    ok = rows.has_pose()
    rng = np.random.default_rng(0)
    gt = PoseRows(*(getattr(rows, f)[ok] for f in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")))
    n = len(gt)
    noise_R = Rotation.from_rotvec(rng.normal(0, 0.15, (n, 3))).as_matrix()
    gt = PoseRows(gt.scene_id, gt.im_id, gt.obj_id, gt.score, gt.R @ noise_R, gt.t_m + rng.normal(0, 0.03, (n, 3)),
                  gt.time, gt.row)
    est = rows  # all 2,178 rows, NaN and zero-confidence ones included
    sym = {o.obj_id: o.symmetry for o in Catalog()}

    t = time.perf_counter()
    m = pose_scoring.apc16_match(gt, est, sym)
    acc = pose_scoring.apc16_accumulate(m)
    t_fast = time.perf_counter() - t
    t = time.perf_counter()
    gr, gtr, nn = loop_apc16(gt, est, sym)
    t_loop = time.perf_counter() - t
    assert nn == acc["n_scored"] and abs(100 * gr / nn - acc["rot_acc"]) < 1e-9 and abs(100 * gtr / nn - acc["trans_acc"]) < 1e-9
    print(f"apc16: {len(est)} estimates in {t_fast:.3f} s; per-row loop {t_loop:.3f} s; speed-up x{t_loop / t_fast:.1f} "
          f"(rot {acc['rot_acc']:.1f} %, trans {acc['trans_acc']:.1f} %)")

    t = time.perf_counter()
    errs = pose_scoring.bop_errors(gt, est, pts, info)
    b = pose_scoring.bop_accumulate(errs, gt, est, info)
    t_fast = time.perf_counter() - t
    t = time.perf_counter()
    ref = loop_bop(gt, est, pts, info)
    t_loop = time.perf_counter() - t
    assert np.allclose(np.array(ref), np.stack([errs.add_mm, errs.adi_mm, errs.mssd_mm], 1), rtol=1e-6, atol=1e-6)
    print(f"bop: {len(est)} estimates ({len(errs.est_row)} pairs) in {t_fast:.3f} s; per-pair loop {t_loop:.3f} s; "
          f"speed-up x{t_loop / t_fast:.1f} (AR_MSSD {b['mssd_ar']:.3f}, ADD-S {b['add_s_recall']:.3f})")

    # segmentation: frames with 4 objects each (the benchmark averages about 4.4 per scene)
    H, W, k = 480, 640, 4
    n_frames = a.frames
    label = np.zeros((H, W), np.uint8)
    for j in range(k):
        label[100 + 60 * j:150 + 60 * j, 100:400] = j + 1
    conf = rng.random((k, H, W), dtype=np.float32) * 0.2
    for j in range(k):
        conf[j, 110 + 60 * j:160 + 60 * j, 90:380] += 0.7
    thr = np.full(k, 0.5)
    t = time.perf_counter()
    counts = np.zeros((n_frames, k, 3), np.int64)
    for f in range(n_frames):
        counts[f] = segmentation.confusion_per_object(conf > thr[:, None, None], label, np.arange(1, k + 1))
    objs = [segmentation.apc16_object_pr(counts[:, j, 0], counts[:, j, 1], counts[:, j, 2]) for j in range(k)]
    s = segmentation.apc16_summary(objs)
    t_fast = time.perf_counter() - t
    n_loop = max(200, n_frames // 20)
    t = time.perf_counter()
    for f in range(n_loop):
        for j in range(k):
            pred, g = conf[j] > thr[j], label == j + 1
            tp = int((pred & g).sum()); fp = int((pred & ~g).sum()); fn = int((~pred & g).sum())
            assert (tp, fp, fn) == tuple(counts[f, j])
    t_loop = (time.perf_counter() - t) * n_frames / n_loop
    print(f"segmentation: {n_frames} frames x {k} objects in {t_fast:.1f} s; per-object loop "
          f"{t_loop:.1f} s (timed on {n_loop} frames, scaled); speed-up x{t_loop / t_fast:.1f} (F {s['f_score']:.1f} %)")


if __name__ == "__main__":
    main()
