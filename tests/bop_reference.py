"""bop_toolkit's BOP 2019 procedure run in-process on a shelftote dataset, for comparison with ours: its `inout`
readers on our files (scene_gt.json, scene_gt_info.json, scene_camera.json, depth PNGs, test_targets_bop19.json,
models_eval PLYs, our exported METHOD_DATASET-SPLIT.csv), its error functions, `pose_matching.match_poses_scene`
and `score.calc_localization_scores`, as eval_calc_errors.py and eval_calc_scores.py chain them (only the
renderer is ours: bop_toolkit's need OpenGL). Used by tests/test_bop_protocol.py and benchmarks/bop_agreement.py."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def perturbed_estimates(ds, split: str, seed: int = 0):
    """World-frame estimates: each GT pose turned by ~8 degrees and moved by ~1.5 cm, random scores, one in
    five moved far away."""
    from scipy.spatial.transform import Rotation

    from eval.task_pose import pose_ground_truth
    from shelftote.predictions import PoseRows

    gt, _ = pose_ground_truth(ds, split)
    rng = np.random.default_rng(seed)
    n = len(gt)
    R = gt.R @ Rotation.from_rotvec(rng.normal(0, 0.08, (n, 3))).as_matrix()
    t = gt.t_m + rng.normal(0, 0.015, (n, 3))
    t[rng.random(n) < 0.2] += [0.3, 0, 0]
    return PoseRows(gt.scene_id, gt.im_id, gt.obj_id, rng.random(n), R, t, np.full(n, 1.0), np.arange(2, n + 2))


def reference_ar(root: Path, misc, pose_error, pose_matching, score, inout=None, split: str = "test",
                 est=None, renderer=None) -> tuple[dict, dict]:
    """(our bop_scores, bop_toolkit's) on the dataset at `root` for `est` (default `perturbed_estimates`).
    bop_toolkit's VSD renders with `renderer(width, height)` (its own renderer's interface: `add_object`,
    `render_object`), by default ours with bop_toolkit's sampling."""
    from bop_toolkit_lib import inout as bop_inout

    from eval import pose as pe
    from eval.bop_export import write_bop_results
    from eval.task_pose import evaluate_pose
    from shelftote.bop import Dataset
    from shelftote.render import ModelRenderer

    inout = inout or bop_inout
    root = Path(root)
    ds = Dataset(root)
    est = perturbed_estimates(ds, split) if est is None else est
    ours = evaluate_pose(ds, split, est)["bop"]
    with tempfile.TemporaryDirectory() as tmp:
        csv = write_bop_results(Path(tmp), ds, split, est, "test")
        ests = inout.load_bop_results(str(csv))
    models_info = inout.load_json(str(root / "models_eval" / "models_info.json"), keys_to_int=True)
    models, ren_models = {}, ModelRenderer("bop")  # sampling as bop_toolkit's own renderer
    for oid in models_info:
        m = inout.load_ply(str(root / "models_eval" / f"obj_{oid:06d}.ply"))
        models[oid] = m
        ren_models.add(oid, m["pts"], m["faces"])
    syms = {oid: misc.get_symmetry_transformations(models_info[oid], 0.01) for oid in models_info}
    targets = inout.load_json(str(root / "test_targets_bop19.json"))
    targets_org = {}
    for t in targets:
        targets_org.setdefault(t["scene_id"], {}).setdefault(t["im_id"], {})[t["obj_id"]] = t
    ests_org = {}
    for e in ests:
        ests_org.setdefault(e["scene_id"], {}).setdefault(e["im_id"], {}).setdefault(e["obj_id"], []).append(e)

    class Ren:
        def __init__(self, w, h):
            self.w, self.h = w, h

        def render_object(self, obj_id, R, t, fx, fy, cx, cy):
            K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
            return {"depth": ren_models.render(obj_id, R, np.asarray(t).ravel(), K, self.w, self.h)}

    made = {}

    def renderers(factory, shape):
        if shape not in made:
            made[shape] = factory(shape[1], shape[0])
            for oid in models_info:
                made[shape].add_object(oid, str(root / "models_eval" / f"obj_{oid:06d}.ply"))
        return made[shape]

    errors = {k: [] for k in ["mssd", "mspd"] + [f"vsd{i}" for i in range(len(pe.VSD_TAUS))]}
    scene_data = {}
    for scene_id, scene_targets in targets_org.items():
        d = root / split / f"{scene_id:06d}"
        scene_gt = inout.load_scene_gt(str(d / "scene_gt.json"))
        scene_gt_info = inout.load_json(str(d / "scene_gt_info.json"), keys_to_int=True)
        scene_camera = inout.load_scene_camera(str(d / "scene_camera.json"))
        scene_data[scene_id] = (scene_gt, scene_gt_info)
        for im_id, im_targets in scene_targets.items():
            K = scene_camera[im_id]["cam_K"]
            depth = inout.load_depth(str(d / "depth" / f"{im_id:06d}.png")) * scene_camera[im_id]["depth_scale"]
            ren = Ren(depth.shape[1], depth.shape[0]) if renderer is None else renderers(renderer, depth.shape)
            for obj_id, target in im_targets.items():
                obj_ests = ests_org.get(scene_id, {}).get(im_id, {}).get(obj_id, [])
                top = sorted(enumerate(obj_ests), key=lambda x: x[1]["score"], reverse=True)[: target["inst_count"]]
                for est_id, e in top:
                    errs = {k: {} for k in errors}
                    vis = {}
                    for gt_id, g in enumerate(scene_gt[im_id]):
                        if g["obj_id"] != obj_id:
                            continue
                        Rg, tg = g["cam_R_m2c"], g["cam_t_m2c"]
                        diam = models_info[obj_id]["diameter"]
                        vis[gt_id] = scene_gt_info[im_id][gt_id]["visib_fract"]
                        near = np.linalg.norm(e["t"] - tg) < diam
                        errs["mssd"][gt_id] = [pose_error.mssd(e["R"], e["t"], Rg, tg, models[obj_id]["pts"],
                                                               syms[obj_id]) if near else float("inf")]
                        errs["mspd"][gt_id] = [pose_error.mspd(e["R"], e["t"], Rg, tg, K, models[obj_id]["pts"],
                                                               syms[obj_id])]
                        if misc.overlapping_sphere_projections(0.5 * diam, e["t"].squeeze(), tg.squeeze()):
                            v = pose_error.vsd(e["R"], e["t"], Rg, tg, depth, K, 15.0, list(pe.VSD_TAUS), True, diam,
                                               ren, obj_id)
                        else:
                            v = [1.0] * len(pe.VSD_TAUS)
                        for i, x in enumerate(v):
                            errs[f"vsd{i}"][gt_id] = [x]
                    for k in errors:
                        errors[k].append({"im_id": im_id, "obj_id": obj_id, "est_id": est_id, "score": e["score"],
                                          "errors": errs[k], "scene_id": scene_id, "gt_visib_fracts": vis})

    def recall(kind, th):
        matches = []
        for scene_id, (scene_gt, scene_gt_info) in scene_data.items():
            valid = {}
            for im_id, im_targets in targets_org[scene_id].items():
                im_gt = scene_gt[im_id]
                order = sorted(range(len(im_gt)), key=lambda g: scene_gt_info[im_id][g]["visib_fract"], reverse=True)
                to_add = {o: t["inst_count"] for o, t in im_targets.items()}
                valid[im_id] = [False] * len(im_gt)
                for g in order:
                    o = im_gt[g]["obj_id"]
                    if to_add.get(o, 0) > 0:
                        valid[im_id][g] = True
                        to_add[o] -= 1
            errs = []
            for e in errors[kind]:
                if e["scene_id"] != scene_id:
                    continue
                e = dict(e, errors=dict(e["errors"]))
                for g in e["errors"]:
                    v = e["errors"][g][0]
                    if kind == "mssd":
                        v /= models_info[e["obj_id"]]["diameter"]
                    elif kind == "mspd":
                        v *= 640.0 / 640.0
                    e["errors"][g] = [v]
                errs.append(e)
            gts = {im: scene_gt[im] for im in targets_org[scene_id]}
            infos = {im: scene_gt_info[im] for im in targets_org[scene_id]}
            matches += pose_matching.match_poses_scene(scene_id, gts, infos, valid, errs, [th], -1)
        with open(os.devnull, "w") as null:
            import contextlib

            with contextlib.redirect_stdout(null):
                s = score.calc_localization_scores(list(scene_data), sorted(models_info), matches, -1, do_print=False)
        return s["recall"]

    ref = {"ar_mssd": float(np.mean([recall("mssd", th) for th in np.arange(0.05, 0.51, 0.05)])),
           "ar_mspd": float(np.mean([recall("mspd", th) for th in np.arange(5, 51, 5)])),
           "ar_vsd": float(np.mean([recall(f"vsd{i}", th) for i in range(len(pe.VSD_TAUS))
                                    for th in np.arange(0.05, 0.51, 0.05)]))}
    ref["ar"] = float(np.mean([ref["ar_vsd"], ref["ar_mssd"], ref["ar_mspd"]]))
    return ours, ref
