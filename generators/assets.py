"""Render/collision assets for catalogue objects, cached as .glb files.

Procedural objects: the catalogue's stand-in mesh (shelftote.procedural) with the product texture box-projected
onto each face. Real scans: the cached watertight mesh (shelftote.meshing) with its vertex colours baked per face
into a texture (SAPIEN's renderer draws textures, not vertex colours). Collision: the convex hull, or the exact
primitive where the shape has one (box, sphere)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from shelftote.atomic import atomic_file
from shelftote.catalog import CatalogObject
from shelftote.meshing import scan_mesh
from shelftote.paths import cache_dir
from shelftote.procedural import object_mesh

from .textures import product_texture

ASSET_VERSION = 2


@dataclass(frozen=True)
class ObjectAsset:
    obj_id: int
    name: str
    visual_path: Path
    vertices: np.ndarray  # meters, model frame (for labels and BOP models)
    faces: np.ndarray
    collision: str  # "box", "sphere" or "convex"
    half_size: tuple[float, float, float]
    source: str  # "procedural" or "scan"
    convex: bool = False  # the mesh is convex (its silhouettes are the hulls of its projected vertices)
    closed: bool = False  # the mesh is watertight (see shelftote.show.silhouette)



def _box_uv(mesh: trimesh.Trimesh) -> np.ndarray:
    """Per-vertex UVs for an unmerged mesh: each face projected on the two axes most orthogonal to its normal."""
    v, f, n = mesh.vertices, mesh.faces, mesh.face_normals
    lo, span = v.min(axis=0), np.maximum(np.ptp(v, axis=0), 1e-9)
    uv = np.zeros((len(v), 2))
    ax = np.argmax(np.abs(n), axis=1)
    for a in range(3):
        sel = f[ax == a].ravel()
        i, j = [k for k in range(3) if k != a]
        if a == 2:  # top/bottom: the long side along u
            i, j = (0, 1)
        uv[sel, 0] = (v[sel, i] - lo[i]) / span[i]
        uv[sel, 1] = (v[sel, j] - lo[j]) / span[j]
    return uv


def _bake_face_colors(mesh: trimesh.Trimesh, vertex_rgb: np.ndarray) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Unmerge vertices; each face gets a 2x2 texel block of its mean vertex colour, UVs at the block centre."""
    face_rgb = vertex_rgb[mesh.faces].mean(axis=1).astype(np.uint8)
    n = len(mesh.faces)
    side = int(np.ceil(np.sqrt(n))) * 2
    tex = np.zeros((side, side, 3), np.uint8)
    k = np.arange(n)
    r, c = (k // (side // 2)) * 2, (k % (side // 2)) * 2
    for dr in (0, 1):
        for dc in (0, 1):
            tex[r + dr, c + dc] = face_rgb
    verts = mesh.vertices[mesh.faces.reshape(-1)]
    faces = np.arange(3 * n).reshape(n, 3)
    uv = np.repeat(np.stack([(c + 1.0) / side, 1.0 - (r + 1.0) / side], axis=1), 3, axis=0)
    out = trimesh.Trimesh(verts, faces, process=False)
    out.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(tex))
    return out, tex


def object_asset(obj: CatalogObject, use_scan: bool = True, cache: Path | None = None) -> ObjectAsset:
    """Build (or reuse from the cache) the asset of `obj`."""
    scan = use_scan and obj.model_path is not None
    key_src = f"{ASSET_VERSION}:{obj.name}:{obj.shape}:{obj.size_m}:{scan}"
    if scan:
        key_src += hashlib.sha256(Path(obj.model_path).read_bytes()).hexdigest()
    key = hashlib.sha256(key_src.encode()).hexdigest()[:16]
    out_dir = (cache or cache_dir()) / "assets"
    path = out_dir / f"{obj.name}-{key}.glb"
    if scan:
        geom = scan_mesh(obj.model_path)  # in the scan's own frame, as the models written beside the data
        collision = "convex"
    else:
        geom = object_mesh(obj)
        collision = {"box": "box", "flat": "box", "sphere": "sphere"}.get(obj.shape, "convex")
    if not path.is_file():
        if scan:
            rgb = np.asarray(geom.visual.vertex_colors)[:, :3]
            vis, _ = _bake_face_colors(trimesh.Trimesh(geom.vertices, geom.faces, process=False), rgb)
        else:
            vis = trimesh.Trimesh(geom.vertices, geom.faces, process=False)
            vis.unmerge_vertices()
            vis.visual = trimesh.visual.TextureVisuals(uv=_box_uv(vis), image=Image.fromarray(product_texture(obj.name)))
        with atomic_file(path, "wb") as f:
            f.write(vis.export(file_type="glb"))
    half = tuple(float(x) for x in np.ptp(geom.vertices, axis=0) / 2)
    merged = trimesh.Trimesh(geom.vertices, geom.faces, process=True)
    return ObjectAsset(obj.obj_id, obj.name, path, np.asarray(geom.vertices, np.float64),
                       np.asarray(geom.faces, np.int64), collision, half, "scan" if scan else "procedural",
                       bool(merged.is_convex), bool(merged.is_watertight))
