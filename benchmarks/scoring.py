"""Benchmark (issues 3, 16): scoring at the real benchmark's size, each against a straightforward or reference
implementation run in the same process.

    python benchmarks/scoring.py [--shared ../shared/data] [--frames 7713] [--readme]

- apc16: the 2,178 estimates of the original system's predictions.mat against synthetic GT (those poses
  perturbed), vectorised against a per-row loop as getError.m;
- bop: exact BOP 2019 scoring of the same estimates, one synthetic view per scene (a camera 0.7 m above the scene's
  objects, the test depth their GT rendered with shelftote.render), VSD included, against bop_toolkit's own error
  functions, matching and scoring on the same data where bop_toolkit_lib is importable (SHELFTOTE_BOP_TOOLKIT);
- segmentation: the APC protocol on `--frames` frames of 640x480 against a per-object loop.
`--readme` writes the numbers into README.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval import pose as pe  # noqa: E402
from eval import pose_scoring, segmentation  # noqa: E402
from eval.models_io import model_points, read_models_info  # noqa: E402
from shelftote.catalog import Catalog  # noqa: E402
from shelftote.convert import convert_apc2016_predictions, write_models  # noqa: E402
from shelftote.predictions import PoseRows, read_pose_csv  # noqa: E402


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


def synthetic_views(gt: PoseRows, est: PoseRows, renderer):
    """One view per scene: a camera 0.7 m above the centroid of the scene's GT objects looking down; GT and
    estimates moved into it (mm); the test depth = the GT objects rendered together (nearest)."""
    from shelftote.transforms import inv

    K = np.array([[615.0, 0, 319.5], [0, 615.0, 239.5], [0, 0, 1]])
    views, cols = [], {k: [] for k in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")}
    for sid in sorted(set(gt.scene_id.tolist())):
        g = np.flatnonzero(gt.scene_id == sid)
        c2w = np.eye(4)
        c2w[:3, :3] = np.diag([1.0, -1.0, -1.0])
        c2w[:3, 3] = gt.t_m[g].mean(axis=0) + [0, 0, 0.7]
        w2c = inv(c2w)
        gts, depth = [], np.zeros((480, 640))
        for i in g:
            R, t = w2c[:3, :3] @ gt.R[i], (w2c[:3, :3] @ gt.t_m[i] + w2c[:3, 3]) * 1000.0
            gts.append((int(gt.obj_id[i]), R, t, 1.0))
            d = renderer.render(int(gt.obj_id[i]), R, t, K, 640, 480)
            depth = np.where((d > 0) & ((depth == 0) | (d < depth)), d, depth)
        views.append(pose_scoring.BopView(int(sid), 0, K, 640, gts, lambda d=depth: d))
        for i in np.flatnonzero(est.scene_id == sid):
            for k, v in (("scene_id", sid), ("im_id", 0), ("obj_id", est.obj_id[i]), ("score", est.score[i]),
                         ("R", w2c[:3, :3] @ est.R[i]), ("t_m", w2c[:3, :3] @ est.t_m[i] + w2c[:3, 3]),
                         ("time", -1.0), ("row", est.row[i])):
                cols[k].append(v)
    rows = PoseRows(*(np.array(cols[k]) for k in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")))
    return views, rows


def bop_toolkit_reference(views, rows, models, info, renderer):
    """bop_toolkit's error functions, matching and scoring on the same views and estimates (its renderer
    interface backed by ours); returns its AR values, or None where bop_toolkit_lib is not importable."""
    path = os.environ.get("SHELFTOTE_BOP_TOOLKIT")
    if path:
        sys.path.insert(0, path)
    try:
        from bop_toolkit_lib import misc, pose_error, pose_matching, score
    except ImportError:
        return None

    class Ren:
        def render_object(self, obj_id, R, t, fx, fy, cx, cy):
            K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
            return {"depth": renderer.render(obj_id, R, np.asarray(t).ravel(), K, 640, 480)}

    syms = {o: misc.get_symmetry_transformations(info[o], 0.01) for o in info}
    targets = pose_scoring.bop_targets(views)
    errs = {k: [] for k in ["mssd", "mspd"] + [f"vsd{i}" for i in range(10)]}
    for v in views:
        depth = v.depth_mm()
        for oid, n in targets.get((v.scene_id, v.im_id), {}).items():
            sel = [i for i in range(len(rows)) if rows.scene_id[i] == v.scene_id and rows.obj_id[i] == oid
                   and np.isfinite(rows.R[i]).all()]
            top = sorted(sel, key=lambda i: -rows.score[i])[:n]
            for i in top:
                Re, te_ = rows.R[i], (rows.t_m[i] * 1000).reshape(3, 1)
                e = {k: {} for k in errs}
                for gid, (g_oid, Rg, tg, _) in enumerate(v.gts):
                    if g_oid != oid:
                        continue
                    tg = tg.reshape(3, 1)
                    d = info[oid]["diameter"]
                    e["mssd"][gid] = [pose_error.mssd(Re, te_, Rg, tg, models[oid], syms[oid]) / d
                                      if np.linalg.norm(te_ - tg) < d else float("inf")]
                    e["mspd"][gid] = [pose_error.mspd(Re, te_, Rg, tg, v.K, models[oid], syms[oid])]
                    vsd = (pose_error.vsd(Re, te_, Rg, tg, depth, v.K, 15, list(pe.VSD_TAUS), True, d, Ren(), oid)
                           if misc.overlapping_sphere_projections(0.5 * d, te_.ravel(), tg.ravel()) else [1.0] * 10)
                    for k in range(10):
                        e[f"vsd{k}"][gid] = [vsd[k]]
                for k in errs:
                    errs[k].append({"im_id": 0, "obj_id": oid, "est_id": int(i), "score": float(rows.score[i]),
                                    "errors": e[k], "scene_id": v.scene_id,
                                    "gt_visib_fracts": {g: 1.0 for g in e[k]}})

    def recall(kind, th):
        matches = []
        for v in views:
            scene_errs = [e for e in errs[kind] if e["scene_id"] == v.scene_id]
            valid = {0: [g[0] in targets.get((v.scene_id, 0), {}) for g in v.gts]}
            gts = {0: [{"obj_id": g[0]} for g in v.gts]}
            matches += pose_matching.match_poses_scene(v.scene_id, gts, {0: [{"visib_fract": 1.0}] * len(v.gts)},
                                                       valid, scene_errs, [th], -1)
        return score.calc_localization_scores(sorted({v.scene_id for v in views}), sorted(info), matches, -1,
                                              do_print=False)["recall"]

    ar = {"ar_mssd": np.mean([recall("mssd", t) for t in pe.BOP_MSSD_THRESHOLDS]),
          "ar_mspd": np.mean([recall("mspd", t) for t in pe.BOP_MSPD_THRESHOLDS]),
          "ar_vsd": np.mean([recall(f"vsd{k}", t) for k in range(10) for t in pe.VSD_THRESHOLDS])}
    ar["ar"] = float(np.mean(list(ar.values())))
    return ar


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--frames", type=int, default=7713)
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        convert_apc2016_predictions(Path(a.shared) / "apc2016" / "evaluation" / "predictions.mat", tmp / "p.csv")
        rows, _ = read_pose_csv(tmp / "p.csv")
        write_models(tmp / "models", Catalog(), list(range(1, 40)))
        info = read_models_info(tmp / "models" / "models_info.json")
        pts = model_points(tmp / "models", range(1, 40))
        from shelftote.bop import model_renderer

        renderer = model_renderer(tmp / "models")
    ok = rows.has_pose()
    rng = np.random.default_rng(0)
    gt = rows.take(ok)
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
    assert nn == acc["n_scored"] and abs(100 * gr / nn - acc["rot_acc"]) < 1e-9
    lines.append(f"apc16: {len(est)} estimates in {t_fast:.3f} s, the per-row loop {t_loop:.3f} s, x{t_loop / t_fast:.0f}")

    views, vrows = synthetic_views(gt, est, renderer)
    t = time.perf_counter()
    records = pose_scoring.bop_errors(views, vrows, pts, info, renderer)
    b = pose_scoring.bop_scores(views, records, info)
    t_bop = time.perf_counter() - t
    line = (f"bop (exact, VSD per view): {len(est)} estimates, {b['n_targets']} targets in {len(views)} views in "
            f"{t_bop:.2f} s (AR {b['ar']:.3f}: VSD {b['ar_vsd']:.3f}, MSSD {b['ar_mssd']:.3f}, MSPD {b['ar_mspd']:.3f})")
    t = time.perf_counter()
    ref = bop_toolkit_reference(views, vrows, pts, info, renderer)
    t_ref = time.perf_counter() - t
    if ref is not None:
        line += (f"; bop_toolkit's functions on the same data {t_ref:.1f} s, x{t_ref / t_bop:.1f} slower, AR "
                 f"{ref['ar']:.3f} (VSD {ref['ar_vsd']:.3f}, MSSD {ref['ar_mssd']:.3f}, MSPD {ref['ar_mspd']:.3f})")
    lines.append(line)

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
    segmentation.apc16_summary(objs)
    t_fast = time.perf_counter() - t
    n_loop = max(200, n_frames // 20)
    t = time.perf_counter()
    for f in range(n_loop):
        for j in range(k):
            pred, g = conf[j] > thr[j], label == j + 1
            tp = int((pred & g).sum()); fp = int((pred & ~g).sum()); fn = int((~pred & g).sum())
            assert (tp, fp, fn) == tuple(counts[f, j])
    t_loop = (time.perf_counter() - t) * n_frames / n_loop
    lines.append(f"segmentation: {n_frames} frames x {k} objects in {t_fast:.1f} s, the per-object loop {t_loop:.1f} s "
                 f"(timed on {n_loop} frames, scaled), x{t_loop / t_fast:.1f}")
    for line in lines:
        print(line)
    if a.readme:
        import readme

        readme.update("scoring", "Scoring (`python benchmarks/scoring.py`, one process, 2 cores):\n\n" +
                      "\n".join(f"- {line}" for line in lines))


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
