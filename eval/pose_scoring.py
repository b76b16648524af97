"""Pose scoring in three phases (match, accumulate, report), for the `apc16` and `bop` protocols.

Ground truth and estimates are `PoseRows` (shelftote.predictions); keys are (scene_id, im_id, obj_id), with
im_id = -1 for world-frame (multi-view) poses.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from shelftote.predictions import PoseRows

from . import pose as pe

ROT_THRESHOLD_DEG = 15.0
TRANS_THRESHOLD_M = 0.05


@dataclass
class Apc16Match:
    """Per estimate: status ('scored', 'no_pose', 'low_confidence', 'no_gt'), matched GT row, errors."""

    status: np.ndarray
    gt_row: np.ndarray
    rot_err_deg: np.ndarray
    trans_err_m: np.ndarray


def _gt_index(gt: PoseRows) -> dict[tuple[int, int, int], list[int]]:
    idx = defaultdict(list)
    for i in range(len(gt)):
        idx[(int(gt.scene_id[i]), int(gt.im_id[i]), int(gt.obj_id[i]))].append(i)
    return idx


def apc16_match(gt: PoseRows, est: PoseRows, symmetry: dict[int, tuple[int, int, int]]) -> Apc16Match:
    """Match each estimate to the GT instance of the same object (same scene and image) nearest in
    translation, as `getError.m`; compute rotation (per-axis symmetric Euler) and translation errors.
    Estimates with NaN poses are 'no_pose', with confidence <= 0 'low_confidence' (both skipped by the
    original), without any GT instance of their object 'no_gt' (ignored by the original)."""
    n = len(est)
    status = np.full(n, "scored", dtype=object)
    gt_row = np.full(n, -1, dtype=np.int64)
    idx = _gt_index(gt)
    has_pose = est.has_pose()
    for i in range(n):
        cands = idx.get((int(est.scene_id[i]), int(est.im_id[i]), int(est.obj_id[i])))
        if not cands:
            status[i] = "no_gt"
            continue
        if not has_pose[i]:
            status[i] = "no_pose"
            continue
        d = np.linalg.norm(gt.t_m[cands] - est.t_m[i], axis=1)
        gt_row[i] = cands[int(np.argmin(d))]  # first of equals, as MATLAB's min
        if not est.score[i] > 0:
            status[i] = "low_confidence"
    rot = np.full(n, np.nan)
    trans = np.full(n, np.nan)
    m = gt_row >= 0
    if m.any():
        sym = np.array([symmetry.get(int(o), (0, 0, 0)) for o in est.obj_id[m]])
        rot[m] = pe.apc16_rotation_error_deg(est.R[m], gt.R[gt_row[m]], sym)
        trans[m] = pe.translation_error_m(est.t_m[m], gt.t_m[gt_row[m]])
    return Apc16Match(status, gt_row, rot, trans)


def apc16_accumulate(match: Apc16Match, subset: np.ndarray | None = None) -> dict:
    """Accuracies (percent) over the estimates in `subset` (boolean mask; default all).

    rot_acc / trans_acc: over scored estimates (the original's numbers); *_strict: over scored + skipped
    (no pose or confidence <= 0), the skipped counted as failures."""
    sel = np.ones(len(match.status), bool) if subset is None else subset
    scored = sel & (match.status == "scored")
    skipped = sel & np.isin(match.status, ["no_pose", "low_confidence"])
    good_r = scored & (match.rot_err_deg < ROT_THRESHOLD_DEG)
    good_t = scored & (match.trans_err_m < TRANS_THRESHOLD_M)
    n, n_all = int(scored.sum()), int(scored.sum() + skipped.sum())

    def pct(k, d):
        return float(100.0 * k / d) if d else float("nan")

    return {"rot_acc": pct(good_r.sum(), n), "trans_acc": pct(good_t.sum(), n),
            "rot_acc_strict": pct(good_r.sum(), n_all), "trans_acc_strict": pct(good_t.sum(), n_all),
            "n_scored": n, "n_skipped": int(skipped.sum()),
            "n_no_pose": int((sel & (match.status == "no_pose")).sum()),
            "n_low_confidence": int((sel & (match.status == "low_confidence")).sum()),
            "n_no_gt": int((sel & (match.status == "no_gt")).sum())}


# --- bop ----------------------------------------------------------------------------------------------------

@dataclass
class BopErrors:
    """Per (estimate, candidate GT) pair errors; model units mm, MSPD px (NaN when no camera)."""

    est_row: np.ndarray
    gt_row: np.ndarray
    re_deg: np.ndarray
    te_mm: np.ndarray
    add_mm: np.ndarray
    adi_mm: np.ndarray
    mssd_mm: np.ndarray
    mspd_px: np.ndarray
    groups: dict = field(default_factory=dict)  # key -> (est rows, gt rows)


class _ModelCache:
    """Per object: model points, their KD-tree and their images under every symmetry (S x N x 3), so that a
    pair's ADD-S is one tree query and its MSSD / MSPD one broadcast, with the same values as the reference
    functions in `pose.py` (compared in tests/test_eval_metrics.py)."""

    def __init__(self, pts: np.ndarray, syms: list[dict]):
        from scipy.spatial import cKDTree

        self.pts = pts
        self.tree = cKDTree(pts)
        Rs = np.stack([s["R"] for s in syms])
        ts = np.stack([np.asarray(s["t"]).reshape(3) for s in syms])
        self.sym_pts = np.einsum("sij,nj->sni", Rs, pts) + ts[:, None, :]

    def errors(self, Re, te_, Rg, tg, K=None):
        e = self.pts @ Re.T + te_
        g = self.pts @ Rg.T + tg
        add = float(np.linalg.norm(e - g, axis=1).mean())
        # ADD-S: nearest estimated point of each GT point = nearest model point of R_e^T (g - t_e)
        adi = float(self.tree.query((g - te_) @ Re)[0].mean())
        # MSSD in the GT's model frame: ||R_g^T (e - t_g) - S x||
        e_in_gt = (e - tg) @ Rg
        mssd_ = float(np.sqrt(((e_in_gt[None] - self.sym_pts) ** 2).sum(axis=2)).max(axis=1).min())
        mspd_ = np.nan
        if K is not None:
            gs = self.sym_pts @ Rg.T + tg  # S x N x 3 in the camera
            pe_ = e @ K.T
            pe_ = pe_[:, :2] / pe_[:, 2:3]
            pg = gs @ K.T
            pg = pg[..., :2] / pg[..., 2:3]
            mspd_ = float(np.sqrt(((pe_[None] - pg) ** 2).sum(axis=2)).max(axis=1).min())
        return add, adi, mssd_, mspd_


def bop_errors(gt: PoseRows, est: PoseRows, models: dict[int, np.ndarray], models_info: dict[int, dict],
               K: np.ndarray | None = None) -> BopErrors:
    """Errors of every estimate against every GT instance of the same object in the same image/scene.
    `models`: obj_id -> nx3 model points in mm. `K` enables MSPD for per-image poses."""
    idx = _gt_index(gt)
    cache = {oid: _ModelCache(models[oid], pe.symmetry_transformations(models_info[oid]))
             for oid in set(est.obj_id.tolist()) if oid in models_info and oid in models}
    cols = defaultdict(list)
    groups = defaultdict(lambda: ([], []))
    has_pose = est.has_pose()
    for i in range(len(est)):
        key = (int(est.scene_id[i]), int(est.im_id[i]), int(est.obj_id[i]))
        cands = idx.get(key)
        if not cands or not has_pose[i]:
            continue
        c = cache[key[2]]
        Re, te_ = est.R[i], est.t_m[i] * 1000.0
        groups[key][0].append(i)
        for g in cands:
            Rg, tg = gt.R[g], gt.t_m[g] * 1000.0
            add_, adi_, mssd_, mspd_ = c.errors(Re, te_, Rg, tg, K if key[1] >= 0 else None)
            cols["est_row"].append(i)
            cols["gt_row"].append(g)
            cols["re_deg"].append(pe.re(Re, Rg))
            cols["te_mm"].append(pe.te(te_, tg))
            cols["add_mm"].append(add_)
            cols["adi_mm"].append(adi_)
            cols["mssd_mm"].append(mssd_)
            cols["mspd_px"].append(mspd_)
    for key, g in idx.items():
        groups[key][1].extend(g)
    arr = {k: np.asarray(cols[k]) for k in ("est_row", "gt_row", "re_deg", "te_mm", "add_mm", "adi_mm",
                                           "mssd_mm", "mspd_px")}
    if not cols:
        arr = {k: np.zeros(0, dtype=np.int64 if k.endswith("row") else np.float64) for k in arr}
    return BopErrors(**arr, groups=dict(groups))


def greedy_match(errors: BopErrors, err: np.ndarray, threshold_of_gt: np.ndarray, est: PoseRows) -> np.ndarray:
    """BOP matching for one error type: in each image/scene and object, estimates in decreasing score take the
    not-yet-matched GT with the lowest error below its threshold. Returns per GT row: matched (bool)."""
    matched = np.zeros(len(threshold_of_gt), bool)
    by_pair = {(int(e), int(g)): v for e, g, v in zip(errors.est_row, errors.gt_row, err)}
    for key, (est_rows, gt_rows) in errors.groups.items():
        if not est_rows:
            continue
        order = sorted(est_rows, key=lambda r: (-est.score[r], r))
        taken = set()
        for r in order:
            best, best_g = np.inf, None
            for g in gt_rows:
                v = by_pair.get((r, g), np.inf)
                if g not in taken and v < threshold_of_gt[g] and v < best:
                    best, best_g = v, g
            if best_g is not None:
                taken.add(best_g)
                matched[best_g] = True
    return matched


def bop_accumulate(errors: BopErrors, gt: PoseRows, est: PoseRows, models_info: dict[int, dict],
                   image_width: int = 640, subset_gt: np.ndarray | None = None) -> dict:
    """Recalls and average recalls: MSSD at 0.05..0.5 x diameter, MSPD at 5..50 px x width/640, ADD-S at
    0.1 x diameter; AR = mean of the available AR_MSSD and AR_MSPD (no VSD: it needs rendered depth)."""
    n_gt = len(gt)
    sel = np.ones(n_gt, bool) if subset_gt is None else subset_gt
    diam = np.array([models_info[int(o)]["diameter"] for o in gt.obj_id]) if n_gt else np.zeros(0)
    out = {"n_gt": int(sel.sum()), "n_est": len(est)}
    mssd_r = []
    for th in pe.BOP_MSSD_THRESHOLDS:
        m = greedy_match(errors, errors.mssd_mm, th * diam, est)
        mssd_r.append(float((m & sel).sum() / max(sel.sum(), 1)))
    out["mssd_recall"] = mssd_r
    out["mssd_ar"] = float(np.mean(mssd_r))
    if np.isfinite(errors.mspd_px).any():
        mspd_r = []
        for th in pe.BOP_MSPD_THRESHOLDS * image_width / 640.0:
            m = greedy_match(errors, errors.mspd_px, np.full(n_gt, th), est)
            mspd_r.append(float((m & sel).sum() / max(sel.sum(), 1)))
        out["mspd_recall"] = mspd_r
        out["mspd_ar"] = float(np.mean(mspd_r))
    else:
        out["mspd_ar"] = float("nan")
    m = greedy_match(errors, errors.adi_mm, 0.1 * diam, est)
    out["add_s_recall"] = float((m & sel).sum() / max(sel.sum(), 1))
    m = greedy_match(errors, errors.add_mm, 0.1 * diam, est)
    out["add_recall"] = float((m & sel).sum() / max(sel.sum(), 1))
    ars = [v for v in (out["mssd_ar"], out["mspd_ar"]) if np.isfinite(v)]
    out["ar"] = float(np.mean(ars)) if ars else float("nan")
    return out
