"""The segmentation task (Table 2.1): per-object confidence maps of every view, thresholded per object, scored by
the APC 2016 protocol (`runEval.m`, eval/segmentation.py: mean per-object precision and recall over frames,
F-score from the means) by the thesis's breakdowns; plus pooled pixel P/R/F/IoU, and COCO mask AP (pycocotools,
one mask per object and view: the label image's object, the thresholded prediction scored by its mean
confidence).

Phases (shelftote.protocol.Task): run (the method's maps written, or the prediction folder given), match
(`match_segmentation`: `segmentation.confusion_per_object` per frame, `apc16_object_pr` per pair, COCO's masks),
accumulate (`accumulate_segmentation`: `apc16_summary` per breakdown, pooled pixels, COCOeval), summarize (the COCO
files written, the dataset's hash)."""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shelftote import argtypes, images
from shelftote.bop import Dataset
from shelftote.errors import InputError
from shelftote.params import EvalParams, option
from shelftote.predictions import confidence_path, read_thresholds, write_thresholds
from shelftote.progress import track

from . import breakdowns, segmentation
from . import reference as ref
from .methods import call


def gt_label(frame, scene) -> np.ndarray | None:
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
    root = Path(out_dir) / "predictions" if out_dir else Path(tempfile.mkdtemp(prefix="shelftote-seg-"))
    thresholds = {}
    scene_ids = ds.scene_ids(split)
    for sid in track(scene_ids, total=len(scene_ids), description=f"{method.name} segmentation", unit="scenes"):
        sc = ds.scene(split, sid)
        where = f"method {method.name!r}, scene {sid}"
        try:
            conf, thr = call(method, "predict", f"scene {sid}", sc)
            thresholds[sid] = {int(k): float(v) for k, v in thr.items()}
            items = [(int(im), int(oid), np.asarray(c, dtype=np.float64)) for im, per in conf.items()
                     for oid, c in per.items()]
        except (TypeError, ValueError, AttributeError) as e:
            raise InputError(None, f"{where}: predict must return ({{im_id: {{obj_id: HxW confidences}}}}, "
                                   f"{{obj_id: threshold}}) ({e})") from None
        shape = (sc.frames[0].intrinsics.height, sc.frames[0].intrinsics.width) if sc.frames else None
        for im_id, oid, c in items:
            if c.shape != shape or not np.isfinite(c).all():
                raise InputError(None, f"{where}, object {oid}, view {im_id}: confidences must be a finite "
                                       f"{shape} array, got {c.shape}")
            p = confidence_path(root, split, sid, im_id, oid)
            p.parent.mkdir(parents=True, exist_ok=True)
            images.write_png(p, np.round(np.clip(c, 0, 1) * 65535).astype(np.uint16))
    write_thresholds(root, thresholds)
    return root


@dataclass
class SegmentationMatch:
    """Per (scene, object) pair: the APC 2016 protocol's P and R with the pair's breakdown attributes; the pooled
    pixel counts (tp, fp, fn); COCO's ground truth and detections (None without COCO)."""

    items: list
    pooled: np.ndarray
    coco_gt: dict | None
    coco_dt: list | None


def match_segmentation(ds: Dataset, split: str, pred_root: Path, with_coco: bool = True) -> SegmentationMatch:
    """Each view's thresholded confidence maps against its label image: per (scene, object) the APC 2016
    protocol's precision and recall over the views, pooled pixel counts, and COCO's ground truth and detections.

    COCO's ground truth is the one the APC protocol scores: one mask per object and view from the label images
    (instances of one product merged, as the labels hold them), images numbered over the split, each naming its
    scene_id and im_id; the detections are in its image ids."""
    from shelftote.coco import rle

    thresholds = read_thresholds(pred_root)
    items, pooled = [], np.zeros(3, np.int64)
    coco_gt = {"images": [], "annotations": [], "categories": [{"id": i, "name": str(i)} for i in range(1, 256)]}
    coco_dt = []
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
            gt = gt_label(fr, sc)
            if gt is None:
                continue
            conf = np.empty((len(oids),) + gt.shape, np.float64)
            for j, oid in enumerate(oids):
                p = confidence_path(pred_root, split, sid, fr.im_id, oid)
                if not p.is_file():
                    raise InputError(p, "file not found (every frame needs a confidence map per scene object)")
                conf[j] = images.read_uint16(p, gt.shape) / 65535.0
            pred = conf > thr[:, None, None]
            counts.append(segmentation.confusion_per_object(pred, gt, oids))
            if with_coco:
                image_id = len(coco_gt["images"]) + 1
                coco_gt["images"].append({"id": image_id, "width": gt.shape[1], "height": gt.shape[0],
                                          "scene_id": sid, "im_id": fr.im_id})
                for j, oid in enumerate(oids):
                    m = gt == oid
                    if m.any():
                        coco_gt["annotations"].append({"id": len(coco_gt["annotations"]) + 1, "image_id": image_id,
                                                       "category_id": oid, "iscrowd": 0, "area": int(m.sum()),
                                                       "bbox": _bbox(m), "segmentation": rle(m)})
                    if pred[j].any():
                        coco_dt.append({"image_id": image_id, "category_id": oid, "segmentation": rle(pred[j]),
                                        "score": float(conf[j][pred[j]].mean()), "bbox": _bbox(pred[j]),
                                        "scene_id": sid, "im_id": fr.im_id})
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
    return SegmentationMatch(items, pooled, coco_gt if with_coco else None, coco_dt if with_coco else None)


def accumulate_segmentation(ds: Dataset, m: SegmentationMatch) -> dict:
    """The APC 2016 summary by the thesis's breakdowns and per object, pooled pixel P / R / F / IoU, and COCO mask
    AP (pycocotools) where there is COCO ground truth."""
    from shelftote.coco import segm_ap

    items = m.items
    fl = breakdowns.flags([it["obj_id"] for it in items], ds.models_info)
    bm = breakdowns.masks([it["venue"] for it in items], [it["env"] for it in items],
                          [it["clutter"] for it in items], [it["occ"] for it in items],
                          fl["deformable"], fl["no_depth"], fl["thin"])
    table = {}
    for col in ref.BREAKDOWN_COLUMNS:
        sel = [(it["P"], it["R"]) for it, keep in zip(items, bm[col]) if keep]
        table[col] = segmentation.apc16_summary(sel) if sel else {"f_score": float("nan"), "n_objects": 0}
    per_object = {}
    for oid in sorted({it["obj_id"] for it in items}):
        per_object[int(oid)] = segmentation.apc16_summary([(it["P"], it["R"]) for it in items if it["obj_id"] == oid])
    out = {"task": "segmentation", "metric": "apc16", "table": table, "per_object": per_object,
           "pixel": segmentation.pixel_prf(*(int(x) for x in m.pooled)), "n_pairs": len(items)}
    if m.coco_gt is not None and m.coco_gt["annotations"]:
        out["coco"] = segm_ap(m.coco_gt, m.coco_dt)
    return out


def write_coco(m: SegmentationMatch, folder: Path) -> None:
    """`coco_gt.json` and `coco_results.json`: the ground truth and detections COCO was scored on, so that
    pycocotools run on the two files gives the AP reported."""
    from shelftote.atomic import atomic_file

    if m.coco_gt is None or not m.coco_gt["annotations"]:
        return
    for name, obj in (("coco_gt.json", m.coco_gt), ("coco_results.json", m.coco_dt)):
        with atomic_file(Path(folder) / name) as f:
            json.dump(obj, f)


def evaluate_segmentation(ds: Dataset, split: str, pred_root: Path, with_coco: bool = True,
                          coco_out: Path | None = None) -> dict:
    """APC 2016 protocol per (scene, object), breakdowns over those pairs; pooled pixel P/R/F/IoU; COCO AP: match
    and accumulate in one call (what the task's phases do). With `coco_out`, COCO's ground truth and the
    predictions scored against it are written there (`write_coco`)."""
    m = match_segmentation(ds, split, pred_root, with_coco)
    out = accumulate_segmentation(ds, m)
    if coco_out is not None:
        write_coco(m, coco_out)
    return out


def _bbox(m: np.ndarray) -> list[float]:
    from shelftote.coco import coco_bbox

    return coco_bbox(m)


@dataclass
class SegmentationParams(EvalParams):
    no_coco: bool = option(False, "skip COCO mask AP (pycocotools)")


@dataclass
class SegmentationScoreParams:
    dataset: str = option(None, "the canonical dataset with the label images", required=True)
    pred: str = option(None, "a segmentation prediction folder (thresholds.json, maps)", required=True)
    split: str = option("test", "which split of the dataset", parse=argtypes.split_name)
    no_coco: bool = option(False, "skip COCO mask AP (pycocotools)")


class SegmentationTask:
    name = "segmentation"
    title = "Table 2.1-shaped: segmentation, mean % F-score (APC 2016 protocol)"
    dataset_help = "a canonical dataset with label images (default: the embedded mini benchmark)"
    Params = SegmentationParams
    ScoreParams = SegmentationScoreParams

    def default_dataset(self, params) -> Path:
        from shelftote.minibench import mini_benchmark

        return mini_benchmark("segmentation", regenerate=params.regenerate)

    def run(self, params, method, out) -> tuple[Dataset, Path, Path | None]:
        """(dataset, prediction folder, out): the method's confidence maps and thresholds written (under `out`,
        or a folder of the run's), or the given prediction folder."""
        ds = Dataset(params.dataset)
        ds.require_split(params.split)
        root = run_segmentation_method(ds, params.split, method, out) if method else Path(params.predictions)
        return ds, root, out

    def match(self, params, run) -> tuple[Dataset, SegmentationMatch, Path | None]:
        ds, root, out = run
        try:
            return ds, match_segmentation(ds, params.split, root, with_coco=not params.no_coco), out
        finally:
            if not params.predictions and not out:  # the run's own folder of maps, read once
                import shutil

                shutil.rmtree(root, ignore_errors=True)

    def accumulate(self, params, matched) -> tuple[Dataset, SegmentationMatch, dict, Path | None]:
        ds, m, out = matched
        return ds, m, accumulate_segmentation(ds, m), out

    def summarize(self, params, accumulated) -> dict:
        ds, m, result, out = accumulated
        if out:
            write_coco(m, out)
        result["dataset_sha256"] = ds.metadata_hash()
        return result

    def score(self, params) -> dict:
        ds = Dataset(params.dataset)
        r = evaluate_segmentation(ds, params.split, Path(params.pred), with_coco=not params.no_coco)
        return {"f_score": r["table"]["all"]["f_score"], "precision": r["table"]["all"].get("precision"),
                "recall": r["table"]["all"].get("recall"), "pixel": r["pixel"], "coco": r.get("coco"),
                "n_pairs": r["n_pairs"]}

    def table(self, result: dict, label: str):
        cols = ref.BREAKDOWN_COLUMNS
        t = result["table"]
        rows = [(f"{label} (F)", [t[c].get("f_score") for c in cols])]
        rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_2_1.items()]
        return [ref.COLUMN_TITLES[c] for c in cols], rows

    def plots(self, result: dict, label: str):
        from .report import breakdown_plots

        return breakdown_plots(result, "f_score", "F-score (%)", "F-score (%)")

    def html_extra(self, result: dict) -> str:
        from .report import fmt

        p = result["pixel"]
        out = (f"<p>Pooled pixels: precision {fmt(p['precision'])} %, recall {fmt(p['recall'])} %, "
               f"F {fmt(p['f_score'])} %, IoU {fmt(p['iou'])} %.</p>")
        if result.get("coco"):
            c = result["coco"]
            out += (f"<p>COCO mask AP (pycocotools, one mask per object and view): AP {fmt(c['ap'])}, "
                    f"AP<sub>50</sub> {fmt(c['ap50'])}, AP<sub>75</sub> {fmt(c['ap75'])}.</p>")
        return out
