"""The pose task (Table 2.2): a method's world-frame 6D poses of the objects of each Shelf&Tote scene, scored by
the original APC 2016 evaluator (`getError.m`: % within 15 degrees / 5 cm, by the thesis's breakdowns) and by the
BOP 2019 protocol per view (the world-frame poses projected into every image: AR = mean of AR_VSD, AR_MSSD,
AR_MSPD; eval/pose_scoring.py).

Phases (shelftote.protocol.Task, as cocoeval): run (the method's estimates on every scene, or the file's, checked),
match (`match_pose`: `pose_scoring.apc16_match`, `pose_scoring.bop_errors` per view), accumulate (`accumulate_pose`:
`apc16_accumulate` per breakdown, `bop_scores`), summarize (`summarize_pose`).

Strict accuracies count as failures what the original skips (NaN poses, confidence <= 0) and the ground-truth
instances no estimate was given for at all (per scene and object, the instances beyond the number of estimates,
those no estimate was nearest to)."""

from __future__ import annotations

import csv
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shelftote import argtypes
from shelftote.bop import Dataset
from shelftote.errors import InputError
from shelftote.params import EvalParams, option
from shelftote.predictions import PoseRows, read_pose_csv, write_pose_csv
from shelftote.progress import track

from . import breakdowns, pose_scoring
from . import reference as ref
from .methods import call
from .models_io import apc16_symmetries, model_points, read_models_info

VSD_SAMPLING = "bop"  # VSD's model depth sampled as bop_toolkit's renderer samples (shelftote.render.SAMPLINGS)


# --- read ---------------------------------------------------------------------------------------------------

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
    return gt, {k: cols[k] for k in ("venue", "env", "clutter", "occ")}


def without_ground_truth(scene, keep_labels: bool = False):
    """A copy of `scene` with what a method must not see removed: object poses and occlusion, true camera
    poses, clean depth, instance masks, and (unless `keep_labels`, for segmentation-oracle ablations) the
    label images. Object ids and names stay: the APC task gives the list of objects in each bin."""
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
    from shelftote.meshing import read_mesh
    from shelftote.transforms import apply

    rel = scene.extra.get("background_model")
    if not rel:
        return
    path = Path(root) / rel
    cache = {} if cache is None else cache
    if path not in cache:
        if not path.is_file():
            raise InputError(path, "file not found (scene_info.json names it as the background scan)")
        cache[path] = np.asarray(read_mesh(path, points=True).vertices, dtype=np.float64)
    scene.extra["background_points"] = apply(np.asarray(scene.extra.get("bin_to_world", np.eye(4))), cache[path])


def check_estimate(method_name: str, scene_id: int, item, known_ids: set[int]):
    """(obj_id, 4x4, score) from one item a pose method returned, validated as the CSV reader validates a row;
    one line naming the method, scene and object otherwise."""
    from shelftote.transforms import rotation_problem

    where = f"method {method_name!r}, scene {scene_id}"
    try:
        obj_id, T, score = item
    except (TypeError, ValueError):
        raise InputError(None, f"{where}: each estimate must be (obj_id, 4x4 obj_to_world, score), got "
                               f"{type(item).__name__}") from None
    if isinstance(obj_id, (bool, np.bool_)) or not isinstance(obj_id, (int, np.integer)):
        raise InputError(None, f"{where}: obj_id must be an integer, got {obj_id!r}")
    obj_id = int(obj_id)
    where += f", object {obj_id}"
    if obj_id not in known_ids:
        raise InputError(None, f"{where}: not an object of the scene's list")
    try:
        T = np.asarray(T, dtype=np.float64)
        score = float(score)
    except (TypeError, ValueError):
        raise InputError(None, f"{where}: the pose must be a 4x4 array and the score a number") from None
    if T.shape != (4, 4):
        raise InputError(None, f"{where}: the pose must be 4x4, got shape {T.shape}")
    if np.isfinite(T).all():
        problem = rotation_problem(T[:3, :3], tol=1e-3)
        if problem:
            raise InputError(None, f"{where}: the rotation is not one: {problem}")
    elif np.isinf(T).any():
        raise InputError(None, f"{where}: the pose has infinite values")
    if not np.isfinite(score) and not np.isnan(score):
        raise InputError(None, f"{where}: the score must be finite")
    return obj_id, T, score


def run_pose_method(ds: Dataset, split: str, method) -> PoseRows:
    """Call `method.predict` on every scene; timing per scene goes into the `time` column."""
    from shelftote.show import load_models

    rows = []
    scene_ids = ds.scene_ids(split)
    models = load_models(ds, list(ds.models_info))
    from shelftote import protocol

    oracle = bool(protocol.optional(method, "oracle_segmentation"))
    scans: dict = {}
    for sid in track(scene_ids, total=len(scene_ids), description=f"{method.name} pose", unit="scenes"):
        sc = without_ground_truth(ds.scene(split, sid), keep_labels=oracle)
        attach_background(sc, ds.root, scans)
        t0 = time.perf_counter()
        ests = call(method, "predict", f"scene {sid}", sc, models)
        dt = time.perf_counter() - t0
        if ests is None or isinstance(ests, (str, bytes, dict)):
            raise InputError(None, f"method {method.name!r}, scene {sid}: predict must return a list of "
                                   f"(obj_id, 4x4 obj_to_world, score), got {type(ests).__name__}")
        known = {o.obj_id for o in sc.objects}
        for item in ests:
            obj_id, T, score = check_estimate(method.name, sid, item, known)
            rows.append((sid, obj_id, score, T[:3, :3], T[:3, 3], dt))
    n = len(rows)
    if n == 0:
        return PoseRows.empty()
    return PoseRows(np.array([r[0] for r in rows]), np.full(n, -1), np.array([r[1] for r in rows]),
                    np.array([r[2] for r in rows]), np.array([r[3] for r in rows]), np.array([r[4] for r in rows]),
                    np.array([r[5] for r in rows]), np.arange(2, n + 2))


def check_predictions_against(ds: Dataset, split: str, est: PoseRows, path) -> None:
    """Predictions for scenes the split does not hold, or of objects that are neither in the models nor in the
    APC 2016 catalogue, are errors (as in `shelftote score`). A catalogue object the dataset has no model of (a
    partial dataset: a prediction of an object none of its scenes holds) is kept: as `getError.m` skips a
    prediction without a label, it is counted in `n_no_gt` and scored nowhere."""
    from shelftote.constants import N_OBJECTS

    scenes = set(ds.scene_ids(split))
    for i in range(len(est)):
        if int(est.scene_id[i]) not in scenes:
            raise InputError(path, f"scene {int(est.scene_id[i])} is not in split {split!r} of {ds.root}",
                             row=int(est.row[i]))
        oid = int(est.obj_id[i])
        if ds.models_info and oid not in ds.models_info and not 1 <= oid <= N_OBJECTS:
            raise InputError(path, f"unknown object id {oid} (not in models_info.json nor the APC 2016 catalogue)",
                             row=int(est.row[i]))


# --- per-view data for the BOP protocol ---------------------------------------------------------------------

def bop_views(ds: Dataset, split: str, renderer=None) -> list[pose_scoring.BopView]:
    """Every image of `split` with its camera, GT instances (scene_gt.json, mm) and their visib_fract
    (scene_gt_info.json; computed here by BOP's definitions where a scene has none, with `renderer`) and a
    loader of its depth in mm."""
    from shelftote import bop, images
    from shelftote.textfiles import load_json

    views = []
    for sid in ds.scene_ids(split):
        d = ds.scene_dir(split, sid)
        cams = bop.read_scene_camera(d)
        gts = bop.read_scene_gt(d)
        info_p = d / "scene_gt_info.json"
        infos = load_json(info_p) if info_p.is_file() else None
        width = load_json(d / "scene_info.json").get("width") or 640
        for key in cams:  # bop.read_scene_camera: in image-id order
            im = int(key)
            K = np.asarray(cams[key]["cam_K"], dtype=np.float64).reshape(3, 3)
            scale = float(cams[key].get("depth_scale", 1.0))
            dp = d / "depth" / f"{im:06d}.png"
            load = (lambda p=dp, s=scale: images.read_uint16(p).astype(np.float64) * s) if dp.is_file() else None
            g = [(x["obj_id"], x["obj_to_cam"][:3, :3], x["obj_to_cam"][:3, 3] * 1000.0) for x in gts.get(im, [])]
            if infos is not None:
                vis = [e["visib_fract"] for e in infos.get(key, [])]
            elif renderer is not None and load is not None:
                vis = [e["visib_fract"] for e in bop.gt_info(g, K, load(), renderer)]
            else:
                vis = [1.0] * len(g)
            views.append(pose_scoring.BopView(sid, im, K, int(width), [gg + (v,) for gg, v in zip(g, vis)], load))
    return views


def per_view_estimates(ds: Dataset, split: str, est: PoseRows) -> PoseRows:
    """World-frame estimates (im_id -1) projected into every image of their scene with its recorded camera pose
    (scene_camera.json, as a BOP tool reads it); per-image rows kept. `row` keeps each estimate's CSV row."""
    from shelftote.transforms import inv, make

    w2c = {}
    for sid in set(est.scene_id.tolist()):
        sc = ds.scene(split, int(sid))
        w2c[int(sid)] = [(fr.im_id, inv(fr.cam_to_world)) for fr in sc.frames]
    cols = {k: [] for k in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")}
    for i in range(len(est)):
        s = int(est.scene_id[i])
        views = w2c.get(s, []) if est.im_id[i] == -1 else [(int(est.im_id[i]), None)]
        T = make(est.R[i], est.t_m[i])
        for im, W in views:
            Tc = T if W is None else W @ T
            for k, v in (("scene_id", s), ("im_id", im), ("obj_id", int(est.obj_id[i])), ("score", est.score[i]),
                         ("R", Tc[:3, :3]), ("t_m", Tc[:3, 3]), ("time", est.time[i]), ("row", est.row[i])):
                cols[k].append(v)
    if not cols["row"]:
        return PoseRows.empty()
    return PoseRows(*(np.array(cols[k]) for k in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")))


def _bop_models(ds: Dataset, vsd_sampling: str = VSD_SAMPLING):
    """(points per object in mm, ModelRenderer with `vsd_sampling`): models_eval/ where the dataset has it, else
    models/."""
    from shelftote.bop import model_renderer

    folder = ds.root / ("models_eval" if (ds.root / "models_eval" / "models_info.json").is_file() else "models")
    return model_points(folder, ds.models_info), model_renderer(folder, sampling=vsd_sampling), folder.name


# --- match, accumulate --------------------------------------------------------------------------------------

def missing_gt(gt: PoseRows, est: PoseRows, match: pose_scoring.Apc16Match) -> np.ndarray:
    """Per GT row: True where no estimate was given for it at all (per scene and object, the instances beyond
    the number of estimate rows, chosen among those no estimate was nearest to)."""
    out = np.zeros(len(gt), bool)
    groups: dict = {}
    for g in range(len(gt)):
        groups.setdefault((int(gt.scene_id[g]), int(gt.obj_id[g])), []).append(g)
    est_keys: dict = {}
    for i in range(len(est)):
        est_keys.setdefault((int(est.scene_id[i]), int(est.obj_id[i])), []).append(i)
    for key, gts in groups.items():
        ests = est_keys.get(key, [])
        k = len(gts) - len(ests)
        if k > 0:
            taken = {int(match.gt_row[i]) for i in ests if match.gt_row[i] >= 0}
            for g in [g for g in gts if g not in taken][:k]:
                out[g] = True
    return out


@dataclass
class PoseMatch:
    """What `match_pose` found: the ground truth and its attributes, each estimate's matched instance (apc16), the
    instances no estimate took, and, with BOP, the targets per view and the error records."""

    ds: Dataset
    est: PoseRows
    gt: PoseRows
    attrs: dict
    match: object  # pose_scoring.apc16_match's result
    missing: np.ndarray
    bop: dict | None = None  # {"views", "records", "models", "vsd_sampling"}


def match_pose(ds: Dataset, split: str, est: PoseRows, with_bop: bool = True,
               vsd_sampling: str = VSD_SAMPLING) -> PoseMatch:
    """Each estimate matched to a ground-truth instance by the thesis's rule (getError.m) and, with `with_bop`,
    the BOP 2019 errors per view (VSD's depth rendered with `vsd_sampling`: shelftote.render.SAMPLINGS; "bop": as
    bop_toolkit's renderer samples). The apc16 accuracies are printed before the BOP errors, the long part."""
    gt, attrs = pose_ground_truth(ds, split)
    sym = apc16_symmetries(ds.models_info, ds.root / "models" / "models_info.json")
    match = pose_scoring.apc16_match(gt, est, sym)
    m = PoseMatch(ds, est, gt, attrs, match, missing_gt(gt, est, match))
    if with_bop and (ds.root / "models").is_dir():
        a = pose_scoring.apc16_accumulate(match, np.ones(len(est), bool), int(m.missing.sum()))
        print(f"apc16: rot {a.get('rot_acc', float('nan')):.1f} % / trans {a.get('trans_acc', float('nan')):.1f} % "
              f"over {a.get('n_scored', 0)} estimates; the BOP 2019 protocol per view next", file=sys.stderr)
        pts, renderer, folder = _bop_models(ds, vsd_sampling)
        views = bop_views(ds, split, renderer)
        records = pose_scoring.bop_errors(views, per_view_estimates(ds, split, est), pts, ds.models_info, renderer)
        m.bop = {"views": views, "records": records, "models": folder, "vsd_sampling": vsd_sampling}
    return m


def accumulate_pose(m: PoseMatch) -> dict:
    """apc16 accuracies by the thesis's breakdowns and per object; BOP's recalls and AR over the views."""
    gt, est, attrs, match, missing = m.gt, m.est, m.attrs, m.match, m.missing
    # each estimate takes its matched GT's attributes (occlusion); unmatched ones their scene's
    scene_attr = {}
    for i in range(len(gt)):
        scene_attr[int(gt.scene_id[i])] = (attrs["venue"][i], attrs["env"][i], attrs["clutter"][i])
    venue, env, clutter, occ = [], [], [], []
    for i in range(len(est)):
        g = int(match.gt_row[i])
        v, e, c = scene_attr.get(int(est.scene_id[i]), ("synthetic", "shelf", 0))
        venue.append(v), env.append(e), clutter.append(c)
        occ.append(attrs["occ"][g] if g >= 0 else None)
    info = m.ds.models_info
    fl = breakdowns.flags(est.obj_id, info)
    bm = breakdowns.masks(venue, env, clutter, occ, fl["deformable"], fl["no_depth"], fl["thin"])
    gfl = breakdowns.flags(gt.obj_id, info)
    gm = breakdowns.masks(attrs["venue"], attrs["env"], attrs["clutter"], attrs["occ"], gfl["deformable"],
                          gfl["no_depth"], gfl["thin"])
    table = {col: pose_scoring.apc16_accumulate(match, bm[col], int((missing & gm[col]).sum()))
             for col in ref.BREAKDOWN_COLUMNS}
    per_object = {}
    for oid in sorted(set(est.obj_id.tolist()) | set(gt.obj_id[missing].tolist())):
        per_object[int(oid)] = pose_scoring.apc16_accumulate(match, est.obj_id == oid,
                                                             int((missing & (gt.obj_id == oid)).sum()))
    out = {"table": table, "per_object": per_object}
    if m.bop is not None:
        b = m.bop
        out["bop"] = {**pose_scoring.bop_scores(b["views"], b["records"], info), "models": b["models"],
                      "per": "view", "vsd_delta_mm": pose_scoring.pe.VSD_DELTA_MM, "vsd_sampling": b["vsd_sampling"]}
    return out


def summarize_pose(m: PoseMatch, acc: dict) -> dict:
    """The result dict: the accumulated numbers with the counts."""
    return {"task": "pose", "metric": "apc16", "table": acc["table"], "per_object": acc["per_object"],
            "n_gt": len(m.gt), "n_est": len(m.est), "n_missing": int(m.missing.sum()),
            "n_beyond_instances": int(pose_scoring.beyond_instances(m.gt, m.est).sum()),
            "mean_time_s_per_scene": _mean_scene_time(m.est), **({"bop": acc["bop"]} if "bop" in acc else {})}


def evaluate_pose(ds: Dataset, split: str, est: PoseRows, with_bop: bool = True,
                  vsd_sampling: str = VSD_SAMPLING) -> dict:
    """`est` scored on `split`: match, accumulate and summarize in one call (what the task's phases do)."""
    m = match_pose(ds, split, est, with_bop, vsd_sampling)
    return summarize_pose(m, accumulate_pose(m))


def _mean_scene_time(est: PoseRows) -> float | None:
    t = {}
    for s, dt in zip(est.scene_id.tolist(), est.time.tolist()):
        t[s] = dt
    vals = [v for v in t.values() if v >= 0]
    return float(np.mean(vals)) if vals else None


# --- score files --------------------------------------------------------------------------------------------

def _check_known(path, est: PoseRows, gt: PoseRows, models_info: dict, lenient: bool, problems: list):
    """Unknown objects (neither in models_info nor in the APC 2016 catalogue) and scenes (not in GT) are errors
    (or skipped when lenient); a catalogue object without a model is kept (no label: `n_no_gt`, as getError.m)."""
    from shelftote.constants import N_OBJECTS

    scenes = set(gt.scene_id.tolist())
    keep = np.ones(len(est), bool)
    for i in range(len(est)):
        msg = None
        if int(est.obj_id[i]) not in models_info and not 1 <= int(est.obj_id[i]) <= N_OBJECTS:
            msg = f"unknown object id {int(est.obj_id[i])} (not in models_info.json nor the APC 2016 catalogue)"
        elif int(est.scene_id[i]) not in scenes:
            msg = f"unknown scene id {int(est.scene_id[i])} (not in the ground truth)"
        if msg:
            if not lenient:
                raise InputError(path, msg, row=int(est.row[i]))
            problems.append(f"{path}, row {int(est.row[i])}: {msg}")
            keep[i] = False
    return est.take(keep)


def score_pose(gt_src, pred_csv, models_info_path, metric: str, errors_csv=None, intrinsics=None,
               lenient: bool = False, split: str = "test", vsd_sampling: str = VSD_SAMPLING) -> dict:
    """`gt_src`: a ground-truth pose CSV, or a canonical dataset folder (its `split`: apc16 on world-frame
    poses, bop per view as `shelftote eval` does; `models_info_path` defaults to its models)."""
    ds = None
    if Path(gt_src).is_dir():
        ds = Dataset(gt_src)
        ds.require_split(split)
        gt, _ = pose_ground_truth(ds, split)
        models_info_path = models_info_path or ds.root / "models" / "models_info.json"
    else:
        if models_info_path is None:
            raise InputError(None, "--models-info is needed when --gt is a CSV file")
        gt, _ = read_pose_csv(gt_src, allow_nan=False)
    models_info = read_models_info(models_info_path)
    est, problems = read_pose_csv(pred_csv, lenient=lenient)
    est = _check_known(pred_csv, est, gt, models_info, lenient, problems)
    extra_cols, extra = [], {}
    if metric == "apc16":
        m = pose_scoring.apc16_match(gt, est, apc16_symmetries(models_info, models_info_path))
        out = pose_scoring.apc16_accumulate(m, None, int(missing_gt(gt, est, m).sum()))
        out["n_beyond_instances"] = int(pose_scoring.beyond_instances(gt, est).sum())
        rows = [(i, int(m.gt_row[i]), m.rot_err_deg[i], m.trans_err_m[i] * 1000) for i in range(len(est))
                if m.status[i] in ("scored", "low_confidence")]
        est_rows = est
    elif metric == "bop":
        if ds is not None:
            pts, renderer, _ = _bop_models(ds, vsd_sampling)
            views = bop_views(ds, split, renderer)
            est_rows = per_view_estimates(ds, split, est)
        else:
            pts = model_points(Path(models_info_path).parent, set(est.obj_id.tolist()) | set(gt.obj_id.tolist()))
            renderer = None
            views = pose_scoring.world_views(gt, models_info)
            est_rows = est
            if intrinsics is not None:
                from shelftote.arc2017 import read_intrinsics

                K = read_intrinsics(intrinsics).K
                for v in views:
                    if v.im_id >= 0:
                        v.K = K
        records = pose_scoring.bop_errors(views, est_rows, pts, models_info, renderer)
        out = pose_scoring.bop_scores(views, records, models_info)
        rows, extra_cols = [], ["vsd_tau_0.2", "mssd_mm", "mspd_px", "add_mm", "add_s_mm"]
        for rec in records:
            k = rec.est_row
            for g in sorted({g for e in rec.errors.values() for g in e}):
                rows.append((k, g, float("nan"), float("nan")))
                extra[len(rows) - 1] = tuple(rec.errors.get(kind, {}).get(g, [float("nan")] * 4)[3 if kind == "vsd" else 0]
                                             for kind in ("vsd", "mssd", "mspd", "add", "adi"))
    else:
        raise InputError(None, f"unknown metric {metric!r} (apc16 or bop)")
    out["metric"] = metric
    out["n_bad_rows"] = len(problems)
    if errors_csv:
        from shelftote.atomic import atomic_file

        try:
            with atomic_file(errors_csv) as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(["scene_id", "im_id", "obj_id", "gt_index", "rot_err_deg", "trans_err_mm"] + extra_cols)
                for k, (i, g, r, t) in enumerate(rows):
                    gi = g if metric == "bop" else _gt_instance(gt, g)
                    w.writerow([int(est_rows.scene_id[i]), int(est_rows.im_id[i]), int(est_rows.obj_id[i]), gi,
                                f"{r:.6f}", f"{t:.6f}"] + [f"{v:.6f}" for v in extra.get(k, ())])
        except OSError as e:
            raise InputError(errors_csv, f"cannot write ({e.strerror or e})") from None
    return out


def note_beyond_instances(result: dict, source) -> None:
    """One stderr line when some estimates outnumber their object's instances in a scene (they are scored, as
    by the original evaluator; see `pose_scoring.beyond_instances`)."""
    n = result.get("n_beyond_instances", 0)
    if n:
        print(f"note: {source}: {n} estimate(s) outnumber their object's instances in the scene; each is scored "
              "against its nearest instance, as getError.m does (n_beyond_instances in results.json)",
              file=sys.stderr)


def _gt_instance(gt: PoseRows, g: int) -> int:
    """Index of GT row `g` among the GT instances of its (scene, image) — BOP's gt_index."""
    same = (gt.scene_id == gt.scene_id[g]) & (gt.im_id == gt.im_id[g])
    return int(np.count_nonzero(same[:g]))


# --- the task -----------------------------------------------------------------------------------------------

def _vsd_sampling_option():
    """The option `--vsd-sampling` of `eval --task pose` and `score pose`."""
    from shelftote.render import SAMPLINGS

    return option(VSD_SAMPLING, "where VSD's model depth samples each pixel: bop, as bop_toolkit's OpenGL renderer "
                                "(half a pixel down and right of OpenCV's centres; the default, so AR equals "
                                "bop_toolkit's), or centres", choices=tuple(SAMPLINGS))


@dataclass
class PoseParams(EvalParams):
    no_bop: bool = option(False, "skip the BOP metrics (VSD, MSSD, MSPD per view)")
    vsd_sampling: str = _vsd_sampling_option()


@dataclass
class PoseScoreParams:
    gt: str = option(None, "ground truth: a BOP pose CSV, or a canonical dataset folder", required=True)
    pred: str = option(None, "estimates BOP pose CSV", required=True)
    models_info: str | None = option(None, "models_info.json (obj_OBJID.ply beside it for bop); default with a "
                                           "dataset: its models/models_info.json")
    split: str = option("test", "with a dataset as --gt: which split", parse=argtypes.split_name)
    metric: str = option("apc16", "apc16: the thesis's rotation/translation errors; bop: VSD, MSSD, MSPD",
                         choices=["apc16", "bop"])
    errors: str | None = option(None, "write one row per scored estimate (and GT instance) to this CSV")
    intrinsics: str | None = option(None, "3x3 camera matrix file, for MSPD of per-image poses in CSV files")
    lenient: bool = option(False, "skip and count bad rows instead of stopping")
    vsd_sampling: str = _vsd_sampling_option()


class PoseTask:
    name = "pose"
    title = "Table 2.2-shaped: % correct (rotation < 15 deg, translation < 5 cm)"
    dataset_help = "a canonical dataset (default: the embedded mini benchmark)"
    Params = PoseParams
    ScoreParams = PoseScoreParams

    def default_dataset(self, params) -> Path:
        from shelftote.minibench import mini_benchmark

        return mini_benchmark("pose", regenerate=params.regenerate)

    def run(self, params, method, out) -> tuple[Dataset, PoseRows, str, Path | None]:
        """(dataset, estimates, their source's name, out): the method's estimates on every scene, or the prediction
        file's checked against the dataset."""
        ds = Dataset(params.dataset)
        ds.require_split(params.split)
        if method:
            est = run_pose_method(ds, params.split, method)
        else:
            est = read_pose_csv(params.predictions)[0]
            check_predictions_against(ds, params.split, est, params.predictions)
        return ds, est, params.predictions or getattr(method, "name", None), out

    def match(self, params, run) -> tuple[PoseMatch, str, Path | None]:
        ds, est, source, out = run
        return match_pose(ds, params.split, est, with_bop=not params.no_bop,
                          vsd_sampling=params.vsd_sampling), source, out

    def accumulate(self, params, matched) -> tuple[PoseMatch, dict, str, Path | None]:
        m, source, out = matched
        return m, accumulate_pose(m), source, out

    def summarize(self, params, accumulated) -> dict:
        """The result; predictions.csv (and, with BOP, its results file) under `out`, once everything scored."""
        m, acc, source, out = accumulated
        result = summarize_pose(m, acc)
        note_beyond_instances(result, source)
        result["dataset_sha256"] = m.ds.metadata_hash()
        if out:
            write_pose_csv(out / "predictions.csv", m.est)
            if "bop" in result:
                from .bop_export import write_bop_results

                write_bop_results(out, m.ds, params.split, m.est, source if not params.predictions else "predictions")
        return result

    def score(self, params) -> dict:
        result = score_pose(params.gt, params.pred, params.models_info, params.metric, params.errors,
                            params.intrinsics, params.lenient, params.split, params.vsd_sampling)
        note_beyond_instances(result, params.pred)
        return result

    def table(self, result: dict, label: str):
        cols = ref.BREAKDOWN_COLUMNS
        t = result["table"]
        rows = [(f"{label} (rot.)", [t[c]["rot_acc"] for c in cols]),
                (f"{label} (trans.)", [t[c]["trans_acc"] for c in cols]),
                (f"{label} (rot., strict)", [t[c]["rot_acc_strict"] for c in cols]),
                (f"{label} (trans., strict)", [t[c]["trans_acc_strict"] for c in cols])]
        n = len(ref.TABLE_2_2_COLUMNS)
        rows += [(f"thesis: {k}", v + [None] * (len(cols) - n)) for k, v in ref.TABLE_2_2.items()]
        return [ref.COLUMN_TITLES[c] for c in cols], rows

    def plots(self, result: dict, label: str):
        from .report import breakdown_plots

        return breakdown_plots(result, "rot_acc", "% correct", "rotation % correct")

    def html_extra(self, result: dict) -> str:
        from .report import fmt

        b = result.get("bop")
        if not b:
            return ""
        ar = (f"AR {fmt(b['ar'], 3)} = mean of AR<sub>VSD</sub> {fmt(b['ar_vsd'], 3)}, AR<sub>MSSD</sub> "
              f"{fmt(b['ar_mssd'], 3)}, AR<sub>MSPD</sub> {fmt(b['ar_mspd'], 3)}")
        return (f"<p>BOP 2019, per view ({b['n_targets']} targets in {b['n_images']} images, models from "
                f"{b['models']}/): {ar}; ADD-S recall at 0.1 d {fmt(b['add_s_recall'], 3)}, ADD recall "
                f"{fmt(b['add_recall'], 3)}.</p>")
