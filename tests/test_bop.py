import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shelftote import bop
from shelftote.atomic import atomic_dir
from shelftote.catalog import Catalog, apc16_to_bop_symmetries
from shelftote.convert import write_models
from shelftote.errors import InputError
from tests.helpers import tiny_scene


def _write(tmp_path, scenes):
    root = tmp_path / "ds"
    with atomic_dir(root) as tmp:
        for sc in scenes:
            bop.write_scene(tmp / "test" / f"{sc.scene_id:06d}", sc)
        write_models(tmp / "models", Catalog(), sorted({o.obj_id for sc in scenes for o in sc.objects}))
        bop.write_dataset_info(tmp, "tiny", ["test"])
    return root


def test_round_trip(tmp_path):
    scene = tiny_scene()
    root = _write(tmp_path, [scene])
    back = bop.Dataset(root).scene("test", 0)
    assert (back.environment, back.bin_id, back.venue, back.name) == ("shelf", "B", "synthetic", scene.name)
    assert [o.obj_id for o in back.objects] == [22, 8, 29]
    assert back.objects[2].obj_to_world is None and back.objects[0].occlusion == pytest.approx(0.1)
    for a, b in zip(back.frames, scene.frames):
        assert np.allclose(a.cam_to_world, b.cam_to_world, atol=1e-9)
        assert np.allclose(a.intrinsics.K, b.intrinsics.K)
        assert np.array_equal(a.color, b.color)
        assert np.array_equal(a.depth, b.depth)
        assert np.array_equal(a.label, b.label)
        for g in (0, 1):
            assert np.array_equal(a.mask(g), b.mask(g)) and np.array_equal(a.mask(g, False), b.mask(g, False))
    for o, p in zip(back.objects[:2], scene.objects[:2]):
        assert np.allclose(o.obj_to_world, p.obj_to_world, atol=1e-9)


def test_bop_fields_as_the_bop_toolkit_reads_them(tmp_path):
    scene = tiny_scene()
    d = _write(tmp_path, [scene]) / "test" / "000000"
    cam = json.loads((d / "scene_camera.json").read_text())["1"]
    gt = json.loads((d / "scene_gt.json").read_text())["1"]
    fr = scene.frames[1]
    w2c = np.linalg.inv(fr.cam_to_world)
    R_w2c, t_w2c = np.array(cam["cam_R_w2c"]).reshape(3, 3), np.array(cam["cam_t_w2c"])
    assert np.allclose(R_w2c, w2c[:3, :3]) and np.allclose(t_w2c, w2c[:3, 3] * 1000)
    assert cam["depth_scale"] == 0.1
    o2c = w2c @ scene.objects[0].obj_to_world
    assert gt[0]["obj_id"] == 22
    assert np.allclose(np.array(gt[0]["cam_R_m2c"]).reshape(3, 3), o2c[:3, :3])  # row-major
    assert np.allclose(gt[0]["cam_t_m2c"], o2c[:3, 3] * 1000)  # mm
    assert (d / "mask" / "000001_000000.png").is_file() and (d / "mask_visib" / "000001_000001.png").is_file()
    import cv2

    depth_raw = cv2.imread(str(d / "depth" / "000001.png"), cv2.IMREAD_UNCHANGED)
    assert depth_raw.dtype == np.uint16
    # BOP: depth_mm = value * depth_scale
    assert np.allclose(depth_raw * 0.1, fr.depth * 1000, atol=0.051)


def test_models_info(tmp_path):
    root = _write(tmp_path, [tiny_scene()])
    mi = json.loads((root / "models" / "models_info.json").read_text())
    box = mi["22"]  # kleenex_tissue_box, 0.24 x 0.12 x 0.09 m, 180-degree symmetric about each axis
    assert box["size_x"] == pytest.approx(240, abs=0.5) and box["min_x"] == pytest.approx(-120, abs=0.5)
    assert box["diameter"] == pytest.approx(np.sqrt(240 ** 2 + 120 ** 2 + 90 ** 2), abs=0.5)
    assert len(box["symmetries_discrete"]) == 3 and "symmetries_continuous" not in box
    ball = mi["29"]
    assert len(ball["symmetries_continuous"]) == 3


def test_symmetry_conversion_by_hand():
    s = apc16_to_bop_symmetries((90, 0, 360))
    R = [np.array(m).reshape(4, 4)[:3, :3] for m in s["symmetries_discrete"]]
    assert len(R) == 3  # 90, 180, 270 about x
    assert np.allclose(R[0], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    assert s["symmetries_continuous"] == [{"axis": [0.0, 0.0, 1.0], "offset": [0.0, 0.0, 0.0]}]
    with pytest.raises(ValueError):
        apc16_to_bop_symmetries((45, 0, 0))


def test_not_a_dataset(tmp_path):
    with pytest.raises(InputError, match="no dataset_info.json"):
        bop.Dataset(tmp_path)
    (tmp_path / "dataset_info.json").write_text("{bad")
    with pytest.raises(InputError, match="invalid JSON"):
        bop.Dataset(tmp_path)


def test_atomic_dir_leaves_nothing_on_error(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_dir(tmp_path / "out") as tmp:
            (tmp / "half.txt").write_text("x")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_same_input_same_bytes(tmp_path):
    a = _write(tmp_path / "a", [tiny_scene()])
    b = _write(tmp_path / "b", [tiny_scene()])
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.mark.parametrize("content", ["color", "smooth", "noisy", "sparse"])
def test_png_modes_are_lossless(tmp_path, content):
    import cv2

    from shelftote import images

    rng = np.random.default_rng(0)
    img16 = rng.integers(0, 65536, (48, 64), dtype=np.uint16)
    img8 = rng.integers(0, 256, (48, 64), dtype=np.uint8)
    for img in (img16, img8):
        images.write_png(tmp_path / "a.png", img, content)
        assert np.array_equal(cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED), img)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    images.write_color(tmp_path / "c.png", rgb)
    assert np.array_equal(images.read_color(tmp_path / "c.png"), rgb)
    with pytest.raises(TypeError):
        images.encode_png(rgb)


def test_deci_mm_encoding_is_exact_and_saturates():
    from shelftote import images

    raw = np.arange(0, 65536, dtype=np.uint16).reshape(256, 256)
    assert np.array_equal(images.encode_deci_mm(images.decode_deci_mm(raw)), raw)
    odd = np.array([np.nan, np.inf, -np.inf, -0.1, 7.0, 0.00004, 0.00005001], np.float32)
    assert images.encode_deci_mm(odd).tolist() == [0, 65535, 0, 0, 65535, 0, 1]


def test_gt_info_by_bops_definitions():
    """A 100 mm cube 1 m away whose lower 20 rows of pixels are hidden by something 10 cm nearer and whose
    left 10 columns have no depth: bop_toolkit's calc_gt_info counts the hidden part not visible, the
    depthless part visible (bop19), px_count_valid the rendered pixels with depth, boxes w = max - min."""
    import trimesh

    from shelftote.render import ModelRenderer

    m = trimesh.creation.box([100.0] * 3)
    r = ModelRenderer()
    r.add(1, m.vertices, m.faces)
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    t = np.array([0.0, 0, 1000.0])
    depth = r.render(1, np.eye(3), t, K, 640, 480)
    ys, xs = np.nonzero(depth)
    n_all = len(ys)
    y1 = ys.max()
    depth[y1 - 19:y1 + 1][depth[y1 - 19:y1 + 1] > 0] -= 100.0  # hidden behind a nearer surface
    depth[:, xs.min():xs.min() + 10] = 0  # no depth there
    e = bop.gt_info([(1, np.eye(3), t)], K, depth, r)[0]
    hidden = int(np.count_nonzero(depth[y1 - 19:y1 + 1, xs.min() + 10:]))
    assert e["px_count_all"] == n_all
    assert e["px_count_visib"] == n_all - hidden
    assert e["px_count_valid"] == n_all - int(np.count_nonzero(r.render(1, np.eye(3), t, K, 640, 480)[:, xs.min():xs.min() + 10]))
    assert e["visib_fract"] == pytest.approx((n_all - hidden) / n_all)
    assert e["bbox_obj"] == [int(xs.min()), int(ys.min()), int(xs.max() - xs.min()), int(ys.max() - ys.min())]
    # the depthless columns keep their lower rows visible: the visible box spans the whole height
    assert e["bbox_visib"] == e["bbox_obj"]
    # partly outside the image: all counts the whole model (bop renders on a canvas 3 times the image)
    t2 = np.array([560.0, 0, 1000.0])
    e = bop.gt_info([(1, np.eye(3), t2)], K, np.zeros((480, 640)), r)[0]
    Kl = K + [[0, 0, 640], [0, 0, 480], [0, 0, 0]]
    whole = int(np.count_nonzero(r.render(1, np.eye(3), t2, Kl, 1920, 1440)))
    inside = int(np.count_nonzero(r.render(1, np.eye(3), t2, K, 640, 480)))
    assert e["px_count_all"] == whole > inside == e["px_count_visib"]
    assert e["bbox_obj"][0] + e["bbox_obj"][2] > 639


def test_bop_sampling_is_pixel_centres_half_a_pixel_on():
    """ModelRenderer("bop") samples pixel (u, v) at (u + 1/2, v + 1/2), as bop_toolkit's OpenGL renderer does:
    the same image as pixel-centre sampling with the principal point half a pixel up and left."""
    import trimesh

    from shelftote.render import ModelRenderer

    m = trimesh.creation.icosphere(2, 50.0)
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    R, t = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix(), np.array([13.0, -7.0, 600.0])
    renders = {}
    for s in ("bop", "centres"):
        r = ModelRenderer(s)
        r.add(1, m.vertices, m.faces)
        renders[s] = r
    shifted = K.copy()
    shifted[:2, 2] -= 0.5
    a = renders["bop"].render(1, R, t, K, 640, 480)
    assert np.array_equal(a, renders["centres"].render(1, R, t, shifted, 640, 480))
    assert not np.array_equal(a, renders["centres"].render(1, R, t, K, 640, 480))
    with pytest.raises(ValueError, match="sampling"):
        ModelRenderer("opengl")


def test_vsd_depth_equals_bop_toolkits_own_renderer():
    """Where bop_toolkit's vispy renderer runs (SHELFTOTE_BOP_TOOLKIT, vispy and an OpenGL context, e.g.
    EGL_PLATFORM=surfaceless PYOPENGL_PLATFORM=egl): the same silhouette pixel for pixel, depth within 0.01 mm."""
    import os
    import sys

    import trimesh

    from shelftote.render import ModelRenderer

    path = os.environ.get("SHELFTOTE_BOP_TOOLKIT")
    if path and path not in sys.path:
        sys.path.insert(0, path)
    try:
        from bop_toolkit_lib.rendering import renderer_vispy
    except Exception as e:  # noqa: BLE001  (not installed, or no OpenGL context here)
        pytest.skip(f"bop_toolkit's vispy renderer does not run here ({type(e).__name__})")
    import tempfile

    m = trimesh.creation.icosphere(2, 50.0)
    K = np.array([[572.4, 0, 325.3], [0, 573.6, 242.0], [0, 0, 1]])
    R, t = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix(), np.array([13.0, -7.0, 600.0])
    with tempfile.TemporaryDirectory() as tmp:
        ply = f"{tmp}/obj_000001.ply"
        m.export(ply)
        ren = renderer_vispy.RendererVispy(640, 480, mode="depth")
        ren.add_object(1, ply)
        theirs = ren.render_object(1, R, t.reshape(3, 1), K[0, 0], K[1, 1], K[0, 2], K[1, 2])["depth"]
    ours = ModelRenderer("bop")
    ours.add(1, m.vertices, m.faces)
    d = ours.render(1, R, t, K, 640, 480)
    assert np.array_equal(d > 0, theirs > 0)
    assert np.abs(d - theirs)[d > 0].max() < 0.01
