"""Canonical format: BOP scenewise, plus `scene_info.json` per scene and `dataset_info.json` at the root.

Layout (a BOP tool reads it unchanged)::

    DATASET/dataset_info.json            {"format": "shelftote-bop", "version": 1, "name", "splits", ...}
    DATASET/models/models_info.json      BOP fields + "name", "apc16_symmetry", "source"
    DATASET/models/obj_000001.ply        mesh in millimetres
    DATASET/<split>/<scene_id:06d>/scene_camera.json   cam_K, depth_scale, cam_R_w2c, cam_t_w2c (mm)
                                 scene_gt.json       obj_id, cam_R_m2c, cam_t_m2c (mm), row-major R
                                 scene_gt_info.json  bbox_obj, bbox_visib, px_count_*, visib_fract
                                 rgb/000000.png depth/000000.png (uint16, mm = value * depth_scale)
                                 mask/ mask_visib/ <im_id:06d>_<gt_index:06d>.png
                                 label/000000.png    uint8 object ids, 0 background, 255 unlabeled
                                 depth_clean/000000.png  noise-free depth of generated scenes (same unit)
                                 scene_info.json     what BOP has no field for (see `write_scene`)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterator

import numpy as np

from . import images
from .camera import Intrinsics
from .errors import InputError
from .scene import Frame, ObjectInstance, Scene
from .textfiles import load_json, reading  # noqa: F401  (reading: bop.reading for its users)
from .transforms import inv, make, rigid_problem

FORMAT = "shelftote-bop"
FORMAT_VERSION = 1
DEPTH_SCALE_MM = 0.1  # depth PNG unit: 0.1 mm, lossless for the original deci-millimetre data


def _dump(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=1, sort_keys=False) + "\n")


def read_scene_camera(scene_dir: str | Path) -> dict[str, dict]:
    """A scene folder's `scene_camera.json`, checked where it is read: image ids as non-negative integer keys
    (in numeric order), each entry with a finite 3x3 `cam_K` of positive focal lengths and, where given, a finite
    positive `depth_scale` and finite `cam_R_w2c` / `cam_t_w2c`; one line naming the file and image otherwise."""
    path = Path(scene_dir) / "scene_camera.json"
    cams = load_json(path)
    out = {}
    for key in cams:
        if not (isinstance(key, str) and key.isdigit()):
            raise InputError(path, f"image id {key!r} is not a non-negative integer")
        c = cams[key]
        try:
            K = np.asarray(c["cam_K"], dtype=np.float64).reshape(3, 3)
            extras = [np.asarray(c[k], dtype=np.float64).reshape(-1) for k in ("cam_R_w2c", "cam_t_w2c") if k in c]
            scale = float(c.get("depth_scale", 1.0))
        except (KeyError, TypeError, ValueError) as e:
            what = f"missing {e}" if isinstance(e, KeyError) else str(e)
            raise InputError(path, f"image {key}: bad camera entry ({what})") from None
        if not (np.isfinite(K).all() and K[0, 0] > 0 and K[1, 1] > 0) or not all(np.isfinite(x).all() for x in extras):
            raise InputError(path, f"image {key}: cam_K, cam_R_w2c and cam_t_w2c must be finite, focal lengths > 0")
        if not (np.isfinite(scale) and scale > 0):
            raise InputError(path, f"image {key}: depth_scale must be finite and positive, got {scale}")
        out[key] = c
    return dict(sorted(out.items(), key=lambda kv: int(kv[0])))


ANNOTATION_JOURNAL = "annotations/journal.json"  # an annotator's save under way (annotate/store.py)


def read_scene_info(scene_dir: str | Path) -> dict:
    """A scene folder's `scene_info.json`, checked where it is read: a JSON object with `environment` (a string)
    and `objects` (a list of objects, each with an integer `obj_id`); one line naming the file otherwise. A scene
    whose annotation save is unfinished (its journal is there: the annotator was stopped mid-save, or is saving
    now) is refused in one line rather than read with its files disagreeing."""
    if (Path(scene_dir) / ANNOTATION_JOURNAL).is_file():
        raise InputError(Path(scene_dir) / ANNOTATION_JOURNAL, "an annotation save of this scene is unfinished; "
                         "start `shelftote annotate` on the dataset once (it finishes the save) or try again")
    path = Path(scene_dir) / "scene_info.json"
    info = load_json(path)
    if not isinstance(info.get("environment"), str):
        raise InputError(path, "unexpected content (missing or non-string 'environment')")
    objs = info.get("objects")
    if not isinstance(objs, list) or not all(isinstance(o, dict) and isinstance(o.get("obj_id"), int)
                                             and not isinstance(o.get("obj_id"), bool) for o in objs):
        raise InputError(path, "unexpected content ('objects' must be a list of objects with an integer obj_id)")
    return info


def _flat(a) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).reshape(-1)]


# ---------------------------------------------------------------------------------------------------------------
# writing

def write_dataset_info(root: Path, name: str, splits: list[str], extra: dict | None = None) -> None:
    info = {"format": FORMAT, "version": FORMAT_VERSION, "name": name, "splits": sorted(splits),
            "depth_unit_mm": DEPTH_SCALE_MM}
    info.update(extra or {})
    _dump(root / "dataset_info.json", info)


def bbox(mask: np.ndarray) -> list[int]:
    """Bounding box [x, y, w, h] of a boolean mask as BOP defines it (bop_toolkit `misc.calc_2d_bbox`: w =
    max x - min x, h = max y - min y); [-1, -1, -1, -1] when empty."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(cols) == 0:
        return [-1, -1, -1, -1]
    return [int(cols[0]), int(rows[0]), int(cols[-1] - cols[0]), int(rows[-1] - rows[0])]


def _write_depth(path: Path, depth_m: np.ndarray, content: str) -> None:
    images.write_png(path, images.encode_deci_mm(depth_m), content)  # DEPTH_SCALE_MM = 0.1


def _write_mask(path: Path, mask: np.ndarray) -> None:
    images.write_png(path, np.multiply(mask, 255, dtype=np.uint8))


def write_scene(scene_dir: Path, scene: Scene, threads: int = 2, renderer=None) -> None:
    """Write one scene. Images are taken from the frames' sources; absent layers are skipped. Frames are
    decoded and encoded in `threads` threads (OpenCV releases the GIL); the files do not depend on their
    number. With `renderer` (`model_renderer` of the dataset's models), `scene_gt_info.json` is written by
    BOP's definitions (`write_gt_info`)."""
    from concurrent.futures import ThreadPoolExecutor

    scene_dir = Path(scene_dir)
    for sub in ("rgb", "depth"):
        (scene_dir / sub).mkdir(parents=True, exist_ok=True)
    posed = scene.posed_objects()
    with ThreadPoolExecutor(max(1, threads)) as pool:
        jobs = [pool.submit(_write_frame, scene_dir, fr, posed) for fr in scene.frames]
        depths_mm = {fr.im_id: job.result() for fr, job in zip(scene.frames, jobs)}
    cams, true_poses = {}, {}
    for fr in scene.frames:
        key = str(fr.im_id)
        w2c_rec = inv(fr.cam_to_world)
        cams[key] = {"cam_K": _flat(fr.intrinsics.K), "depth_scale": DEPTH_SCALE_MM,
                     "cam_R_w2c": _flat(w2c_rec[:3, :3]), "cam_t_w2c": _flat(w2c_rec[:3, 3] * 1000.0)}
        if fr.cam_to_world_true is not None:
            true_poses[key] = np.asarray(fr.cam_to_world_true).tolist()
    # per-image ground truth is relative to where the image was taken
    gts = scene_gt_json({str(fr.im_id): inv(fr.true_cam_to_world) for fr in scene.frames},
                        [(inst.obj_id, inst.obj_to_world) for _, inst in posed])
    _dump(scene_dir / "scene_camera.json", cams)
    _dump(scene_dir / "scene_gt.json", gts)
    gt_index_of = {id(inst): i for i, inst in posed}
    info = {
        "scene_id": scene.scene_id, "name": scene.name, "environment": scene.environment,
        "bin_id": scene.bin_id, "venue": scene.venue, "clutter": scene.clutter,
        "objects": [{"obj_id": o.obj_id, "name": o.name, "gt_index": gt_index_of.get(id(o)),
                     "obj_to_world": None if o.obj_to_world is None else np.asarray(o.obj_to_world).tolist(),
                     "occlusion": o.occlusion} for o in scene.objects],
        "width": scene.frames[0].intrinsics.width if scene.frames else None,
        "height": scene.frames[0].intrinsics.height if scene.frames else None,
    }
    if true_poses:
        info["cam_to_world_true"] = true_poses
    info.update(scene.extra)
    _dump(scene_dir / "scene_info.json", info)
    if renderer is not None:
        write_gt_info(scene_dir, renderer, depths_mm)


def scene_gt_json(world_to_cam: dict[str, np.ndarray], posed: list[tuple[int, np.ndarray]]) -> dict:
    """The content of `scene_gt.json`: per image (key -> world-to-camera 4x4, m), each posed instance (obj_id,
    obj_to_world 4x4, m) as BOP writes it: obj_id, cam_R_m2c (row-major), cam_t_m2c (mm)."""
    out = {}
    for key, w2c in world_to_cam.items():
        out[key] = []
        for obj_id, T in posed:
            o2c = np.asarray(w2c) @ np.asarray(T, dtype=np.float64)
            out[key].append({"obj_id": int(obj_id), "cam_R_m2c": _flat(o2c[:3, :3]),
                             "cam_t_m2c": _flat(o2c[:3, 3] * 1000.0)})
    return out


# scene_gt_info entry of an instance no mask was made for (no model to render it from): nothing rendered, as
# bop_toolkit's calc_gt_info records an object that projects to no pixel
NOT_RENDERED = {"bbox_obj": [-1, -1, -1, -1], "bbox_visib": [-1, -1, -1, -1], "px_count_all": 0,
                "px_count_valid": 0, "px_count_visib": 0, "visib_fract": 0.0}


def _write_frame(scene_dir: Path, fr: Frame, posed) -> np.ndarray | None:
    """Write one frame's images: color, depth, clean depth, label, and each posed instance's full and visible
    masks where the frame has them. Returns the depth as written, in mm (None without depth)."""
    name = f"{fr.im_id:06d}.png"
    data = Path(fr.color_png).read_bytes() if fr.color_png is not None else None
    if data is not None and images.png_intact(data):  # already a whole 8-bit RGB PNG: kept byte for byte
        (scene_dir / "rgb" / name).write_bytes(data)
    else:  # decoded (a damaged PNG is one error line naming it) and encoded again
        color = fr.color
        if color is not None:
            images.write_color(scene_dir / "rgb" / name, color)
    depth_mm = None
    if fr.depth_deci_mm_source is not None:  # DEPTH_SCALE_MM = 0.1: the PNG holds deci-millimetres as they are
        raw = fr.depth_deci_mm
        images.write_png(scene_dir / "depth" / name, raw, "sparse")
        depth_mm = raw.astype(np.float64) * DEPTH_SCALE_MM
    else:
        depth = fr.depth
        if depth is not None:
            raw = images.encode_deci_mm(depth)
            images.write_png(scene_dir / "depth" / name, raw, "noisy")
            depth_mm = raw.astype(np.float64) * DEPTH_SCALE_MM
    clean = fr.depth_clean
    if clean is not None:
        (scene_dir / "depth_clean").mkdir(exist_ok=True)
        _write_depth(scene_dir / "depth_clean" / name, clean, "smooth")
    label = fr.label
    if label is not None:
        (scene_dir / "label").mkdir(exist_ok=True)
        images.write_png(scene_dir / "label" / name, label.astype(np.uint8))
    for gt_index, _ in posed:
        if gt_index not in fr.mask_sources:
            continue
        for sub, visible in (("mask", False), ("mask_visib", True)):
            m = fr.mask(gt_index, visible=visible)
            if m is None:  # e.g. no full mask of an instance without a model (its visible one from labels)
                continue
            (scene_dir / sub).mkdir(exist_ok=True)
            _write_mask(scene_dir / sub / f"{fr.im_id:06d}_{gt_index:06d}.png", m)
    return depth_mm


def write_models_info(models_dir: Path, entries: dict[int, dict]) -> None:
    models_dir.mkdir(parents=True, exist_ok=True)
    _dump(models_dir / "models_info.json", {str(k): v for k, v in sorted(entries.items())})


# ---------------------------------------------------------------------------------------------------------------
# reading

class Dataset:
    """A canonical dataset on disk. Scenes are read on demand; images lazily."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError(self.root, "dataset folder not found")
        if not (self.root / "dataset_info.json").is_file() and (self.root / "canonical" / "dataset_info.json").is_file():
            self.root = self.root / "canonical"  # a download's root: its converted dataset
        info_path = self.root / "dataset_info.json"
        if not info_path.is_file():
            if (self.root / ".convert.json").is_file():
                raise InputError(self.root, "an interrupted conversion, not a complete dataset; run the same "
                                            "`shelftote convert` command again to resume it")
            raise InputError(info_path, "not a shelftote dataset (no dataset_info.json); "
                                        "convert one with `shelftote convert` or download one")
        self.info = load_json(info_path)
        if self.info.get("format") != FORMAT:
            raise InputError(info_path, f"format is {self.info.get('format')!r}, expected {FORMAT!r}")
        sp = self.info.get("splits", [])
        if not isinstance(sp, list) or not all(isinstance(x, str) and x and "/" not in x and x != ".." for x in sp):
            raise InputError(info_path, f"splits must be a list of folder names, got {sp!r}")
        mi = self.root / "models" / "models_info.json"
        if mi.parent.is_dir() and not mi.is_file():  # models without their info: symmetries and flags unknown
            raise InputError(mi, "is a folder, not a file" if mi.is_dir() else
                             "file not found (the dataset's models/ folder needs it: symmetries, flags, diameters)")
        with reading(mi):
            self.models_info = {int(k): v for k, v in load_json(mi).items()} if mi.is_file() else {}

    @property
    def name(self) -> str:
        return self.info.get("name", self.root.name)

    def splits(self) -> list[str]:
        return [s for s in self.info.get("splits", []) if (self.root / s).is_dir()]

    def require_split(self, split: str) -> list[int]:
        """The scene ids of `split`; one line naming the dataset when it has no such split or no scene in it."""
        if split not in self.splits():
            raise InputError(self.root, f"no split {split!r} (have {', '.join(self.splits()) or 'none'})")
        ids = self.scene_ids(split)
        if not ids:
            raise InputError(self.root, f"split {split!r} has no scenes (nothing to evaluate)")
        return ids

    def scene_ids(self, split: str) -> list[int]:
        d = self.root / split
        return sorted(int(p.name) for p in d.iterdir() if p.is_dir() and p.name.isdigit()) if d.is_dir() else []

    def scene_dir(self, split: str, scene_id: int) -> Path:
        return self.root / split / f"{scene_id:06d}"

    def scenes(self, split: str | None = None) -> Iterator[Scene]:
        for s in ([split] if split else self.splits()):
            for sid in self.scene_ids(s):
                yield self.scene(s, sid)

    def scene(self, split: str, scene_id: int) -> Scene:
        return read_scene(self.scene_dir(split, scene_id), split)

    def model_path(self, obj_id: int) -> Path:
        return self.root / "models" / f"obj_{obj_id:06d}.ply"

    def metadata_hash(self) -> str:
        """sha256 over the dataset's metadata (dataset_info, models_info, every scene's JSON files): changes
        whenever a label, pose or camera changes, without reading the images."""
        import hashlib

        h = hashlib.sha256()
        files = [self.root / "dataset_info.json", self.root / "models" / "models_info.json"]
        for split in self.splits():
            for sid in self.scene_ids(split):
                d = self.scene_dir(split, sid)
                files += [d / n for n in ("scene_info.json", "scene_camera.json", "scene_gt.json",
                                          "scene_gt_info.json")]
        for f in files:
            if f.is_file():
                h.update(str(f.relative_to(self.root)).encode())
                h.update(f.read_bytes())
        return h.hexdigest()

    def summary(self) -> dict:
        """Counts for `shelftote info`."""
        out = {"name": self.name, "root": str(self.root), "splits": {}, "scenes": 0, "frames": 0,
               "objects": 0, "posed": 0, "environments": {}, "venues": {}}
        gt = self.info.get("ground_truth")
        out["ground_truth_note"] = (None if not gt else "converted without labels.mat" if not gt.get("labels")
                                    else None)
        obj_ids = set()
        for s in self.splits():
            n_sc = n_fr = 0
            for sid in self.scene_ids(s):
                d = self.scene_dir(s, sid)
                info = read_scene_info(d)
                cams = read_scene_camera(d)
                n_sc += 1
                n_fr += len(cams)
                with reading(d / "scene_info.json"):
                    out["environments"][info["environment"]] = out["environments"].get(info["environment"], 0) + 1
                    out["venues"][info["venue"]] = out["venues"].get(info["venue"], 0) + 1
                    obj_ids.update(int(o["obj_id"]) for o in info["objects"])
                    out["objects"] += len(info["objects"])
                    out["posed"] += sum(o.get("obj_to_world") is not None for o in info["objects"])
            out["splits"][s] = {"scenes": n_sc, "frames": n_fr}
            out["scenes"] += n_sc
            out["frames"] += n_fr
        out["object_ids"] = sorted(obj_ids)
        out["models"] = len(self.models_info)
        return out


def read_scene(scene_dir: str | Path, split: str = "test") -> Scene:
    """Read one canonical scene folder into a `Scene` with lazy images."""
    d = Path(scene_dir)
    info = read_scene_info(d)
    cams = read_scene_camera(d)
    w, h = info.get("width"), info.get("height")
    shape = (h, w) if w and h else None
    frames = []
    for key in cams:  # read_scene_camera: in image-id order
        c = cams[key]
        im_id = int(key)
        try:
            K = np.asarray(c["cam_K"], dtype=np.float64).reshape(3, 3)
            w2c = make(np.asarray(c["cam_R_w2c"]).reshape(3, 3), np.asarray(c["cam_t_w2c"]) / 1000.0)
            scale = float(c.get("depth_scale", 1.0))
        except (KeyError, ValueError, TypeError) as e:
            raise InputError(d / "scene_camera.json", f"image {key}: bad camera entry ({e})") from None
        problem = rigid_problem(w2c, tol=1e-3)
        if problem:
            raise InputError(d / "scene_camera.json", f"image {key}: camera pose {problem}")
        intr = Intrinsics.from_K(K, w or 640, h or 480)
        frames.append(Frame(
            im_id=im_id, intrinsics=intr, cam_to_world=inv(w2c),
            color_source=_lazy(images.read_color, d / "rgb" / f"{im_id:06d}.png", shape),
            depth_source=_lazy(_read_depth, d / "depth" / f"{im_id:06d}.png", shape, scale),
            label_source=_lazy(images.read_uint8, d / "label" / f"{im_id:06d}.png", shape),
            mask_sources={},
            cam_to_world_true=(np.asarray(info["cam_to_world_true"][key], dtype=np.float64)
                               if key in info.get("cam_to_world_true", {}) else None),
            depth_clean_source=_lazy(_read_depth, d / "depth_clean" / f"{im_id:06d}.png", shape, scale),
        ))
    objects = []
    for o in info["objects"]:
        T = None if o.get("obj_to_world") is None else np.asarray(o["obj_to_world"], dtype=np.float64)
        objects.append(ObjectInstance(int(o["obj_id"]), o.get("name", ""), T, o.get("occlusion")))
    n_posed = sum(o.obj_to_world is not None for o in objects)
    if (d / "mask_visib").is_dir():
        for fr in frames:
            for g in range(n_posed):
                full = d / "mask" / f"{fr.im_id:06d}_{g:06d}.png"
                vis = d / "mask_visib" / f"{fr.im_id:06d}_{g:06d}.png"
                if vis.is_file():
                    fr.mask_sources[g] = (_lazy(images.read_uint8, full, shape), _lazy(images.read_uint8, vis, shape))
    known = {"scene_id", "name", "environment", "bin_id", "venue", "clutter", "objects", "width", "height",
             "cam_to_world_true"}
    extra = {k: v for k, v in info.items() if k not in known}
    return Scene(scene_id=int(info["scene_id"]), environment=info["environment"], bin_id=info["bin_id"],
                 venue=info["venue"], objects=objects, frames=frames, name=info.get("name", ""), split=split,
                 extra=extra)


def _lazy(fn, path: Path, *args):
    if not path.is_file():
        return None
    return lambda: fn(path, *args)


def _read_depth(path: Path, shape, depth_scale_mm: float) -> np.ndarray:
    raw = images.read_uint16(path, shape)
    # divide by the units per meter (10000 for 0.1 mm) so that values match the importers' decoding bit for bit
    return raw.astype(np.float32) / np.float32(1000.0 / depth_scale_mm)


def read_scene_gt(scene_dir: str | Path) -> dict[int, list[dict]]:
    """`scene_gt.json` as {im_id: [{obj_id, obj_to_cam (4x4 m)}]}."""
    path = Path(scene_dir) / "scene_gt.json"
    raw = load_json(path)
    out = {}
    for key, lst in raw.items():
        out[int(key)] = [{"obj_id": int(g["obj_id"]),
                          "obj_to_cam": make(np.asarray(g["cam_R_m2c"]).reshape(3, 3),
                                             np.asarray(g["cam_t_m2c"]) / 1000.0)} for g in lst]
    return out


# ---------------------------------------------------------------------------------------------------------------
# what BOP tools need beyond the scenes: scene_gt_info by BOP's definitions, camera.json, models_eval/,
# test_targets_bop19.json

BOP_VISIB_DELTA_MM = 15.0  # bop_toolkit calc_gt_info.py's delta
TARGET_VISIB_MIN = 0.1  # test_targets_bop19: instances at least 10 % visible


def model_renderer(models_dir: Path, sources: set[str] | None = None, sampling: str = "centres"):
    """A shelftote.render.ModelRenderer holding the obj_XXXXXX.ply of `models_dir` (mm): all of them, or those
    whose models_info `source` is in `sources` (a real scene's instances are rendered from their scans only: a
    procedural stand-in is not the object's shape); `sampling` as ModelRenderer's."""
    from .meshing import read_mesh
    from .render import ModelRenderer

    info_path = Path(models_dir) / "models_info.json"
    info = {int(k): v for k, v in load_json(info_path).items()} if info_path.is_file() else {}
    r = ModelRenderer(sampling)
    for p in sorted(Path(models_dir).glob("obj_*.ply")):
        oid = int(p.stem.split("_")[1])
        if sources is not None and info.get(oid, {}).get("source") not in sources:
            continue
        m = read_mesh(p)
        r.add(oid, np.asarray(m.vertices), np.asarray(m.faces))
    return r


def gt_info(gts: list[tuple[int, np.ndarray, np.ndarray]], K: np.ndarray, depth_mm: np.ndarray | None, renderer,
            delta: float = BOP_VISIB_DELTA_MM) -> list[dict]:
    """scene_gt_info entries of one image as bop_toolkit's calc_gt_info.py computes them: each instance's model
    rendered (on a canvas three times the image, so that parts outside it count), px_count_all its pixels there;
    visible where the rendering is not behind the image's depth by more than `delta` or the image has no depth
    there (mode bop19); px_count_valid the in-image pixels of the rendering with depth; visib_fract = visible /
    all; boxes by `bbox` (bbox_obj from the whole rendering, possibly outside the image), [-1]*4 when nothing is
    visible. `gts`: (obj_id, R, t in mm); `depth_mm`: HxW (None: every rendered pixel counts as visible)."""
    from .visibility import visib_mask_gt

    H, W = depth_mm.shape
    Kl = np.asarray(K, dtype=np.float64).copy()
    Kl[0, 2] += W
    Kl[1, 2] += H
    xs = (np.arange(W, dtype=np.float64) - K[0, 2]) / np.float64(K[0, 0])
    ys = (np.arange(H, dtype=np.float64) - K[1, 2]) / np.float64(K[1, 1])

    def dist(d, x0, y0):  # bop_toolkit's depth_im_to_dist_im_fast over a box of the image
        xx, yy = xs[x0:x0 + d.shape[1]], ys[y0:y0 + d.shape[0]]
        return np.sqrt((xx[None, :] * d) ** 2 + (yy[:, None] * d) ** 2 + d.astype(np.float64) ** 2)

    out = []
    for oid, R, t in gts:
        if oid not in renderer:
            out.append(dict(NOT_RENDERED))
            continue
        box, patch = renderer.render_patch(oid, R, t, Kl, 3 * W, 3 * H)
        if box is None or not patch.any():
            out.append(dict(NOT_RENDERED))
            continue
        n_all = int(np.count_nonzero(patch))
        # the part inside the image: the canvas box [W, 2W) x [H, 2H), in image coordinates
        x0, y0, x1, y1 = max(box[0], W) - W, max(box[1], H) - H, min(box[2], 2 * W) - W, min(box[3], 2 * H) - H
        n_visib = n_valid = 0
        visib = None
        if x0 < x1 and y0 < y1:
            d_gt = patch[y0 + H - box[1]:y1 + H - box[1], x0 + W - box[0]:x1 + W - box[0]]
            d_im = dist(depth_mm[y0:y1, x0:x1], x0, y0)
            d_g = dist(d_gt, x0, y0)
            visib = visib_mask_gt(d_im, d_g, delta)
            n_visib = int(np.count_nonzero(visib))
            n_valid = int(np.count_nonzero(d_im[d_g > 0] > 0))
        entry = {"bbox_obj": [-1, -1, -1, -1], "bbox_visib": [-1, -1, -1, -1], "px_count_all": n_all,
                 "px_count_valid": n_valid, "px_count_visib": n_visib,
                 "visib_fract": float(n_visib / n_all) if n_all else 0.0}
        if n_visib > 0:
            b = bbox(patch > 0)
            entry["bbox_obj"] = [b[0] + box[0] - W, b[1] + box[1] - H, b[2], b[3]]
            b = bbox(visib)
            entry["bbox_visib"] = [b[0] + x0, b[1] + y0, b[2], b[3]]
        out.append(entry)
    return out


def write_gt_info(scene_dir: Path, renderer, depths_mm: dict[int, np.ndarray | None] | None = None) -> None:
    """Write `scene_gt_info.json` of a written scene folder by BOP's definitions (`gt_info`), from its
    scene_camera.json (K), scene_gt.json and depth/ images (`depths_mm`: those images in mm where the caller
    has them; all pixels visible where a view has no depth)."""
    scene_dir = Path(scene_dir)
    cams = read_scene_camera(scene_dir)
    gts = read_scene_gt(scene_dir)
    info = load_json(scene_dir / "scene_info.json")
    shape = (info.get("height") or 480, info.get("width") or 640)
    out = {}
    for key in cams:  # read_scene_camera: in image-id order
        im = int(key)
        K = np.asarray(cams[key]["cam_K"], dtype=np.float64).reshape(3, 3)
        p = scene_dir / "depth" / f"{im:06d}.png"
        depth = (depths_mm or {}).get(im)
        if depth is None:
            depth = (images.read_uint16(p).astype(np.float64) * float(cams[key].get("depth_scale", 1.0))
                     if p.is_file() else np.zeros(shape))
        out[key] = gt_info([(g["obj_id"], g["obj_to_cam"][:3, :3], g["obj_to_cam"][:3, 3] * 1000.0)
                            for g in gts.get(im, [])], K, depth, renderer)
        for g, source in info.get("mask_sources", {}).items():
            if source == "scan":  # a real scene: visible where its human labels show the object, not a depth test
                _visible_from_mask(out[key][int(g)], scene_dir / "mask_visib" / f"{im:06d}_{int(g):06d}.png")
    _dump(scene_dir / "scene_gt_info.json", out)


def _visible_from_mask(entry: dict, mask_path: Path) -> None:
    """A scene_gt_info entry's visible part (px_count_visib, visib_fract, bbox_visib) from the instance's
    mask_visib, where that mask comes from the scene's labels (real scenes): the same pixels as the mask file.
    Where the rendering has no pixel in the image, nothing is visible."""
    vis = images.read_uint8(mask_path) > 0 if mask_path.is_file() else None
    if vis is None or entry["px_count_all"] == 0:
        return
    n = int(np.count_nonzero(vis))
    entry["px_count_visib"] = n
    entry["visib_fract"] = float(n / entry["px_count_all"])
    entry["bbox_visib"] = bbox(vis) if n else [-1, -1, -1, -1]


def write_bop_extras(root: Path, models_eval_edge: float = 1 / 40) -> None:
    """The dataset-level files of a BOP dataset and each scene's `scene_gt_coco.json` (shelftote.coco, where it has
    instance masks): `camera.json` (the first image's intrinsics and depth scale),
    `models_eval/` (the models subdivided until no edge is longer than `models_eval_edge` x the diameter, as
    BOP's evaluation models are denser than display ones; with models_info.json) and
    `test_targets_bop19.json` (per image and object, the instances at least 10 % visible by scene_gt_info)."""
    import trimesh

    from .meshing import read_mesh

    root = Path(root)
    models_info = {int(k): v for k, v in load_json(root / "models" / "models_info.json").items()}
    first = None
    targets = []
    for split in sorted(p.name for p in root.iterdir() if p.is_dir() and p.name in ("train", "val", "test")):
        for d in sorted(p for p in (root / split).iterdir() if p.is_dir() and p.name.isdigit()):
            sid = int(d.name)
            cams = read_scene_camera(d)
            if first is None and cams:
                info = load_json(d / "scene_info.json")
                c = next(iter(cams.values()))  # the first image (read_scene_camera's order)
                K = np.asarray(c["cam_K"]).reshape(3, 3)
                first = {"cx": float(K[0, 2]), "cy": float(K[1, 2]), "depth_scale": float(c.get("depth_scale", 1.0)),
                         "fx": float(K[0, 0]), "fy": float(K[1, 1]), "height": int(info.get("height") or 480),
                         "width": int(info.get("width") or 640)}
            gi_path = d / "scene_gt_info.json"
            if (d / "mask_visib").is_dir():
                from .coco import scene_gt_coco

                cats = [{"id": oid, "name": v.get("name", str(oid)), "supercategory": "product"}
                        for oid, v in sorted(models_info.items())]
                _dump(d / "scene_gt_coco.json", scene_gt_coco(d, cats))
            if split != "test" or not gi_path.is_file():
                continue
            gts, gi = load_json(d / "scene_gt.json"), load_json(gi_path)
            for key in sorted(gts, key=int):
                counts: dict[int, int] = {}
                for g, e in zip(gts[key], gi.get(key, [])):
                    if e["visib_fract"] >= TARGET_VISIB_MIN:
                        counts[int(g["obj_id"])] = counts.get(int(g["obj_id"]), 0) + 1
                targets += [{"im_id": int(key), "inst_count": n, "obj_id": o, "scene_id": sid}
                            for o, n in sorted(counts.items())]
    if first is not None:
        _dump(root / "camera.json", first)
    _dump(root / "test_targets_bop19.json", targets)
    eval_dir = root / "models_eval"
    eval_dir.mkdir(exist_ok=True)
    entries = {}
    for oid, info in sorted(models_info.items()):
        m = read_mesh(root / "models" / f"obj_{oid:06d}.ply")
        v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=float(info["diameter"]) * models_eval_edge,
                                                 max_iter=20)
        (eval_dir / f"obj_{oid:06d}.ply").write_bytes(trimesh.Trimesh(v, f, process=False).export(file_type="ply"))
        entries[oid] = info
    write_models_info(eval_dir, entries)
