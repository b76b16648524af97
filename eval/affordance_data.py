"""Readers of the ARC 2017 affordance layouts (real and generated sets are interchangeable).

Suction: DIR/color-input/NAME.png, depth-input/NAME.png (uint16, 1e-4 m), color-background/, depth-background/,
camera-intrinsics/NAME.txt (3x3), label/NAME.png (0 / 128 / 255), optional test-split.txt and train-split.txt
(one NAME a line).
Grasp: DIR/heightmap-color/NAME.png, heightmap-depth/NAME.png (uint16, 1e-4 m), label/NAME-RR.png (RR = 00..15).

A split reads `SPLIT-split.txt`; without that file, the test split is every labelled image, and the train split
every labelled image not listed in test-split.txt.
"""

from __future__ import annotations

from pathlib import Path

from shelftote import images
from shelftote.arc2017 import read_intrinsics
from shelftote.errors import InputError


def _listed(path: Path) -> list[str]:
    return [l.strip() for l in path.read_text().splitlines() if l.strip()]


def split_names(root: Path, pattern: str, strip: str = "", split: str = "test") -> list[str]:
    root = Path(root)
    listing = root / f"{split}-split.txt"
    if listing.is_file():
        return _listed(listing)
    names = sorted({p.name[: -len(strip)] if strip else p.stem for p in (root / "label").glob(pattern)})
    if split != "test" and (root / "test-split.txt").is_file():
        test = set(_listed(root / "test-split.txt"))
        names = [n for n in names if n not in test]
    if not names:
        raise InputError(root / "label", f"no label PNGs for the {split} split (not an ARC affordance dataset?)")
    return names


def suction_samples(root: Path, split: str = "test"):
    root = Path(root)
    for name in split_names(root, "*.png", split=split):
        color = images.read_color(root / "color-input" / f"{name}.png")
        shape = color.shape[:2]
        yield name, {
            "color": color,
            "depth_m": images.read_depth_deci_mm(root / "depth-input" / f"{name}.png", shape),
            "bg_color": images.read_color(root / "color-background" / f"{name}.png", shape),
            "bg_depth_m": images.read_depth_deci_mm(root / "depth-background" / f"{name}.png", shape),
            "intrinsics": read_intrinsics(root / "camera-intrinsics" / f"{name}.txt", shape[1], shape[0]),
        }, root / "label" / f"{name}.png"


def grasp_samples(root: Path, split: str = "test"):
    root = Path(root)
    names = split_names(root, "*-00.png", strip="-00.png", split=split)
    for name in names:
        color = images.read_color(root / "heightmap-color" / f"{name}.png")
        yield name, {"color": color,
                     "height_m": images.read_depth_deci_mm(root / "heightmap-depth" / f"{name}.png", color.shape[:2])}, \
            [root / "label" / f"{name}-{r:02d}.png" for r in range(16)]
