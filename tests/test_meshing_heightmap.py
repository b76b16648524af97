import numpy as np
import pytest

from shelftote import arc2017
from shelftote.camera import Intrinsics
from shelftote.heightmap import HeightmapSpec, foreground_mask, heightmap, rotations
from shelftote.meshing import read_scan, scan_mesh
from shelftote.transforms import make


def test_scan_mesh_is_watertight_and_close(models_dir):
    from scipy.spatial import cKDTree

    path = models_dir / "objects" / "rawlings_baseball.ply"
    mesh = scan_mesh(path)
    assert mesh.is_watertight
    pts, _ = read_scan(path)
    import trimesh

    surface, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    d, _ = cKDTree(surface).query(pts[::20])
    assert np.median(d) < 0.003  # within 3 mm of the scan
    again = scan_mesh(path)  # cached
    assert np.allclose(again.vertices, mesh.vertices, atol=1e-6)


def _flat_view(depth_value, bg_value, intr, size=(20, 20)):
    h, w = size
    cam_to_world = make(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.0])  # looking straight down from 1 m
    return {"color": np.full((h, w, 3), 200, np.uint8), "depth_m": np.full((h, w), depth_value, np.float32),
            "bg_color": np.full((h, w, 3), 200, np.uint8), "bg_depth_m": np.full((h, w), bg_value, np.float32),
            "intrinsics": intr, "cam_to_world": cam_to_world}


def test_heightmap_by_hand():
    # camera 1 m above the origin looking down; floor (background) at 1 m depth, a 10x10 px block at 0.9 m
    intr = Intrinsics(100.0, 100.0, 9.5, 9.5, 20, 20)
    v = _flat_view(1.0, 1.0, intr)
    v["depth_m"][5:15, 5:15] = 0.9
    spec = HeightmapSpec(origin=(-0.05, -0.05, 0.0), nx=50, ny=50, pixel_m=0.002, pad_rows=0, pad_cols=0,
                         min_component_px=1)
    color, h = heightmap([v], spec)
    assert h.shape == (50, 50)
    assert h.max() == pytest.approx(0.1, abs=1e-6)
    assert np.all(h[h > 0] == pytest.approx(0.1, abs=1e-6))
    # block of 10 px at 0.9 m with f = 100 spans 0.09 m: about 0.09 / 0.002 = 45 grid px across (sparse)
    ys, xs = np.nonzero(h > 0)
    assert 40 <= xs.max() - xs.min() + 1 <= 46
    # 30 cm cap
    v["depth_m"][5:15, 5:15] = 0.5
    _, h = heightmap([v], spec)
    assert h.max() == pytest.approx(0.3)


def test_foreground_by_color_or_depth():
    c = np.zeros((1, 3, 3), np.uint8)
    bg = c.copy()
    c[0, 0, 1] = 77  # 0.302 > 0.3
    c[0, 1, 2] = 76  # 0.298 < 0.3
    d = np.array([[1.0, 1.0, 0.97]], np.float32)
    bgd = np.ones((1, 3), np.float32)
    assert foreground_mask(c, d, bg, bgd).tolist() == [[True, False, True]]


def test_rotations():
    img = np.zeros((5, 5), np.uint8)
    img[2, 4] = 1
    r = rotations(img, 4)
    assert r.shape == (4, 5, 5)
    assert r[1][0, 2] == 1  # 90 degrees counter-clockwise: right -> top
    assert r[2][2, 0] == 1


def test_real_capture_heightmap(tmp_path):
    from tests.conftest import shared_path

    d = shared_path("arc2017", "parallel-jaw-demo")
    views, bin_pos = arc2017.read_capture(d)
    color, h = heightmap(views, HeightmapSpec.arc2017(bin_pos))
    assert h.shape == (224, 320) and color.shape == (224, 320, 3)
    obj = h[h > 0]
    # objects (flashlight, whisk, scissors) stand out: a few % of the bin, 2-10 cm above the bin origin
    assert 0.01 < (h > 0).mean() < 0.10
    assert 0.02 < np.median(obj) < 0.10 and obj.max() <= 0.3
    # padding is empty as in the original (12 rows, 10 columns)
    assert h[:12].max() == 0 and h[:, :10].max() == 0
    import subprocess, sys

    out = tmp_path / "hm"
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "heightmap", str(d), str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    import cv2

    dep = cv2.imread(str(out / "heightmap.depth.png"), cv2.IMREAD_UNCHANGED)
    assert dep.dtype == np.uint16 and dep.shape == (224, 320)
    prev = cv2.imread(str(out / "heightmap.preview.png"))
    assert prev.shape == (224, 640, 3) and prev[:, 320:].std() > 5
    assert np.allclose(dep / 10000.0, h, atol=6e-5)


def test_bad_capture(tmp_path):
    from shelftote.errors import InputError

    (tmp_path / "camera-0.pose.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(InputError, match="expected 16 numbers"):
        arc2017.read_pose(tmp_path / "camera-0.pose.txt")
    with pytest.raises(InputError, match="no input-K.color.png"):
        arc2017.read_capture(tmp_path)


def _getheightmap_port(views, bin_pos):
    """getHeightmap.m line by line, one point at a time (MATLAB's column-major pixel order, 1-based pixel
    coordinates, round half away from zero, later assignments overwrite earlier ones): an independent check of
    shelftote.heightmap's vectorised default rule."""
    from scipy import ndimage

    def mround(x):
        return np.sign(x) * np.floor(abs(x) + 0.5)

    ox, oy, oz = bin_pos[0] - 0.3, bin_pos[1] - 0.2, bin_pos[2]
    color = np.zeros((200, 300, 3), np.uint8)
    maps, missing = [], []
    for v in views:
        c = v["color"].astype(np.float64) / 255
        bgc = v["bg_color"].astype(np.float64) / 255
        d, bgd = v["depth_m"].astype(np.float64), v["bg_depth_m"].astype(np.float64)
        fg = ~((np.abs(c - bgc) < 0.3).sum(axis=2) == 3) | ((bgd != 0) & (np.abs(d - bgd) > 0.02))
        K, T = v["intrinsics"], v["cam_to_world"]
        hm = np.zeros((200, 300))
        mhm = np.zeros((200, 300))
        for col in range(640):  # column-major: rows fastest
            for row in range(480):
                for depth, is_bg in ((d[row, col], False), (bgd[row, col], True)):
                    if is_bg and not (d[row, col] == 0 and bgd[row, col] > 0):
                        continue
                    p = T[:3, :3] @ [(col + 1 - K.cx) * depth / K.fx, (row + 1 - K.cy) * depth / K.fy, depth] + T[:3, 3]
                    gx, gy, gz = mround((p[0] - ox) / 0.002), mround((p[1] - oy) / 0.002), p[2] - oz
                    if not (0 < gx <= 300 and 0 < gy <= 200):
                        continue
                    if is_bg:
                        mhm[int(gy) - 1, int(gx) - 1] = 1
                        continue
                    color[int(gy) - 1, int(gx) - 1] = v["color"][row, col]
                    if gz > 0 and fg[row, col] and depth != 0:
                        hm[int(gy) - 1, int(gx) - 1] = gz
        for m in (hm, mhm):
            lab, n = ndimage.label(m > 0, structure=np.ones((3, 3)))
            small = np.bincount(lab.ravel()) < 50
            small[0] = False
            m[small[lab]] = 0
        maps.append(hm)
        missing.append(mhm)
    h = np.minimum(np.maximum(maps[0], maps[1]), 0.3)
    return np.pad(np.flipud(color), ((12, 12), (10, 10), (0, 0))), np.pad(np.flipud(h), ((12, 12), (10, 10)))


def test_default_rule_is_getheightmap_m_exactly():
    """On the real two-camera demo capture, the default heightmap equals the line-by-line port of the original
    (heights to float32, colors exactly); the order-free variant differs where the original's rules matter."""
    from tests.conftest import shared_path

    views, bin_pos = arc2017.read_capture(shared_path("arc2017", "parallel-jaw-demo"))
    want_c, want_h = _getheightmap_port(views, bin_pos)
    color, h = heightmap(views, HeightmapSpec.arc2017(bin_pos))
    assert np.array_equal(color, want_c)
    assert np.array_equal(h, want_h.astype(np.float32))
    c2, h2 = heightmap(views, HeightmapSpec.arc2017(bin_pos), rule="highest")
    assert ((h2 > 0) != (h > 0)).sum() > 100 and (c2 != color).any()


def test_capture_depth_is_decoded_in_double_as_getHeightmap_does():
    from shelftote import arc2017, images
    from tests.conftest import shared_path

    d = shared_path("arc2017", "parallel-jaw-demo")
    views, _ = arc2017.read_capture(d)
    raw = images.read_uint16(d / "input-0.depth.png")
    assert views[0]["depth_m"].dtype == np.float64
    assert np.array_equal(views[0]["depth_m"], raw.astype(np.float64) / 10000.0)
