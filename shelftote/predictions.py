"""Prediction formats, read and written at the edge.

Pose: the BOP results CSV, one row per estimate::

    scene_id,im_id,obj_id,score,R,t,time
    0,-1,8,0.805,0.997 -0.054 -0.049 0.051 0.997 -0.057 0.052 0.055 0.997,1696.4 212.5 1033.6,-1

R is the row-major 3x3 rotation (9 numbers, space separated), t the translation in millimetres, time in
seconds (-1 unknown). `im_id = -1` means the pose is in the scene's world frame (Shelf&Tote is multi-view:
one pose per object per scene); otherwise it is object-to-camera for that image. NaN in R or t marks a
method that gave no pose (the original evaluator skips such rows; shelftote counts them).

Segmentation: a folder of per-object confidence maps, `<split>/<scene_id:06d>/<im_id:06d>_<obj_id:06d>.png`
(uint16, confidence = value / 65535), with `thresholds.json` = {"<scene_id>": {"<obj_id>": threshold}};
a pixel is predicted as the object where confidence > threshold (the APC 2016 protocol).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .transforms import rotation_problem

POSE_HEADER = ["scene_id", "im_id", "obj_id", "score", "R", "t", "time"]
WORLD = -1


@dataclass
class PoseRows:
    """Pose estimates as column arrays: n rows; R is nx3x3, t_m nx3 (meters)."""

    scene_id: np.ndarray
    im_id: np.ndarray
    obj_id: np.ndarray
    score: np.ndarray
    R: np.ndarray
    t_m: np.ndarray
    time: np.ndarray
    row: np.ndarray  # 1-based CSV line of each row, for messages

    def __len__(self) -> int:
        return len(self.scene_id)

    @classmethod
    def empty(cls) -> "PoseRows":
        z = np.zeros(0)
        return cls(z.astype(int), z.astype(int), z.astype(int), z, np.zeros((0, 3, 3)), np.zeros((0, 3)), z,
                   z.astype(int))

    def take(self, keep: np.ndarray) -> "PoseRows":
        """The rows selected by a boolean mask or index array."""
        return PoseRows(*(getattr(self, f)[keep] for f in ("scene_id", "im_id", "obj_id", "score", "R", "t_m",
                                                            "time", "row")))

    def has_pose(self) -> np.ndarray:
        return np.isfinite(self.R).all(axis=(1, 2)) & np.isfinite(self.t_m).all(axis=1)


def _fmt(x: float) -> str:
    return "nan" if not math.isfinite(x) else repr(float(x))


def write_pose_csv(path: str | Path, rows: PoseRows) -> None:
    """The pose CSV, written to a temporary name and renamed when complete (a full disk leaves no part)."""
    from .atomic import atomic_file

    with atomic_file(path) as f:
        f.write(pose_csv_text(rows))


def pose_csv_text(rows: PoseRows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(POSE_HEADER)
    for i in range(len(rows)):
        w.writerow([int(rows.scene_id[i]), int(rows.im_id[i]), int(rows.obj_id[i]), _fmt(rows.score[i]),
                    " ".join(_fmt(v) for v in rows.R[i].reshape(-1)),
                    " ".join(_fmt(v * 1000.0) for v in rows.t_m[i]), _fmt(rows.time[i])])
    return buf.getvalue()


def read_pose_csv(path: str | Path, lenient: bool = False, allow_nan: bool = True,
                  rot_tol: float = 1e-3) -> tuple[PoseRows, list[str]]:
    """Parse a BOP pose CSV. Returns (rows, problems).

    Strict (default): the first bad row raises InputError naming file, row and problem. Lenient: bad rows are
    skipped and described in `problems`. Rows whose R or t contain NaN are kept (a method's 'no pose') when
    `allow_nan`; a finite R must be a rotation within `rot_tol`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    text = path.read_text(errors="replace")
    lines = text.splitlines()
    if not lines:
        raise InputError(path, "empty file; expected the header " + ",".join(POSE_HEADER))
    header = [h.strip() for h in lines[0].split(",")]
    if header != POSE_HEADER:
        raise InputError(path, f"header is {','.join(header)!r}, expected {','.join(POSE_HEADER)!r}", row=1)
    cols = {k: [] for k in ("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time", "row")}
    problems = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            vals = _parse_pose_line(line, allow_nan, rot_tol)
        except ValueError as e:
            if not lenient:
                raise InputError(path, str(e), row=lineno) from None
            problems.append(f"{path}, row {lineno}: {e}")
            continue
        for k, v in zip(("scene_id", "im_id", "obj_id", "score", "R", "t_m", "time"), vals):
            cols[k].append(v)
        cols["row"].append(lineno)
    if not cols["row"]:
        return PoseRows.empty(), problems
    return PoseRows(np.array(cols["scene_id"], dtype=np.int64), np.array(cols["im_id"], dtype=np.int64),
                    np.array(cols["obj_id"], dtype=np.int64), np.array(cols["score"], dtype=np.float64),
                    np.array(cols["R"], dtype=np.float64), np.array(cols["t_m"], dtype=np.float64),
                    np.array(cols["time"], dtype=np.float64), np.array(cols["row"], dtype=np.int64)), problems


def _int(s: str, what: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise ValueError(f"{what} must be an integer, got {s.strip()!r}") from None
    if not -2**62 < v < 2**62:
        raise ValueError(f"{what} {s.strip()[:24]!r} is out of range")
    return v


def _floats(s: str, n: int, what: str) -> list[float]:
    parts = s.split()
    if len(parts) != n:
        raise ValueError(f"{what} must have {n} numbers, got {len(parts)}")
    try:
        return [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{what} has a non-numeric value in {s.strip()!r}") from None


def _parse_pose_line(line: str, allow_nan: bool, rot_tol: float):
    parts = line.split(",")
    if len(parts) != len(POSE_HEADER):
        raise ValueError(f"expected {len(POSE_HEADER)} columns, got {len(parts)}")
    scene_id = _int(parts[0], "scene_id")
    im_id = _int(parts[1], "im_id")
    obj_id = _int(parts[2], "obj_id")
    if obj_id < 1:
        raise ValueError(f"obj_id must be >= 1, got {obj_id}")
    if im_id < WORLD:
        raise ValueError(f"im_id must be >= -1, got {im_id}")
    score = _floats(parts[3], 1, "score")[0]
    R = np.array(_floats(parts[4], 9, "R")).reshape(3, 3)
    t = np.array(_floats(parts[5], 3, "t"))
    time = _floats(parts[6], 1, "time")[0]
    if not math.isfinite(score) and not math.isnan(score):
        raise ValueError(f"score must be finite, got {score}")
    finite = np.isfinite(R).all() and np.isfinite(t).all()
    if not finite:
        if np.isinf(R).any() or np.isinf(t).any():
            raise ValueError("R or t has an infinite value")
        if not allow_nan:
            raise ValueError("R or t has NaN values")
        if not (np.isnan(R).all() and np.isnan(t).all()):
            raise ValueError("R and t must be all NaN (no pose) or all finite, not partly NaN")
    else:
        if math.isnan(score):  # a NaN score is only "no pose"'s; for a pose it would rank as the lowest silently
            raise ValueError("score is NaN for a pose (NaN is allowed only with R and t all NaN: no pose)")
        problem = rotation_problem(R, tol=rot_tol)
        if problem:
            raise ValueError(f"R is not a rotation: {problem}")
    return scene_id, im_id, obj_id, score, R, t / 1000.0, time


# --- segmentation confidence maps --------------------------------------------------------------------------

def confidence_path(root: Path, split: str, scene_id: int, im_id: int, obj_id: int) -> Path:
    return Path(root) / split / f"{scene_id:06d}" / f"{im_id:06d}_{obj_id:06d}.png"


def write_thresholds(root: Path, thresholds: dict[int, dict[int, float]]) -> None:
    Path(root).mkdir(parents=True, exist_ok=True)
    out = {str(s): {str(o): float(t) for o, t in sorted(d.items())} for s, d in sorted(thresholds.items())}
    (Path(root) / "thresholds.json").write_text(json.dumps(out, indent=1) + "\n")


def read_thresholds(root: Path) -> dict[int, dict[int, float]]:
    path = Path(root) / "thresholds.json"
    if not path.is_file():
        raise InputError(path, "file not found (a segmentation prediction folder needs thresholds.json)")
    try:
        raw = json.loads(path.read_text())
        return {int(s): {int(o): float(t) for o, t in d.items()} for s, d in raw.items()}
    except (json.JSONDecodeError, ValueError, AttributeError, TypeError) as e:
        raise InputError(path, f"expected {{scene_id: {{obj_id: threshold}}}} ({e})") from None


# --- affordance maps ---------------------------------------------------------------------------------------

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
