"""What the annotation tools read and write in a dataset (pure file logic; the server is a thin layer over it).

Pose edits update `scene_info.json` (the object's world pose) and `scene_gt.json` (its per-image pose), each
replaced atomically, under a per-scene lock so that two tabs saving at once serialise; every edit is appended to
`annotations/history.jsonl` beside them (the previous pose included), which `undo` pops. Affordance labels are
written in the ARC layout: `label/NAME.png` (suction) and `label/NAME-RR.png` for the 16 rotations (grasps),
0 negative, 128 positive, 255 unlabeled. Nothing is written outside the dataset folder."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from shelftote import images
from shelftote.atomic import atomic_file
from shelftote.bop import ANNOTATION_JOURNAL, Dataset, read_scene_info
from shelftote.heightmap import rotate_point, rotation_of
from shelftote.transforms import inv, rigid_problem

POSITIVE, NEGATIVE, UNLABELED = 128, 0, 255
N_ROT = 16

_locks: dict[str, threading.Lock] = {}
_locks_guard = threading.Lock()


class BadRequest(Exception):
    """The client asked for something invalid; becomes a 4xx with this message."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


def _lock(key: str) -> threading.Lock:
    with _locks_guard:
        return _locks.setdefault(key, threading.Lock())


def confined(root: Path, path: Path) -> Path:
    """`path` if it and the folder it is written in resolve inside `root` (no symlink leads out), else a 403."""
    real = path.parent.resolve() / path.name
    if path.is_symlink() or path.exists():
        real = path.resolve()
    if not real.is_relative_to(root.resolve()):
        raise BadRequest(f"refusing to write {path.name} outside the dataset (a symlink leads to {real.parent})", 403)
    return path


def _jsonl(rows: list[dict]) -> str:
    return "".join(json.dumps(h) + "\n" for h in rows)


JOURNAL = ANNOTATION_JOURNAL  # the scene readers of shelftote.bop refuse a scene while it is there
SAVED = ("scene_gt.json", "scene_info.json", "annotations/history.jsonl")


def commit(root: Path, d: Path, files: dict[str, str]) -> None:
    """Write `files` ({name relative to d: text}) all or nothing: first the journal (one atomic file holding all
    of them), then each file (atomically), then the journal goes. A save cut off before the journal is complete
    changed nothing; one cut off after it is finished by `recover`."""
    for name in [JOURNAL, *files]:
        confined(root, d / name)
    (d / "annotations").mkdir(exist_ok=True)
    with atomic_file(d / JOURNAL) as f:
        json.dump(files, f)
    _apply_journal(root, d, files)


def _apply_journal(root: Path, d: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        with atomic_file(confined(root, d / name)) as f:
            f.write(text)
    (d / JOURNAL).unlink()


def recover(root: Path, d: Path) -> bool:
    """Finish a save a kill interrupted (its journal is there) and remove stale temporary files; True if a save
    was finished."""
    for sub in (d, d / "annotations"):
        for tmp in sub.glob(".*.partial"):
            tmp.unlink(missing_ok=True)
    j = d / JOURNAL
    if not j.is_file():
        return False
    files = json.loads(j.read_text())
    if set(files) - set(SAVED):
        raise BadRequest(f"{j}: a journal naming files a save never writes", 500)
    _apply_journal(root, d, files)
    return True


class SceneStore:
    """Pose annotation of one canonical dataset. Each save changes scene_gt.json, scene_info.json and
    annotations/history.jsonl together (`commit`); a save a kill interrupted is finished or undone before the
    scene is next read (`recover`)."""

    def __init__(self, root: Path):
        self.ds = Dataset(root)
        self.root = self.ds.root.resolve()
        for split in self.ds.splits():
            for sid in self.ds.scene_ids(split):
                recover(self.root, self.ds.scene_dir(split, sid))

    def scene_dir(self, split: str, scene_id: int) -> Path:
        if split not in self.ds.splits() or scene_id not in self.ds.scene_ids(split):
            raise BadRequest(f"no scene {scene_id} in split {split!r}", 404)
        return self.ds.scene_dir(split, scene_id)

    def scenes(self) -> list[dict]:
        out = []
        for split in self.ds.splits():
            for sid in self.ds.scene_ids(split):
                d = self.ds.scene_dir(split, sid)
                with _lock(str(d)):  # not while this server's own save of it is under way
                    info = read_scene_info(d)
                out.append({"split": split, "scene_id": sid, "name": info.get("name", ""),
                            "environment": info["environment"], "n_objects": len(info["objects"])})
        return out

    def scene(self, split: str, scene_id: int) -> dict:
        d = self.scene_dir(split, scene_id)
        with _lock(str(d)):  # not while this server's own save of it is under way
            info = read_scene_info(d)
            sc = self.ds.scene(split, scene_id)
        frames = [{"im_id": fr.im_id, "K": fr.intrinsics.K.tolist(), "width": fr.intrinsics.width,
                   "height": fr.intrinsics.height, "cam_to_world": fr.cam_to_world.tolist(),
                   "rgb": f"/files/{split}/{scene_id:06d}/rgb/{fr.im_id:06d}.png"} for fr in sc.frames]
        return {"split": split, "scene_id": scene_id, "name": info.get("name", ""), "objects": info["objects"],
                "frames": frames, "history": len(self._history(d))}

    def cloud(self, split: str, scene_id: int, stride: int = 4, max_points: int = 200_000) -> bytes:
        """The fused world cloud as little-endian float32 x, y, z, r, g, b (colors in [0, 1])."""
        from shelftote.geometry import fuse_views

        self.scene_dir(split, scene_id)
        sc = self.ds.scene(split, scene_id)
        pts, cols = fuse_views(sc.frames, stride=max(1, int(stride)))
        if len(pts) > max_points:
            pts, cols = pts[:: len(pts) // max_points + 1], cols[:: len(pts) // max_points + 1]
        return np.concatenate([pts, cols / 255.0], axis=1).astype("<f4").tobytes()

    def model(self, obj_id: int) -> dict:
        import trimesh

        p = self.ds.model_path(int(obj_id))
        if not p.is_file():
            raise BadRequest(f"no model for object {obj_id}", 404)
        m = trimesh.load(p, process=False, force="mesh")
        return {"obj_id": int(obj_id), "vertices": (np.asarray(m.vertices) / 1000.0).round(6).ravel().tolist(),
                "faces": np.asarray(m.faces).ravel().tolist()}

    def _history(self, d: Path) -> list[dict]:
        h = d / "annotations" / "history.jsonl"
        return [json.loads(l) for l in h.read_text().splitlines() if l.strip()] if h.is_file() else []

    def set_pose(self, split: str, scene_id: int, index: int, obj_to_world) -> dict:
        try:
            T = np.asarray(obj_to_world, dtype=np.float64)
        except (ValueError, TypeError):
            raise BadRequest("obj_to_world must be a 4x4 array of numbers") from None
        if T.shape != (4, 4):
            raise BadRequest(f"obj_to_world must be 4x4, got shape {T.shape}")
        problem = rigid_problem(T, tol=1e-4)
        if problem:
            raise BadRequest(f"obj_to_world is not a rigid transform: {problem}")
        d = self.scene_dir(split, scene_id)
        with _lock(str(d)):
            info = read_scene_info(d)
            if not 0 <= index < len(info["objects"]):
                raise BadRequest(f"object index {index} out of range (scene has {len(info['objects'])})")
            before = info["objects"][index].get("obj_to_world")
            hist = self._history(d) + [{"time": time.time(), "index": index, "before": before, "after": T.tolist()}]
            commit(self.root, d, self._apply(d, info, index, T.tolist()) | {SAVED[2]: _jsonl(hist)})
        return {"ok": True, "history": len(self._history(d))}

    def undo(self, split: str, scene_id: int) -> dict:
        d = self.scene_dir(split, scene_id)
        with _lock(str(d)):
            hist = self._history(d)
            if not hist:
                raise BadRequest("nothing to undo", 409)
            last = hist.pop()
            info = read_scene_info(d)
            commit(self.root, d, self._apply(d, info, last["index"], last["before"]) | {SAVED[2]: _jsonl(hist)})
        return {"ok": True, "history": len(hist)}

    def _apply(self, d: Path, info: dict, index: int, T) -> dict[str, str]:
        """The object's pose in scene_info.json and scene_gt.json rebuilt from the posed objects: the two files'
        new texts."""
        info["objects"][index]["obj_to_world"] = T
        posed = [o for o in info["objects"] if o.get("obj_to_world") is not None]
        for g, o in enumerate(info["objects"]):
            o["gt_index"] = posed.index(o) if o.get("obj_to_world") is not None else None
        from shelftote.bop import scene_gt_json

        cams = json.loads((d / "scene_camera.json").read_text())
        true = info.get("cam_to_world_true", {})
        w2c_of = {}
        for key, c in cams.items():
            if key in true:
                w2c_of[key] = inv(np.asarray(true[key]))
            else:
                w2c = np.eye(4)
                w2c[:3, :3] = np.asarray(c["cam_R_w2c"]).reshape(3, 3)
                w2c[:3, 3] = np.asarray(c["cam_t_w2c"]) / 1000.0
                w2c_of[key] = w2c
        gts = scene_gt_json(w2c_of, [(o["obj_id"], o["obj_to_world"]) for o in posed])
        return {SAVED[0]: json.dumps(gts, indent=1) + "\n", SAVED[1]: json.dumps(info, indent=1) + "\n"}


class AffordanceStore:
    """Suction and grasp labels in an ARC 2017 layout folder."""

    def __init__(self, root: Path):
        self.root = Path(root).resolve()

    def items(self) -> list[dict]:
        out = []
        for p in sorted((self.root / "color-input").glob("*.png")):
            out.append({"kind": "suction", "name": p.stem, "image": f"/files/color-input/{p.name}"})
        for p in sorted((self.root / "heightmap-color").glob("*.png")):
            out.append({"kind": "grasp", "name": p.stem, "image": f"/files/heightmap-color/{p.name}"})
        return out

    def _image_shape(self, kind: str, name: str) -> tuple[int, int]:
        if "/" in name or "\\" in name or name.startswith("."):
            raise BadRequest(f"bad image name {name!r}")
        sub = "color-input" if kind == "suction" else "heightmap-color"
        p = self.root / sub / f"{name}.png"
        if not p.is_file():
            raise BadRequest(f"no {kind} image {name!r}", 404)
        return images.read_color(p).shape[:2]

    def overlay(self, kind: str, name: str) -> bytes:
        """The labels already in the folder for one image, as an RGBA PNG over it: positive green, negative red,
        unlabeled clear. A grasp heightmap's 16 rotation maps (or its grasp endpoint files) are turned back into
        the heightmap's frame and merged, positive over negative."""
        from shelftote.arc2017 import GraspLabels
        from shelftote.errors import InputError
        from shelftote.heightmap import rotate

        if kind not in ("suction", "grasp"):
            raise BadRequest(f"kind must be suction or grasp, got {kind!r}")
        H, W = self._image_shape(kind, name)
        pos, neg = np.zeros((H, W), bool), np.zeros((H, W), bool)
        try:
            if kind == "suction":
                p = self.root / "label" / f"{name}.png"
                if p.is_file():
                    lab = images.read_uint8(p, (H, W))
                    pos, neg = lab == POSITIVE, lab == NEGATIVE
            elif any((self.root / "label" / f"{name}{end}").is_file() for end in ("-00.png", ".good.txt", ".bad.txt")):
                for r, lab in enumerate(GraspLabels(self.root / "label", name, (H, W)).maps()):
                    back = rotate(lab, -r, N_ROT)  # nearest neighbour; the corners turned in are 0: masked below
                    inside = rotate(np.ones((H, W), np.uint8), -r, N_ROT) > 0
                    pos |= inside & (back == POSITIVE)
                    neg |= inside & (back == NEGATIVE)
        except InputError as e:
            raise BadRequest(str(e), 422) from None
        rgba = np.zeros((H, W, 4), np.uint8)
        rgba[neg & ~pos] = (68, 68, 239, 150)  # BGRA for OpenCV
        rgba[pos] = (94, 197, 34, 150)
        ok, buf = cv2.imencode(".png", rgba)
        return buf.tobytes()

    def save(self, kind: str, name: str, strokes: list[dict]) -> dict:
        if kind not in ("suction", "grasp"):
            raise BadRequest(f"kind must be suction or grasp, got {kind!r}")
        if not isinstance(strokes, list):
            raise BadRequest("strokes must be a list")
        H, W = self._image_shape(kind, name)
        (self.root / "label").mkdir(exist_ok=True)
        with _lock(str(self.root / "label" / name)):
            if kind == "suction":
                p = self.root / "label" / f"{name}.png"
                lab = images.read_uint8(p, (H, W)) if p.is_file() else np.full((H, W), UNLABELED, np.uint8)
                for s in strokes:
                    x, y, r, value = _stroke(s, ("x", "y", "radius"), (H, W))
                    cv2.circle(lab, (int(round(x)), int(round(y))), max(1, int(round(r))), int(value), -1)
                _write_png_atomic(self.root, p, lab)
                return {"ok": True, "labelled_px": int((lab < UNLABELED).sum())}
            labs = []
            for r in range(N_ROT):
                p = self.root / "label" / f"{name}-{r:02d}.png"
                labs.append(images.read_uint8(p, (H, W)) if p.is_file() else np.full((H, W), UNLABELED, np.uint8))
            for s in strokes:
                x, y, angle, value = _stroke(s, ("x", "y", "angle_deg"), (H, W))
                length, width = _extent(s, "length", 20, (H, W)), _extent(s, "width", 6, (H, W))
                # a closing direction at visual angle a (counter-clockwise) is horizontal in the heightmap turned
                # counter-clockwise by -a (shelftote.heightmap.rotations' frames): rotation round(-a / 22.5)
                # a parallel-jaw grasp is symmetric under a half turn: the same label in the opposite rotation
                r = rotation_of(angle, N_ROT)
                for rr in (r, r + N_ROT // 2):
                    cx, cy = rotate_point(x, y, rr, (H, W), N_ROT)
                    cv2.rectangle(labs[rr], (int(round(cx - length / 2)), int(round(cy - width / 2))),
                                  (int(round(cx + length / 2)), int(round(cy + width / 2))), int(value), -1)
            for r, lab in enumerate(labs):
                _write_png_atomic(self.root, self.root / "label" / f"{name}-{r:02d}.png", lab)
            return {"ok": True, "labelled_px": int(sum((l < UNLABELED).sum() for l in labs))}


def _stroke(s: dict, keys, shape: tuple[int, int]) -> tuple:
    """A stroke's values (x, y inside the image; a radius within its diagonal; any finite angle) and label."""
    if not isinstance(s, dict):
        raise BadRequest("each stroke must be an object")
    try:
        vals = [float(s[k]) for k in keys]
    except (KeyError, TypeError, ValueError):
        raise BadRequest(f"a stroke needs numeric {', '.join(keys)}") from None
    if not all(np.isfinite(vals)):
        raise BadRequest("stroke values must be finite")
    H, W = shape
    if not (0 <= vals[0] < W and 0 <= vals[1] < H):
        raise BadRequest(f"stroke at ({vals[0]:g}, {vals[1]:g}) lies outside the {W} x {H} image")
    if "radius" in keys and not 0 < vals[2] <= np.hypot(H, W):
        raise BadRequest(f"stroke radius must be in (0, {np.hypot(H, W):.0f}] px, got {vals[2]:g}")
    label = s.get("label")
    if label not in ("positive", "negative", "erase"):
        raise BadRequest(f"stroke label must be positive, negative or erase, got {label!r}")
    return (*vals, {"positive": POSITIVE, "negative": NEGATIVE, "erase": UNLABELED}[label])


def _extent(s: dict, key: str, default: float, shape: tuple[int, int]) -> float:
    """A grasp stroke's length or width in px: finite, positive, at most the image's diagonal."""
    try:
        v = float(s.get(key, default))
    except (TypeError, ValueError):
        raise BadRequest(f"stroke {key} must be a number") from None
    if not (np.isfinite(v) and 0 < v <= np.hypot(*shape)):
        raise BadRequest(f"stroke {key} must be in (0, {np.hypot(*shape):.0f}] px, got {v:g}")
    return v


def _write_png_atomic(root: Path, path: Path, img: np.ndarray) -> None:
    data = images.encode_png(img)
    with atomic_file(confined(root, path), "wb") as f:
        f.write(data)
