"""Benchmark (issue 21): generated Shelf&Tote frames against the real sample scene, and the registered depth's cost.

    python benchmarks/realism.py [--shared ../shared/data] [--layouts 2] [--scenes 2] [--readme]

Realism: the sample scene's bin (B) and its four products, dropped by the generator's sampler (`--layouts`
different drops), rendered from the sample's own 15 camera poses with the registered RealSense depth (the
default) and with the earlier color-camera depth model; each compared with the 15 real frames by the
statistics of generators/realism.py (missing-depth fraction, valid runs along rows, depth-edge dropout, and
the earth mover's distance of the bin opening's colors to the real frame from the same viewpoint, and the
exposure: mean luminance of the whole frame, the real frames' being the sensor model's `exposure_target`);
also with the color camera's exposure as the renderer lit it (`auto_exposure: false`). Targets:
missing fraction within 5 points of the real frames' mean and a median valid run within 1 px of theirs, with
the registered depth. Writes benchmarks/figures/realism.png (real and generated frames, color and depth, side
by side).

Cost: labeled frames per second end to end (render, labels, sensor model, written to disk) of `--scenes`
mini-benchmark scenes with each sensor, alternating in one process, and the registered depth's extra time as a
fraction of the earlier model's.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def real_frames(scene_dir: Path):
    """The sample's frames (color, depth in m) and camera-to-bin poses."""
    from shelftote.apc2016 import parse_cam_info, read_scene
    from shelftote.catalog import Catalog

    info = parse_cam_info(scene_dir / "cam.info.txt")
    scene = read_scene(scene_dir, 0, Catalog(), venue="competition")
    poses = [np.linalg.inv(info.bin_to_world) @ T for T in info.cam_to_world]
    return scene, poses


def depth_picture(depth: np.ndarray, far: float = 1.2) -> np.ndarray:
    import cv2

    d = cv2.applyColorMap((np.clip(depth / far, 0, 1) * 255).astype(np.uint8), cv2.COLORMAP_JET)
    d[~(depth > 0)] = 0
    return cv2.cvtColor(d, cv2.COLOR_BGR2RGB)


def main() -> None:
    import cv2

    from generators import bins
    from generators.realism import bin_opening_mask, color_distance, luminance, summary
    from generators.sensor import SensorConfig
    from generators.shelf_scene import load_assets, render_scene, sample_layout
    from generators.cameras import REALSENSE
    from shelftote.catalog import Catalog

    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--layouts", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--models", help="models folder with objects/ and bins/ scans (default: SHARED/apc2016/models)")
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()

    real, poses = real_frames(Path(a.shared) / "apc2016" / "sample" / "scene-0000")
    models = Path(a.models) if a.models else Path(a.shared) / "apc2016" / "models"
    catalog = Catalog(models)
    ids = tuple(catalog.id_of(o.name) for o in real.objects)
    scanned = sum(catalog.by_name(o.name).model_path is not None for o in real.objects)
    _, width, height = bins.BIN_SIZE_M[real.bin_id]
    masks = [bin_opening_mask(REALSENSE, T, width, height) for T in poses]
    real_depth = [fr.depth for fr in real.frames]
    real_color = [fr.color for fr in real.frames]
    rows = {"real": (summary(real_depth), 0.0, [luminance(c) for c in real_color])}
    pictures = {"real": (real_color, real_depth)}
    for name, sensor in (("registered", SensorConfig()), ("registered, exposure as lit", SensorConfig(auto_exposure=False)),
                         ("color-camera", SensorConfig(registered=False))):
        depths, colors, emd = [], [], []
        for k in range(a.layouts):
            layout = sample_layout(k, 21, "shelf", "4-5", catalog, bin_id=real.bin_id, obj_ids=ids)
            assets = load_assets(list(ids), catalog, True)
            sc = render_scene(layout, k, 21, catalog, assets, sensor, views=poses)
            for v, fr in enumerate(sc.frames):
                depths.append(fr.depth)
                colors.append(fr.color)
                emd.append(color_distance(fr.color, masks[v], real_color[v], masks[v]))
            if k == 0:
                pictures[name] = (colors[:], depths[:])
        rows[name] = (summary(depths), float(np.mean(emd)), [luminance(c) for c in colors])

    def line(name):
        s, emd, lum = rows[name]
        return (f"| {name} | {s['missing'] * 100:.1f} ({s['missing_min'] * 100:.1f}-{s['missing_max'] * 100:.1f}) | "
                f"{s['run_median']:.0f} ({s['run_q1']:.0f}-{s['run_q3']:.0f}) | {s['edge_dropout'] * 100:.1f} | "
                + ("-" if name == "real" else f"{emd:.1f}")
                + f" | {np.mean(lum):.1f} ({np.min(lum):.0f}-{np.max(lum):.0f}) |")

    real_s, new_s = rows["real"][0], rows["registered"][0]
    miss_ok = abs(new_s["missing"] - real_s["missing"]) <= 0.05
    run_ok = abs(new_s["run_median"] - real_s["run_median"]) <= 1
    table = ["| frames | missing depth % (min-max) | valid run along a row, px: median (quartiles) | "
             "depth-edge dropout % | bin-opening color EMD to the real view, levels | exposure: mean luminance "
             "(min-max over frames) |",
             "|---|---|---|---|---|---|", line("real"), line("registered"), line("registered, exposure as lit"),
             line("color-camera")]

    # cost: labeled frames per second, end to end, alternating the two sensors
    from shelftote import bop
    from generators.shelftote_gen import MINIBENCH, render_one

    secs = {"registered": 0.0, "color-camera": 0.0}
    frames = {"registered": 0, "color-camera": 0}
    with tempfile.TemporaryDirectory() as tmp:
        for sensor in (SensorConfig(), SensorConfig(registered=False)):  # warm-up: shaders, caches
            render_one(dataclasses.replace(MINIBENCH, sensor=sensor), a.scenes)
        for i in range(a.scenes):
            for name, sensor in (("registered", SensorConfig()), ("color-camera", SensorConfig(registered=False))):
                cfg = dataclasses.replace(MINIBENCH, sensor=sensor)
                t = time.perf_counter()
                sc = render_one(cfg, i)
                bop.write_scene(Path(tmp) / f"{name}-{i}", sc)
                secs[name] += time.perf_counter() - t
                frames[name] += len(sc.frames)
    fps = {k: frames[k] / secs[k] for k in secs}
    extra = fps["color-camera"] / fps["registered"] - 1.0

    # the picture: real, registered, color-camera for views 0 and 7; color | depth
    tiles = []
    for name in ("real", "registered", "color-camera"):
        cs, ds = pictures[name]
        row = []
        for v in (0, 7):
            c = cs[v].copy()
            cv2.putText(c, f"{name} view {v}", (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 0), 2)
            row += [c, depth_picture(ds[v])]
        tiles.append(np.hstack(row))
    fig = np.vstack(tiles)
    fig = cv2.resize(fig, (fig.shape[1] // 2, fig.shape[0] // 2), interpolation=cv2.INTER_AREA)
    out = ROOT / "benchmarks" / "figures" / "realism.png"
    cv2.imwrite(str(out), cv2.cvtColor(fig, cv2.COLOR_RGB2BGR))

    text = "\n".join([
        f"Generated frames against the real sample scene (`python benchmarks/realism.py --layouts {a.layouts} "
        f"--scenes {a.scenes}`): bin {real.bin_id} with the sample's {len(ids)} products dropped {a.layouts} ways, "
        f"rendered from the sample's 15 camera poses ({scanned} of the products scanned, the rest procedural stand-ins; "
        f"bin walls, floor and back textured from the bin's scan; the color camera's exposure set per scene "
        f"around the real frames', `auto_exposure`):",
        "", *table, "",
        f"Targets with the registered depth: missing fraction within 5 points of the real frames' "
        f"({'met' if miss_ok else 'missed'}: {abs(new_s['missing'] - real_s['missing']) * 100:.1f} points), median "
        f"valid run within 1 px ({'met' if run_ok else 'missed'}: {new_s['run_median']:.0f} against "
        f"{real_s['run_median']:.0f}). Picture: benchmarks/figures/realism.png (rows: real, registered, "
        f"color-camera; views 0 and 7, color and depth).",
        "",
        f"Cost, labeled frames end to end (render, labels, sensor, written), {a.scenes} mini-benchmark scenes per "
        f"sensor alternating in one process: registered depth {fps['registered']:.2f} frames/s, the color-camera "
        f"model {fps['color-camera']:.2f} frames/s; the depth camera's pass costs {extra * 100:.0f} % "
        f"(target under 30 %)."])
    print(text)
    if a.readme:
        import readme

        readme.update("realism", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
