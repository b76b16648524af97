"""Segmentation metrics: the APC 2016 protocol and plain pixel P/R/F/IoU. Pure functions on boolean masks.

APC 2016 (`runEval.m` + `getError.m`, apc-vision-toolbox): per frame and object, P = tp / (tp + fp),
R = tp / (tp + fn), both undefined (NaN) when tp < 200 pixels; per object, the mean over frames ignoring
undefined values; then the mean over objects ignoring undefined; F = 2 P R / (P + R) from those means.
"""

from __future__ import annotations

import numpy as np

MIN_TP_PX = 200


def confusion(pred: np.ndarray, gt: np.ndarray) -> tuple[int, int, int]:
    """(tp, fp, fn) pixel counts of boolean HxW masks."""
    pred, gt = np.asarray(pred, bool), np.asarray(gt, bool)
    tp = int(np.count_nonzero(pred & gt))
    return tp, int(np.count_nonzero(pred)) - tp, int(np.count_nonzero(gt)) - tp


def confusion_per_object(pred: np.ndarray, label: np.ndarray, obj_ids) -> np.ndarray:
    """k x 3 (tp, fp, fn) for a k x H x W boolean prediction stack against one HxW label image (object ids).

    One histogram of the label image gives every object's labelled pixel count; per object, the labels under
    its predicted pixels give tp (those equal to its id) and fp (the rest); fn = labelled - tp."""
    obj_ids = np.asarray(obj_ids, dtype=np.int64)
    lab = label.ravel()
    hist = np.bincount(lab, minlength=int(max(obj_ids.max(initial=0), 0)) + 1)
    flat = pred.reshape(len(obj_ids), -1)
    out = np.empty((len(obj_ids), 3), np.int64)
    for j, oid in enumerate(obj_ids):
        under = lab[flat[j]]
        tp = int(np.count_nonzero(under == oid))
        out[j] = (tp, len(under) - tp, int(hist[oid]) - tp)
    return out


def apc16_frame_pr(tp, fp, fn, min_tp: int = MIN_TP_PX) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame precision and recall arrays from count arrays, NaN where tp < `min_tp`."""
    tp, fp, fn = (np.asarray(x, dtype=np.float64) for x in (tp, fp, fn))
    with np.errstate(invalid="ignore", divide="ignore"):
        p = tp / (tp + fp)
        r = tp / (tp + fn)
    undefined = tp < min_tp
    p[undefined] = np.nan
    r[undefined] = np.nan
    return p, r


def nanmean(x) -> float:
    """Mean ignoring NaN; NaN for no values (MATLAB `nanmean` without the warning)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else float("nan")


def f_score(p: float, r: float) -> float:
    """2 P R / (P + R); NaN when undefined."""
    if not (np.isfinite(p) and np.isfinite(r)) or p + r == 0:
        return float("nan") if not (np.isfinite(p) and np.isfinite(r)) else 0.0
    return 2.0 * p * r / (p + r)


def apc16_object_pr(tp, fp, fn) -> tuple[float, float]:
    """Per-object (P, R): mean over that object's frames of the defined per-frame values."""
    p, r = apc16_frame_pr(tp, fp, fn)
    return nanmean(p), nanmean(r)


def apc16_summary(object_pr: list[tuple[float, float]]) -> dict:
    """Mean P and R over objects (ignoring undefined), and F from the means (percent)."""
    P = nanmean([p for p, _ in object_pr])
    R = nanmean([r for _, r in object_pr])
    return {"precision": 100 * P, "recall": 100 * R, "f_score": 100 * f_score(P, R), "n_objects": len(object_pr),
            "n_defined": int(sum(np.isfinite(p) for p, _ in object_pr))}


def pixel_prf(tp: int, fp: int, fn: int) -> dict:
    """Pooled pixel precision, recall, F1 and IoU = tp / (tp + fp + fn), percent (NaN where undefined)."""
    p = tp / (tp + fp) if tp + fp else float("nan")
    r = tp / (tp + fn) if tp + fn else float("nan")
    iou = tp / (tp + fp + fn) if tp + fp + fn else float("nan")
    return {"precision": 100 * p, "recall": 100 * r, "f_score": 100 * f_score(p, r), "iou": 100 * iou}
