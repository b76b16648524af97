"""Conversion of the original layouts into the canonical format (IO at the edge; the CLI calls these)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from . import apc2016, bop, images
from .atomic import atomic_dir
from .catalog import Catalog, apc16_to_bop_symmetries
from .errors import InputError
from .predictions import confidence_path, write_pose_csv, write_thresholds
from .procedural import object_mesh
from .progress import track

SPLIT_NAMES = ("train", "val", "test")


def _split_of(rel: Path) -> str:
    for part in rel.parts:
        if part in SPLIT_NAMES:
            return part
    return "test"


def convert_apc2016(src: str | Path, dest: str | Path, *, models_dir: str | Path | None = None,
                    venue: str | None = None, calibration: bool | Path = True, overwrite: bool = False,
                    name: str | None = None) -> dict:
    """APC 2016 scene folder (or tree of them) -> canonical dataset at `dest`.

    Scene ids follow the sorted relative paths; each scene's original name (its path below `src`) is kept in
    `scene_info.json`. The original system's confidence maps, where a scene has `masks/`, are written as a
    segmentation prediction folder `dest/predictions/apc2016-fcn/`. Models: the scans in `models_dir`
    meshed (cached), else procedural stand-ins, for every object that appears.
    """
    src, dest = Path(src), Path(dest)
    catalog = Catalog(models_dir)
    scene_dirs = apc2016.find_scene_dirs(src)
    root = src if len(scene_dirs) > 1 or scene_dirs[0] != src else src.parent
    if dest.exists() and not overwrite:
        raise InputError(dest, "already exists (pass --overwrite to replace it)")
    splits, obj_ids, n_frames = set(), set(), 0
    with atomic_dir(dest, overwrite=overwrite) as tmp:
        thresholds = {}
        for sid, sdir in enumerate(track(scene_dirs, total=len(scene_dirs), description="convert", unit="scenes")):
            rel = sdir.relative_to(root)
            split = _split_of(rel)
            scene = apc2016.read_scene(sdir, sid, catalog, venue=venue, name=rel.as_posix(), split=split,
                                       calibration=calibration)
            bop.write_scene(tmp / split / f"{sid:06d}", scene)
            if "background_model" in scene.extra:  # the bin / tote scan, copied once
                scan = tmp / scene.extra["background_model"]
                if not scan.is_file():
                    scan.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(apc2016.background_scan(catalog, scene.environment, scene.bin_id), scan)
            splits.add(split)
            obj_ids.update(o.obj_id for o in scene.objects)
            n_frames += len(scene.frames)
            conf = apc2016.read_confidences(sdir, [o.name for o in scene.objects], len(scene.frames))
            if conf is not None:
                thr, load = conf
                pred_root = tmp / "predictions" / "apc2016-fcn"
                thresholds[sid] = {catalog.id_of(o): t for o, t in thr.items()}
                for fr in scene.frames:
                    for obj in thr:
                        p = confidence_path(pred_root, split, sid, fr.im_id, catalog.id_of(obj))
                        p.parent.mkdir(parents=True, exist_ok=True)
                        images.write_png(p, load(fr.im_id, obj))
        if thresholds:
            write_thresholds(tmp / "predictions" / "apc2016-fcn", thresholds)
        write_models(tmp / "models", catalog, sorted(obj_ids))
        bop.write_dataset_info(tmp, name or dest.name, sorted(splits),
                               {"source": {"format": "apc2016", "path": str(src)}, "objects": catalog.names()})
    return {"scenes": len(scene_dirs), "frames": n_frames, "objects": len(obj_ids), "dest": str(dest)}


def write_models(models_dir: Path, catalog: Catalog, obj_ids: list[int]) -> None:
    """obj_XXXXXX.ply in millimetres + models_info.json for `obj_ids` (scan meshes where available)."""
    from .meshing import scan_mesh

    models_dir.mkdir(parents=True, exist_ok=True)
    entries = {}
    for oid in track(obj_ids, total=len(obj_ids), description="models", unit="models"):
        obj = catalog.by_id(oid)
        if obj.model_path is not None:
            mesh, source = scan_mesh(obj.model_path), "scan"
        else:
            mesh, source = object_mesh(obj), "procedural"
        mesh_mm = mesh.copy()
        mesh_mm.apply_scale(1000.0)
        (models_dir / f"obj_{oid:06d}.ply").write_bytes(mesh_mm.export(file_type="ply"))
        lo, hi = mesh_mm.bounds
        hull = mesh_mm.convex_hull.vertices
        diameter = float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=2)))
        entries[oid] = {"diameter": diameter, "min_x": float(lo[0]), "min_y": float(lo[1]), "min_z": float(lo[2]),
                        "size_x": float(hi[0] - lo[0]), "size_y": float(hi[1] - lo[1]),
                        "size_z": float(hi[2] - lo[2]), **apc16_to_bop_symmetries(obj.symmetry),
                        "name": obj.name, "apc16_symmetry": list(obj.symmetry), "source": source,
                        **{k: v for k, v in obj.properties.items() if k in ("deformable", "thin", "no_depth",
                                                                             "porous", "mass_kg")}}
    bop.write_models_info(models_dir, entries)


def convert_apc2016_predictions(mat: str | Path, out_csv: str | Path, dataset: str | Path | None = None) -> dict:
    """The original `predictions.mat` -> pose CSV (world frame, im_id = -1) + `<out>.scenes.json` mapping
    scene ids to the original scene names + `<out>.segm.csv` with the stored segmentation precision/recall.

    With `dataset`, scene ids are those of the converted dataset (matched by scene name; unmatched names are
    an error); without, ids follow the sorted names.
    """
    import json

    from .atomic import atomic_file

    catalog = Catalog()
    entries = apc2016.read_predictions_mat(mat, catalog)
    names = sorted({e["scene"] for e in entries})
    if dataset is not None:
        ds = bop.Dataset(dataset)
        by_name = {sc.name: sc.scene_id for sc in ds.scenes()}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise InputError(mat, f"{len(missing)} scene names are not in {dataset}, e.g. {missing[0]!r}")
        ids = {n: by_name[n] for n in names}
    else:
        ids = {n: i for i, n in enumerate(names)}
    rows = apc2016.predictions_to_rows(entries, ids)
    out_csv = Path(out_csv)
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_csv.with_name(f".{out_csv.name}.partial")
    write_pose_csv(tmp, rows)
    with atomic_file(out_csv.with_suffix(".scenes.json")) as f:
        json.dump({str(i): n for n, i in sorted(ids.items(), key=lambda kv: kv[1])}, f, indent=1)
    with atomic_file(out_csv.with_suffix(".segm.csv")) as f:
        f.write("scene_id,obj_id,segm_precision,segm_recall\n")
        for e in entries:
            f.write(f"{ids[e['scene']]},{e['obj_id']},{e['segm_precision']!r},{e['segm_recall']!r}\n")
    tmp.replace(out_csv)
    return {"predictions": len(entries), "scenes": len(names), "out": str(out_csv)}
