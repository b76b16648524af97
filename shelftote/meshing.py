"""Watertight surface meshes from the pre-scanned colored point clouds, cached.

Poisson reconstruction (open3d) balloons where a scan is partial (most APC scans miss their underside), so we
close the scan volumetrically instead: occupancy on a voxel grid, morphological closing, interior fill,
Gaussian smoothing, marching cubes (scikit-image) at a level that keeps thin parts, Taubin smoothing (trimesh)
and quadric decimation (open3d). The result is watertight by construction; vertex colors come from the nearest
scan point. Meshes are cached under `cache_dir()/meshes`, keyed by the scan's sha256 and the parameters.
"""

from __future__ import annotations

import contextlib

import hashlib
import json
from pathlib import Path

import numpy as np
import trimesh

from .atomic import atomic_file
from .errors import InputError
from .paths import cache_dir

PARAMS = {"voxel_m": 0.002, "closing": 2, "sigma_vox": 1.0, "level": 0.35, "taubin": 10, "faces": 20000, "v": 1}


def read_mesh(path: str | Path, points: bool = False):
    """A mesh file (a model's PLY) as a trimesh.Trimesh, or with `points` any PLY whose vertices are wanted (a
    scan's point cloud too); a missing, damaged or empty one is one line naming it."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        m = trimesh.load(path, process=False) if points else trimesh.load(path, process=False, force="mesh")
    except Exception as e:  # noqa: BLE001  (trimesh raises many kinds on damaged files)
        raise InputError(path, f"not a readable mesh ({type(e).__name__}: {str(e)[:120]})") from None
    v = np.asarray(getattr(m, "vertices", np.zeros((0, 3))), dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise InputError(path, "holds no vertices")
    if not np.isfinite(v).all():
        raise InputError(path, "has a vertex that is not finite")
    return m


_PLY_SIZES = {b"char": 1, b"uchar": 1, b"int8": 1, b"uint8": 1, b"short": 2, b"ushort": 2, b"int16": 2,
              b"uint16": 2, b"int": 4, b"uint": 4, b"int32": 4, b"uint32": 4, b"float": 4, b"float32": 4,
              b"double": 8, b"float64": 8}


def _ply_vertex_count(path: Path) -> int:
    """The vertex count a PLY header declares, after checking that the file holds them all (binary: its size;
    ASCII: its lines); one line naming the file otherwise."""
    with open(path, "rb") as f:
        head = f.read(4096)
    if not head.startswith(b"ply") or b"end_header" not in head:
        raise InputError(path, "not a PLY file (no PLY header)")
    header, _, _ = head.partition(b"end_header")
    header_len = len(header) + len(b"end_header") + (2 if head[len(header) + 10:len(header) + 12] == b"\r\n" else 1)
    n, stride, fmt, in_vertex, sized = None, 0, b"", False, True
    for line in header.splitlines():
        parts = line.split()
        if parts[:1] == [b"format"] and len(parts) > 1:
            fmt = parts[1]
        elif parts[:1] == [b"element"] and len(parts) == 3:
            in_vertex = parts[1] == b"vertex"
            if in_vertex and parts[2].isdigit():
                n = int(parts[2])
        elif parts[:1] == [b"property"] and in_vertex:
            if len(parts) == 3 and parts[1] in _PLY_SIZES:
                stride += _PLY_SIZES[parts[1]]
            else:
                sized = False  # list properties on vertices: no fixed size
    if n is None:
        raise InputError(path, "PLY header declares no vertices")
    size = path.stat().st_size
    if fmt.startswith(b"binary") and sized and size < header_len + n * stride:
        raise InputError(path, f"holds {(size - header_len) // max(stride, 1)} of the {n} points its header declares "
                               "(truncated?)")
    if fmt == b"ascii":
        with open(path, "rb") as f:
            lines = sum(1 for _ in f) - header.count(b"\n") - 1
        if lines < n:
            raise InputError(path, f"holds {lines} of the {n} points its header declares (truncated?)")
    return n


@contextlib.contextmanager
def _quiet_stderr():
    """Silence what C libraries print straight to file descriptor 2 (RPly's "Invalid file format"): the error
    the caller raises is the one line the user sees."""
    import os
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def read_scan(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(Nx3 float64 points in meters, Nx3 uint8 colors or None) from a PLY point cloud."""
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    declared = _ply_vertex_count(path)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error), _quiet_stderr():
        pc = o3d.io.read_point_cloud(str(path), format="ply")  # its parse messages: ours below
    pts = np.asarray(pc.points, dtype=np.float64)
    if len(pts) == 0:
        raise InputError(path, "no points (not a PLY point cloud, or a damaged one)")
    if len(pts) != declared:
        raise InputError(path, f"holds {len(pts)} of the {declared} points its header declares (truncated?)")
    if not np.isfinite(pts).all():
        raise InputError(path, "points with NaN or infinite coordinates")
    cols = (np.asarray(pc.colors) * 255).round().astype(np.uint8) if pc.has_colors() else None
    return pts, cols


def mesh_from_points(points: np.ndarray, colors: np.ndarray | None = None, params: dict = PARAMS) -> trimesh.Trimesh:
    """A watertight mesh around Nx3 `points` (meters)."""
    import open3d as o3d
    from scipy import ndimage
    from scipy.spatial import cKDTree
    from skimage.measure import marching_cubes

    vox, pad = params["voxel_m"], 3 + params["closing"]
    lo = points.min(axis=0) - pad * vox
    idx = np.floor((points - lo) / vox).astype(np.int64)
    grid = np.zeros(idx.max(axis=0) + pad + 1, dtype=bool)
    grid[tuple(idx.T)] = True
    grid = ndimage.binary_closing(grid, iterations=params["closing"])
    grid = ndimage.binary_fill_holes(grid)
    vol = ndimage.gaussian_filter(grid.astype(np.float32), params["sigma_vox"])
    verts, faces, _, _ = marching_cubes(vol, params["level"])
    mesh = trimesh.Trimesh(verts * vox + lo, faces, process=True)
    trimesh.smoothing.filter_taubin(mesh, iterations=params["taubin"])
    if len(mesh.faces) > params["faces"]:
        om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                       o3d.utility.Vector3iVector(mesh.faces))
        om = om.simplify_quadric_decimation(params["faces"])
        candidate = trimesh.Trimesh(np.asarray(om.vertices), np.asarray(om.triangles), process=True)
        if candidate.is_watertight:
            mesh = candidate
    if colors is not None:
        _, nn = cKDTree(points).query(mesh.vertices)
        rgba = np.concatenate([colors[nn], np.full((len(nn), 1), 255, np.uint8)], axis=1)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=rgba)
    return mesh


def _key(path: Path, params: dict) -> str:
    h = hashlib.sha256(path.read_bytes())
    h.update(json.dumps(params, sort_keys=True).encode())
    return h.hexdigest()[:24]


def scan_mesh(path: str | Path, params: dict = PARAMS, cache: Path | None = None) -> trimesh.Trimesh:
    """The cached watertight mesh of the scan at `path` (meters)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    cache = (cache or cache_dir()) / "meshes"
    out = cache / f"{path.stem}-{_key(path, params)}.ply"
    if out.is_file():
        return trimesh.load(out, process=False, force="mesh")
    pts, cols = read_scan(path)
    mesh = mesh_from_points(pts, cols, params)
    with atomic_file(out, "wb") as f:
        f.write(mesh.export(file_type="ply"))
    return mesh
