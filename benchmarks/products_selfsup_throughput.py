"""Images per second of the products and selfsup generators against a bare SAPIEN render loop in the same run.

products: generate_one for 3 objects (views + edits + observed images written), against rendering the same
number of 160x160 frames of one object in one scene. selfsup: make_scene for 2 scenes (one shelf, one tote:
two multi-view renders each plus labelling), against rendering the same number of 640x480 frames of one scene.
Run: python benchmarks/products_selfsup_throughput.py"""

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def bare(n_frames: int, size: tuple[int, int]) -> float:
    import sapien

    from generators.cameras import look_at
    from generators.pictures import set_view
    from generators.shelf_scene import load_assets
    from shelftote.catalog import Catalog

    a = load_assets([10], Catalog(), False)[10]
    s = sapien.Scene()
    s.set_ambient_light([0.5] * 3)
    s.add_directional_light([0.3, 0.4, -1.0], [0.6] * 3)
    b = s.create_actor_builder()
    b.add_visual_from_file(str(a.visual_path))
    b.build_kinematic(name="o")
    cam = s.add_camera("c", size[0], size[1], 0.6, 0.01, 5.0)
    t0 = time.perf_counter()
    for k in range(n_frames):
        set_view(cam, look_at([0.4 * np.cos(k), 0.4 * np.sin(k), 0.2], [0, 0, 0]))
        s.update_render()
        cam.take_picture()
        cam.get_picture("Color")
    return n_frames / (time.perf_counter() - t0)


def main() -> None:
    from generators import products_gen, selfsup
    from generators.sensor import SensorConfig
    from generators.warm import keep_warm

    keep_warm()
    cfg = products_gen.ProductsConfig()
    with tempfile.TemporaryDirectory() as d:
        products_gen.generate_one(cfg, Path(d), 1)  # assets cached, pipelines warm
        t0 = time.perf_counter()
        for oid in (10, 20, 29):
            products_gen.generate_one(cfg, Path(d), oid)
        n = 3 * (cfg.views * (2 if cfg.edits else 1) + cfg.observed)
        prod_rate = n / (time.perf_counter() - t0)
    prod_bare = bare(n, (160, 160))
    selfsup.make_scene(0, 0, SensorConfig(), "train")
    t0 = time.perf_counter()
    frames = 0
    for i in (2, 3):
        sc, auto, _ = selfsup.make_scene(i, 0, SensorConfig(), "train")
        frames += len(sc.frames)  # labelled images; each needed a background frame too
    ss_rate = frames / (time.perf_counter() - t0)
    ss_bare = bare(2 * frames, (640, 480)) / 2  # two renders per labelled image
    print(json.dumps({"products_images_per_s": round(prod_rate, 1), "products_bare_160px_frames_per_s": round(prod_bare, 1),
                      "products_ratio": round(prod_rate / prod_bare, 3), "selfsup_labelled_images_per_s": round(ss_rate, 2),
                      "selfsup_bare_pairs_per_s": round(ss_bare, 1), "selfsup_ratio": round(ss_rate / ss_bare, 3)}))
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
