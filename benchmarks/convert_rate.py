"""Benchmark (issue 15): conversion rate of APC 2016 scenes beside a bare copy of the same files, in one run.

    python benchmarks/convert_rate.py [--shared ../shared/data] [--scenes 8] [--rounds 3] [--readme]

Builds a benchmark-shaped tree holding the real sample scene `--scenes` times (office/test/shelf/scene-NNNN,
with the calibration folder), then alternates, `--rounds` times: a bare copy of the tree (shutil.copytree of the
scenes' files) and `convert_apc2016` of it end to end (depth re-encoded, labels divided, color PNGs kept, scene
metadata, procedural models). Prints the median frames/s of each and their ratio; `--readme` writes them into
README.md. At the ratio measured, the 7,713-frame benchmark converts in 7,713 / rate seconds.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def build_tree(sample: Path, root: Path, n: int) -> int:
    """`n` copies of the sample scene in the benchmark's layout; returns the number of frames."""
    shutil.copytree(sample.parent / "calibration", root / "office" / "calibration")
    for k in range(n):
        d = root / "office" / "test" / "shelf" / f"scene-{k:04d}"
        d.mkdir(parents=True)
        for f in sample.iterdir():
            if f.is_file():
                shutil.copy(f, d / f.name)
        shutil.copytree(sample / "segm", d / "segm")
    return 15 * n


def main() -> None:
    from shelftote.convert import convert_apc2016

    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--readme", action="store_true", help="write the numbers into README.md")
    a = ap.parse_args()
    sample = Path(a.shared) / "apc2016" / "sample" / "scene-0000"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        n_frames = build_tree(sample, tmp / "src", a.scenes)
        copy_s, conv_s = [], []
        for r in range(a.rounds):
            t = time.perf_counter()
            shutil.copytree(tmp / "src", tmp / f"copy{r}")
            copy_s.append(time.perf_counter() - t)
            t = time.perf_counter()
            convert_apc2016(tmp / "src", tmp / f"ds{r}")
            conv_s.append(time.perf_counter() - t)
            shutil.rmtree(tmp / f"copy{r}")
            shutil.rmtree(tmp / f"ds{r}")
    copy_fps = n_frames / statistics.median(copy_s)
    conv_fps = n_frames / statistics.median(conv_s)
    ratio = conv_fps / copy_fps
    print(f"{n_frames} frames: bare copy {copy_fps:.1f} frames/s, conversion {conv_fps:.1f} frames/s "
          f"(medians of {a.rounds} alternating rounds), ratio {ratio:.2f}; the 7,713-frame benchmark: "
          f"{7713 / conv_fps / 60:.1f} min")
    if a.readme:
        import readme

        readme.update("convert-rate", f"Conversion of APC 2016 scenes (`python benchmarks/convert_rate.py "
                                      f"--scenes {a.scenes} --rounds {a.rounds}`, the sample scene repeated, "
                                      f"{n_frames} frames): {conv_fps:.1f} frames/s end to end against "
                                      f"{copy_fps:.1f} frames/s for a bare copy of the same files, ratio "
                                      f"{ratio:.2f}; the 7,713-frame benchmark converts in about "
                                      f"{7713 / conv_fps / 60:.0f} min.")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
