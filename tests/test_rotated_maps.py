"""The rotated network frames shared by the VPG and TossingBot learners: a heightmap pixel, its place in each
rotated input, and the output maps turned back, agree for the square and the rectangular heightmap."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.rotated_maps import RotatedMaps

GEOMETRIES = [(224, 224), (140, 180)]  # VPG's tabletop, TossingBot's bin


@pytest.mark.parametrize("height,width", GEOMETRIES)
def test_frames_hold_every_rotation(height, width):
    F = RotatedMaps(height, width)
    assert F.padded % 16 == 0 and F.padded >= np.hypot(F.h, F.w)
    py, px = F.pad
    assert 0 <= py and 0 <= px and py + F.h <= F.padded and px + F.w <= F.padded


@pytest.mark.parametrize("height,width", GEOMETRIES)
def test_pixel_matches_the_rotated_inputs_and_the_maps_turned_back(height, width):
    pytest.importorskip("torch")
    from shelftote.heightmap import rotations

    F = RotatedMaps(height, width)
    rng = np.random.default_rng(0)
    for r in (0, 3, 8, 13):
        y, x = int(rng.integers(20, height - 20)), int(rng.integers(20, width - 20))
        i, j = F.pixel(r, y, x)
        # a 6 x 6 pixel block raised in the heightmap is under (i, j) in rotation r's input
        hm = np.zeros((height, width), np.float32)
        hm[y - 3:y + 3, x - 3:x + 3] = 0.1
        _, d = F.frame(np.zeros((height, width, 3), np.uint8), hm)
        d = rotations(d)[r]
        assert d[i, j] > 0.5 * d.max(), (r, (y, x), (i, j))
        # a value at (i, j) in rotation r's output comes back at (y, x)
        vals = np.zeros((16, F.padded, F.padded), np.float32)
        vals[r, max(i - 1, 0):i + 2, max(j - 1, 0):j + 2] = 1.0
        back = F.maps(vals)[r]
        assert back.shape == (height, width)
        yy, xx = np.unravel_index(int(np.argmax(back)), back.shape)
        assert abs(yy - y) <= 3 and abs(xx - x) <= 3, (r, (y, x), (yy, xx))


def test_frame_normalizes_colour_and_heights():
    F = RotatedMaps(140, 180)
    c, d = F.frame(np.full((140, 180, 3), 255, np.uint8), np.full((140, 180), 0.04, np.float32))
    py, px = F.pad
    assert c.shape == (F.padded, F.padded, 3) and d.shape == (F.padded, F.padded)
    np.testing.assert_allclose(c[py + 5, px + 5], (1.0 - np.array([0.485, 0.456, 0.406])) / [0.229, 0.224, 0.225],
                               rtol=1e-6)
    assert d[py + 5, px + 5] == pytest.approx(1.0) and d[0, 0] == pytest.approx(-1 / 3)  # (h - 0.01) / 0.03
