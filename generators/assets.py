"""Render/collision assets for catalogue objects, cached as .glb files.

Procedural objects: the catalogue's stand-in mesh (shelftote.procedural) with the product texture box-projected
onto each face. Real scans: the cached watertight mesh (shelftote.meshing) with the scan's colored points baked into a
texture atlas, a square of texels per face (SAPIEN's renderer draws textures, not vertex colours; the scan's points
are some ten times denser than the mesh's vertices, so the print on a box survives). Collision: the convex hull, or the exact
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

from . import bins
from .textures import product_texture

ASSET_VERSION = 3  # 3: scans' textures baked from their colored points, BLOCK_TEXELS per face
BLOCK_TEXELS = 6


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


def _bake_scan_texture(mesh: trimesh.Trimesh, points: np.ndarray, colors: np.ndarray,
                       block: int = BLOCK_TEXELS) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Unmerge vertices; each face gets a `block` x `block` texel square of the atlas, its corners at the centres
    of three of the square's corner texels, and each texel the color of the scan at the texel's point on the face
    (barycentric; texels past the face's long edge take the nearest point on it, a gutter against bleeding): the
    inverse-distance mean of the 4 nearest colored scan `points`."""
    from scipy.spatial import cKDTree

    n = len(mesh.faces)
    per_row = int(np.ceil(np.sqrt(n)))
    side = per_row * block
    k = np.arange(n)
    r0, c0 = (k // per_row) * block, (k % per_row) * block
    t = np.arange(block) / (block - 1)  # texel centres, 0 to 1 between the corner texels' centres
    ly, lx = np.meshgrid(t, t, indexing="ij")  # rows: along the second edge; columns: along the first
    l1, l2 = lx.ravel(), ly.ravel()
    over = l1 + l2 > 1  # past the long edge: onto it
    l1[over], l2[over] = l1[over] / (l1[over] + l2[over]), l2[over] / (l1[over] + l2[over])
    l0 = 1 - l1 - l2
    tri = mesh.vertices[mesh.faces]  # n x 3 x 3
    pts = (l0[None, :, None] * tri[:, None, 0] + l1[None, :, None] * tri[:, None, 1]
           + l2[None, :, None] * tri[:, None, 2]).reshape(-1, 3)
    d, nn = cKDTree(points).query(pts, k=4)
    w = 1.0 / np.maximum(d, 1e-5)
    rgb = (np.asarray(colors, np.float64)[nn] * w[..., None]).sum(axis=1) / w.sum(axis=1, keepdims=True)
    tex = np.zeros((side, side, 3), np.uint8)
    rows = (r0[:, None] + np.repeat(np.arange(block), block)[None]).ravel()
    cols = (c0[:, None] + np.tile(np.arange(block), block)[None]).ravel()
    tex[rows, cols] = np.clip(np.round(rgb), 0, 255).astype(np.uint8)
    verts = mesh.vertices[mesh.faces.reshape(-1)]
    faces = np.arange(3 * n).reshape(n, 3)
    corner = np.array([[0.5, 0.5], [block - 0.5, 0.5], [0.5, block - 0.5]])  # (column, row) in the square
    cu = (c0[:, None] + corner[None, :, 0]) / side
    cv = 1.0 - (r0[:, None] + corner[None, :, 1]) / side
    uv = np.stack([cu, cv], axis=2).reshape(-1, 2)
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
            from shelftote.meshing import read_scan

            points, colors = read_scan(obj.model_path)
            if colors is None:  # an uncolored scan: its mesh's vertex colors
                points, colors = geom.vertices, np.asarray(geom.visual.vertex_colors)[:, :3]
            vis, _ = _bake_scan_texture(trimesh.Trimesh(geom.vertices, geom.faces, process=False), points, colors)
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


def face_asset(box: bins.Box, cache: Path | None = None) -> Path:
    """The textured rectangle of a bin wall's inner face (bins.face_quad, bin frame) as a cached .glb, keyed by
    its texture and geometry."""
    v, f, uv = bins.face_quad(box)
    h = hashlib.sha256(box.texture.tobytes() + str(box.texture.shape).encode() + v.tobytes()).hexdigest()[:16]
    path = (cache or cache_dir()) / "bin-textures" / f"{box.name}-{h}.glb"
    if not path.is_file():
        m = trimesh.Trimesh(v, f, process=False)
        m.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(box.texture))
        with atomic_file(path, "wb") as fh:
            fh.write(m.export(file_type="glb"))
    return path
