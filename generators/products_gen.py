"""The `products` generator: product-image pairs for the recognition benchmark (ARC 2017 novel-object matching).

Per catalogue object (a job each):
- product images `products/OBJ/view-KK.png`: white background, catalog lighting (bright, even), `views`
  canonical views (front, back, sides, top, three-quarter), the object centred and filling the frame; with
  `edits` on, each also gets a photo-edited copy `view-KK-edit.png` (random crop and saturation / brightness),
  like web product photos;
- observed images `observed/OBJ/NNN.png`: half held by the gripper (a suction tool pressing on the object's
  top, the object in a random orientation, seen from below by an upward-facing camera against a random dark
  backdrop, random lighting), half in-bin crops (the object in a tote with up to four other products, seen from
  above, cropped around its visible mask), `observed` per object.

Then `objects.json` (the known / novel split: `novel` objects, chosen by seed, never appear in training
episodes; `observed`: the observed images of each split; `product_images`: each object's product images, edits
included; `names`) and `episodes.json`, the layout `shelftote eval --task recognition` reads:
`{"episodes": [{"id", "split" (train|val|test), "query_image", "query_object", "query_known",
"candidates" (obj ids), "candidate_images" (one list of product-image paths per candidate), "answer_index"}]}`,
paths relative to the dataset folder. Each episode is 1-vs-20: the query's object among 10 known and 10 novel
candidates. Observed images are split per object by index (60 % train, 20 % val, 20 % test); train episodes
only query known objects; val and test query both."""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
from pathlib import Path

import cv2
import numpy as np

from shelftote import argtypes
from shelftote.protocol import Generator
from shelftote import images
from shelftote.camera import Intrinsics
from shelftote.catalog import Catalog
from shelftote.errors import InputError

from . import executor

VERSION = 2  # what each version changed: docs/generators.md, "Versions"
SIZE = 160  # product and observed images are SIZE x SIZE


@dataclasses.dataclass(frozen=True)
class ProductsConfig:
    seed: int = 0
    views: int = 6
    observed: int = 10
    novel: int = 13
    edits: bool = True
    episodes_per_split: dict = dataclasses.field(default_factory=lambda: {"train": 400, "val": 100, "test": 200})

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _intr(size: int, fov_deg: float) -> Intrinsics:
    f = size / 2 / np.tan(np.deg2rad(fov_deg) / 2)
    return Intrinsics(f, f, (size - 1) / 2, (size - 1) / 2, size, size)


def _render(scene, cam, cam_to_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(color, actor segmentation) of `cam` (shelf_scene.add_camera) at `cam_to_world`."""
    from .pictures import convert_pictures, fetch_pictures, set_view

    set_view(cam, cam_to_world)
    scene.update_render()
    cam.take_picture()
    pic = convert_pictures(fetch_pictures(cam))
    return pic["color"], pic["seg"]


def _scene(ambient: float, lights: list[tuple[list[float], float]]):
    import sapien

    s = sapien.Scene()
    s.set_ambient_light([ambient] * 3)
    for d, i in lights:
        s.add_directional_light(d, [i] * 3)
    return s


def _add_object(scene, asset, pose: np.ndarray):
    import sapien

    b = scene.create_actor_builder()
    b.add_visual_from_file(str(asset.visual_path))
    e = b.build_kinematic(name=f"obj-{asset.name}")
    e.set_pose(sapien.Pose(pose))
    return e


def _add_box(scene, half, center, color):
    import sapien

    b = scene.create_actor_builder()
    b.add_box_visual(half_size=half, material=sapien.render.RenderMaterial(base_color=list(color) + [1.0], roughness=0.9))
    e = b.build_kinematic(name="box")
    e.set_pose(sapien.Pose(center))
    return e


CANONICAL = [(0, 0), (180, 0), (90, 0), (-90, 0), (0, 80), (35, 30)]  # (azimuth, elevation) degrees


def product_views(asset, n: int) -> list[np.ndarray]:
    """White background, even light: n canonical views (the first six; more at a golden-angle spiral)."""
    from .cameras import look_at
    from .pictures import add_camera

    s = _scene(0.55, [([0.3, 0.4, -1.0], 0.6), ([-0.5, -0.3, -0.6], 0.35), ([0.0, 0.8, 0.2], 0.25)])
    obj = _add_object(s, asset, np.eye(4))
    radius = float(np.linalg.norm(np.ptp(asset.vertices, axis=0))) / 2
    cam = add_camera(s, "products", _intr(SIZE, 30.0), near=0.01)
    dist = 1.15 * radius / np.tan(np.deg2rad(15.0))
    out = []
    for k in range(n):
        az, el = CANONICAL[k] if k < len(CANONICAL) else ((k * 137.5) % 360, 20 + 40 * ((k * 0.618) % 1))
        a, e = np.deg2rad(az), np.deg2rad(el)
        eye = dist * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        color, seg = _render(s, cam, look_at(eye, [0, 0, 0], up=(0, 0, 1) if el < 75 else (1, 0, 0)))
        color[seg != obj.per_scene_id] = 255  # a white page: the backdrop renders grey
        out.append(color)
    return out


def photo_edit(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random crop (70-100 % of the side, resized back) and saturation / brightness change."""
    h, w = img.shape[:2]
    s = rng.uniform(0.7, 1.0)
    ch, cw = int(h * s), int(w * s)
    y, x = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
    out = cv2.resize(img[y:y + ch, x:x + cw], (w, h), interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(out, cv2.COLOR_RGB2HSV).astype(np.float32)
    hsv[..., 1] *= rng.uniform(0.6, 1.4)
    hsv[..., 2] *= rng.uniform(0.8, 1.15)
    return cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2RGB)


def held_view(asset, rng: np.random.Generator) -> np.ndarray:
    """The object held by a suction tool on its top, seen from below by an upward-facing camera."""
    from scipy.spatial.transform import Rotation

    from .cameras import look_at
    from .pictures import add_camera

    d = rng.normal(size=3)
    d[2] = -abs(d[2]) - 0.3
    s = _scene(float(rng.uniform(0.2, 0.5)), [(d.tolist(), float(rng.uniform(0.5, 1.2))),
                                              ([rng.normal(), rng.normal(), 0.5], float(rng.uniform(0.1, 0.5)))])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3) * 0.8).as_matrix()
    T[:3, 3] = [0, 0, 0.5]
    _add_object(s, asset, T)
    v = asset.vertices @ T[:3, :3].T + T[:3, 3]
    top = float(v[:, 2].max())
    # the tool: a grey tube down to the object's top, and a dark backdrop far above
    _add_box(s, [0.012, 0.012, 0.15], [float(rng.normal(0, 0.01)), float(rng.normal(0, 0.01)), top + 0.15], (0.5, 0.5, 0.52))
    _add_box(s, [2, 2, 0.01], [0, 0, 2.0], tuple(rng.uniform(0.02, 0.2, size=3)))
    radius = float(np.linalg.norm(np.ptp(asset.vertices, axis=0))) / 2
    dist = radius / np.tan(np.deg2rad(17.5)) * rng.uniform(1.05, 1.4)
    eye = np.array([rng.normal(0, 0.03), rng.normal(0, 0.03), 0.5 - dist])
    cam = add_camera(s, "products", _intr(SIZE, 35.0), near=0.01)
    color, _ = _render(s, cam, look_at(eye, [rng.normal(0, 0.01), rng.normal(0, 0.01), 0.5], up=(1, 0, 0)))
    return color


def bin_crop(obj_id: int, index: int, seed: int, catalog: Catalog, rng: np.random.Generator) -> np.ndarray:
    """The object among up to four others in a tote, seen from above, cropped around its visible mask."""
    from .cameras import REALSENSE, look_at
    from .pictures import add_camera
    from .shelf_scene import Layout, Placement, build_and_settle, load_assets, sample_layout

    base = sample_layout(index, seed, "tote", "4-5", catalog, duplicate_p=0.0, lean_p=0.0)
    others = [p for p in base.placements if p.obj_id != obj_id][:4]
    first = base.placements[0].pose.copy()
    first[:2, 3] = rng.uniform(-0.08, 0.08, size=2)
    layout = Layout(index, "tote", "tote", (Placement(obj_id, first), *others), base.light, seed)
    assets = load_assets([p.obj_id for p in layout.placements], catalog, False)
    scene, actors = build_and_settle(layout, assets, catalog, settle_s=1.0)
    target = [e for e, oid in actors if oid == obj_id][0]
    T = target.get_pose().to_transformation_matrix()
    eye = T[:3, 3] + np.array([rng.normal(0, 0.05), rng.normal(0, 0.05), 0.55])
    color, seg = _render(scene, add_camera(scene, "products", REALSENSE, near=0.01), look_at(eye, T[:3, 3], up=(1, 0, 0)))
    m = seg == target.per_scene_id
    if m.sum() < 50:  # hidden: the middle of the image
        r0, r1, c0, c1 = 140, 340, 220, 420
    else:
        rr, cc = np.nonzero(m)
        r0, r1, c0, c1 = rr.min(), rr.max(), cc.min(), cc.max()
    side = int(max(r1 - r0, c1 - c0) * 1.2) + 8
    cy, cx = (r0 + r1) // 2, (c0 + c1) // 2
    pad = np.pad(color, ((side, side), (side, side), (0, 0)), mode="edge")
    crop = pad[cy + side - side // 2:cy + side + side // 2, cx + side - side // 2:cx + side + side // 2]
    return cv2.resize(crop, (SIZE, SIZE), interpolation=cv2.INTER_AREA)


def _slug(catalog: Catalog, obj_id: int) -> str:
    return f"{obj_id:02d}-{catalog.by_id(obj_id).name}"


def generate_one(cfg: ProductsConfig, out: Path, obj_id: int) -> None:
    from .shelf_scene import load_assets
    from .warm import keep_warm

    keep_warm()
    catalog = Catalog()
    asset = load_assets([obj_id], catalog, False)[obj_id]
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, obj_id, 31]))
    slug = _slug(catalog, obj_id)
    files = {}
    for k, img in enumerate(product_views(asset, cfg.views)):
        files[f"products/{slug}/view-{k:02d}.png"] = functools.partial(images.write_color, rgb=img)
        if cfg.edits:
            files[f"products/{slug}/view-{k:02d}-edit.png"] = functools.partial(images.write_color,
                                                                                 rgb=photo_edit(img, rng))
    for k in range(cfg.observed):
        img = held_view(asset, rng) if k % 2 == 0 else bin_crop(obj_id, 1000 * obj_id + k, cfg.seed, catalog, rng)
        files[f"observed/{slug}/{k:03d}.png"] = functools.partial(images.write_color, rgb=img)
    executor.write_files_atomically(out, obj_id, files)


def split_objects(n_objects: int, novel: int, seed: int) -> tuple[list[int], list[int]]:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 41]))
    ids = np.arange(1, n_objects + 1)
    nov = sorted(int(i) for i in rng.choice(ids, size=novel, replace=False))
    return [int(i) for i in ids if i not in nov], nov


def observed_split(k: int, n: int) -> str:
    """Observed image k of n: the first 60 % train, the next 20 % val, the rest test."""
    return "train" if k < round(0.6 * n) else "val" if k < round(0.8 * n) else "test"


def make_episodes(cfg: ProductsConfig, catalog: Catalog) -> dict:
    """The known / novel split and the 1-vs-20 episodes (a pure function of cfg)."""
    known, novel = split_objects(len(catalog), cfg.novel, cfg.seed)
    if len(known) < 10 or len(novel) < 10:
        raise InputError(None, f"1-vs-20 episodes need >= 10 known and >= 10 novel objects (have {len(known)} / {len(novel)})")
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 43]))
    views = [f"view-{k:02d}.png" for k in range(cfg.views)]
    eps = []
    for split in ("train", "val", "test"):
        pool = [(o, k) for o in (known if split == "train" else known + novel) for k in range(cfg.observed)
                if observed_split(k, cfg.observed) == split]
        for _ in range(int(cfg.episodes_per_split.get(split, 0))):
            oid, k = pool[int(rng.integers(0, len(pool)))]
            is_known = oid in known
            cands = [int(x) for x in rng.choice([o for o in known if o != oid], 10 - is_known, replace=False)]
            cands += [int(x) for x in rng.choice([o for o in novel if o != oid], 10 - (not is_known), replace=False)]
            cands.append(oid)
            cands = [cands[i] for i in rng.permutation(len(cands))]
            eps.append({"id": len(eps), "split": split, "query_image": f"observed/{_slug(catalog, oid)}/{k:03d}.png",
                        "query_object": oid, "query_known": is_known, "candidates": cands,
                        "candidate_images": [[f"products/{_slug(catalog, c)}/{v}" for v in views] for c in cands],
                        "answer_index": cands.index(oid)})
    all_ids = sorted(known + novel)
    observed = {split: [f"observed/{_slug(catalog, o)}/{k:03d}.png" for o in all_ids for k in range(cfg.observed)
                        if observed_split(k, cfg.observed) == split] for split in ("train", "val", "test")}
    suffixes = ["", "-edit"] if cfg.edits else [""]
    product_images = {o: [f"products/{_slug(catalog, o)}/view-{k:02d}{x}.png" for k in range(cfg.views) for x in suffixes]
                      for o in all_ids}
    return {"objects": {"known": known, "novel": novel, "observed": observed, "product_images": product_images},
            "episodes": eps}


def generate(cfg: ProductsConfig, out, workers: int = 1, backend: str = "local", ray_address=None,
             overwrite: bool = False, objects: tuple[int, ...] = ()) -> dict:
    from shelftote.atomic import atomic_file

    from .shelftote_gen import init_worker

    out = Path(out)
    catalog = Catalog()
    ep = make_episodes(cfg, catalog)
    executor.prepare(out, {"generator": "products", "version": VERSION, "config": cfg.to_json()}, overwrite)
    ids = list(objects) or list(range(1, len(catalog) + 1))
    todo = [i for i in ids if not executor.files_done(out, i)]
    wall = executor.run(functools.partial(generate_one, cfg, out), todo, workers, backend, ray_address,
                        initializer=init_worker, frames_per_scene=cfg.views + cfg.observed)
    if all(executor.files_done(out, i) for i in range(1, len(catalog) + 1)):
        with atomic_file(out / "objects.json") as f:
            json.dump({**ep["objects"], "names": {i: catalog.by_id(i).name for i in range(1, len(catalog) + 1)}},
                      f, indent=1)
        with atomic_file(out / "episodes.json") as f:  # last: the set is complete
            json.dump({"episodes": ep["episodes"]}, f, indent=0)
    return {"objects": len(ids), "generated": len(todo), "wall_s": wall, "episodes": len(ep["episodes"]),
            "out": str(out)}


class ProductsGenerator(Generator):
    """Product images and observed images of every object, and 1-vs-20 recognition episodes."""

    summary = "product-image / observed-image pairs and 1-vs-20 known/novel recognition episodes"
    needs_render = True

    @staticmethod
    def describe() -> str:
        return (__doc__ or "").strip() + ("\n\nOptions: --out DIR [--seed S] [--views N] [--observed N] [--novel N] "
                                          "[--no-edits] [--episodes TRAIN,VAL,TEST] [--objects ID,...] [--workers K] "
                                          "[--backend local|ray]")

    @staticmethod
    def parse(argv: list[str]):
        """The arguments and config checked; returns the generation to run (nothing rendered yet)."""
        p = argparse.ArgumentParser(prog="generators run products")
        executor.add_run_options(p)
        p.add_argument("--seed", type=argtypes.seed, default=0, help="same seed, same bytes (default 0)")
        p.add_argument("--views", type=argtypes.count, default=ProductsConfig.views,
                       help=f"product images per object (default {ProductsConfig.views})")
        p.add_argument("--observed", type=argtypes.count, default=ProductsConfig.observed,
                       help=f"observed images per object, >= 5 (default {ProductsConfig.observed})")
        p.add_argument("--novel", type=argtypes.nonneg, default=ProductsConfig.novel,
                       help=f"objects held out of training as novel (default {ProductsConfig.novel})")
        p.add_argument("--no-edits", action="store_true", help="no photo-edited copy of each product image")
        p.add_argument("--episodes", default="400,100,200", help="episodes per split: train,val,test")
        p.add_argument("--objects", help="only these object ids (the episodes are written once all exist)")
        a = p.parse_args(argv)
        try:
            n = [int(x) for x in a.episodes.split(",")]
            objects = tuple(int(x) for x in a.objects.split(",")) if a.objects else ()
            if len(n) != 3 or min(n) < 0:
                raise ValueError
        except ValueError:
            raise InputError(None, "--episodes must be three counts TRAIN,VAL,TEST and --objects integers") from None
        if a.views < 1 or a.observed < 5:
            raise InputError(None, "--views must be >= 1 and --observed >= 5 (train, val and test need images)")
        bad = [o for o in objects if not 1 <= o <= 39]
        if bad:
            raise InputError(None, f"--objects: unknown object id {bad[0]} (valid: 1-39)")
        cfg = ProductsConfig(a.seed, a.views, a.observed, a.novel, not a.no_edits, dict(zip(("train", "val", "test"), n)))
        return functools.partial(generate, cfg, a.out, a.workers, a.backend, a.ray_address, a.overwrite, objects)
