"""`shelftote predict`: a registered method on the user's own data, one input at a time (registered through the
entry-point group `shelftote.commands`).

    shelftote predict --method suction-baseline --color C.png --depth D.png [--background-color BC.png
                      --background-depth BD.png] [--intrinsics K.txt] [--depth-scale 1e-4] --out DIR
    shelftote predict --method grasp-baseline (--heightmap-color HC.png --heightmap-depth HD.png | --capture DIR)
                      --out DIR
    shelftote predict --method recog-two-stage --query Q.png --products DIR --out DIR

Suction: DIR/affordance.npy (HxW in [0, 1]), DIR/heatmap.png (the affordance over the image) and DIR/best.json
(the best pixel). Without a background image pair every valid depth pixel is foreground. Depth PNGs are uint16
in `--depth-scale` meters per unit (ARC 2017: 1e-4). Grasp: on a heightmap pair (height in 1e-4 m, ARC layout)
or a capture folder (the heightmap made as `shelftote heightmap` makes it): DIR/affordance.npy (16xHxW, map r
in the heightmap turned by r x 22.5 degrees, as the ARC 2017 labels), DIR/heatmap.png (the best rotation per pixel, the best grasp drawn across its
closing direction) and DIR/best.json. Recognition: `--products` holds one folder of images per product (its
name the folder's); DIR/ranking.json has the products by score and the novelty score."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from shelftote import argtypes
from shelftote.constants import ROTATION_STEP_DEG
from shelftote.errors import InputError

from .methods import call

KINDS = ("suction", "grasp", "recognition")


def _read_depth(path: Path, scale: float, shape=None) -> np.ndarray:
    from shelftote import images

    return images.read_uint16(path, shape).astype(np.float64) * scale


def suction_sample(a) -> dict:
    from shelftote import arc2017, images

    color = images.read_color(a.color)
    H, W = color.shape[:2]
    depth = _read_depth(Path(a.depth), a.depth_scale, (H, W))
    if (a.background_color is None) != (a.background_depth is None):
        raise InputError(a.background_color or a.background_depth, "give both --background-color and "
                                                                   "--background-depth, or neither")
    if a.background_color:
        bg_color = images.read_color(a.background_color, (H, W))
        bg_depth = _read_depth(Path(a.background_depth), a.depth_scale, (H, W))
    else:  # no background: nothing is subtracted
        bg_color, bg_depth = np.zeros_like(color), np.zeros_like(depth)
    if a.intrinsics:
        intr = arc2017.read_intrinsics(a.intrinsics, W, H)
    else:
        from shelftote.camera import Intrinsics

        intr = Intrinsics(617.0, 617.0, (W - 1) / 2, (H - 1) / 2, W, H)  # the ARC 2017 RealSense, about
    return {"color": color, "depth_m": depth, "bg_color": bg_color, "bg_depth_m": bg_depth, "intrinsics": intr}


def grasp_sample(a) -> dict:
    from shelftote import arc2017, images
    from shelftote.heightmap import HeightmapSpec, heightmap

    if a.capture:
        views, bin_pos = arc2017.read_capture(a.capture)
        color, h = heightmap(views, HeightmapSpec.arc2017(bin_pos))
        return {"color": color, "height_m": h.astype(np.float64)}
    if not (a.heightmap_color and a.heightmap_depth):
        raise InputError(None, "a grasp method needs --heightmap-color and --heightmap-depth, or --capture")
    color = images.read_color(a.heightmap_color)
    return {"color": color, "height_m": _read_depth(Path(a.heightmap_depth), 1e-4, color.shape[:2])}


def recognition_episode(a) -> tuple[dict, list[str]]:
    from shelftote import images

    prod = Path(a.products)
    if not prod.is_dir():
        raise InputError(prod, "products folder not found (one folder of images per product)")
    names, cands = [], []
    for d in sorted(p for p in prod.iterdir() if p.is_dir()):
        imgs = sorted(p for p in d.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
        if imgs:
            names.append(d.name)
            cands.append([images.read_color(p) for p in imgs])
    if not names:
        raise InputError(prod, "no product folders with images")
    return {"query": images.read_color(a.query), "candidates": cands, "candidate_ids": list(range(1, len(names) + 1))}, names


def _check_map(m, shape, method: str) -> np.ndarray:
    try:
        m = np.asarray(m, np.float64)
    except (TypeError, ValueError):
        raise InputError(None, f"method {method!r} returned something that is not an array") from None
    if m.shape != tuple(shape) or not np.isfinite(m).all():
        raise InputError(None, f"method {method!r} returned an array of shape {m.shape}, expected {tuple(shape)} "
                               "finite values")
    return np.clip(m, 0.0, 1.0)


def main(argv: list[str]) -> int:
    from shelftote import images
    from shelftote.atomic import atomic_dir, atomic_file

    from . import methods

    p = argparse.ArgumentParser(prog="shelftote predict", description="Run a registered method on your own "
                                "images: suction and grasp affordances, recognition.")
    p.add_argument("--method", required=True, help="a suction, grasp or recognition method (shelftote methods)")
    p.add_argument("--out", required=True, help="output folder (must not exist, unless --overwrite)")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--color")
    p.add_argument("--depth")
    p.add_argument("--background-color")
    p.add_argument("--background-depth")
    p.add_argument("--intrinsics", help="3x3 camera matrix, whitespace separated (default: the ARC RealSense's)")
    p.add_argument("--depth-scale", type=argtypes.positive, default=1e-4, help="meters per depth PNG unit")
    p.add_argument("--heightmap-color")
    p.add_argument("--heightmap-depth")
    p.add_argument("--capture", help="an ARC 2017 capture folder (input-K.*, background-K.*, camera-K.*, "
                                     "bin-position.txt)")
    p.add_argument("--query")
    p.add_argument("--products")
    a = p.parse_args(argv)
    task = None
    for kind in KINDS:
        try:
            method = methods.load(a.method, kind)
            task = kind
            break
        except InputError as e:
            if "is for task" not in str(e):
                raise
    if task is None:
        raise InputError(None, f"method {a.method!r} is not a suction, grasp or recognition method")
    out = Path(a.out)
    if out.exists() and not a.overwrite:
        raise InputError(out, "exists; pass --overwrite to replace it")
    if a.overwrite:
        from shelftote.atomic import refuse_clobbering_inputs

        refuse_clobbering_inputs(out, [a.color, a.depth, a.background_color, a.background_depth, a.intrinsics,
                                       a.heightmap_color, a.heightmap_depth, a.capture, a.query, a.products])
    if task == "suction":
        if not (a.color and a.depth):
            raise InputError(None, "a suction method needs --color and --depth")
        sample = suction_sample(a)
        aff = _check_map(call(method, "predict", "the input", sample), sample["depth_m"].shape, a.method)
        y, x = np.unravel_index(int(np.argmax(aff)), aff.shape)
        from shelftote.show import heat_overlay

        picture = heat_overlay(sample["color"], aff)
        best = {"x": int(x), "y": int(y), "value": float(aff[y, x])}
    elif task == "grasp":
        sample = grasp_sample(a)
        aff = _check_map(call(method, "predict", "the input", sample), (16, *sample["height_m"].shape), a.method)
        r, v, u = np.unravel_index(int(np.argmax(aff)), aff.shape)  # map r is in rotation r's frame
        from shelftote.heightmap import rotate_point

        x, y = rotate_point(float(u), float(v), -int(r), aff.shape[1:])
        picture = grasp_picture(sample["color"], aff, (int(r), y, x))
        best = {"rotation": int(r), "angle_deg": float(r * ROTATION_STEP_DEG), "x": int(round(x)), "y": int(round(y)),
                "value": float(aff[r, v, u])}
    else:
        if not (a.query and a.products):
            raise InputError(None, "a recognition method needs --query and --products")
        ep, names = recognition_episode(a)
        try:
            scores, novelty = call(method, "predict", "the query", ep)
            scores = np.asarray(scores, np.float64).reshape(-1)
        except (TypeError, ValueError) as e:
            raise InputError(None, f"method {a.method!r}: predict must return (scores, novelty) ({e})") from None
        if len(scores) != len(names) or not np.isfinite(scores).all():
            raise InputError(None, f"method {a.method!r}: expected {len(names)} finite scores, got {len(scores)}")
        order = np.argsort(-scores, kind="stable")
        ranking = {"ranking": [{"product": names[i], "score": float(scores[i])} for i in order],
                   "novelty": float(novelty)}
    with atomic_dir(out, overwrite=True) as tmp:
        if task == "recognition":
            with atomic_file(tmp / "ranking.json") as f:
                json.dump(ranking, f, indent=1)
        else:
            np.save(tmp / "affordance.npy", aff.astype(np.float32))
            images.write_color(tmp / "heatmap.png", picture)
            with atomic_file(tmp / "best.json") as f:
                json.dump(best, f, indent=1)
    if task == "recognition":
        top = ranking["ranking"][0]
        print(f"{out}: best match {top['product']} (score {top['score']:.3f}), novelty {ranking['novelty']:.3f}")
    else:
        print(f"{out}: best {task} at {best}", file=sys.stdout)
    return 0


def grasp_picture(color: np.ndarray, aff: np.ndarray, best: tuple[int, float, float]) -> np.ndarray:
    """The best rotation's value per pixel over the heightmap (each map turned back from its rotation's frame),
    and the best grasp: a line along its closing direction with the fingers at its ends."""
    import cv2

    from shelftote.heightmap import rotate
    from shelftote.show import heat_overlay

    back = np.max([rotate(aff[k].astype(np.float32), -k) for k in range(len(aff))], axis=0)
    img = heat_overlay(color, back)
    r, y, x = best
    t = np.deg2rad(r * ROTATION_STEP_DEG)
    d = np.array([np.cos(t), np.sin(t)]) * 15
    p0 = (int(round(x - d[0])), int(round(y - d[1])))
    p1 = (int(round(x + d[0])), int(round(y + d[1])))
    cv2.line(img, p0, p1, (255, 255, 255), 2, cv2.LINE_AA)
    for q in (p0, p1):
        cv2.circle(img, q, 3, (255, 255, 255), -1, cv2.LINE_AA)
    return img
