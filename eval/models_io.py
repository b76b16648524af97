"""Reading what scoring needs from disk: models_info.json and model points (IO at the edge)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from shelftote.errors import InputError


def read_models_info(path: str | Path) -> dict[int, dict]:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        raw = json.loads(path.read_text())
        return {int(k): v for k, v in raw.items()}
    except (json.JSONDecodeError, ValueError, AttributeError) as e:
        raise InputError(path, f"not a models_info.json ({e})") from None


def apc16_symmetries(models_info: dict[int, dict], path: Path | str = "models_info.json") -> dict[int, tuple]:
    out = {}
    for oid, info in models_info.items():
        sym = info.get("apc16_symmetry", [0, 0, 0])
        if len(sym) != 3 or any(s not in (0, 90, 180, 360) for s in sym):
            raise InputError(path, f"object {oid}: apc16_symmetry must be 3 of 0/90/180/360, got {sym}")
        out[oid] = tuple(int(s) for s in sym)
    return out


def model_points(models_dir: Path, obj_ids) -> dict[int, np.ndarray]:
    """obj_id -> every vertex (mm) of `obj_OBJID.ply` (bop_toolkit uses every point of its evaluation models:
    MSSD, MSPD and ADD-S are maxima or minima over them)."""
    from shelftote.meshing import read_mesh

    out = {}
    for oid in sorted(set(int(o) for o in obj_ids)):
        p = Path(models_dir) / f"obj_{oid:06d}.ply"
        if not p.is_file():
            raise InputError(p, "file not found (the bop metric needs the model of every scored object)")
        out[oid] = np.asarray(read_mesh(p).vertices, dtype=np.float64)
    return out
