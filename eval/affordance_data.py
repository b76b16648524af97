"""Readers of the ARC 2017 affordance layouts (real and generated sets are interchangeable).

Suction: DIR/color-input/NAME.png, depth-input/NAME.png (uint16, 1e-4 m), color-background/, depth-background/,
camera-intrinsics/NAME.txt (3x3), label/NAME.png (0 / 128 / 255), optional test-split.txt (one NAME a line).
Grasp: DIR/heightmap-color/NAME.png, heightmap-depth/NAME.png (uint16, 1e-4 m), label/NAME-RR.png (RR = 00..15).
"""

from __future__ import annotations

from pathlib import Path

from shelftote import images
from shelftote.arc2017 import read_intrinsics
from shelftote.errors import InputError


def split_names(root: Path, pattern: str, strip: str = "") -> list[str]:
    root = Path(root)
    split = root / "test-split.txt"
    if split.is_file():
        return [l.strip() for l in split.read_text().splitlines() if l.strip()]
    names = sorted({p.name[: -len(strip)] if strip else p.stem for p in (root / "label").glob(pattern)})
    if not names:
        raise InputError(root / "label", "no label PNGs (not an ARC affordance dataset?)")
    return names


def suction_samples(root: Path):
    root = Path(root)
    for name in split_names(root, "*.png"):
        color = images.read_color(root / "color-input" / f"{name}.png")
        shape = color.shape[:2]
        yield name, {
            "color": color,
            "depth_m": images.read_depth_deci_mm(root / "depth-input" / f"{name}.png", shape),
            "bg_color": images.read_color(root / "color-background" / f"{name}.png", shape),
            "bg_depth_m": images.read_depth_deci_mm(root / "depth-background" / f"{name}.png", shape),
            "intrinsics": read_intrinsics(root / "camera-intrinsics" / f"{name}.txt", shape[1], shape[0]),
        }, root / "label" / f"{name}.png"


def grasp_samples(root: Path):
    root = Path(root)
    names = split_names(root, "*-00.png", strip="-00.png")
    for name in names:
        color = images.read_color(root / "heightmap-color" / f"{name}.png")
        yield name, {"color": color,
                     "height_m": images.read_depth_deci_mm(root / "heightmap-depth" / f"{name}.png", color.shape[:2])}, \
            [root / "label" / f"{name}-{r:02d}.png" for r in range(16)]
