"""Pose scoring in three phases (match, accumulate, report), for the `apc16` and `bop` protocols.

Ground truth and estimates are `PoseRows` (shelftote.predictions); keys are (scene_id, im_id, obj_id), with
im_id = -1 for world-frame (multi-view) poses.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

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


def beyond_instances(gt: PoseRows, est: PoseRows) -> np.ndarray:
    """Per estimate: True where its scene (and image) already has as many earlier estimates of its object as
    ground-truth instances of it (file order).

    `getError.m` scores every prediction row against its object's nearest instance, so such rows are counted
    again, as they are here: the original system's own predictions.mat holds a pair of them
    (office/test/shelf/scene-0072: both dasani_water_bottle instances given one pose), and its numbers depend
    on them. This flag only makes them visible."""
    n_gt: dict = defaultdict(int)
    for i in range(len(gt)):
        n_gt[(int(gt.scene_id[i]), int(gt.im_id[i]), int(gt.obj_id[i]))] += 1
    seen: dict = defaultdict(int)
    out = np.zeros(len(est), bool)
    for i in range(len(est)):
        key = (int(est.scene_id[i]), int(est.im_id[i]), int(est.obj_id[i]))
        out[i] = n_gt[key] > 0 and seen[key] >= n_gt[key]
        seen[key] += 1
    return out


def apc16_accumulate(match: Apc16Match, subset: np.ndarray | None = None, n_missing: int = 0) -> dict:
    """Accuracies (percent) over the estimates in `subset` (boolean mask; default all).

    rot_acc / trans_acc: over scored estimates (the original's numbers); *_strict: over scored + skipped (no pose
    or confidence <= 0) + `n_missing` (ground-truth instances of the subset with no estimate at all), the skipped
    and missing counted as failures."""
    sel = np.ones(len(match.status), bool) if subset is None else subset
    scored = sel & (match.status == "scored")
    skipped = sel & np.isin(match.status, ["no_pose", "low_confidence"])
    good_r = scored & (match.rot_err_deg < ROT_THRESHOLD_DEG)
    good_t = scored & (match.trans_err_m < TRANS_THRESHOLD_M)
    n, n_all = int(scored.sum()), int(scored.sum() + skipped.sum()) + int(n_missing)

    def pct(k, d):
        return float(100.0 * k / d) if d else float("nan")

    return {"rot_acc": pct(good_r.sum(), n), "trans_acc": pct(good_t.sum(), n),
            "rot_acc_strict": pct(good_r.sum(), n_all), "trans_acc_strict": pct(good_t.sum(), n_all),
            "n_scored": n, "n_skipped": int(skipped.sum()), "n_missing": int(n_missing),
            "n_no_pose": int((sel & (match.status == "no_pose")).sum()),
            "n_low_confidence": int((sel & (match.status == "low_confidence")).sum()),
            "n_no_gt": int((sel & (match.status == "no_gt")).sum())}


# --- bop ----------------------------------------------------------------------------------------------------
#
# The BOP 2019 localization protocol, as bop_toolkit's eval_bop19_pose.py (eval_calc_errors.py ->
# eval_calc_scores.py: pose_matching.match_poses_scene, score.calc_localization_scores) computes it, per image:
# - targets: per image and object, inst_count = the GT instances with visib_fract >= 0.1 (test_targets_bop19);
# - per target, the inst_count estimates of highest score (ties in file order) are evaluated against every GT
#   instance of their object in the image: VSD (1 where the two bounding spheres' projections cannot overlap),
#   MSSD, ADD, ADD-S (infinite where the centres are a diameter or more apart), MSPD;
# - valid GT instances (visib_gt_min = -1): per target object, its inst_count most visible instances;
# - per image and object, estimates in decreasing score greedily take the valid, unmatched GT instance with the
#   lowest error below the threshold (strictly); recall = matches / sum of inst_count over all targets;
# - MSSD, ADD, ADD-S errors are divided by the object's diameter, MSPD multiplied by 640 / image width;
#   AR_VSD = mean recall over tau in 0.05..0.5 x threshold in 0.05..0.5, AR_MSSD over 0.05..0.5, AR_MSPD over
#   5..50 px; AR = mean(AR_VSD, AR_MSSD, AR_MSPD).


@dataclass
class BopView:
    """One image: camera matrix, size, its GT instances (obj_id, R, t in mm, visib_fract) in scene_gt order,
    and a loader of its depth image in mm (None: no depth, so no VSD)."""

    scene_id: int
    im_id: int
    K: np.ndarray | None
    width: int
    gts: list[tuple[int, np.ndarray, np.ndarray, float]]
    depth_mm: object = None


@dataclass
class BopRecord:
    """One evaluated estimate: its view, object, score, row in the estimates, and its errors against each GT
    instance of its object in the view: {kind: {gt_id: [value(s)]}} (VSD: one value per tau)."""

    view: tuple[int, int]
    obj_id: int
    score: float
    est_row: int
    errors: dict


def bop_targets(views: list[BopView], visib_min: float = 0.1) -> dict[tuple[int, int], dict[int, int]]:
    """{(scene_id, im_id): {obj_id: inst_count}}: the GT instances with visib_fract >= visib_min, as BOP's
    test_targets_bop19.json counts them."""
    out: dict[tuple[int, int], dict[int, int]] = {}
    for v in views:
        for oid, _, _, vis in v.gts:
            if vis >= visib_min:
                out.setdefault((v.scene_id, v.im_id), {})
                out[(v.scene_id, v.im_id)][oid] = out[(v.scene_id, v.im_id)].get(oid, 0) + 1
    return out


PROBE = 256  # points of a model whose errors bound each symmetry's maximum from below (_PoseCache._min_max)
CHUNK = 8  # symmetries whose exact maxima are computed together


class _PoseCache:
    """Per object: model points (mm), their KD-tree and its symmetries, so that a pair's ADD-S is one tree query
    and its MSSD / MSPD a few broadcasts over the symmetries a lower bound does not rule out, with the values of
    the reference functions in `pose.py` (compared in tests/test_eval_metrics.py)."""

    def __init__(self, pts: np.ndarray, syms: list[dict]):
        from scipy.spatial import cKDTree

        self.pts = pts
        self.tree = cKDTree(pts)
        self.Rs = np.stack([s["R"] for s in syms]).astype(np.float64)
        self.ts = np.stack([np.asarray(s["t"], dtype=np.float64).reshape(3) for s in syms])
        far = np.argsort(-np.linalg.norm(pts - pts.mean(axis=0), axis=1), kind="stable")[:PROBE // 2]
        self.probe = np.unique(np.concatenate([far, np.linspace(0, len(pts) - 1, PROBE // 2).astype(np.int64)]))

    def add(self, Re, te_, Rg, tg) -> float:
        return float(np.linalg.norm((self.pts @ Re.T + te_) - (self.pts @ Rg.T + tg), axis=1).mean())

    def adi(self, Re, te_, Rg, tg) -> float:
        # nearest estimated point of each GT point = nearest model point of R_e^T (g - t_e)
        return float(self.tree.query(((self.pts @ Rg.T + tg) - te_) @ Re)[0].mean())

    def mssd(self, Re, te_, Rg, tg) -> float:
        e_in_gt = ((self.pts @ Re.T + te_) - tg) @ Rg  # ||R_g^T (e - t_g) - S x||

        def dist(syms, idx):
            return np.sqrt(((e_in_gt[idx][None] - self.symmetric_points(syms, idx)) ** 2).sum(axis=2))

        return self._min_max(dist)

    def mspd(self, Re, te_, Rg, tg, K) -> float:
        pe_ = (self.pts @ Re.T + te_) @ K.T
        pe_ = pe_[:, :2] / pe_[:, 2:3]

        def dist(syms, idx):
            pg = (self.symmetric_points(syms, idx) @ Rg.T + tg) @ K.T
            pg = pg[..., :2] / pg[..., 2:3]
            return np.sqrt(((pe_[idx][None] - pg) ** 2).sum(axis=2))

        return self._min_max(dist)

    def symmetric_points(self, syms: np.ndarray | None = None, idx: np.ndarray | None = None) -> np.ndarray:
        """S x x: the model points `idx` (default all) under the symmetries `syms` (default all), len(syms) x
        len(idx) x 3, made only for those asked: elementwise products and sums in a fixed order, so each value is
        the same float whichever subset it is made in (the whole S x N array of a dense model with a continuous
        symmetry would be hundreds of MB)."""
        R = self.Rs if syms is None else self.Rs[syms]
        t = self.ts if syms is None else self.ts[syms]
        p = self.pts if idx is None else self.pts[idx]
        out = R[:, None, :, 0] * p[None, :, None, 0]
        out += R[:, None, :, 1] * p[None, :, None, 1]
        out += R[:, None, :, 2] * p[None, :, None, 2]
        out += t[:, None, :]
        return out

    def _min_max(self, dist) -> float:
        """min over symmetries s of max over points x of dist(s, x), exactly as the whole S x N array gives it,
        without computing every row: each row's max over a probe of points (the farthest from the centroid,
        where the maximum is usually attained, and every k-th) is a lower bound of its max; rows are taken in
        the order of their bounds, whole, in chunks, until the next bound is no lower than the best whole row;
        the rows left have a max at least their bound, so none is lower. Each row's values are computed by the
        same arithmetic as the whole array's, so the minimum is the same float."""
        S, N = len(self.Rs), len(self.pts)
        every = np.arange(N)
        if S <= CHUNK or N <= 2 * PROBE:  # few symmetries or points: the whole array is cheaper
            return float(dist(np.arange(S), every).max(axis=1).min())
        bound = dist(np.arange(S), self.probe).max(axis=1)
        order = np.argsort(bound, kind="stable")
        best = np.inf
        for k in range(0, S, CHUNK):
            rows = order[k:k + CHUNK]
            if bound[rows[0]] >= best:
                break
            best = min(best, float(dist(rows, every).max(axis=1).min()))
        return best


ERROR_KINDS = ("vsd", "mssd", "mspd", "add", "adi")


def bop_errors(views: list[BopView], est: PoseRows, models: dict[int, np.ndarray], models_info: dict[int, dict],
               renderer=None, kinds=ERROR_KINDS, targets=None) -> list[BopRecord]:
    """Errors of the evaluated estimates (see above). `est`: per-image rows (im_id >= 0: object-to-camera) or
    world-frame rows, matched to views with im_id -1; `models`: obj_id -> N x 3 points (mm); `renderer`: a
    shelftote.render.ModelRenderer holding the models (VSD; None skips it). Views without K get no MSPD or VSD,
    views without depth no VSD."""
    targets = bop_targets(views) if targets is None else targets
    view_of = {(v.scene_id, v.im_id): v for v in views}
    by_target: dict = defaultdict(list)
    has_pose = est.has_pose()
    for i in range(len(est)):
        key = (int(est.scene_id[i]), int(est.im_id[i]))
        if has_pose[i] and key in targets and int(est.obj_id[i]) in targets[key]:
            by_target[key + (int(est.obj_id[i]),)].append(i)
    caches: dict[int, _PoseCache] = {}
    records = []
    from shelftote.progress import track

    for (sid, im, oid), rows in track(sorted(by_target.items()), total=len(by_target), description="BOP errors",
                                      unit="targets"):
        v = view_of[(sid, im)]
        top = sorted(rows, key=lambda r: -est.score[r])[: targets[(sid, im)][oid]]  # stable: file order on ties
        if oid not in caches:
            caches[oid] = _PoseCache(models[oid], pe.symmetry_transformations(models_info[oid], pe.MAX_SYM_DISC_STEP))
        c, diam = caches[oid], float(models_info[oid]["diameter"])
        depth = v.depth_mm() if ("vsd" in kinds and renderer is not None and v.depth_mm is not None
                                 and v.K is not None) else None
        vsd_view = _VsdView(depth, v.K, renderer) if depth is not None else None
        for r in top:
            Re, te_ = est.R[r], est.t_m[r] * 1000.0
            errs = {k: {} for k in kinds}
            for g, (g_oid, Rg, tg, _) in enumerate(v.gts):
                if g_oid != oid:
                    continue
                near = np.linalg.norm(te_ - tg) < diam
                if "mssd" in kinds:
                    errs["mssd"][g] = [c.mssd(Re, te_, Rg, tg) if near else float("inf")]
                if "add" in kinds:
                    errs["add"][g] = [c.add(Re, te_, Rg, tg) if near else float("inf")]
                if "adi" in kinds:
                    errs["adi"][g] = [c.adi(Re, te_, Rg, tg) if near else float("inf")]
                if "mspd" in kinds and v.K is not None:
                    errs["mspd"][g] = [c.mspd(Re, te_, Rg, tg, v.K)]
                if vsd_view is not None:
                    if not pe.overlapping_sphere_projections(0.5 * diam, te_, tg):
                        errs["vsd"][g] = [1.0] * len(pe.VSD_TAUS)
                        continue
                    errs["vsd"][g] = vsd_view.vsd(oid, (r, Re, te_), (("gt", g), Rg, tg), diam)
            records.append(BopRecord((sid, im), oid, float(est.score[r]), r,
                                     {k: e for k, e in errs.items() if e}))
    return records


class _VsdView:
    """VSD in one image, each pose rendered once (over its box only) and each pair's distance images made over
    the union of its two boxes: outside it neither model is rendered, so no pixel there is in either visible
    surface, and the value is the one `pe.vsd` gives on whole images."""

    def __init__(self, depth_mm: np.ndarray, K: np.ndarray, renderer):
        self.depth, self.K, self.renderer = depth_mm, K, renderer
        H, W = depth_mm.shape
        self.xs = (np.arange(W, dtype=np.float64) - K[0, 2]) / np.float64(K[0, 0])
        self.ys = (np.arange(H, dtype=np.float64) - K[1, 2]) / np.float64(K[1, 1])
        self.patches: dict = {}

    def _patch(self, key, oid, R, t):
        if key not in self.patches:
            H, W = self.depth.shape
            self.patches[key] = self.renderer.render_patch(oid, R, t, self.K, W, H)
        return self.patches[key]

    def _dist(self, d: np.ndarray, x0: int, y0: int) -> np.ndarray:
        xs, ys = self.xs[x0:x0 + d.shape[1]], self.ys[y0:y0 + d.shape[0]]
        return np.sqrt((xs[None, :] * d) ** 2 + (ys[:, None] * d) ** 2 + d ** 2)

    def vsd(self, oid: int, est, gt, diameter: float) -> list[float]:
        (ke, Re, te_), (kg, Rg, tg) = est, gt
        be, pe_ = self._patch(ke, oid, Re, te_)
        bg, pg = self._patch(kg, oid, Rg, tg)
        boxes = [b for b in (be, bg) if b is not None]
        if not boxes:
            return [1.0] * len(pe.VSD_TAUS)
        x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
        x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)

        def place(b, patch):
            out = np.zeros((y1 - y0, x1 - x0))
            if b is not None:
                out[b[1] - y0:b[3] - y0, b[0] - x0:b[2] - x0] = patch
            return out

        d_test = self.depth[y0:y1, x0:x1].astype(np.float64)
        return pe.vsd_from_distances(self._dist(place(be, pe_), x0, y0), self._dist(place(bg, pg), x0, y0),
                                     self._dist(d_test, x0, y0), pe.VSD_DELTA_MM, pe.VSD_TAUS, True, diameter)


def _valid_gts(views: list[BopView], targets) -> dict[tuple[int, int], list[bool]]:
    """Per image, which GT instances count (visib_gt_min = -1): of each target object, its inst_count most
    visible instances (ties in scene_gt order)."""
    out = {}
    for v in views:
        key = (v.scene_id, v.im_id)
        tg = targets.get(key, {})
        to_add = dict(tg)
        valid = [False] * len(v.gts)
        for g in sorted(range(len(v.gts)), key=lambda g: -v.gts[g][3]):
            oid = v.gts[g][0]
            if to_add.get(oid, 0) > 0:
                valid[g] = True
                to_add[oid] -= 1
        out[key] = valid
    return out


def bop_recall(records: list[BopRecord], kind: str, threshold: float, valid: dict, n_targets: int,
               scale: dict[int, float] | None = None, tau_index: int = 0, width_of: dict | None = None) -> float:
    """Recall at one threshold of one error kind (pose_matching.match_poses per image and object, then
    score.calc_localization_scores). `scale`: obj_id -> divisor of the errors (the diameter); `width_of`: view
    -> image width, errors times 640 / width (MSPD); `tau_index`: which VSD tau."""
    groups: dict = defaultdict(list)
    for rec in records:
        if kind in rec.errors:
            groups[(rec.view, rec.obj_id)].append(rec)
    tp = 0
    for (view, oid), recs in groups.items():
        matched = set()
        for rec in sorted(recs, key=lambda r: -r.score):
            best_g, best_e = -1, threshold
            for g, vals in rec.errors[kind].items():
                e = vals[tau_index]
                if scale is not None:
                    e = e / scale[oid]
                if width_of is not None:
                    e = e * 640.0 / width_of[view]
                if valid[view][g] and g not in matched and e < best_e:
                    best_g, best_e = g, e
            if best_g >= 0:
                matched.add(best_g)
                tp += 1
    return tp / n_targets if n_targets else float("nan")


def bop_scores(views: list[BopView], records: list[BopRecord], models_info: dict[int, dict], targets=None) -> dict:
    """Recalls and average recalls of the BOP 2019 protocol over the views (see above), plus ADD and ADD-S
    recall at 0.1 d (not part of BOP's AR). AR is given only where all three of VSD, MSSD and MSPD were
    computed; `ar_of` names what `ar_available` (the mean of those computed) averages."""
    targets = bop_targets(views) if targets is None else targets
    valid = _valid_gts(views, targets)
    n_targets = sum(n for tg in targets.values() for n in tg.values())
    diam = {oid: float(info["diameter"]) for oid, info in models_info.items()}
    width_of = {(v.scene_id, v.im_id): v.width for v in views}
    computed = {k for rec in records for k in rec.errors}
    out = {"n_targets": n_targets, "n_images": len(targets), "n_estimates_evaluated": len(records)}
    ars = {}
    if "vsd" in computed:
        rec = [[bop_recall(records, "vsd", th, valid, n_targets, tau_index=i) for th in pe.VSD_THRESHOLDS]
               for i in range(len(pe.VSD_TAUS))]
        out["vsd_recall"], ars["vsd"] = rec, float(np.mean(rec))
    if "mssd" in computed:
        rec = [bop_recall(records, "mssd", th, valid, n_targets, scale=diam) for th in pe.BOP_MSSD_THRESHOLDS]
        out["mssd_recall"], ars["mssd"] = rec, float(np.mean(rec))
    if "mspd" in computed:
        rec = [bop_recall(records, "mspd", th, valid, n_targets, width_of=width_of) for th in pe.BOP_MSPD_THRESHOLDS]
        out["mspd_recall"], ars["mspd"] = rec, float(np.mean(rec))
    for k in ("vsd", "mssd", "mspd"):
        out[f"ar_{k}"] = ars.get(k, float("nan"))
    for k, name in (("add", "add_recall"), ("adi", "add_s_recall")):
        out[name] = bop_recall(records, k, 0.1, valid, n_targets, scale=diam) if k in computed else float("nan")
    out["ar"] = float(np.mean([ars[k] for k in ("vsd", "mssd", "mspd")])) if len(ars) == 3 else float("nan")
    out["ar_of"] = [k for k in ("vsd", "mssd", "mspd") if k in ars]
    out["ar_available"] = float(np.mean(list(ars.values()))) if ars else float("nan")
    return out


def world_views(gt: PoseRows, models_info: dict[int, dict]) -> list[BopView]:
    """Each scene's world-frame GT as one BOP 'image' without camera (im_id -1, every instance visible): the
    protocol on multi-view poses where no per-view data is at hand (MSSD, ADD, ADD-S only)."""
    views: dict[tuple[int, int], BopView] = {}
    for i in range(len(gt)):
        key = (int(gt.scene_id[i]), int(gt.im_id[i]))
        if key not in views:
            views[key] = BopView(key[0], key[1], None, 640, [])
        views[key].gts.append((int(gt.obj_id[i]), gt.R[i], gt.t_m[i] * 1000.0, 1.0))
    return list(views.values())
