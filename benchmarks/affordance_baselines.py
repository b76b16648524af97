"""Benchmark and demo (issue 7): the heuristic suction and parallel-jaw baselines on the real ARC 2017 demo
data, timed on 2 cores, with heat-map overlays written to --out.

    python benchmarks/affordance_baselines.py [--shared ../shared/data] [--out affordance-demo]

Targets (issue 7, for the learned FCNs; reported here for the heuristics): <= 0.15 s per 640x480 suction image,
<= 1.0 s per 16-rotation heightmap.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from baselines.affordance_heuristics import grasp_maps, hill_grasps, suction_affordance
from shelftote import arc2017, images
from shelftote.heightmap import HeightmapSpec, heightmap
from shelftote.show import heat_overlay as overlay


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--out", default="affordance-demo")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    d = Path(a.shared) / "arc2017" / "suction-demo"
    color = images.read_color(d / "test-image.color.png")
    depth = images.read_depth_deci_mm(d / "test-image.depth.png")
    bg_c = images.read_color(d / "test-background.color.png")
    bg_d = images.read_depth_deci_mm(d / "test-background.depth.png")
    K = arc2017.read_intrinsics(d / "test-camera-intrinsics.txt")
    t = time.perf_counter()
    aff = suction_affordance(color, depth, bg_c, bg_d, K)
    t_s = time.perf_counter() - t
    best = np.unravel_index(np.argmax(aff), aff.shape)
    vis = overlay(color, aff)
    cv2.circle(vis, (int(best[1]), int(best[0])), 8, (255, 255, 255), 2)
    images.write_color(out / "suction-baseline.png", vis)
    print(f"suction baseline on the real ARC image: {t_s:.2f} s (640x480); best pixel (u, v) = ({best[1]}, {best[0]})")

    views, bin_pos = arc2017.read_capture(Path(a.shared) / "arc2017" / "parallel-jaw-demo")
    hm_color, hm = heightmap(views, HeightmapSpec.arc2017(bin_pos))
    t = time.perf_counter()
    grasps = hill_grasps(hm)
    maps = grasp_maps(hm, grasps)
    t_g = time.perf_counter() - t
    vis = overlay(hm_color, (hm / max(hm.max(), 1e-6)) * 0.0, alpha=0.0)
    for x, y, ang, conf in sorted(grasps, key=lambda g: g[3]):
        dx, dy = np.cos(np.deg2rad(ang)), -np.sin(np.deg2rad(ang))
        col = tuple(int(c) for c in cv2.applyColorMap(np.uint8([[conf * 255]]), cv2.COLORMAP_JET)[0, 0][::-1])
        cv2.line(vis, (int(x - 12 * dx), int(y - 12 * dy)), (int(x + 12 * dx), int(y + 12 * dy)), col, 2, cv2.LINE_AA)
    images.write_color(out / "grasp-baseline.png", cv2.resize(vis, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    print(f"grasp baseline on a heightmap of the real parallel-jaw capture: {t_g:.2f} s for 16 rotations, "
          f"{len(grasps)} grasps, best confidence {max([g[3] for g in grasps], default=0):.2f}; maps {maps.shape}")
    print(f"overlays in {out}/")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
