"""Benchmark (issue 4): labeled Shelf&Tote frames per second end to end (physics, rendering, labels, sensor
model, PNG writing, manifest) against the bare SAPIEN render loop (update_render, take_picture, read back the
color image) on one shelf scene, in the same process, in alternating rounds.

Two bare loops: SAPIEN's default picture formats (32-bit floats per channel, what a camera gets out of the
box), and the generators' formats (`generators.pictures.PICTURE_FORMATS`, which make the renderer itself
faster). The end-to-end run uses the latter; the ratio is reported against both.

    python benchmarks/generator_throughput.py [--scenes 8] [--rounds 3] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import sys
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def bare_cameras():
    """One settled shelf scene and two cameras on it: SAPIEN's default picture formats, and the generators'."""
    from generators.cameras import REALSENSE, shelf_views
    from generators.pictures import configure, set_view
    from generators.shelf_scene import build_and_settle, load_assets, sample_layout
    from shelftote.catalog import Catalog

    cat = Catalog()
    layout = sample_layout(1, 0, "shelf", "4-5", cat)
    scene, _ = build_and_settle(layout, load_assets([p.obj_id for p in layout.placements], cat, False), cat)
    views = shelf_views()
    cams = {}
    for name in ("default", "generators"):
        if name == "generators":
            configure()  # formats are taken by a camera at its first picture
        cam = scene.add_camera(name, REALSENSE.width, REALSENSE.height, 1.0, 0.02, 5.0)
        cam.set_focal_lengths(REALSENSE.fx, REALSENSE.fy)
        set_view(cam, views[0])
        scene.update_render()
        cam.take_picture()
        cam.get_picture("Color")
        cams[name] = cam
    return scene, cams, views


def bare_fps(scene, cam, views, n_frames: int = 45) -> float:
    from generators.pictures import set_view

    t = time.perf_counter()
    for k in range(n_frames):
        set_view(cam, views[k % len(views)])
        scene.update_render()
        cam.take_picture()
        cam.get_picture("Color")
    return n_frames / (time.perf_counter() - t)


def end_to_end_fps(n_scenes: int, workers: int, out: Path) -> tuple[float, int]:
    from generators.shelftote_gen import GenConfig, generate

    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    generate(GenConfig(scenes=n_scenes, seed=0), out, workers=workers)
    wall = time.perf_counter() - t
    n_frames = sum(len(list((out / "test" / d / "rgb").iterdir())) for d in os.listdir(out / "test"))
    return n_frames / wall, n_frames


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1])
    ap.add_argument("--readme", action="store_true", help="write the numbers into README.md")
    a = ap.parse_args()
    from generators.shelftote_gen import GenConfig, generate

    scene, cams, views = bare_cameras()
    tmp = Path(tempfile.mkdtemp(prefix="shelftote-bench-"))
    try:
        generate(GenConfig(scenes=1, seed=0), tmp / "warm", workers=1)  # assets cached, process warm
        rates: dict[str, list[float]] = {}
        for r in range(a.rounds):
            for name, cam in cams.items():
                rates.setdefault(f"bare-{name}", []).append(bare_fps(scene, cam, views))
            for w in a.workers:
                fps, n = end_to_end_fps(a.scenes, w, tmp / "run")
                rates.setdefault(f"end-to-end-{w}", []).append(fps)
            print(f"round {r + 1}: " + ", ".join(f"{k} {v[-1]:.1f}" for k, v in rates.items()) + f" frames/s ({n} frames)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"bare SAPIEN render loop, default picture formats: {med['bare-default']:.1f} frames/s (median of {a.rounds})")
    print(f"bare SAPIEN render loop, the generators' formats: {med['bare-generators']:.1f} frames/s")
    lines = []
    for w in a.workers:
        fps = med[f"end-to-end-{w}"]
        lines.append(f"end to end, {w} worker(s): {fps:.1f} labeled frames/s; ratio {fps / med['bare-default']:.2f} "
                     f"to the default bare loop, {fps / med['bare-generators']:.2f} to the generators' bare loop; "
                     f"136,575 frames would take {136575 / fps / 3600:.1f} h")
        print(lines[-1])
    if a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("generator-throughput", f"Generator throughput (`python benchmarks/generator_throughput.py --scenes "
                      f"{a.scenes} --rounds {a.rounds}`, medians of alternating rounds in one process): the bare SAPIEN "
                      f"render loop of a shelf scene {med['bare-default']:.1f} frames/s with SAPIEN's default picture "
                      f"formats and {med['bare-generators']:.1f} with the generators' narrower ones; " + "; ".join(lines)
                      + ". Rendering, labelling and PNG writing share the 2 cores; use more workers where there are "
                      "more cores.")
    os._exit(0)  # SAPIEN on lavapipe can crash in teardown


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
