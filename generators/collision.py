"""Collision shapes for SAPIEN actors from meshes: one convex hull, or an approximate convex decomposition
(CoACD) for shapes a hull would fill in (an arch's opening, a groove). Written once as .obj files and reused."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    import trimesh

    from shelftote.atomic import atomic_file

    with atomic_file(path, "w") as f:
        f.write(trimesh.Trimesh(vertices, faces, process=False).export(file_type="obj"))


def hull_file(vertices: np.ndarray, faces: np.ndarray, path: Path) -> Path:
    """The convex hull written at `path` (kept if it is there)."""
    import trimesh

    if not path.is_file():
        hull = trimesh.Trimesh(vertices, faces, process=False).convex_hull
        _write_obj(path, hull.vertices, hull.faces)
    return path


def mesh_file(vertices: np.ndarray, faces: np.ndarray, folder: Path) -> Path:
    """The mesh as `folder/<hash>.obj` (written once): a visual for meshes made in code."""
    v = np.ascontiguousarray(vertices, np.float64)
    f = np.ascontiguousarray(faces, np.int64)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{hashlib.sha256(v.tobytes() + f.tobytes()).hexdigest()[:16]}.obj"
    if not path.is_file():
        _write_obj(path, v, f)
    return path


def convex_part_files(vertices: np.ndarray, faces: np.ndarray, folder: Path, threshold: float = 0.05) -> list[Path]:
    """CoACD's convex parts (concavity `threshold`, relative to the mesh's size; no remeshing, so the parts keep
    the mesh's surface; seed 0, so the same parts every time) as `folder/<hash>-<k>.obj`, the hash over the mesh
    and the settings; a convex mesh gives one part."""
    import coacd

    v = np.ascontiguousarray(vertices, np.float64)
    f = np.ascontiguousarray(faces, np.int64)
    key = hashlib.sha256(v.tobytes() + f.tobytes() + repr(threshold).encode()).hexdigest()[:16]
    folder.mkdir(parents=True, exist_ok=True)
    index = folder / f"{key}.parts"
    if index.is_file():
        return [folder / name for name in index.read_text().split()]
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(v, f), threshold=threshold, seed=0, preprocess_mode="off")
    names = []
    for k, (pv, pf) in enumerate(parts):
        names.append(f"{key}-{k}.obj")
        _write_obj(folder / names[-1], np.asarray(pv), np.asarray(pf))
    from shelftote.atomic import atomic_file

    with atomic_file(index, "w") as fh:  # written last: the parts are complete when it is there
        fh.write("\n".join(names) + "\n")
    return [folder / n for n in names]
