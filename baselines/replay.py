"""What the trial-and-error learners share: the heightmaps of past steps kept on disk (the original's logs), and
prioritized experience replay's rank-based draw."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shelftote import images


class HeightmapStore:
    """`folder/NNNNNN.color.png` (RGB) and `NNNNNN.depth.png` (uint16, heights in 10 um, as the original's logs)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def save(self, step: int, obs: dict) -> None:
        images.write_color(self.folder / f"{step:06d}.color.png", obs["color"])
        images.write_png(self.folder / f"{step:06d}.depth.png",
                         np.round(obs["depth"] * 1e5).clip(0, 65535).astype(np.uint16))

    def load(self, step: int) -> dict:
        color = images.read_color(self.folder / f"{step:06d}.color.png")
        depth = images.read_uint16(self.folder / f"{step:06d}.depth.png")
        return {"color": color, "depth": depth.astype(np.float32) / 1e5}


def rank_pick(candidates: np.ndarray, surprise: np.ndarray, rng: np.random.Generator) -> int:
    """One of `candidates`, ranked by `surprise` (ascending) and drawn by rank with a power law (exponent 2),
    towards the most surprising (the original's `np.random.power(2)` draw)."""
    order = candidates[np.argsort(surprise, kind="stable")]
    return int(order[int(np.round(rng.power(2) * (candidates.size - 1)))])
