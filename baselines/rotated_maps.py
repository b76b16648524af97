"""A heightmap in the 16 rotations as the pixel-wise Q and affordance networks of VPG and TossingBot see it, and
their output maps brought back to the heightmap's frame.

The heightmap is downscaled by `scale` (colour by area, heights by nearest), padded with zeros to a square whose
side (a multiple of 16) holds the diagonal, so no rotation cuts a corner off, normalized (colour as ImageNet,
heights (h - 0.01) / 0.03) and turned by r x 22.5 degrees (shelftote.heightmap.rotations; each learner rotates
its channels as its networks take them, colour and heights together or apart). A network's output in rotation r
is turned back by -r, cropped and upscaled (bilinear) to the heightmap's size."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shelftote.constants import N_ROTATIONS as N_ROT

COLOR_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
COLOR_STD = np.array([0.229, 0.224, 0.225], np.float32)


@dataclass(frozen=True)
class RotatedMaps:
    """The rotated network frames of a `height` x `width` heightmap."""

    height: int
    width: int
    scale: int = 2

    @property
    def h(self) -> int:
        return self.height // self.scale

    @property
    def w(self) -> int:
        return self.width // self.scale

    @property
    def padded(self) -> int:
        """The network frames' side."""
        return int(math.ceil(math.hypot(self.h, self.w) / 16) * 16)

    @property
    def pad(self) -> tuple[int, int]:
        """Rows and columns of padding before the heightmap in a network frame."""
        return (self.padded - self.h) // 2, (self.padded - self.w) // 2

    def heights(self, height_m: np.ndarray) -> np.ndarray:
        """The heights (m) in the unrotated network frame, not normalized: S x S float32, 0 in the padding."""
        import cv2

        h, w, S = self.h, self.w, self.padded
        py, px = self.pad
        d = cv2.resize(height_m.astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST)
        return np.pad(d, ((py, S - h - py), (px, S - w - px)))

    def frame(self, color: np.ndarray, height_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The heightmap in the unrotated network frame, normalized: (S x S x 3 colour, S x S heights) float32,
        S = `padded`; `shelftote.heightmap.rotations` turns it into the 16 network inputs."""
        import cv2

        h, w, S = self.h, self.w, self.padded
        py, px = self.pad
        c = cv2.resize(color, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        c = (np.pad(c, ((py, S - h - py), (px, S - w - px), (0, 0))) - COLOR_MEAN) / COLOR_STD
        return c, (self.heights(height_m) - 0.01) / 0.03

    def maps(self, values: np.ndarray) -> np.ndarray:
        """16 x S x S values in the rotated frames -> 16 x height x width in the heightmap's frame."""
        import cv2

        from shelftote.heightmap import rotate

        (py, px), h, w = self.pad, self.h, self.w
        out = np.empty((N_ROT, self.height, self.width), np.float32)
        for r in range(N_ROT):
            back = rotate(values[r].astype(np.float32), -r)[py:py + h, px:px + w]
            out[r] = cv2.resize(back, (self.width, self.height), interpolation=cv2.INTER_LINEAR)
        return out

    def pixel(self, r: int, y: int, x: int) -> tuple[int, int]:
        """Where heightmap pixel (y, x) lies in rotation r's network frame (row, column), nearest pixel."""
        from shelftote.heightmap import rotate_point

        (py, px), S = self.pad, self.padded
        u, v = (x + 0.5) / self.scale - 0.5 + px, (y + 0.5) / self.scale - 0.5 + py
        u, v = rotate_point(u, v, r, (S, S))
        return int(np.clip(round(v), 0, S - 1)), int(np.clip(round(u), 0, S - 1))
