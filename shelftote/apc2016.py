"""Importer for the APC 2016 Shelf&Tote layout (apc-vision-toolbox) and its `.mat` prediction lists.

Scene folder::

    cam.info.txt                  '#' header (environment, bin id, object list as JSON), then color K (3x3),
                                  depth K (3x3), depth-to-color (4x4), bin-to-world (4x4), and one
                                  camera-to-world (4x4) per frame, tab separated
    frame-NNNNNN.color.png        640x480 RGB
    frame-NNNNNN.depth.png        uint16 deci-mm circularly shifted right by 3 bits, registered to color
    segm/frame-NNNNNN.segm.png    ground-truth labels, value = 6 * object id (when present)
    masks/frame-NNNNNN.OBJ.mask.png, masks/OBJ.thresh.txt   the original system's confidences (predictions)

Calibration folder (`calibration/shelf/cam.poses.<BIN>.txt`, `calibration/tote/cam.poses.txt`): camera-to-pivot
poses; the original `loadCalib.m` sets cam_to_world[k] = cam_to_world[pivot] @ cam_to_pivot[k], the pivot
being frame 7 for the shelf and frame 0 for the tote.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import images
from .camera import Intrinsics
from .catalog import BIN_IDS, Catalog
from .errors import InputError
from .predictions import PoseRows
from .scene import Frame, ObjectInstance, Scene
from .transforms import apply, inv, rigid_problem

PIVOT = {"shelf": 7, "tote": 0}
WIDTH, HEIGHT = 640, 480
LABEL_STEP = 6


@dataclass
class CamInfo:
    environment: str
    bin_id: str
    objects: list[str]
    color_K: np.ndarray
    depth_K: np.ndarray
    depth_to_color: np.ndarray
    bin_to_world: np.ndarray
    cam_to_world: list[np.ndarray]


def _numeric_rows(path: Path) -> list[tuple[int, list[float]]]:
    """(line number, values) for every non-comment, non-empty line."""
    rows = []
    for lineno, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        try:
            vals = [float(v) for v in s.split()]
        except ValueError:
            raise InputError(path, f"non-numeric value in {s[:60]!r}", row=lineno) from None
        if not all(np.isfinite(vals)):
            raise InputError(path, "values must be finite (found nan or inf)", row=lineno)
        rows.append((lineno, vals))
    return rows


def _matrices(path: Path, rows, sizes: list[int]) -> list[np.ndarray]:
    out, i = [], 0
    for n in sizes:
        block = rows[i:i + n]
        if len(block) < n:
            raise InputError(path, f"expected {n} more matrix rows, file ended after {len(rows)} rows")
        for lineno, vals in block:
            if len(vals) != n:
                raise InputError(path, f"expected {n} numbers in a {n}x{n} matrix row, got {len(vals)}", row=lineno)
        out.append(np.array([v for _, v in block], dtype=np.float64))
        i += n
    return out


def _check_rigid(path: Path, T: np.ndarray, lineno: int, what: str) -> None:
    problem = rigid_problem(T, tol=1e-3)
    if problem:
        raise InputError(path, f"{what} is not a rigid transform: {problem}", row=lineno)


def parse_cam_info(path: str | Path) -> CamInfo:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    header = {}
    for lineno, line in enumerate(path.read_text(errors="replace").splitlines()[:8], start=1):
        m = re.match(r"#\s*(Environment|Bin ID|Objects)\s*:\s*(.*)$", line.strip())
        if m:
            header[m.group(1)] = (lineno, m.group(2).strip())
    for key in ("Environment", "Bin ID", "Objects"):
        if key not in header:
            raise InputError(path, f"missing '# {key}:' header line")
    env = header["Environment"][1]
    if env not in PIVOT:
        raise InputError(path, f"environment must be shelf or tote, got {env!r}", row=header["Environment"][0])
    bin_id = header["Bin ID"][1]
    if env == "shelf" and bin_id not in BIN_IDS:
        raise InputError(path, f"shelf bin id must be one of A-L, got {bin_id!r}", row=header["Bin ID"][0])
    try:
        objects = json.loads(header["Objects"][1])
        if not isinstance(objects, list) or not all(isinstance(o, str) for o in objects):
            raise ValueError("not a list of names")
    except (json.JSONDecodeError, ValueError) as e:
        raise InputError(path, f"object list is not a JSON list of names ({e})", row=header["Objects"][0]) from None
    rows = _numeric_rows(path)
    n_rest = len(rows) - 14
    if n_rest <= 0 or n_rest % 4:
        raise InputError(path, f"expected 14 rows of intrinsics/extrinsics and 4 rows per frame, got {len(rows)} "
                               "numeric rows")
    n_frames = n_rest // 4
    mats = _matrices(path, rows, [3, 3, 4, 4] + [4] * n_frames)
    _check_rigid(path, mats[2], rows[6][0], "depth-to-color matrix")
    _check_rigid(path, mats[3], rows[10][0], "bin-to-world matrix")
    for k in range(n_frames):
        _check_rigid(path, mats[4 + k], rows[14 + 4 * k][0], f"camera pose of frame {k}")
    return CamInfo(env, "tote" if env == "tote" else bin_id, objects, mats[0], mats[1], mats[2], mats[3],
                   list(mats[4:]))


def parse_calibration(path: str | Path) -> tuple[int, list[np.ndarray]]:
    """(pivot frame, [cam_to_pivot 4x4 per frame]) from a `cam.poses*.txt` file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    pivots = set(re.findall(r"to frame-(\d+)", path.read_text(errors="replace")))
    rows = _numeric_rows(path)
    if not rows or len(rows) % 4:
        raise InputError(path, f"expected 4 rows per pose, got {len(rows)} numeric rows")
    mats = _matrices(path, rows, [4] * (len(rows) // 4))
    for k, T in enumerate(mats):
        _check_rigid(path, T, rows[4 * k][0], f"camera-to-pivot pose {k}")
    if len(pivots) > 1:
        raise InputError(path, f"poses name several pivot frames: {sorted(pivots)}")
    return (int(pivots.pop()) if pivots else None), mats


def find_calibration(scene_dir: Path, env: str, bin_id: str) -> Path | None:
    """The calibration file the original `runEval.m` would use: `calibration/` 1-3 folders above the scene."""
    name = Path("tote") / "cam.poses.txt" if env == "tote" else Path("shelf") / f"cam.poses.{bin_id}.txt"
    for up in (scene_dir.parent, scene_dir.parent.parent, scene_dir.parent.parent.parent):
        p = up / "calibration" / name
        if p.is_file():
            return p
    return None


def venue_from_path(path: Path) -> str | None:
    parts = {p.lower() for p in path.parts}
    for v in ("competition", "office", "warehouse"):
        if v in parts or any(v in p for p in parts):
            return v
    return None


def find_scene_dirs(src: str | Path) -> list[Path]:
    src = Path(src)
    if not src.exists():
        raise InputError(src, "not found")
    if (src / "cam.info.txt").is_file():
        return [src]
    dirs = sorted(p.parent for p in src.rglob("cam.info.txt"))
    if not dirs:
        raise InputError(src, "no scene folders (holding cam.info.txt) found")
    return dirs


def background_scan(catalog: Catalog, environment: str, bin_id: str) -> Path | None:
    """The pre-scanned empty bin (shelf) or tote of a scene, where the catalogue's models folder has it."""
    return catalog.bin_model_path(bin_id if environment == "shelf" else "tote")


def read_scene(scene_dir: str | Path, scene_id: int, catalog: Catalog, *, venue: str | None = None,
               name: str | None = None, split: str = "test", calibration: Path | None | bool = True) -> Scene:
    """Import one APC 2016 scene. `calibration`: True = look for it as the original did, a path = use that
    file, False/None = keep the recorded (kinematic) camera poses."""
    scene_dir = Path(scene_dir)
    ci = parse_cam_info(scene_dir / "cam.info.txt")
    venue = venue or venue_from_path(scene_dir.resolve())
    if venue is None:
        raise InputError(scene_dir, "cannot tell the venue (office, warehouse, competition) from the path; "
                                    "pass --venue")
    for obj in ci.objects:
        if obj not in catalog.names():
            raise InputError(scene_dir / "cam.info.txt", f"unknown object {obj!r} in the object list", row=3)
    poses = list(ci.cam_to_world)
    calib_file = find_calibration(scene_dir, ci.environment, ci.bin_id) if calibration is True else calibration
    extra = {"source": {"format": "apc2016", "path": str(scene_dir)},
             "bin_to_world": ci.bin_to_world.tolist(), "depth_K": ci.depth_K.tolist(),
             "depth_to_color": ci.depth_to_color.tolist(), "camera_poses": "recorded",
             "cam_to_world_recorded": [T.tolist() for T in ci.cam_to_world]}
    bin_scan = background_scan(catalog, ci.environment, ci.bin_id)
    if bin_scan is not None:
        # the pre-scanned background (bin or tote, in the bin's frame): pose estimation may drop points near it;
        # the converter copies it to models/bins/. No workspace box is derived from it: the scan's extent, tried,
        # cut objects that cross the open front of the bin (on the sample scene, chenille stems 1.2 -> 5.7 cm off)
        extra["background_model"] = f"models/bins/{bin_scan.name}"
    if calib_file:
        pivot, cam_to_pivot = parse_calibration(calib_file)
        pivot = PIVOT[ci.environment] if pivot is None else pivot
        if len(cam_to_pivot) != len(poses):
            raise InputError(calib_file, f"has {len(cam_to_pivot)} poses, the scene has {len(poses)} frames")
        poses = [ci.cam_to_world[pivot] @ T for T in cam_to_pivot]
        extra.update(camera_poses="calibrated", calibration_file=str(calib_file), calibration_pivot=pivot)
    intr = Intrinsics.from_K(ci.color_K, WIDTH, HEIGHT)
    frames = []
    for k, T in enumerate(poses):
        base = scene_dir / f"frame-{k:06d}"
        color_p, depth_p = Path(f"{base}.color.png"), Path(f"{base}.depth.png")
        for p in (color_p, depth_p):
            if not p.is_file():
                raise InputError(p, "file not found (cam.info.txt lists this frame)")
        segm_p = scene_dir / "segm" / f"frame-{k:06d}.segm.png"
        if segm_p.parent.is_dir() and not segm_p.is_file():
            raise InputError(segm_p, "is a folder, not a file" if segm_p.is_dir() else
                             "file not found (the scene's segm/ folder has ground-truth labels for other frames)")
        hdr = images.png_header(depth_p)
        if hdr is not None and hdr[2:] != (16, 0):  # checked now: a color image here would convert "fine"
            raise InputError(depth_p, f"expected a single-channel 16-bit PNG (APC 2016 depth), got a "
                                      f"{hdr[2]}-bit PNG of color type {hdr[3]}")
        hdr = images.png_header(color_p)
        if hdr is not None and (hdr[2] != 8 or hdr[3] not in (2, 6)):  # and a depth image here as color
            raise InputError(color_p, f"expected an 8-bit RGB PNG (APC 2016 color), got a {hdr[2]}-bit PNG of "
                                      f"color type {hdr[3]}")
        frames.append(Frame(
            im_id=k, intrinsics=intr, cam_to_world=T,
            color_source=(lambda p=color_p: images.read_color(p, (HEIGHT, WIDTH))),
            depth_source=(lambda p=depth_p: images.read_depth_apc2016(p, (HEIGHT, WIDTH))),
            depth_deci_mm_source=(lambda p=depth_p: images.read_deci_mm_apc2016(p, (HEIGHT, WIDTH))),
            label_source=(lambda p=segm_p: read_segm_label(p)) if segm_p.is_file() else None,
            color_png=str(color_p) if images.is_rgb8_png(color_p, (HEIGHT, WIDTH)) else None,
        ))
    objects = [ObjectInstance(catalog.id_of(o), o) for o in ci.objects]
    return Scene(scene_id=scene_id, environment=ci.environment, bin_id=ci.bin_id, venue=venue, objects=objects,
                 frames=frames, name=name or scene_dir.name, split=split, extra=extra)


def attach_masks(scene: Scene, meshes: dict[int, tuple[np.ndarray, np.ndarray]]) -> None:
    """Per-instance full and visible masks of a posed real scene, rendered from the object scans (`meshes`:
    {obj_id: (vertices m, faces)}). Full: the pixels the posed model covers. Visible: of those, the pixels where
    the view's `segm` label shows the object, split between duplicates of an object by which one's model is
    nearer; in views without a label, the pixels where this model is the nearest of the rendered ones. An
    instance without a scan, the only one of its object in the scene, gets a visible mask from the labels alone
    (where `segm` shows its object) and no full one; a duplicate without a scan gets none (the labels cannot tell
    the two apart). `scene.extra["mask_sources"]` says which each instance got ("scan", "segm", "none").
    Masks are computed when a frame's masks are first read."""
    from .render import DepthRenderer, projected_box

    from collections import Counter

    posed = scene.posed_objects()
    copies = Counter(inst.obj_id for _, inst in posed)
    rendered = [(g, inst) for g, inst in posed if inst.obj_id in meshes]
    from_labels = [(g, inst) for g, inst in posed if inst.obj_id not in meshes and copies[inst.obj_id] == 1]
    sources = {g: "scan" for g, _ in rendered} | {g: "segm" for g, _ in from_labels}
    scene.extra["mask_sources"] = {str(g): sources.get(g, "none") for g, _ in posed}
    for fr in scene.frames:
        for g, inst in from_labels:
            fr.mask_sources[g] = (None, lambda fr=fr, oid=inst.obj_id: (fr.label == oid) if fr.label is not None
                                  else None)
    if not rendered:
        return
    r = DepthRenderer()
    verts = []
    for _, inst in rendered:
        v, f = meshes[inst.obj_id]
        verts.append(apply(inst.obj_to_world, v))
        r.add(verts[-1], f)
    r.warm()  # build every ray-casting scene now: frames are written from several threads

    def compute(fr: Frame, memo: dict) -> dict:
        if memo:
            return memo
        w2c = inv(fr.cam_to_world)
        boxes = [projected_box(v, w2c, fr.intrinsics) for v in verts]
        depths = [r.render(fr.cam_to_world, fr.intrinsics, b, only=k)[0] if b else None
                  for k, b in enumerate(boxes)]
        label = fr.label
        nearest = None
        if label is None:
            nearest = r.render(fr.cam_to_world, fr.intrinsics, _union(boxes))[1]
        for k, (g, inst) in enumerate(rendered):
            if depths[k] is None:
                full = np.zeros((fr.intrinsics.height, fr.intrinsics.width), bool)
                memo[g] = (full, full)
                continue
            full = depths[k] > 0
            if label is None:
                vis = nearest == k
            else:
                vis = full & (label == inst.obj_id)
                for j, (_, other) in enumerate(rendered):  # a duplicate nearer at a pixel takes it
                    if j != k and other.obj_id == inst.obj_id and depths[j] is not None:
                        vis &= ~((depths[j] > 0) & (depths[j] < depths[k]))
            memo[g] = (full, vis)
        return memo

    for fr in scene.frames:
        memo: dict = {}
        for g, _ in rendered:
            fr.mask_sources[g] = (lambda fr=fr, memo=memo, g=g: compute(fr, memo)[g][0],
                                  lambda fr=fr, memo=memo, g=g: compute(fr, memo)[g][1])


def _union(boxes):
    boxes = [b for b in boxes if b]
    if not boxes:
        return (0, 0, 0, 0)
    return (min(b[0] for b in boxes), min(b[1] for b in boxes), max(b[2] for b in boxes), max(b[3] for b in boxes))


def read_segm_label(path: Path) -> np.ndarray:
    """`segm` PNG (value = 6 * object id) -> uint8 object ids, 0 background."""
    raw = images.read_uint8(path, (HEIGHT, WIDTH))
    bad = raw % LABEL_STEP != 0
    if bad.any():
        v = int(raw[bad][0])
        raise InputError(path, f"label value {v} is not a multiple of {LABEL_STEP} (value = 6 * object id)")
    return (raw // LABEL_STEP).astype(np.uint8)


def read_confidences(scene_dir: Path, objects: list[str], n_frames: int):
    """The original system's masks: ({object: threshold}, loader(k, object) -> uint16 HxW) or None if absent."""
    masks = Path(scene_dir) / "masks"
    if not masks.is_dir():
        return None
    thresholds = {}
    for obj in sorted(set(objects)):
        p = masks / f"{obj}.thresh.txt"
        if not p.is_file():
            raise InputError(p, "file not found (masks/ holds confidences for this object)")
        try:
            thresholds[obj] = float(p.read_text().split()[0])
        except (ValueError, IndexError):
            raise InputError(p, "expected one number (the confidence threshold)") from None

    def load(k: int, obj: str) -> np.ndarray:
        return images.read_uint16(masks / f"frame-{k:06d}.{obj}.mask.png", (HEIGHT, WIDTH))

    return thresholds, load


# --- .mat files: prediction and label lists, object properties ------------------------------------------------

def _load_mat(path: Path, variable: str) -> np.ndarray:
    """The cell array `variable` of a MATLAB .mat file, flattened (one cell per entry)."""
    import scipy.io

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        m = scipy.io.loadmat(str(path))
    except Exception as e:  # scipy raises ValueError, TypeError, OSError... on damaged or foreign files
        raise InputError(path, f"not a readable MATLAB .mat file ({type(e).__name__}: {e})") from None
    if variable not in m:
        have = ", ".join(k for k in m if not k.startswith("__")) or "none"
        raise InputError(path, f"holds no variable {variable!r} (variables: {have})")
    cells = np.asarray(m[variable])
    if cells.dtype != object:
        raise InputError(path, f"{variable!r} must be a cell array of structs, got a {cells.dtype} array")
    return cells.reshape(-1)


class _Entry:
    """One struct of a cell array, with field access that names the file, entry and field on error."""

    def __init__(self, path: Path, variable: str, index: int, cell):
        self.path, self.variable, self.index = path, variable, index
        s = np.asarray(cell)
        if s.dtype == object and s.size == 1:  # a cell holding the struct
            s = np.asarray(s.reshape(-1)[0])
        if s.dtype.names is None or s.size != 1:
            self.fail("is not a struct")
        self.s = s.reshape(-1)[0]

    def fail(self, what: str):
        raise InputError(self.path, f"{self.variable}{{{self.index}}} {what}", row=None)

    def raw(self, field: str):
        if field not in self.s.dtype.names:
            self.fail(f"has no field {field!r} (fields: {', '.join(self.s.dtype.names)})")
        return np.asarray(self.s[field])

    def text(self, field: str) -> str:
        v = self.raw(field)
        if v.dtype.kind not in "US" or v.size != 1:
            self.fail(f"field {field!r} must be a string")
        return str(v.reshape(-1)[0])

    def matrix(self, field: str, shape: tuple[int, ...]) -> np.ndarray:
        v = self.raw(field)
        if v.dtype.kind not in "fiub" or v.shape != shape:
            self.fail(f"field {field!r} must be a {'x'.join(map(str, shape))} numeric matrix, "
                      f"got {v.dtype} with shape {'x'.join(map(str, v.shape))}")
        return v.astype(np.float64)

    def numbers(self, field: str) -> np.ndarray:
        v = self.raw(field)
        if v.dtype.kind not in "fiub":
            self.fail(f"field {field!r} must be numeric, got {v.dtype}")
        return v.astype(np.float64).reshape(-1)

    def number(self, field: str, default: float | None = None) -> float:
        if default is not None and field not in self.s.dtype.names:
            return default
        v = self.numbers(field)
        if v.size != 1:
            self.fail(f"field {field!r} must be one number, got {v.size}")
        return float(v[0])


def _entries(path: Path, variable: str) -> list[_Entry]:
    path = Path(path)
    return [_Entry(path, variable, i, c) for i, c in enumerate(_load_mat(path, variable), start=1)]


def _object_name(e: _Entry, catalog: Catalog) -> str:
    name = e.text("objectName")
    if name not in catalog.names():
        e.fail(f"names an unknown object {name!r}")
    return name


def read_predictions_mat(path: str | Path, catalog: Catalog) -> list[dict]:
    """Entries of the original `predictions.mat` (variable `predictions`: cells with sceneName, objectName,
    objectPose 4x4 world-frame meters, confidence, segmPrecision, segmRecall)."""
    out = []
    for e in _entries(Path(path), "predictions"):
        obj = _object_name(e, catalog)
        out.append({"scene": e.text("sceneName"), "obj_id": catalog.id_of(obj),
                    "obj_to_world": e.matrix("objectPose", (4, 4)), "confidence": e.number("confidence"),
                    "segm_precision": e.number("segmPrecision", float("nan")),
                    "segm_recall": e.number("segmRecall", float("nan"))})
    return out


def read_labels_mat(path: str | Path, catalog: Catalog) -> dict[str, list[dict]]:
    """The benchmark's ground truth, `labels.mat` (variable `labels`: cells with sceneName, objectName,
    objectPose 4x4 object-to-world in meters, occlusion in percent, a number or one per view) ->
    {scene name: [{"name", "obj_id", "obj_to_world", "occlusion" (fraction: the nanmean over views / 100, as
    `getError.m` averages it; None when every view is NaN), "entry" (1-based cell index)}]} in file order.
    Duplicated objects are several cells with the same scene and object name."""
    from .transforms import rigid_problem

    out: dict[str, list[dict]] = {}
    for e in _entries(Path(path), "labels"):
        obj = _object_name(e, catalog)
        T = e.matrix("objectPose", (4, 4))
        problem = rigid_problem(T, tol=1e-3)
        if problem:
            e.fail(f"objectPose is not a rigid transform: {problem}")
        occ = e.numbers("occlusion")
        finite = occ[np.isfinite(occ)]
        if (finite < 0).any() or (finite > 100).any():
            e.fail(f"occlusion must be a percentage in [0, 100], got {finite.min():g}..{finite.max():g}")
        out.setdefault(e.text("sceneName"), []).append(
            {"name": obj, "obj_id": catalog.id_of(obj), "obj_to_world": T, "entry": e.index,
             "occlusion": float(finite.mean()) / 100.0 if len(finite) else None})
    return out


def read_objects_mat(path: str | Path, catalog: Catalog) -> dict[int, dict]:
    """The benchmark's object properties, `objects.mat` (variable `objects`: one cell per object in
    `objectNames.mat` order, with xSymmetry, ySymmetry, zSymmetry in {0, 90, 180, 360} and the logical flags
    isDeformable, noDepth, isThin) -> {obj_id: {"symmetry": (x, y, z), "deformable", "no_depth", "thin"}}."""
    entries = _entries(Path(path), "objects")
    if len(entries) != len(catalog):
        raise InputError(path, f"'objects' has {len(entries)} cells, expected {len(catalog)} "
                               "(one per object, in objectNames.mat order)")
    out = {}
    for oid, e in enumerate(entries, start=1):
        sym = tuple(e.number(f) for f in ("xSymmetry", "ySymmetry", "zSymmetry"))
        if any(s not in (0, 90, 180, 360) for s in sym):
            e.fail(f"symmetries must be 0, 90, 180 or 360, got {sym}")
        flags = {k: e.number(f) for k, f in (("deformable", "isDeformable"), ("no_depth", "noDepth"),
                                             ("thin", "isThin"))}
        for k, v in flags.items():
            if v not in (0, 1):
                e.fail(f"flag {k} must be logical (0 or 1), got {v:g}")
        out[oid] = {"symmetry": tuple(int(s) for s in sym), **{k: bool(v) for k, v in flags.items()}}
    return out


def attach_ground_truth(scene: Scene, labels: list[dict], path: Path) -> None:
    """Give the scene's objects (the cam.info.txt list, duplicates included) the poses and occlusions of their
    `labels.mat` entries: each entry takes the first object of its name not yet posed, in list order."""
    free = list(scene.objects)
    for lab in labels:
        k = next((i for i, o in enumerate(free) if o.name == lab["name"]), None)
        if k is None:
            n_list = sum(o.name == lab["name"] for o in scene.objects)
            raise InputError(path, f"labels{{{lab['entry']}}}: scene {scene.name!r} lists {n_list} "
                                   f"{lab['name']!r} in cam.info.txt but labels.mat has more")
        inst = free.pop(k)
        inst.obj_to_world, inst.occlusion = lab["obj_to_world"], lab["occlusion"]


def predictions_to_rows(entries: list[dict], scene_ids: dict[str, int]) -> PoseRows:
    """World-frame pose rows (im_id = -1) for `entries`, scene names mapped through `scene_ids`."""
    n = len(entries)
    T = np.array([e["obj_to_world"] for e in entries]).reshape(n, 4, 4)
    return PoseRows(scene_id=np.array([scene_ids[e["scene"]] for e in entries], dtype=np.int64),
                    im_id=np.full(n, -1, dtype=np.int64),
                    obj_id=np.array([e["obj_id"] for e in entries], dtype=np.int64),
                    score=np.array([e["confidence"] for e in entries]), R=T[:, :3, :3], t_m=T[:, :3, 3],
                    time=np.full(n, -1.0), row=np.arange(1, n + 1))


# --- the self-supervised segmentation training set -------------------------------------------------------------

@dataclass(frozen=True)
class TrainingFrame:
    """One image of the APC 2016 training set: `<root>/<environment>/<object>/scene-NNNN/frame-NNNNNN.*`."""

    environment: str
    object_name: str
    scene_dir: Path
    frame: str  # "frame-NNNNNN"

    def path(self, kind: str) -> Path:
        """`color`, `depth`, `mask` (masks/frame-N.mask.png) or `hha` (HHA/frame-N.HHA.png)."""
        if kind == "mask":
            return self.scene_dir / "masks" / f"{self.frame}.mask.png"
        if kind == "hha":
            return self.scene_dir / "HHA" / f"{self.frame}.HHA.png"
        return self.scene_dir / f"{self.frame}.{kind}.png"


def is_training_layout(root: Path) -> bool:
    """True for a folder in the layout of the APC 2016 self-supervised training set (`shelf/` and/or `tote/`
    holding one folder per object, each holding `scene-NNNN/` folders)."""
    root = Path(root)
    for env in PIVOT:
        d = root / env
        if d.is_dir() and any(p.is_dir() and any(q.name.startswith("scene-") for q in p.iterdir())
                              for p in d.iterdir() if p.is_dir()):
            return True
    return False


def training_frames(root: str | Path, catalog: Catalog, environment: str | None = None) -> list[TrainingFrame]:
    """Every image of the training set (or of one environment), in sorted order, listed without reading any
    image. Object folders must be catalogue names (the label of a mask pixel is the object's id)."""
    import os

    root = Path(root)
    envs = [environment] if environment else [e for e in PIVOT if (root / e).is_dir()]
    out = []
    for env in envs:
        if not (root / env).is_dir():
            raise InputError(root / env, "folder not found (the training set has shelf/ and tote/)")
        for obj in sorted(p.name for p in (root / env).iterdir() if p.is_dir()):
            if obj not in catalog.names():
                raise InputError(root / env / obj, "is not one of the 39 object names (objectNames.mat)")
            for sc in sorted(p for p in (root / env / obj).iterdir() if p.is_dir() and p.name.startswith("scene-")):
                with os.scandir(sc) as it:
                    names = sorted(e.name[: -len(".color.png")] for e in it if e.name.endswith(".color.png"))
                out += [TrainingFrame(env, obj, sc, n) for n in names]
    if not out:
        raise InputError(root, "no frame-NNNNNN.color.png images in the training layout")
    return out


def read_training_frame(fr: TrainingFrame, catalog: Catalog, with_hha: bool = False) -> dict:
    """{"color" HxWx3 uint8, "depth_m" HxW float32 (the APC depth encoding), "label" HxW uint8 (the object's
    id where its mask is > 0, else 0), "hha" HxWx3 uint8 (with `with_hha`: the set's own HHA image)}."""
    color = images.read_color(fr.path("color"))
    shape = color.shape[:2]
    mask = images.read_uint8(fr.path("mask"), shape)
    out = {"color": color, "depth_m": images.read_depth_apc2016(fr.path("depth"), shape),
           "label": np.where(mask > 0, np.uint8(catalog.id_of(fr.object_name)), np.uint8(0))}
    if with_hha:
        out["hha"] = images.read_color(fr.path("hha"), shape)
    return out
