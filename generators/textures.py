"""Procedural product textures: a colour scheme from the product's name, a pattern, and the printed name, so that
generated objects are visually distinct (pure: name -> image)."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np


def _rng(name: str) -> np.random.Generator:
    return np.random.default_rng(int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little"))


def product_texture(name: str, size: int = 512) -> np.ndarray:
    """size x size x 3 uint8 RGB: background colour, stripes or dots, a label band with the product's name."""
    rng = _rng(name)
    hsv = np.array([[[rng.integers(0, 180), rng.integers(120, 255), rng.integers(120, 240)]]], np.uint8)
    base = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(int)
    accent = 255 - base
    img = np.empty((size, size, 3), np.uint8)
    img[:] = base
    kind = rng.integers(0, 3)
    if kind == 0:  # stripes
        w = int(rng.integers(16, 48))
        for x in range(0, size, 2 * w):
            img[:, x:x + w] = (0.7 * base + 0.3 * accent).astype(np.uint8)
    elif kind == 1:  # dots
        r = int(rng.integers(6, 16))
        for y in range(r, size, 4 * r):
            for x in range(r + (y // (4 * r)) % 2 * 2 * r, size, 4 * r):
                cv2.circle(img, (x, y), r, tuple(int(c) for c in accent), -1, cv2.LINE_AA)
    else:  # diagonal gradient
        g = np.linspace(0, 1, size)
        mix = (g[:, None] + g[None, :]) / 2
        img[:] = (base[None, None] * (1 - 0.5 * mix[..., None]) + accent[None, None] * 0.5 * mix[..., None]).astype(np.uint8)
    band = size // 4
    y0 = int(rng.integers(size // 8, size - band - size // 8))
    img[y0:y0 + band] = 245
    words = name.replace("_", " ").upper().split()
    lines = [" ".join(words[i:i + 2]) for i in range(0, len(words), 2)][:2]
    for k, line in enumerate(lines):
        scale = 0.9
        (tw, th), _ = cv2.getTextSize(line, cv2.FONT_HERSHEY_DUPLEX, scale, 2)
        scale *= min(1.0, (size - 20) / max(tw, 1))
        (tw, th), _ = cv2.getTextSize(line, cv2.FONT_HERSHEY_DUPLEX, scale, 2)
        y = y0 + (k + 1) * band // (len(lines) + 1) + th // 2
        cv2.putText(img, line, ((size - tw) // 2, y), cv2.FONT_HERSHEY_DUPLEX, scale,
                    tuple(int(c) for c in base // 2), 2, cv2.LINE_AA)
    return img
