"""Conversion of the original layouts into the canonical format (IO at the edge; the CLI calls these)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from . import apc2016, bop, images
from .atomic import atomic_dir, atomic_file, refuse_clobbering_inputs
from .catalog import Catalog, apc16_to_bop_symmetries
from .errors import InputError
from .predictions import confidence_path, pose_csv_text, write_thresholds
from .procedural import object_mesh
from .progress import track

SPLIT_NAMES = ("train", "val", "test")
VENUE_DIRS = ("office", "warehouse")
STATE = ".convert.json"  # in an incomplete canonical dataset: what is being converted, so a re-run resumes it


def _split_of(rel: Path) -> str:
    for part in rel.parts:
        if part in SPLIT_NAMES:
            return part
    return "test"


def scene_name(scene_dir: Path, root: Path, names: dict[str, str] | None = None) -> str:
    """The name the benchmark gives a scene folder, as its `labels.mat` and `predictions.mat` use it:
    `names[rel]` where given (rel = the folder below `root`), else its last four path components
    (venue/session/environment/scene-NNNN, as the original `runEval.m` cuts them) when those start with
    office or warehouse, else its path below `root`."""
    rel = scene_dir.relative_to(root).as_posix() if scene_dir != root else scene_dir.name
    if names and rel in names:
        return names[rel]
    parts = scene_dir.resolve().parts
    if len(parts) >= 4 and parts[-4] in VENUE_DIRS:
        return "/".join(parts[-4:])
    return rel


def find_ground_truth(scene_dirs: list[Path], src: Path, filename: str) -> Path | None:
    """`labels.mat` / `objects.mat` at the benchmark root: the nearest folder holding it among the folders
    from the scenes' common parent up to `src`."""
    common = Path(os.path.commonpath([str(d.parent) for d in scene_dirs]))
    for d in [common, *common.parents]:
        if (d / filename).is_file():
            return d / filename
        if d == src or src not in d.parents:
            break
    return None


def convert_apc2016(src: str | Path, dest: str | Path, *, models_dir: str | Path | None = None,
                    venue: str | None = None, calibration: bool | Path = True, overwrite: bool = False,
                    name: str | None = None, scene_names: dict[str, str] | None = None,
                    labels: str | Path | None = None, objects: str | Path | None = None) -> dict:
    """APC 2016 scene folder (or a tree of them, e.g. the benchmark root) -> canonical dataset at `dest`.

    Scene ids follow the sorted folder paths; each scene's benchmark name (`scene_name`) is kept in
    `scene_info.json`. Ground truth: `labels` / `objects` (default: `labels.mat` / `objects.mat` at the benchmark
    root, when there) give per-instance world poses and occlusion, written as `scene_gt.json` per view and the
    objects of `scene_info.json`, with per-instance full and visible masks rendered from the scans (where
    `models_dir` has them; the visible part is where the view's `segm` label shows the object); `objects.mat`'s
    symmetries and flags replace the catalogue's in `models_info.json`. Without `labels.mat` the scenes import
    without poses. The original system's confidence maps, where a scene has `masks/`, go to a segmentation
    prediction folder `dest/predictions/apc2016-fcn/`. Models: the scans in `models_dir` meshed (cached), else
    procedural stand-ins, for every object that appears.

    Scene by scene: each scene is written to a temporary folder and renamed when complete, and
    `dataset_info.json` is written last. An interrupted conversion resumes where it stopped when run again with
    the same source and options (`overwrite` starts afresh).
    """
    src, dest = Path(src), Path(dest)
    if overwrite:
        refuse_clobbering_inputs(dest, [src, models_dir, labels, objects,
                                        calibration if isinstance(calibration, Path) else None])
    if models_dir is not None and not Path(models_dir).is_dir():
        raise InputError(models_dir, "models folder not found (it should hold objects/NAME.ply scans)")
    catalog = Catalog(models_dir)
    scene_dirs = apc2016.find_scene_dirs(src)
    root = src if len(scene_dirs) > 1 or scene_dirs[0] != src else src.parent
    labels_p = Path(labels) if labels else find_ground_truth(scene_dirs, src, "labels.mat")
    objects_p = Path(objects) if objects else find_ground_truth(scene_dirs, src, "objects.mat")
    gt = apc2016.read_labels_mat(labels_p, catalog) if labels_p else {}
    props = apc2016.read_objects_mat(objects_p, catalog) if objects_p else {}
    state = {"format": "apc2016", "src": str(src.resolve()), "scenes": len(scene_dirs),
             "models": None if models_dir is None else str(Path(models_dir).resolve()), "venue": venue,
             "calibration": str(calibration), "scene_names": scene_names or {},
             "labels": _file_id(labels_p), "objects": _file_id(objects_p), "version": 1}
    _prepare_dest(dest, state, overwrite)
    try:
        return _convert_scenes(src, dest, root, scene_dirs, catalog, gt, props, labels_p, objects_p, venue,
                               calibration, name, scene_names)
    except BaseException as e:
        done = [p for split in SPLIT_NAMES for p in (dest / split).glob("[0-9]*") if p.is_dir()]
        if not done:  # nothing worth resuming: leave nothing behind
            shutil.rmtree(dest, ignore_errors=True)
        elif isinstance(e, InputError):
            e.message += f" ({len(done)} scenes converted so far are kept: run the same command again to resume)"
            e.args = (e.line(),)
        raise


def _convert_scenes(src, dest, root, scene_dirs, catalog, gt, props, labels_p, objects_p, venue, calibration,
                    name, scene_names) -> dict:
    names = {d: scene_name(d, root, scene_names) for d in scene_dirs}
    meshes = _scan_meshes(catalog, gt, names.values())
    # the models first: each scene's scene_gt_info is rendered from them (from the scans; stand-ins are not
    # the objects' shapes)
    all_ids = set()
    for d in scene_dirs:
        for o in apc2016.parse_cam_info(d / "cam.info.txt").objects:
            if o not in catalog.names():
                bad = "not UTF-8 text" if "\ufffd" in o else "not an APC 2016 object name"
                raise InputError(d / "cam.info.txt", f"unknown object {o!r} in the object list ({bad})", row=3)
            all_ids.add(catalog.id_of(o))
    all_ids = sorted(all_ids)
    write_models(dest / "models", catalog, all_ids, props)
    renderer = bop.model_renderer(dest / "models", sources={"scan"}) if gt else None
    splits, obj_ids, n_frames, n_posed, thresholds = set(), set(), 0, 0, {}
    used_names = set()
    for sid, sdir in enumerate(track(scene_dirs, total=len(scene_dirs), description="convert", unit="scenes")):
        split = _split_of(sdir.relative_to(root) if sdir != root else Path(sdir.name))
        scene = apc2016.read_scene(sdir, sid, catalog, venue=venue, name=names[sdir], split=split,
                                   calibration=calibration)
        used_names.add(scene.name)
        if scene.name in gt:
            apc2016.attach_ground_truth(scene, gt[scene.name], labels_p)
            apc2016.attach_masks(scene, meshes)
        splits.add(split)
        obj_ids.update(o.obj_id for o in scene.objects)
        n_frames += len(scene.frames)
        n_posed += len(scene.posed_objects())
        conf = apc2016.read_confidences(sdir, [o.name for o in scene.objects], len(scene.frames))
        if conf is not None:
            thresholds[sid] = {catalog.id_of(o): t for o, t in conf[0].items()}
        final = dest / split / f"{sid:06d}"
        if final.is_dir():  # converted by an earlier, interrupted run
            continue
        if conf is not None:
            _write_confidences(dest / "predictions" / "apc2016-fcn", split, scene, conf, catalog)
        with atomic_dir(final, overwrite=True) as tmp:
            bop.write_scene(tmp, scene, renderer=renderer if scene.posed_objects() else None)
        if "background_model" in scene.extra:  # the bin / tote scan, copied once
            scan = dest / scene.extra["background_model"]
            if not scan.is_file():
                with atomic_file(scan, "wb") as f:
                    f.write(apc2016.background_scan(catalog, scene.environment, scene.bin_id).read_bytes())
    if thresholds:
        write_thresholds(dest / "predictions" / "apc2016-fcn", thresholds)
    unmatched = sorted(set(gt) - used_names)
    ground_truth = {"labels": labels_p.name if labels_p else None, "objects": objects_p.name if objects_p else None,
                    "posed_instances": n_posed, "label_scenes_not_found": len(unmatched)}
    bop.write_bop_extras(dest)
    bop.write_dataset_info(dest, name or dest.name, sorted(splits),
                           {"source": {"format": "apc2016", "path": str(src)}, "objects": catalog.names(),
                            "ground_truth": ground_truth})
    (dest / STATE).unlink(missing_ok=True)
    return {"scenes": len(scene_dirs), "frames": n_frames, "objects": len(obj_ids), "dest": str(dest),
            "posed": n_posed, "labels": str(labels_p) if labels_p else None,
            "label_scenes_not_found": unmatched}


def _file_id(path: Path | None) -> dict | None:
    if path is None:
        return None
    st = path.stat()
    return {"path": str(path.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _prepare_dest(dest: Path, state: dict, overwrite: bool) -> None:
    """Start afresh, or resume a conversion of the same source with the same options."""
    import json

    state_p = dest / STATE
    if dest.exists() and overwrite:
        shutil.rmtree(dest)
    if dest.exists():
        if (dest / "dataset_info.json").is_file() or not state_p.is_file():
            raise InputError(dest, "already exists (pass --overwrite to replace it)")
        try:
            old = json.loads(state_p.read_text())
        except (OSError, ValueError):
            old = None
        if old != state:
            raise InputError(dest, "holds an interrupted conversion of another source or with other options; "
                                   "pass --overwrite to start afresh")
        for junk in dest.rglob(".*.partial"):  # the scene folder being written when it stopped
            shutil.rmtree(junk, ignore_errors=True) if junk.is_dir() else junk.unlink()
        return
    dest.mkdir(parents=True)
    with atomic_file(state_p) as f:
        json.dump(state, f, indent=1)


def _scan_meshes(catalog: Catalog, gt: dict, scene_names) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{obj_id: (vertices m, faces)} of the meshed scans of the objects the converted scenes' labels pose."""
    from .meshing import scan_mesh

    wanted = sorted({lab["obj_id"] for n in scene_names for lab in gt.get(n, [])})
    out = {}
    for oid in wanted:
        path = catalog.by_id(oid).model_path
        if path is not None:
            m = scan_mesh(path)
            out[oid] = (np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces))
    return out


def _write_confidences(pred_root: Path, split: str, scene, conf, catalog: Catalog) -> None:
    """The original system's confidence maps of one scene, into the prediction folder (atomically per scene)."""
    thr, load = conf
    final = pred_root / split / f"{scene.scene_id:06d}"
    with atomic_dir(final, overwrite=True) as tmp:
        for fr in scene.frames:
            for obj in thr:
                p = confidence_path(pred_root, split, scene.scene_id, fr.im_id, catalog.id_of(obj))
                images.write_png(tmp / p.name, load(fr.im_id, obj))


def write_models(models_dir: Path, catalog: Catalog, obj_ids: list[int], properties: dict[int, dict] | None = None
                 ) -> None:
    """obj_XXXXXX.ply in millimetres + models_info.json for `obj_ids` (scan meshes where available).
    `properties` ({obj_id: {"symmetry", "deformable", "no_depth", "thin"}}, the benchmark's `objects.mat`)
    replace the catalogue's symmetry and flags; `models_info.json` records which source each came from."""
    models_dir = Path(models_dir)
    if not models_dir.exists():  # a new folder appears whole, or not at all
        with atomic_dir(models_dir) as tmp:
            write_models(tmp, catalog, obj_ids, properties)
        return
    from .meshing import scan_mesh

    entries = {}
    for oid in track(obj_ids, total=len(obj_ids), description="models", unit="models"):
        obj = catalog.by_id(oid)
        if obj.model_path is not None:
            mesh, source = scan_mesh(obj.model_path), "scan"
        else:
            mesh, source = object_mesh(obj), "procedural"
        mesh_mm = mesh.copy()
        mesh_mm.apply_scale(1000.0)
        with atomic_file(models_dir / f"obj_{oid:06d}.ply", "wb") as f:
            f.write(mesh_mm.export(file_type="ply"))
        lo, hi = mesh_mm.bounds
        hull = mesh_mm.convex_hull.vertices
        diameter = float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=2)))
        flags = {k: v for k, v in obj.properties.items() if k in ("deformable", "thin", "no_depth", "porous",
                                                                   "mass_kg")}
        symmetry, prop_source = obj.symmetry, "catalog"
        if properties and oid in properties:
            symmetry, prop_source = properties[oid]["symmetry"], "objects.mat"
            flags.update({k: properties[oid][k] for k in ("deformable", "thin", "no_depth")})
        entries[oid] = {"diameter": diameter, "min_x": float(lo[0]), "min_y": float(lo[1]), "min_z": float(lo[2]),
                        "size_x": float(hi[0] - lo[0]), "size_y": float(hi[1] - lo[1]),
                        "size_z": float(hi[2] - lo[2]), **apc16_to_bop_symmetries(symmetry),
                        "name": obj.name, "apc16_symmetry": list(symmetry), "source": source,
                        "properties_source": prop_source, **flags}
    bop.write_models_info(models_dir, entries)


def convert_apc2016_predictions(mat: str | Path, out_csv: str | Path, dataset: str | Path | None = None) -> dict:
    """The original `predictions.mat` -> pose CSV (world frame, im_id = -1) + `<out>.scenes.json` mapping
    scene ids to the original scene names + `<out>.segm.csv` with the stored segmentation precision/recall.

    With `dataset`, scene ids are those of the converted dataset (matched by scene name), and only the rows of
    the scenes it holds are converted (a dataset may hold part of the benchmark: the sample scene, say); the
    result counts the rows and scenes left out. Without, every row is converted, ids following the sorted names.
    """
    import json

    catalog = Catalog()
    entries = apc2016.read_predictions_mat(mat, catalog)
    names = sorted({e["scene"] for e in entries})
    left_out = {"predictions": 0, "scenes": 0}
    if dataset is not None:
        ds = bop.Dataset(dataset)
        by_name = {sc.name: sc.scene_id for sc in ds.scenes()}
        held = [n for n in names if n in by_name]
        if not held:
            raise InputError(mat, f"none of its {len(names)} scene names is in {dataset} (its scenes are named "
                                  f"e.g. {next(iter(by_name), 'nothing')!r}, predictions.mat's e.g. {names[0]!r}); "
                                  "a scene converted from its own folder is named by that folder: convert the "
                                  "benchmark's tree, or take the sample by `shelftote download apc2016-sample`, "
                                  "which gives it its benchmark name")
        left_out = {"predictions": sum(e["scene"] not in by_name for e in entries),
                    "scenes": len(names) - len(held)}
        entries = [e for e in entries if e["scene"] in by_name]
        ids = {n: by_name[n] for n in held}
    else:
        ids = {n: i for i, n in enumerate(names)}
    rows = apc2016.predictions_to_rows(entries, ids)
    out_csv = Path(out_csv)
    with atomic_file(out_csv.with_suffix(".scenes.json")) as f:
        json.dump({str(i): n for n, i in sorted(ids.items(), key=lambda kv: kv[1])}, f, indent=1)
    with atomic_file(out_csv.with_suffix(".segm.csv")) as f:
        f.write("scene_id,obj_id,segm_precision,segm_recall\n")
        for e in entries:
            f.write(f"{ids[e['scene']]},{e['obj_id']},{e['segm_precision']!r},{e['segm_recall']!r}\n")
    with atomic_file(out_csv) as f:  # last: the CSV's presence means the three files are complete
        f.write(pose_csv_text(rows))
    return {"predictions": len(entries), "scenes": len(ids), "out": str(out_csv), "left_out": left_out}


def convert_arc2017_image_matching(src: str | Path, dest: str | Path, *, val_fraction: float = 0.2,
                                   overwrite: bool = False, train_products_as_candidates: bool = False) -> dict:
    """The ARC 2017 image-matching set (the `data/` folder of `image-matching-dataset.zip`, or the folder
    holding it) -> the products layout that `shelftote eval --task recognition` and `shelftote train
    recognition` read: `observed/ID-CLASS/*.png`, `products/ID-CLASS/*`, `objects.json`, `episodes.json`.

    Read as the original `evaluateModel.m` and `DataLoader.lua` read it: classes are the folders of
    `test-item-data/` (ids 1..T in that order, as `test-labels.txt` and `test-other-objects-list.txt` number them)
    and of `train-imgs/` (a training class whose lower-case name is a test class's is that class; the others get
    ids T+1...); a test class is known when it is a training class. Each test image is a 1-vs-N episode whose
    candidates are its row of `test-other-objects-list.txt` (20 objects in the original) and whose candidates'
    images are their product images as `evaluateModel.m` shows them: those of `test-product-imgs.txt` (with
    `train_products_as_candidates` also those of `train-product-imgs.txt` for known classes, our option; the
    training product images are copied into products/ either way, for `shelftote train recognition`).
    Observed images (train and test) are cropped to x 120-520, y 30-430, as the original's loaders crop them.

    The original has no validation split: it chose its known-vs-novel threshold on the test images themselves
    (reported as "optimistic"). Here every test image whose index k has floor((k+1) f) > floor(k f) (f =
    `val_fraction`, evenly spread) becomes a validation episode, on which the threshold is chosen; with
    `val_fraction` 0 every test image stays a test episode, as in the original, and only the optimistic number
    is defined.
    """
    import json

    from . import arc2017

    src, dest = Path(src), Path(dest)
    data = src / "data" if (src / "data" / "test-labels.txt").is_file() else src
    if not (data / "test-labels.txt").is_file():
        raise InputError(src, "not the image-matching set: no test-labels.txt here or in data/")
    if not 0 <= val_fraction < 1:
        raise InputError(None, f"--val-fraction must be in [0, 1), got {val_fraction}")
    if dest.exists() and not overwrite:
        raise InputError(dest, "already exists (pass --overwrite to replace it)")
    if overwrite:
        refuse_clobbering_inputs(dest, [src])
    test_classes = arc2017.class_folders(data / "test-item-data")
    train_classes = arc2017.class_folders(data / "train-imgs")
    T = len(test_classes)
    test_id_of = {c.lower(): i for i, c in enumerate(test_classes, start=1)}
    train_ids, next_id = [], T + 1
    for c in train_classes:
        if c.lower() in test_id_of:
            train_ids.append(test_id_of[c.lower()])
        else:
            train_ids.append(next_id)
            next_id += 1
    names = {i: c for i, c in enumerate(test_classes, start=1)}
    names.update({i: c for i, c in zip(train_ids, train_classes) if i > T})
    known = sorted(set(train_ids))
    novel = [i for i in range(1, T + 1) if i not in known]

    def paired(img_list: str, label_list: str, ids: list[int]) -> list[tuple[Path, int, int]]:
        imgs = arc2017.read_list(data / img_list)
        labels = arc2017.read_int_list(data / label_list, 1, len(ids))
        if len(imgs) != len(labels):
            raise InputError(data / label_list, f"has {len(labels)} labels for the {len(imgs)} images of {img_list}")
        return [(_resolve_listed(data, rel, data / img_list, row), ids[lab - 1], row)
                for row, (rel, lab) in enumerate(zip(imgs, labels), start=1)]

    test_ids = list(range(1, T + 1))
    tests = paired("test-imgs.txt", "test-labels.txt", test_ids)
    products = [(*p, "test") for p in paired("test-product-imgs.txt", "test-product-labels.txt", test_ids)]
    trains = paired("train-imgs.txt", "train-labels.txt", train_ids)
    if (data / "train-product-imgs.txt").is_file():  # for training; candidates only with train_products_as_candidates
        products += [(*p, "train") for p in paired("train-product-imgs.txt", "train-product-labels.txt", train_ids)]
    cands = arc2017.read_candidate_rows(data / "test-other-objects-list.txt", T)
    if len(cands) != len(tests):
        raise InputError(data / "test-other-objects-list.txt", f"has {len(cands)} rows for {len(tests)} test images")
    for row, ((_, oid, _), c) in enumerate(zip(tests, cands), start=1):
        if oid not in c:
            raise InputError(data / "test-other-objects-list.txt", f"the test image's object ({oid}, "
                             f"{names[oid]}) is not among its candidates", row=row)

    def slug(oid: int) -> str:
        return f"{oid:03d}-{names[oid]}"

    with atomic_dir(dest, overwrite=overwrite) as tmp:
        product_images: dict[int, list[str]] = {}  # every product image, by object (training reads them all)
        candidate_images: dict[int, list[str]] = {}  # those an episode shows (the original: the test list's)
        seen = set()
        for path, oid, _, source in track(products, total=len(products), description="product images",
                                          unit="images"):
            if path.resolve() in seen:
                continue
            seen.add(path.resolve())
            rel = f"products/{slug(oid)}/{len(product_images.get(oid, [])):04d}{path.suffix.lower()}"
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, tmp / rel)
            product_images.setdefault(oid, []).append(rel)
            if source == "test" or train_products_as_candidates:
                candidate_images.setdefault(oid, []).append(rel)
        for row, c in enumerate(cands, start=1):
            lacking = [i for i in c if i not in candidate_images]
            if lacking:
                raise InputError(data / "test-other-objects-list.txt", f"candidate {lacking[0]} "
                                 f"({names[lacking[0]]}) has no product image", row=row)

        def observed(items, prefix: str) -> list[str]:
            out = []
            for k, (path, oid, row) in enumerate(track(items, total=len(items), description=f"{prefix} images",
                                                      unit="images")):
                img = images.read_color(path)
                x0, y0, x1, y1 = arc2017.MATCHING_CROP
                if img.shape[0] < y1 or img.shape[1] < x1:
                    raise InputError(path, f"image is {img.shape[1]}x{img.shape[0]}; the original crops observed "
                                           f"images to x {x0}-{x1}, y {y0}-{y1}")
                rel = f"observed/{slug(oid)}/{prefix}-{k:05d}.png"
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                images.write_color(tmp / rel, img[y0:y1, x0:x1])
                out.append(rel)
            return out

        train_files = observed(trains, "train")
        test_files = observed(tests, "test")
        episodes, split_files = [], {"train": train_files, "val": [], "test": []}
        for k, ((_, oid, _), rel, c) in enumerate(zip(tests, test_files, cands)):
            split = "val" if int((k + 1) * val_fraction) > int(k * val_fraction) else "test"
            split_files[split].append(rel)
            episodes.append({"id": k, "split": split, "query_image": rel, "query_object": oid,
                             "query_known": oid in known, "candidates": c,
                             "candidate_images": [candidate_images[i] for i in c], "answer_index": c.index(oid)})
        with atomic_file(tmp / "objects.json") as f:
            json.dump({"known": known, "novel": novel, "observed": split_files,
                       "product_images": {str(k): v for k, v in sorted(product_images.items())},
                       "names": {str(k): v for k, v in sorted(names.items())},
                       "source": {"format": "arc2017-image-matching", "path": str(src), "val_fraction": val_fraction}},
                      f, indent=1)
        with atomic_file(tmp / "episodes.json") as f:
            json.dump({"episodes": episodes}, f, indent=0)
    n_val = sum(e["split"] == "val" for e in episodes)
    return {"classes": len(names), "known": len(known), "novel": len(novel), "train_images": len(train_files),
            "episodes": len(episodes), "val": n_val, "test": len(episodes) - n_val, "dest": str(dest)}


def _resolve_listed(data: Path, rel: str, listing: Path, row: int) -> Path:
    """An image path as a list file of the image-matching set gives it: relative to the set's parent folder (the
    original scripts ran beside `data/`), to `data/` itself, or absolute."""
    p = Path(rel)
    for cand in ([p] if p.is_absolute() else [data.parent / p, data / p, listing.parent / p]):
        if cand.is_file():
            return cand
    raise InputError(listing, f"image {rel!r} not found (looked beside data/ and in it)", row=row)
