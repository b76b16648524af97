"""The registered RealSense depth (generators/sensor.register_depth) and the realism statistics."""

from pathlib import Path

import numpy as np
import pytest

from generators.cameras import DEPTH_TO_COLOR, REALSENSE, REALSENSE_DEPTH
from generators.realism import color_distance, edge_dropout, luminance, missing_fraction, valid_runs
from generators.sensor import SensorConfig, apply_depth_model, register_depth, sigma_z

SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "apc2016" / "sample" / "scene-0000"


def plane_depth(intr, n, d):
    """Depth image of the plane n . p = d (camera frame, OpenCV axes) seen by a camera with `intr`."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float64)
    ray = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=2)
    return d / (ray @ n)


def test_a_depth_pixel_lands_where_the_depth_to_color_transform_puts_it():
    depth = np.zeros((480, 640), np.float32)
    u, v, z = 400, 100, 0.6
    depth[v, u] = z
    out = register_depth(depth, REALSENSE_DEPTH, DEPTH_TO_COLOR, REALSENSE)
    p = np.array([(u - REALSENSE_DEPTH.cx) / REALSENSE_DEPTH.fx * z, (v - REALSENSE_DEPTH.cy) / REALSENSE_DEPTH.fy * z, z, 1])
    q = DEPTH_TO_COLOR @ p
    uc, vc = (REALSENSE.K @ q[:3])[:2] / q[2]
    assert np.count_nonzero(out) == 1
    assert out[int(round(vc)), int(round(uc))] == pytest.approx(q[2], abs=1e-6)
    # the 2.6 cm baseline moves a point at 0.6 m by about 615 * 0.0257 / 0.6 = 26 px
    assert abs(uc - (REALSENSE.cx + (u - REALSENSE_DEPTH.cx) * REALSENSE.fx / REALSENSE_DEPTH.fx) - 26) < 3


def test_a_registered_plane_matches_the_analytic_plane_within_the_noise():
    n = np.array([0.2, -0.1, 1.0])
    n /= np.linalg.norm(n)
    d = 0.7
    depth_d = plane_depth(REALSENSE_DEPTH, n, d).astype(np.float32)
    # the same plane in the color camera's frame: points p_c = R p_d + t, so n_c = R n, d_c = d + n_c . t
    R, t = DEPTH_TO_COLOR[:3, :3], DEPTH_TO_COLOR[:3, 3]
    truth = plane_depth(REALSENSE, R @ n, d + (R @ n) @ t)
    clean = register_depth(depth_d, REALSENSE_DEPTH, DEPTH_TO_COLOR, REALSENSE)
    valid = clean > 0
    # the coarser depth camera leaves a grid of holes: about 1 - (478 / 615)^2 of the pixels, none filled
    assert 0.3 < 1 - valid.mean() < 0.5
    assert np.abs(clean[valid] - truth[valid]).max() < 1e-3  # a point lands within half a pixel of its own
    rng = np.random.default_rng(0)
    noisy_d = apply_depth_model(depth_d, REALSENSE_DEPTH, None, rng, SensorConfig(missing_depth=False))
    noisy = register_depth(noisy_d, REALSENSE_DEPTH, DEPTH_TO_COLOR, REALSENSE)
    ok = noisy > 0
    err = (noisy[ok] - truth[ok]) / sigma_z(truth[ok])
    assert abs(err.mean()) < 0.1 and 0.85 < err.std() < 1.15  # the noise model's sigma, unchanged


def test_nearest_surface_wins_and_no_hole_is_filled():
    depth = np.zeros((480, 640), np.float32)
    depth[200:260, 300:340] = 0.5  # a near patch in front of ...
    far = np.zeros_like(depth)
    far[:, :] = 1.0  # ... a far wall
    both = np.where(depth > 0, depth, far)
    out = register_depth(both, REALSENSE_DEPTH, DEPTH_TO_COLOR, REALSENSE)
    near_only = register_depth(depth, REALSENSE_DEPTH, DEPTH_TO_COLOR, REALSENSE)
    m = near_only > 0
    assert np.all(out[m] == near_only[m])  # where the patch lands, the patch wins over the wall
    assert np.all(np.abs(out[(out > 0) & ~m] - 1.0) < 0.01)  # the wall elsewhere
    # no hole filling: each of the 2,400 patch pixels lands on one color pixel, more of which lie between them
    assert np.count_nonzero(m) <= 2400
    ys, xs = np.nonzero(m)
    assert (np.ptp(ys) + 1) * (np.ptp(xs) + 1) > 1.4 * np.count_nonzero(m)


def test_realism_statistics_on_hand_made_images():
    d = np.zeros((2, 10), np.float32)
    d[0, [0, 1, 2, 5, 6, 9]] = 1.0
    d[1, 3:8] = 1.0
    assert sorted(valid_runs(d).tolist()) == [1, 2, 3, 5]
    assert missing_fraction(d) == pytest.approx(9 / 20)
    step = np.ones((50, 50), np.float32)
    step[:, 25:] = 2.0
    assert edge_dropout(step) == 0.0
    holed = step.copy()
    holed[:, 24:26] = 0.0
    # band: the columns c whose window [c - 3, c + 3] holds a valid 1 (c - 3 <= 23) and a valid 2 (c + 3 >= 26),
    # 23..26; columns 24 and 25 of them are empty
    assert edge_dropout(holed) == 0.5
    assert np.isnan(edge_dropout(np.ones((20, 20), np.float32)))
    a = np.full((10, 10, 3), 100, np.uint8)
    m = np.ones((10, 10), bool)
    assert color_distance(a, m, a, m) == 0.0
    assert color_distance(a, m, a + 10, m) == pytest.approx(10.0)


def test_the_sample_bin_generated_from_the_sample_viewpoint_misses_as_much_depth_as_the_real_frame():
    from tests.helpers import skip_without_vulkan

    skip_without_vulkan()
    if not SAMPLE.is_dir():
        pytest.skip("no shared sample scene")
    from shelftote.apc2016 import parse_cam_info
    from shelftote.catalog import Catalog
    from shelftote.images import read_depth_apc2016
    from generators.shelf_scene import load_assets, render_scene, sample_layout

    info = parse_cam_info(SAMPLE / "cam.info.txt")
    cat = Catalog()
    ids = tuple(cat.id_of(n) for n in info.objects)
    for view in (0, 7):
        pose = np.linalg.inv(info.bin_to_world) @ info.cam_to_world[view]
        layout = sample_layout(0, 21, "shelf", "4-5", cat, bin_id=info.bin_id, obj_ids=ids)
        sc = render_scene(layout, 0, 21, cat, load_assets(list(ids), cat, False), SensorConfig(), views=[pose])
        real = read_depth_apc2016(SAMPLE / f"frame-{view:06d}.depth.png")
        assert abs(missing_fraction(sc.frames[0].depth) - missing_fraction(real)) < 0.05, view
        assert abs(np.median(valid_runs(sc.frames[0].depth)) - np.median(valid_runs(real))) <= 1
        # the color camera's exposure met the scene's target, drawn around the real frames' exposure
        exposure = sc.extra["color_exposure"]
        assert abs(luminance(sc.frames[0].color) - exposure["target_luminance"]) < 1.0
        assert abs(np.log(exposure["target_luminance"] / SensorConfig().exposure_target)) < 0.4


def test_exposure_gain_meets_its_target():
    from generators.sensor import expose, exposure_gain, exposure_lut

    assert np.array_equal(exposure_lut(1.0), np.arange(256))
    lut = exposure_lut(2.0)
    assert lut[0] == 0 and lut[255] == 255 and np.all(np.diff(lut.astype(int)) >= 0) and lut[100] > 100
    rng = np.random.default_rng(0)
    img = rng.integers(0, 200, (60, 80, 3)).astype(np.uint8)
    for target in (40.0, 99.1, 180.0):
        g = exposure_gain([img, img[::-1]], target)
        assert abs(luminance(expose(img, g)) - target) < 0.5, (target, g)
    assert exposure_gain([img], luminance(img)) == pytest.approx(1.0, abs=0.01)


def test_bin_textures_follow_their_scans():
    """A floor scanned red on one side and blue on the other renders so, from above, under neutral light
    (the texture's orientation from scan points to the rendered surface)."""
    from tests.helpers import skip_without_vulkan

    skip_without_vulkan()
    import sapien

    from generators import bins
    from generators.cameras import look_at
    from generators.pictures import add_camera, convert_pictures, fetch_pictures, set_view
    from generators.assets import face_asset

    d, w, h = bins.BIN_SIZE_M["B"]
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0, d, 4000), rng.uniform(-w / 2, w / 2, 4000), np.zeros(4000)]
    red = (pts[:, 1] < 0) & (pts[:, 0] < d / 2)  # one quadrant red, the rest blue
    cols = np.where(red[:, None], [200, 30, 30], [30, 30, 200])
    floor = {b.name: b for b in bins.scan_colors(bins.shelf_bin_boxes("B"), pts, cols, "shelf", "B")}["floor"]
    assert floor.texture is not None
    tex = floor.texture.astype(int)  # rows along x, columns along y
    assert tex[2, 2, 0] > 150 and tex[-3, -3, 2] > 150
    scene = sapien.Scene()
    scene.set_ambient_light([1, 1, 1])
    b = scene.create_actor_builder()
    b.add_visual_from_file(str(face_asset(floor)), pose=sapien.Pose(-np.asarray(floor.center)))
    b.build_static(name="floor").set_pose(sapien.Pose(floor.center))
    cam = add_camera(scene, "c", REALSENSE)
    T = look_at(np.array([d / 2, 0, 0.6]), np.array([d / 2, 0, 0]), up=np.array([1.0, 0, 0]))
    set_view(cam, T)
    scene.update_render()
    cam.take_picture()
    pic = convert_pictures(fetch_pictures(cam))
    K = REALSENSE.K
    for x, y, want in ((d / 4, -w / 4, 0), (d / 4, w / 4, 2), (3 * d / 4, -w / 4, 2)):
        q = np.linalg.inv(T) @ np.array([x, y, 0.0005, 1])
        u, v = (K @ q[:3])[:2] / q[2]
        px = pic["color"][int(round(v)), int(round(u))].astype(int)
        assert px[want] > 150 and px[2 - want] < 80, (x, y, px)


def test_bin_walls_take_their_scans_colors():
    from generators import bins

    d, w, h = bins.BIN_SIZE_M["B"]
    rng = np.random.default_rng(0)
    floor = np.c_[rng.uniform(0, d, 500), rng.uniform(-w / 2, w / 2, 500), np.zeros(500)]
    left = np.c_[rng.uniform(0, d, 500), np.full(500, -w / 2), rng.uniform(0.02, h, 500)]
    cols = np.r_[np.tile([130, 116, 104], (500, 1)), np.tile([105, 85, 65], (500, 1))]
    out = {b.name: b for b in bins.scan_colors(bins.shelf_bin_boxes("B"), np.r_[floor, left], cols, "shelf", "B")}
    assert np.allclose(np.array(out["floor"].color[:3]) * 255, [130, 116, 104])
    assert np.allclose(np.array(out["left"].color[:3]) * 255, [105, 85, 65])
    default = {b.name: b for b in bins.shelf_bin_boxes("B")}
    assert out["top"].color == default["top"].color and out["pad-left"].surface == "foam"  # no scan points there


def test_scans_are_the_default_where_they_are(tmp_path, monkeypatch):
    from generators.shelftote_gen import MINIBENCH, GenConfig, models_folder

    monkeypatch.setenv("SHELFTOTE_DATA", str(tmp_path))
    assert models_folder(GenConfig()) is None  # nothing downloaded: stand-ins
    (tmp_path / "apc2016-models" / "objects").mkdir(parents=True)
    assert models_folder(GenConfig()) == tmp_path / "apc2016-models"
    assert models_folder(GenConfig(models_dir="/x")) == Path("/x")
    assert models_folder(GenConfig(use_scans=False)) is None and models_folder(MINIBENCH) is None


def test_scanned_objects_render_with_their_scans_colors():
    """Under neutral light (ambient 1, no other light), the rendered pixels of a scanned product are within 10
    levels of the colors of the scan points nearest to the surface they show, on average and pixel by pixel
    (the median pixel within 5 levels over the views: the texture carries the scan's detail, which one flat
    color per mesh face does not)."""
    from tests.helpers import skip_without_vulkan

    skip_without_vulkan()
    models = SAMPLE.parents[1] / "models"
    if not (models / "objects").is_dir():
        pytest.skip("no shared scans")
    import sapien
    from scipy.spatial import cKDTree

    from generators.assets import object_asset
    from generators.cameras import look_at
    from generators.pictures import add_camera, convert_pictures, fetch_pictures, set_view
    from shelftote.catalog import Catalog
    from shelftote.meshing import read_scan

    cat = Catalog(models)
    per_pixel = []
    for name in ("crayola_24_ct", "fiskars_scissors_red", "womens_knit_gloves"):
        obj = cat.by_name(name)
        asset = object_asset(obj, use_scan=True)
        assert asset.source == "scan"
        scene = sapien.Scene()
        scene.set_ambient_light([1, 1, 1])
        b = scene.create_actor_builder()
        b.add_visual_from_file(str(asset.visual_path))
        e = b.build_static(name="o")
        cam = add_camera(scene, "c", REALSENSE)
        pts, cols = read_scan(obj.model_path)
        tree, cols = cKDTree(pts), np.asarray(cols)[:, :3].astype(np.float64)
        centre = asset.vertices.mean(axis=0)
        for eye in ([0.4, 0, 0.25], [-0.4, 0.1, 0.25]):
            T = look_at(centre + np.array(eye), centre)
            set_view(cam, T)
            scene.update_render()
            cam.take_picture()
            pic = convert_pictures(fetch_pictures(cam))
            v, u = np.nonzero((pic["seg"] == e.per_scene_id) & (pic["depth"] > 0))
            z = pic["depth"][v, u]
            P = np.stack([(u - REALSENSE.cx) / REALSENSE.fx * z, (v - REALSENSE.cy) / REALSENSE.fy * z, z, np.ones_like(z)])
            dist, idx = tree.query((T @ P)[:3].T, distance_upper_bound=0.005)
            ok = np.isfinite(dist)
            assert ok.mean() > 0.9
            rendered, scanned = pic["color"][v, u][ok].mean(axis=0), cols[idx[ok]].mean(axis=0)
            assert np.abs(rendered - scanned).max() < 10, (name, rendered, scanned)
            per_pixel.append(np.median(np.abs(pic["color"][v, u][ok].astype(float) - cols[idx[ok]]).mean(axis=1)))
    assert np.mean(per_pixel) < 5.0, per_pixel
