"""Task harnesses: run a method (or read its predictions), match, accumulate by breakdown, and return a result
dict that `report.py` prints and writes. Each phase is its own function, as pycocotools' evaluate /
accumulate / summarize."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np

from shelftote import images
from shelftote.bop import Dataset
from shelftote.catalog import Catalog
from shelftote.errors import InputError
from shelftote.predictions import (PoseRows, confidence_path, read_thresholds,
                                   write_thresholds)
from shelftote.progress import track

from . import breakdowns, pose_scoring, segmentation
from .reference import BREAKDOWN_COLUMNS


def _flags(obj_ids, models_info: dict[int, dict]) -> dict[str, np.ndarray]:
    """Per item: the deformable / no-depth / thin flags of its object, from the dataset's models_info.json (which
    holds the benchmark's objects.mat flags where it was converted with them), else from the catalogue."""
    cat = Catalog()

    def flag(o: int, f: str) -> bool:
        if f in models_info.get(o, {}):
            return bool(models_info[o][f])
        return cat.by_id(o).is_(f) if 1 <= o <= len(cat) else False

    return {f: np.array([flag(int(o), f) for o in obj_ids], bool) for f in ("deformable", "no_depth", "thin")}


# --- pose ---------------------------------------------------------------------------------------------------

def pose_ground_truth(ds: Dataset, split: str) -> tuple[PoseRows, dict]:
    """World-frame GT rows for the posed instances of `split`, and their per-row attributes."""
    cols = {k: [] for k in ("scene_id", "obj_id", "R", "t", "venue", "env", "clutter", "occ")}
    for sc in ds.scenes(split):
        for _, inst in sc.posed_objects():
            cols["scene_id"].append(sc.scene_id)
            cols["obj_id"].append(inst.obj_id)
            cols["R"].append(inst.obj_to_world[:3, :3])
            cols["t"].append(inst.obj_to_world[:3, 3])
            cols["venue"].append(sc.venue)
            cols["env"].append(sc.environment)
            cols["clutter"].append(sc.clutter)
            cols["occ"].append(inst.occlusion)
    n = len(cols["scene_id"])
    if n == 0:
        raise InputError(ds.root, f"split {split!r} has no objects with ground-truth poses")
    gt = PoseRows(np.array(cols["scene_id"]), np.full(n, -1), np.array(cols["obj_id"]), np.ones(n),
                  np.array(cols["R"]), np.array(cols["t"]), np.full(n, -1.0), np.arange(n))
    attrs = {k: cols[k] for k in ("venue", "env", "clutter", "occ")}
    return gt, attrs


def without_ground_truth(scene, keep_labels: bool = False):
    """A copy of `scene` with what a method must not see removed: object poses and occlusion, true camera
    poses, clean depth, instance masks, and (unless `keep_labels`, for segmentation-oracle ablations) the
    label images. Object ids and names stay: the APC task gives the list of objects in each bin."""
    import dataclasses

    frames = [dataclasses.replace(fr, mask_sources={}, cam_to_world_true=None, depth_clean_source=None,
                                  label_source=fr.label_source if keep_labels else None) for fr in scene.frames]
    objects = [dataclasses.replace(o, obj_to_world=None, occlusion=None) for o in scene.objects]
    extra = {k: v for k, v in scene.extra.items()
             if k in ("source", "bin_to_world", "clutter_level", "workspace", "background_model")}
    return dataclasses.replace(scene, objects=objects, frames=frames, extra=extra)


def attach_background(scene, root, cache: dict | None = None) -> None:
    """Where the scene names a pre-scanned background (`background_model`, a bin or tote scan in the dataset's
    models/bins/, in the bin's frame), put its points in the world frame into `scene.extra["background_points"]`
    (N x 3 meters) for the method."""
    import trimesh

    from shelftote.errors import InputError
    from shelftote.transforms import apply

    rel = scene.extra.get("background_model")
    if not rel:
        return
    path = Path(root) / rel
    cache = {} if cache is None else cache
    if path not in cache:
        if not path.is_file():
            raise InputError(path, "file not found (scene_info.json names it as the background scan)")
        cache[path] = np.asarray(trimesh.load(path, process=False).vertices, dtype=np.float64)
    scene.extra["background_points"] = apply(np.asarray(scene.extra.get("bin_to_world", np.eye(4))), cache[path])


def run_pose_method(ds: Dataset, split: str, method) -> PoseRows:
    """Call `method.predict` on every scene; timing per scene goes into the `time` column."""
    from shelftote.show import load_models

    rows = []
    scene_ids = ds.scene_ids(split)
    models = load_models(ds, list(ds.models_info))
    oracle = bool(getattr(method, "oracle_segmentation", False))
    scans: dict = {}
    for sid in track(scene_ids, total=len(scene_ids), description=f"{method.name} pose", unit="scenes"):
        sc = without_ground_truth(ds.scene(split, sid), keep_labels=oracle)
        attach_background(sc, ds.root, scans)
        t0 = time.perf_counter()
        ests = method.predict(sc, models)
        dt = time.perf_counter() - t0
        for obj_id, T, score in ests:
            T = np.asarray(T, dtype=np.float64)
            rows.append((sid, int(obj_id), float(score), T[:3, :3], T[:3, 3], dt))
    n = len(rows)
    if n == 0:
        return PoseRows.empty()
    return PoseRows(np.array([r[0] for r in rows]), np.full(n, -1), np.array([r[1] for r in rows]),
                    np.array([r[2] for r in rows]), np.array([r[3] for r in rows]), np.array([r[4] for r in rows]),
                    np.array([r[5] for r in rows]), np.arange(2, n + 2))


def evaluate_pose(ds: Dataset, split: str, est: PoseRows, with_bop: bool = True) -> dict:
    gt, attrs = pose_ground_truth(ds, split)
    from .models_io import apc16_symmetries

    sym = apc16_symmetries(ds.models_info, ds.root / "models" / "models_info.json")
    match = pose_scoring.apc16_match(gt, est, sym)
    # each estimate takes its matched GT's attributes (occlusion); unmatched ones their scene's
    scene_attr = {}
    for i in range(len(gt)):
        scene_attr[int(gt.scene_id[i])] = (attrs["venue"][i], attrs["env"][i], attrs["clutter"][i])
    venue, env, clutter, occ = [], [], [], []
    for i in range(len(est)):
        g = int(match.gt_row[i])
        v, e, c = scene_attr.get(int(est.scene_id[i]), ("synthetic", "shelf", 0))
        venue.append(v); env.append(e); clutter.append(c)
        occ.append(attrs["occ"][g] if g >= 0 else None)
    fl = _flags(est.obj_id, ds.models_info)
    bm = breakdowns.masks(venue, env, clutter, occ, fl["deformable"], fl["no_depth"], fl["thin"])
    table = {col: pose_scoring.apc16_accumulate(match, bm[col]) for col in BREAKDOWN_COLUMNS}
    per_object = {}
    for oid in sorted(set(est.obj_id.tolist())):
        per_object[int(oid)] = pose_scoring.apc16_accumulate(match, est.obj_id == oid)
    out = {"task": "pose", "metric": "apc16", "table": table, "per_object": per_object,
           "n_gt": len(gt), "n_est": len(est), "mean_time_s_per_scene": _mean_scene_time(est)}
    if with_bop and (ds.root / "models").is_dir():
        from .models_io import model_points

        pts = model_points(ds.root / "models", set(gt.obj_id.tolist()) | set(est.obj_id.tolist()))
        errs = pose_scoring.bop_errors(gt, est, pts, ds.models_info)
        out["bop"] = pose_scoring.bop_accumulate(errs, gt, est, ds.models_info)
    return out


def _mean_scene_time(est: PoseRows) -> float | None:
    t = {}
    for s, dt in zip(est.scene_id.tolist(), est.time.tolist()):
        t[s] = dt
    vals = [v for v in t.values() if v >= 0]
    return float(np.mean(vals)) if vals else None


# --- segmentation -------------------------------------------------------------------------------------------

def _gt_label(frame, scene) -> np.ndarray | None:
    """The frame's label image (object ids), or one built from the posed instances' visible masks."""
    label = frame.label
    if label is not None:
        return label
    out = None
    for g, inst in scene.posed_objects():
        m = frame.mask(g)
        if m is not None:
            out = np.zeros(m.shape, np.uint8) if out is None else out
            out[m] = inst.obj_id
    return out


def run_segmentation_method(ds: Dataset, split: str, method, out_dir: Path | None) -> Path:
    """Run `method` and write its confidences in the segmentation prediction format; returns the folder."""
    import tempfile

    root = Path(out_dir) / "predictions" if out_dir else Path(tempfile.mkdtemp(prefix="shelftote-seg-"))
    thresholds = {}
    scene_ids = ds.scene_ids(split)
    for sid in track(scene_ids, total=len(scene_ids), description=f"{method.name} segmentation", unit="scenes"):
        sc = ds.scene(split, sid)
        conf, thr = method.predict(sc)
        thresholds[sid] = {int(k): float(v) for k, v in thr.items()}
        for im_id, per_obj in conf.items():
            for oid, c in per_obj.items():
                c = np.asarray(c, dtype=np.float64)
                p = confidence_path(root, split, sid, int(im_id), int(oid))
                p.parent.mkdir(parents=True, exist_ok=True)
                images.write_png(p, np.round(np.clip(c, 0, 1) * 65535).astype(np.uint16))
    write_thresholds(root, thresholds)
    return root


def evaluate_segmentation(ds: Dataset, split: str, pred_root: Path) -> dict:
    """APC 2016 protocol per (scene, object), breakdowns over those pairs; plus pooled pixel P/R/F/IoU."""
    thresholds = read_thresholds(pred_root)
    items, pooled = [], np.zeros(3, np.int64)
    scene_ids = ds.scene_ids(split)
    for sid in track(scene_ids, total=len(scene_ids), description="segmentation", unit="scenes"):
        sc = ds.scene(split, sid)
        if sid not in thresholds:
            raise InputError(pred_root / "thresholds.json", f"no thresholds for scene {sid}")
        oids = sorted({o.obj_id for o in sc.objects})
        missing = [o for o in oids if o not in thresholds[sid]]
        if missing:
            raise InputError(pred_root / "thresholds.json", f"scene {sid}: no threshold for object {missing[0]}")
        thr = np.array([thresholds[sid][o] for o in oids])
        counts = []
        for fr in sc.frames:
            gt = _gt_label(fr, sc)
            if gt is None:
                continue
            conf = np.empty((len(oids),) + gt.shape, np.float64)
            for j, oid in enumerate(oids):
                p = confidence_path(pred_root, split, sid, fr.im_id, oid)
                if not p.is_file():
                    raise InputError(p, "file not found (every frame needs a confidence map per scene object)")
                conf[j] = images.read_uint16(p, gt.shape) / 65535.0
            counts.append(segmentation.confusion_per_object(conf > thr[:, None, None], gt, oids))
        if not counts:
            continue
        counts = np.stack(counts)  # frames x objects x (tp, fp, fn)
        pooled += counts.sum(axis=(0, 1))
        for j, oid in enumerate(oids):
            P, R = segmentation.apc16_object_pr(counts[:, j, 0], counts[:, j, 1], counts[:, j, 2])
            occ = [o.occlusion for o in sc.objects if o.obj_id == oid and o.occlusion is not None]
            items.append({"scene_id": sid, "obj_id": oid, "P": P, "R": R, "venue": sc.venue,
                          "env": sc.environment, "clutter": sc.clutter, "occ": float(np.mean(occ)) if occ else None})
    if not items:
        raise InputError(ds.root, f"split {split!r} has no segmentation labels to score")
    fl = _flags([it["obj_id"] for it in items], ds.models_info)
    bm = breakdowns.masks([it["venue"] for it in items], [it["env"] for it in items],
                          [it["clutter"] for it in items], [it["occ"] for it in items],
                          fl["deformable"], fl["no_depth"], fl["thin"])
    table = {}
    for col in BREAKDOWN_COLUMNS:
        sel = [(it["P"], it["R"]) for it, m in zip(items, bm[col]) if m]
        table[col] = segmentation.apc16_summary(sel) if sel else {"f_score": float("nan"), "n_objects": 0}
    per_object = {}
    for oid in sorted({it["obj_id"] for it in items}):
        per_object[int(oid)] = segmentation.apc16_summary([(it["P"], it["R"]) for it in items if it["obj_id"] == oid])
    return {"task": "segmentation", "metric": "apc16", "table": table, "per_object": per_object,
            "pixel": segmentation.pixel_prf(*(int(x) for x in pooled)), "n_pairs": len(items)}


def versions() -> dict:
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version()}
    for p in ("shelftote", "numpy", "scipy", "opencv-python-headless", "open3d", "torch", "sapien"):
        try:
            out[p] = md.version(p)
        except md.PackageNotFoundError:
            pass
    return out
