"""Benchmark (issue 2): convert the real 15-view sample scene; canonical reader vs plain PIL decoding.

    python benchmarks/convert_and_read.py [--shared ../shared/data] [--repeat 3]

Prints frames/s for conversion (without model meshing, which is cached and measured apart), the canonical
reader's frames/s (color + depth in meters + label) and plain PIL decoding of the same PNGs, and their ratio.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from shelftote.bop import Dataset
from shelftote.convert import convert_apc2016


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    scene = Path(a.shared) / "apc2016" / "sample" / "scene-0000"
    with tempfile.TemporaryDirectory() as tmp:
        conv = []
        for r in range(a.repeat):
            t = time.perf_counter()
            convert_apc2016(scene, Path(tmp) / f"ds{r}", venue="office")  # procedural models: no meshing
            conv.append(time.perf_counter() - t)
        ds = Dataset(Path(tmp) / "ds0")
        sc_dir = ds.scene_dir("test", 0)
        reader, pil = [], []
        for _ in range(a.repeat):
            t = time.perf_counter()
            n = 0
            for fr in ds.scene("test", 0).frames:
                c, d, lab = fr.color, fr.depth, fr.label
                n += 1
            reader.append((time.perf_counter() - t) / n)
            t = time.perf_counter()
            for k in range(n):
                c = np.asarray(Image.open(sc_dir / "rgb" / f"{k:06d}.png").convert("RGB"))
                d = np.asarray(Image.open(sc_dir / "depth" / f"{k:06d}.png"), dtype=np.float32) / 10000.0
                lab = np.asarray(Image.open(sc_dir / "label" / f"{k:06d}.png"))
            pil.append((time.perf_counter() - t) / n)
    conv_fps = 15 / min(conv)
    r_fps, p_fps = 1 / min(reader), 1 / min(pil)
    print(f"convert sample scene: {min(conv):.2f} s, {conv_fps:.1f} frames/s (best of {a.repeat})")
    print(f"canonical reader: {r_fps:.1f} frames/s; PIL decode of the same PNGs: {p_fps:.1f} frames/s; "
          f"ratio reader/PIL = {r_fps / p_fps:.2f}")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
