"""`shelftote score`: score prediction files with no dataset folder (the same code paths as `eval`)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from shelftote.errors import InputError
from shelftote.predictions import PoseRows, read_pose_csv

from . import affordance, pose_scoring, recognition
from .models_io import apc16_symmetries, model_points, read_models_info


def _check_known(path, est: PoseRows, gt: PoseRows, models_info: dict, lenient: bool, problems: list):
    """Unknown objects (not in models_info) and scenes (not in GT) are errors (or skipped when lenient)."""
    scenes = set(gt.scene_id.tolist())
    keep = np.ones(len(est), bool)
    for i in range(len(est)):
        msg = None
        if int(est.obj_id[i]) not in models_info:
            msg = f"unknown object id {int(est.obj_id[i])} (not in models_info.json)"
        elif int(est.scene_id[i]) not in scenes:
            msg = f"unknown scene id {int(est.scene_id[i])} (not in the ground truth)"
        if msg:
            if not lenient:
                raise InputError(path, msg, row=int(est.row[i]))
            problems.append(f"{path}, row {int(est.row[i])}: {msg}")
            keep[i] = False
    return _take(est, keep)


def _take(rows: PoseRows, keep: np.ndarray) -> PoseRows:
    return PoseRows(*(getattr(rows, f)[keep] for f in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time",
                                                       "row")))


def score_pose(gt_csv, pred_csv, models_info_path, metric: str, errors_csv=None, intrinsics=None,
               lenient: bool = False, split: str = "test") -> dict:
    """`gt_csv`: a ground-truth pose CSV, or a canonical dataset folder (its `split`'s world-frame poses; then
    `models_info_path` defaults to the dataset's models/models_info.json)."""
    if Path(gt_csv).is_dir():
        from shelftote.bop import Dataset

        from .harness import pose_ground_truth

        ds = Dataset(gt_csv)
        if split not in ds.splits():
            raise InputError(gt_csv, f"no split {split!r} (have {', '.join(ds.splits()) or 'none'})")
        gt, _ = pose_ground_truth(ds, split)
        models_info_path = models_info_path or ds.root / "models" / "models_info.json"
    else:
        if models_info_path is None:
            raise InputError(None, "--models-info is needed when --gt is a CSV file")
        gt, _ = read_pose_csv(gt_csv, allow_nan=False)
    models_info = read_models_info(models_info_path)
    est, problems = read_pose_csv(pred_csv, lenient=lenient)
    est = _check_known(pred_csv, est, gt, models_info, lenient, problems)
    if metric == "apc16":
        m = pose_scoring.apc16_match(gt, est, apc16_symmetries(models_info, models_info_path))
        out = pose_scoring.apc16_accumulate(m)
        rows = [(i, int(m.gt_row[i]), m.rot_err_deg[i], m.trans_err_m[i] * 1000) for i in range(len(est))
                if m.status[i] in ("scored", "low_confidence")]
        extra_cols, extra = [], {}
    elif metric == "bop":
        K = None
        if intrinsics is not None:
            from shelftote.arc2017 import read_matrix

            K = read_matrix(intrinsics, (3, 3))
        pts = model_points(Path(models_info_path).parent, set(est.obj_id.tolist()) | set(gt.obj_id.tolist()))
        e = pose_scoring.bop_errors(gt, est, pts, models_info, K)
        out = pose_scoring.bop_accumulate(e, gt, est, models_info)
        rows = [(int(e.est_row[k]), int(e.gt_row[k]), e.re_deg[k], e.te_mm[k]) for k in range(len(e.est_row))]
        extra_cols = ["add_mm", "add_s_mm", "mssd_mm", "mspd_px"]
        extra = {k: (e.add_mm[k], e.adi_mm[k], e.mssd_mm[k], e.mspd_px[k]) for k in range(len(e.est_row))}
    else:
        raise InputError(None, f"unknown metric {metric!r} (apc16 or bop)")
    out["metric"] = metric
    out["n_bad_rows"] = len(problems)
    if errors_csv:
        with open(errors_csv, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["scene_id", "im_id", "obj_id", "gt_index", "rot_err_deg", "trans_err_mm"] + extra_cols)
            for k, (i, g, r, t) in enumerate(rows):
                w.writerow([int(est.scene_id[i]), int(est.im_id[i]), int(est.obj_id[i]), _gt_instance(gt, g),
                            f"{r:.6f}", f"{t:.6f}"] + [f"{v:.6f}" for v in extra.get(k, ())])
    return out


def _gt_instance(gt: PoseRows, g: int) -> int:
    """Index of GT row `g` among the GT instances of its (scene, image) — BOP's gt_index."""
    same = (gt.scene_id == gt.scene_id[g]) & (gt.im_id == gt.im_id[g])
    return int(np.count_nonzero(same[:g]))


# --- affordances --------------------------------------------------------------------------------------------

def read_affordance_pred(path: Path, ndim: int, n_rot: int | None = None) -> np.ndarray:
    """A prediction `.npy`: HxW (suction) or 16xHxW (grasp) numbers in [0, 1]."""
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise InputError(path, f"not a .npy array ({e})") from None
    want = "HxW" if ndim == 2 else f"{n_rot}xHxW"
    if a.ndim != ndim or (n_rot is not None and a.shape[0] != n_rot) or not np.issubdtype(a.dtype, np.number) \
            or np.issubdtype(a.dtype, np.complexfloating) or a.size == 0:
        raise InputError(path, f"expected a real numeric {want} array, got {a.dtype} with shape {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(path, "prediction has NaN or infinite values")
    if a.min() < 0 or a.max() > 1:
        raise InputError(path, f"values must lie in [0, 1], got {a.min():.4g}..{a.max():.4g}")
    return a


def suction_pairs(labels: Path, pred_dir: Path, split: str = "test"):
    """`labels`: an ARC suction folder (its `split`) or a bare label folder (every label in it)."""
    from shelftote import arc2017

    labels, pred_dir = Path(labels), Path(pred_dir)
    label_dir = labels / "label" if (labels / "label").is_dir() else labels
    for name in arc2017.split_names(labels, "suction", split):
        pred = read_affordance_pred(pred_dir / f"{name}.npy", 2)
        from shelftote import images

        yield pred, images.read_affordance_label(label_dir / f"{name}.png", pred.shape)


def grasp_pairs(labels: Path, pred_dir: Path, split: str = "test", protocol: list | None = None):
    """`labels`: an ARC parallel-jaw folder (its `split`) or a bare label folder (every heightmap in it)."""
    from shelftote import arc2017

    labels, pred_dir = Path(labels), Path(pred_dir)
    label_dir = labels / "label" if (labels / "label").is_dir() else labels
    for name in arc2017.split_names(labels, "grasp", split):
        pred = read_affordance_pred(pred_dir / f"{name}.npy", 3, arc2017.N_ROTATIONS)
        yield from affordance.grasp_rotation_pairs(pred, arc2017.GraspLabels(label_dir, name, pred.shape[1:]),
                                                   protocol)


def score_suction(labels, pred, split: str = "test") -> dict:
    return _affordance_json(affordance.pooled_precision(suction_pairs(labels, pred, split), smooth=True))


def score_grasp(labels, pred, split: str = "test") -> dict:
    protocol: list = []
    out = _affordance_json(affordance.pooled_precision(grasp_pairs(labels, pred, split, protocol), smooth=False))
    out["protocol"] = protocol[0] if protocol else None
    return out


def _affordance_json(r: dict) -> dict:
    return {"top1": r["top1"], "top1pct": r["top1pct"], "top5pct": r["top5pct"], "top10pct": r["top10pct"],
            "counts": r["counts"], "n_scored": r["n_scored"], "n_skipped": r["n_skipped"]}


# --- recognition --------------------------------------------------------------------------------------------

def read_episodes(path) -> list[dict]:
    """EPISODES.json: {"episodes": [{"id", "split" (val|test), "candidates": [obj ids], "answer_index",
    "query_known"}]}."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        eps = json.loads(path.read_text())["episodes"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise InputError(path, f"expected {{\"episodes\": [...]}} ({e})") from None
    for i, e in enumerate(eps):
        for k in ("id", "split", "candidates", "answer_index", "query_known"):
            if k not in e:
                raise InputError(path, f"episode {i} has no {k!r}")
        if not 0 <= int(e["answer_index"]) < len(e["candidates"]):
            raise InputError(path, f"episode {e['id']}: answer_index out of range")
    return eps


def read_recognition_pred(path, episodes: list[dict], lenient=False) -> tuple[dict, list[str]]:
    """PRED.csv: episode_id,scores,novelty — scores = one number per candidate (space separated, higher =
    more similar), novelty = higher means more likely a novel object."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    n_cand = {int(e["id"]): len(e["candidates"]) for e in episodes}
    out, problems = {}, []
    lines = path.read_text().splitlines()
    if not lines or [h.strip() for h in lines[0].split(",")] != ["episode_id", "scores", "novelty"]:
        raise InputError(path, "header must be episode_id,scores,novelty", row=1)
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            parts = line.split(",")
            if len(parts) != 3:
                raise ValueError(f"expected 3 columns, got {len(parts)}")
            eid = int(parts[0])
            if eid not in n_cand:
                raise ValueError(f"unknown episode id {eid}")
            scores = np.array([float(x) for x in parts[1].split()])
            if len(scores) != n_cand[eid]:
                raise ValueError(f"expected {n_cand[eid]} scores, got {len(scores)}")
            nov = float(parts[2])
            if not (np.isfinite(scores).all() and np.isfinite(nov)):
                raise ValueError("scores and novelty must be finite")
        except ValueError as e:
            msg = str(e) if "could not convert" not in str(e) else "non-numeric value"
            if not lenient:
                raise InputError(path, msg, row=lineno) from None
            problems.append(f"{path}, row {lineno}: {msg}")
            continue
        out[eid] = (scores, nov)
    return out, problems


def score_recognition(episodes_path, pred_path, lenient=False) -> dict:
    eps = read_episodes(episodes_path)
    pred, problems = read_recognition_pred(pred_path, eps, lenient)
    res = {"n_bad_rows": len(problems)}
    by_split = {}
    for split in ("val", "test"):
        sel = [e for e in eps if e["split"] == split]
        missing = [e["id"] for e in sel if int(e["id"]) not in pred]
        if missing and not lenient:
            raise InputError(pred_path, f"no prediction for episode {missing[0]} ({len(missing)} missing)")
        sel = [e for e in sel if int(e["id"]) in pred]
        if not sel:
            continue
        scores = np.array([pred[int(e["id"])][0] for e in sel])
        nov = np.array([pred[int(e["id"])][1] for e in sel])
        known = np.array([bool(e["query_known"]) for e in sel])
        ans = np.array([int(e["answer_index"]) for e in sel])
        by_split[split] = (recognition.top1_correct(scores, ans), known, nov)
    if "test" not in by_split:
        raise InputError(episodes_path, "no test episodes with predictions")
    correct, known, nov = by_split["test"]
    res.update(recognition.accuracies(correct, known))
    t_opt = recognition.choose_threshold(nov, known)
    res["kvn_optimistic"] = recognition.kvn_accuracy(nov, known, t_opt)
    if "val" in by_split:
        t_val = recognition.choose_threshold(by_split["val"][2], by_split["val"][1])
        res["kvn"], res["kvn_threshold"] = recognition.kvn_accuracy(nov, known, t_val), t_val
    else:
        res["kvn"], res["kvn_threshold"] = float("nan"), None
    return res
