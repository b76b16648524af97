"""Benchmark (issue 4): labeled Shelf&Tote frames per second end to end (physics, rendering, labels, sensor
model, PNG writing, manifest) against the bare SAPIEN render loop (update_render, take_picture, read back the
color image) on the same scene, in the same run.

    python benchmarks/generator_throughput.py [--scenes 8] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np


def bare_render_fps(n_frames: int = 60) -> float:
    from generators.cameras import REALSENSE, shelf_views
    from generators.shelf_scene import _CV_TO_ENTITY, _pose, build_and_settle, load_assets, sample_layout
    from generators.warm import keep_warm
    from shelftote.catalog import Catalog

    keep_warm()
    cat = Catalog()
    layout = sample_layout(1, 0, "shelf", "4-5", cat)
    scene, _ = build_and_settle(layout, load_assets([p.obj_id for p in layout.placements], cat, False), cat)
    cam = scene.add_camera("bench", REALSENSE.width, REALSENSE.height, 1.0, 0.02, 5.0)
    cam.set_focal_lengths(REALSENSE.fx, REALSENSE.fy)
    views = shelf_views()
    for k in range(3):
        cam.set_entity_pose(_pose(views[k] @ _CV_TO_ENTITY)); scene.update_render(); cam.take_picture(); cam.get_picture("Color")
    t = time.perf_counter()
    for k in range(n_frames):
        cam.set_entity_pose(_pose(views[k % len(views)] @ _CV_TO_ENTITY))
        scene.update_render()
        cam.take_picture()
        cam.get_picture("Color")
    return n_frames / (time.perf_counter() - t)


def end_to_end_fps(n_scenes: int, workers: int) -> tuple[float, int]:
    from generators.shelftote_gen import GenConfig, generate

    cfg = GenConfig(scenes=n_scenes, seed=0)
    out = Path(tempfile.mkdtemp(prefix="shelftote-bench-"))
    try:
        # warm caches (assets) and the process, so both sides of the ratio measure steady state
        generate(GenConfig(scenes=1, seed=0), out / "warm", workers=1)
        t = time.perf_counter()
        generate(cfg, out / "run", workers=workers)
        wall = time.perf_counter() - t
        n_frames = sum(len(list((out / "run" / "test" / d / "rgb").iterdir())) for d in os.listdir(out / "run" / "test"))
        return n_frames / wall, n_frames
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    a = ap.parse_args()
    bare = bare_render_fps()
    print(f"bare SAPIEN render loop (640x480 color, one shelf scene): {bare:.1f} frames/s")
    for w in a.workers:
        fps, n = end_to_end_fps(a.scenes, w)
        print(f"end to end, {w} worker(s): {fps:.1f} labeled frames/s ({n} frames); ratio to bare = {fps / bare:.2f}; "
              f"136,575 frames would take {136575 / fps / 3600:.1f} h")
    os._exit(0)  # SAPIEN on lavapipe can crash in teardown


if __name__ == "__main__":
    main()
