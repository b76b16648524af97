"""Affordance metrics of the ARC 2017 evaluator (arc-robot-vision `*/convnet/evaluate.m`). Pure functions.

Labels: 0 negative, 128 positive, 255 unlabeled. Suction: values >= 1 become 0.9999 and negative ones 0, then
smoothed with a Gaussian of sigma 7 px (MATLAB `imgaussfilt`: 31-tap kernel, replicated borders). Per image,
threshold Top-1 = max - 1e-4; Top 1 / 5 / 10 % = the 99th / 95th / 90th percentile (MATLAB `prctile`);
TP = prediction > threshold and label 128, FP = prediction > threshold and label 0; TP and FP are pooled over
all pixels of all images and precision = sum TP / (sum TP + sum FP). Grasps: the same per rotation of each
heightmap without smoothing, rotations whose label has no pixel < 255 skipped.
"""

from __future__ import annotations

import numpy as np

from shelftote.constants import AFFORDANCE_NEGATIVE as NEGATIVE
from shelftote.constants import AFFORDANCE_POSITIVE as POSITIVE
from shelftote.constants import AFFORDANCE_UNLABELED as UNLABELED

LEVELS = {"top1": None, "top1pct": 99.0, "top5pct": 95.0, "top10pct": 90.0}


def smooth_suction(pred: np.ndarray, sigma: float = 7.0) -> np.ndarray:
    """As `evaluate.m`: values >= 1 set to 0.9999 and values < 0 to 0 (those in [0.9999, 1) are kept), then
    Gaussian-smoothed as `imgaussfilt(x, 7)` (kernel radius ceil(2 sigma), replicated borders)."""
    from scipy.ndimage import gaussian_filter

    p = np.array(pred, dtype=np.float64)
    p[p >= 1] = 0.9999
    p[p < 0] = 0.0
    return gaussian_filter(p, sigma=sigma, truncate=np.ceil(2 * sigma) / sigma, mode="nearest")


def threshold(pred: np.ndarray, level: str) -> float:
    """Per-image threshold: Top-1 = max - 1e-4, else the percentile of `LEVELS` (MATLAB prctile = 'hazen')."""
    if level == "top1":
        return float(np.max(pred)) - 1e-4
    return float(np.percentile(pred, LEVELS[level], method="hazen"))


def tp_fp(pred: np.ndarray, label: np.ndarray, thr: float) -> tuple[int, int]:
    above = pred > thr
    return int(np.count_nonzero(above & (label == POSITIVE))), int(np.count_nonzero(above & (label == NEGATIVE)))


def has_labels(label: np.ndarray) -> bool:
    return bool(np.any(label < UNLABELED))


def precision(tp: int, fp: int) -> float:
    return 100.0 * tp / (tp + fp) if tp + fp else float("nan")


def match_pair(pred: np.ndarray, label: np.ndarray, smooth: bool) -> dict | None:
    """One image (or rotation): {level: (TP, FP)} above each level's threshold, or None when its label has no
    labelled pixel (skipped, as evaluate.m skips it)."""
    if not has_labels(label):
        return None
    p = smooth_suction(pred) if smooth else np.asarray(pred, dtype=np.float64)
    return {lv: tp_fp(p, label, threshold(p, lv)) for lv in LEVELS}


def pool(records) -> dict:
    """`records`: `match_pair`'s per image or rotation. Per level, precision (percent) of the pooled counts, and
    the counts; how many were scored and skipped."""
    sums = {lv: [0, 0] for lv in LEVELS}
    n = skipped = 0
    for rec in records:
        if rec is None:
            skipped += 1
            continue
        n += 1
        for lv, (tp, fp) in rec.items():
            sums[lv][0] += tp
            sums[lv][1] += fp
    out = {lv: precision(*sums[lv]) for lv in LEVELS}
    out["counts"] = {lv: {"tp": sums[lv][0], "fp": sums[lv][1]} for lv in LEVELS}
    out["n_scored"], out["n_skipped"] = n, skipped
    return out


def pooled_precision(pairs, smooth: bool) -> dict:
    """`pairs`: iterable of (prediction HxW, label HxW). `pool` of `match_pair` over them."""
    return pool(match_pair(pred, label, smooth) for pred, label in pairs)


def proposal_correct(u: float, v: float, angle_deg: float, pos_labels: list[tuple[np.ndarray, float]],
                     max_px: float = 4.0, max_angle_deg: float = 11.25) -> bool:
    """The thesis's proposal-level grasp criterion: correct if within `max_px` pixels and `max_angle_deg`
    (modulo 180, a parallel-jaw grasp's symmetry) of a positive label. `pos_labels`: [(HxW bool positive
    mask of a rotation, its angle in degrees)]."""
    for mask, ang in pos_labels:
        d_ang = abs((angle_deg - ang + 90.0) % 180.0 - 90.0)
        if d_ang > max_angle_deg + 1e-9:
            continue
        ys, xs = np.nonzero(mask)
        if len(xs) and np.min((xs - u) ** 2 + (ys - v) ** 2) <= max_px ** 2:
            return True
    return False


def grasp_rotation_pairs(pred: np.ndarray, labels, protocol: list | None = None):
    """(prediction, label) per rotation of one heightmap. `pred`: 16 x H x W in shelftote's rotation frames;
    `labels`: shelftote.arc2017.GraspLabels. Sets labelled with grasp endpoints (the real ARC 2017 set) are
    scored as `evaluate.m` scores them, on the original's 40 x 40 grid per rotation (`arc2017.grasp_label_grid`),
    the prediction max-pooled over each 8 x 8 cell of the padded map (`arc2017.maps_to_grid`; cells of the padding
    that a rotation brings into view score 0); sets with per-rotation label images at heightmap resolution.
    `protocol` (a list) gets "arc2017-grid" or "per-pixel" appended once."""
    from shelftote import arc2017

    grid = labels.grid()
    if protocol is not None and not protocol:
        protocol.append("per-pixel" if grid is None else "arc2017-grid")
    if grid is None:
        maps = labels.maps()
        for r in range(len(maps)):
            yield pred[r], maps[r]
        return
    scores = arc2017.maps_to_grid(pred)
    for k in range(len(grid)):
        yield scores[k], grid[k]
