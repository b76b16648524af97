"""The `selfsup` generator: the APC 2016 self-supervised data collection. For each scene, the empty bin (or tote)
is captured from the same viewpoints, then one object in an arbitrary pose; every image is labelled
automatically (the color camera's exposure set on the empty bin and kept for the object's capture, as a robot
would lock it) and the automatic label is stored beside the true masks, so that
`shelftote eval --task segmentation --dataset OUT --predictions OUT/predictions/selfsup` measures the noise of
self-supervision.

- 2D pipeline: the background image is aligned to the image (OpenCV ECC, affine), then pixels differing in HSV
  (hue by > 15 with saturation, or saturation or value by > 40) or in depth (> 1 cm where both have depth) are
  foreground; morphological opening and closing; components under 100 pixels dropped.
- 3D pipeline: the view's points (recorded camera pose) are ICP-aligned (open3d) to the background model (the
  fused cloud of the empty-bin views), and points within 1 cm of it are dropped; the rest is projected back.
- Combined: both pipelines where the view has depth, the 2D one where it has none. Labels: 0 background, the
  object's id (40 classes)."""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import cv2
import numpy as np

from shelftote import argtypes, bop, images
from shelftote.catalog import Catalog
from shelftote.constants import N_OBJECTS
from shelftote.geometry import depth_to_points, fuse_views
from shelftote.predictions import confidence_path, write_thresholds
from shelftote.protocol import Generator
from shelftote.transforms import apply

from . import executor
from .sensor import SensorConfig

VERSION = 4  # what each version changed: docs/generators.md, "Versions"


def align_background(color: np.ndarray, bg_color: np.ndarray) -> np.ndarray:
    """`bg_color` warped onto `color` by an affine ECC alignment (identity where ECC does not converge)."""
    g1 = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY).astype(np.float32)
    g0 = cv2.cvtColor(bg_color, cv2.COLOR_RGB2GRAY).astype(np.float32)
    warp = np.eye(2, 3, dtype=np.float32)
    try:
        _, warp = cv2.findTransformECC(g1, g0, warp, cv2.MOTION_AFFINE,
                                       (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-5), None, 5)
    except cv2.error:
        return bg_color
    return cv2.warpAffine(bg_color, warp, (color.shape[1], color.shape[0]), flags=cv2.INTER_LINEAR + cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


def label_2d(color, depth_m, bg_color, bg_depth_m) -> np.ndarray:
    bg = align_background(color, bg_color)
    h1, h0 = (cv2.cvtColor(c, cv2.COLOR_RGB2HSV).astype(np.int32) for c in (color, bg))
    dh = np.abs(h1[..., 0] - h0[..., 0])
    dh = np.minimum(dh, 180 - dh)
    sat = np.maximum(h1[..., 1], h0[..., 1])
    fg = ((dh > 15) & (sat > 40)) | (np.abs(h1[..., 1] - h0[..., 1]) > 40) | (np.abs(h1[..., 2] - h0[..., 2]) > 40)
    fg |= (depth_m > 0) & (bg_depth_m > 0) & (np.abs(depth_m - bg_depth_m) > 0.01)
    fg = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= 100
    return keep[lab]


def label_3d(frame, bg_pcd, bg_tree, candidates: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(foreground mask, where the view has depth). Only `candidates` pixels (default all) are tested; the ICP
    alignment to the background model uses a subsample of the whole view."""
    import open3d as o3d

    depth = frame.depth
    pts, uv = depth_to_points(depth, frame.intrinsics)
    mask = np.zeros(depth.shape, bool)
    if len(pts) < 50:
        return mask, depth > 0
    world = apply(frame.cam_to_world, pts)
    sub = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(world[:: max(1, len(world) // 5000)]))
    reg = o3d.pipelines.registration.registration_icp(
        sub, bg_pcd, 0.02, np.eye(4), o3d.pipelines.registration.TransformationEstimationPointToPoint(),
        o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=20))
    if candidates is not None:
        sel = candidates[uv[:, 1], uv[:, 0]]
        world, uv = world[sel], uv[sel]
    world = apply(np.asarray(reg.transformation), world)
    # only "within 1 cm of the background or not" matters: the bound lets far points stop early (60x faster)
    d, _ = bg_tree.query(world, k=1, distance_upper_bound=0.02)
    fg = d > 0.01
    mask[uv[fg, 1], uv[fg, 0]] = True
    mask = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    return mask, depth > 0


def auto_label(frame, bg_frame, bg_pcd, bg_tree) -> np.ndarray:
    m2 = label_2d(frame.color, frame.depth, bg_frame.color, bg_frame.depth)
    # the combination keeps only pixels both pipelines call foreground: test the 2D pipeline's, grown a little
    cand = cv2.dilate(m2.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    m3, has_depth = label_3d(frame, bg_pcd, bg_tree, cand)
    return np.where(has_depth, m2 & m3, m2)


def scene_kind(index: int, objects: tuple[int, ...] = ()) -> tuple[str, int]:
    """Shelf and tote alternate; the products (all 39, or `objects`) take turns."""
    ids = objects or tuple(range(1, N_OBJECTS + 1))
    return ("shelf" if index % 2 == 0 else "tote"), ids[(index // 2) % len(ids)]


def make_scene(index: int, seed: int, sensor: SensorConfig, split: str, objects: tuple[int, ...] = ()):
    """(scene with one object and true labels, {im_id: automatic label}) for scene `index`."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    from .shelf_scene import Layout, Placement, load_assets, render_scene, sample_layout

    catalog = Catalog()
    env, obj_id = scene_kind(index, objects)
    base = sample_layout(index, seed, env, "1-3", catalog, duplicate_p=0.0, lean_p=0.0)
    # one object, dropped like the first of the sampled layout; the empty bin with the same light and cameras
    pl = base.placements[0]
    obj = catalog.by_id(obj_id)
    T = pl.pose.copy()
    T[2, 3] = max(T[2, 3], max(obj.size_m) / 2 + 0.002)
    layout = Layout(index, env, base.bin_id, (Placement(obj_id, T),), base.light, seed)
    empty = Layout(index, env, base.bin_id, (), base.light, seed)
    bg = render_scene(empty, index, seed, catalog, {}, sensor, split=split)
    # the camera's exposure stays as it was set on the empty bin, so that the two captures differ by the object
    locked = (bg.extra.get("color_exposure") or {}).get("gain")
    sc = render_scene(layout, index, seed, catalog, load_assets([obj_id], catalog, False), sensor, split=split,
                      exposure_gain_fixed=locked)
    pts, _ = fuse_views(bg.frames, stride=2)
    bg_pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)).voxel_down_sample(0.003)
    bg_pts = np.asarray(bg_pcd.points)
    tree = cKDTree(bg_pts)
    auto = {}
    for fr, bfr in zip(sc.frames, bg.frames):
        auto[fr.im_id] = auto_label(fr, bfr, bg_pcd, tree)
    sc.extra["selfsup"] = {"object": obj_id, "environment": env}
    return sc, auto, obj_id


def generate_one(out: Path, seed: int, sensor: SensorConfig, split: str, objects: tuple[int, ...], index: int) -> None:
    sc, auto, obj_id = make_scene(index, seed, sensor, split, objects)
    from .shelftote_gen import dataset_renderer

    renderer = dataset_renderer(out)
    executor.write_scene_atomically(out, split, index, lambda tmp: bop.write_scene(tmp, sc, renderer=renderer))
    pred = out / "predictions" / "selfsup"
    for im_id, m in auto.items():
        p = confidence_path(pred, split, index, im_id, obj_id)
        p.parent.mkdir(parents=True, exist_ok=True)
        images.write_png(p, (m.astype(np.uint16) * 65535))


def generate(out, scenes: int, seed: int = 0, workers: int = 1, backend: str = "local", ray_address=None,
             split: str = "train", overwrite: bool = False, objects: tuple[int, ...] = ()) -> dict:
    from shelftote.convert import write_models

    out = Path(out)
    sensor = SensorConfig()  # the default sensor model: selfsup takes no --config (its describe() says so)
    for oid in objects:
        if not 1 <= oid <= N_OBJECTS:
            from shelftote.errors import InputError

            raise InputError(None, f"--objects: unknown object id {oid} (valid: 1-{N_OBJECTS})")
    executor.prepare(out, {"generator": "selfsup", "version": VERSION, "scenes": scenes, "seed": seed, "split": split,
                           "objects": list(objects)}, overwrite)
    catalog = Catalog()
    if not (out / "models" / "models_info.json").is_file():
        write_models(out / "models", catalog, list(range(1, len(catalog) + 1)))
    from .shelftote_gen import write_backgrounds

    write_backgrounds(out / "models" / "bins")
    bop.write_dataset_info(out, f"shelftote-selfsup-seed{seed}", [split], {"source": {"generator": "selfsup"}})
    todo = [i for i in range(scenes) if not executor.scene_done(out, split, i)]
    from .shelftote_gen import init_worker

    wall = executor.run(functools.partial(generate_one, out, seed, sensor, split, tuple(objects)), todo, workers, backend,
                        ray_address, initializer=init_worker)
    # the automatic labels are binary: threshold 0.5 for each scene's one object
    write_thresholds(out / "predictions" / "selfsup", {i: {scene_kind(i, tuple(objects))[1]: 0.5} for i in range(scenes)})
    bop.write_bop_extras(out)
    return {"scenes": scenes, "generated": len(todo), "wall_s": wall, "out": str(out)}


class SelfSupGenerator(Generator):
    """Self-supervised segmentation labels: empty-bin backgrounds and single-object scenes, labelled automatically."""

    summary = "self-supervised segmentation labels (2D + 3D background subtraction) beside the true masks"
    needs_render = True

    @staticmethod
    def describe() -> str:
        return (__doc__ or "").strip() + ("\n\nOptions: --scenes N --seed S --out DIR [--workers K] [--backend local|ray] "
                                          "[--objects ID,ID,...] [--split S]\n\nThe sensor model is the default one "
                                          "(generators.sensor.SensorConfig()); there is no --config.")

    @staticmethod
    def parse(argv: list[str]):
        """The arguments and config checked; returns the generation to run (nothing rendered yet)."""
        p = argparse.ArgumentParser(prog="generators run selfsup")
        p.add_argument("--scenes", type=argtypes.count, default=10, help="scenes, one object each (default 10)")
        p.add_argument("--seed", type=argtypes.seed, default=0, help="same seed, same bytes (default 0)")
        executor.add_run_options(p)
        p.add_argument("--split", type=argtypes.split_name, default="train", help="split the scenes go to (default train)")
        p.add_argument("--objects", help="comma-separated object ids to take turns (default: all 39)")
        a = p.parse_args(argv)
        try:
            objects = tuple(int(x) for x in a.objects.split(",")) if a.objects else ()
        except ValueError:
            from shelftote.errors import InputError

            raise InputError(None, f"--objects must be comma-separated integers, got {a.objects!r}") from None
        return functools.partial(generate, a.out, a.scenes, a.seed, a.workers, a.backend, a.ray_address, a.split, a.overwrite,
                                  objects)
