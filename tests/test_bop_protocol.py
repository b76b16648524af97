"""The BOP 2019 errors and protocol: hand-worked cases, and, where bop_toolkit_lib is importable
(SHELFTOTE_BOP_TOOLKIT = a folder holding it), bop_toolkit's own functions on the same inputs."""

import json
import os
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eval import pose, pose_scoring
from eval.pose_scoring import BopView
from shelftote.predictions import PoseRows
from shelftote.render import ModelRenderer


def _bop_toolkit():
    path = os.environ.get("SHELFTOTE_BOP_TOOLKIT")
    if path and path not in sys.path:
        sys.path.insert(0, path)
    try:
        from bop_toolkit_lib import misc, pose_error, pose_matching, score  # noqa: F401
    except ImportError:
        pytest.skip("bop_toolkit_lib is not importable (set SHELFTOTE_BOP_TOOLKIT to a folder holding it)")
    return misc, pose_error, pose_matching, score


def _box(size_mm=100.0):
    import trimesh

    m = trimesh.creation.box([size_mm] * 3)
    return np.asarray(m.vertices), np.asarray(m.faces)


K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])


def test_vsd_by_hand():
    """A 100 mm cube 1 m in front of the camera, the test depth its own rendering. The estimate 30 mm behind it
    is hidden by the depth test but covers the GT's visible surface, so the two visible surfaces coincide and
    every pixel is 30 mm off: 30 / diameter (173.2 mm) = 0.173 of it; the step cost is 1 for tau <= 0.173."""
    v, f = _box()
    r = ModelRenderer()
    r.add(1, v, f)
    I = np.eye(3)
    t = np.array([0.0, 0.0, 1000.0])
    depth = r.render(1, I, t, K, 640, 480)
    assert depth[240, 320] == pytest.approx(950.0, abs=1e-3)  # the front face
    diam = float(np.linalg.norm([100, 100, 100]))
    render = lambda R, tt: r.render(1, R, tt, K, 640, 480)  # noqa: E731
    taus = pose.VSD_TAUS
    assert pose.vsd(I, t, I, t, depth, K, 15.0, taus, True, diam, render) == [0.0] * 10
    e = pose.vsd(I, t + [0, 0, 30], I, t, depth, K, 15.0, taus, True, diam, render)
    ratio = 30 / diam
    for tau, err in zip(taus, e):
        # the back-shifted cube looks smaller: where only the GT covers, the cost is 1 as well
        assert err == pytest.approx(1.0) if tau <= ratio else 0 < err < 0.2
    far = pose.vsd(I, t + [500, 0, 0], I, t, depth, K, 15.0, taus, True, diam, render)
    assert far == [1.0] * 10  # disjoint surfaces


def test_protocol_by_hand():
    """One image, two instances of object 1 (visible 90 % and 5 %): one target (inst_count 1, the 5 % one is
    no target). Estimates of scores 0.9 (on the hidden instance) and 0.8 (on the visible one): only the top
    inst_count = 1 estimate is evaluated, its only match would be the hidden instance, which is not valid: recall
    0. With the scores swapped: 1."""
    v, f = _box()
    info = {1: {"diameter": float(np.linalg.norm([100, 100, 100]))}}
    I = np.eye(3)
    ta, tb = np.array([0.0, 0, 1000]), np.array([300.0, 0, 1000])
    view = BopView(0, 0, K, 640, [(1, I, ta, 0.9), (1, I, tb, 0.05)])
    pts = {1: v}

    def est(scores):
        return PoseRows(np.zeros(2, int), np.zeros(2, int), np.ones(2, int), np.array(scores), np.stack([I, I]),
                        np.stack([tb, ta]) / 1000.0, np.full(2, -1.0), np.arange(2))

    assert pose_scoring.bop_targets([view]) == {(0, 0): {1: 1}}
    rec = pose_scoring.bop_errors([view], est([0.9, 0.8]), pts, info, kinds=("mssd",))
    assert len(rec) == 1 and rec[0].est_row == 0
    s = pose_scoring.bop_scores([view], rec, info)
    assert s["ar_mssd"] == 0.0 and s["n_targets"] == 1
    s = pose_scoring.bop_scores([view], pose_scoring.bop_errors([view], est([0.5, 0.8]), pts, info,
                                                                kinds=("mssd",)), info)
    assert s["ar_mssd"] == 1.0
    assert np.isnan(s["ar"]) and s["ar_of"] == ["mssd"]  # AR needs all three


def _pairs(rng, n=6):
    for _ in range(n):
        Rg = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        Re = Rg @ Rotation.from_rotvec(rng.normal(0, 0.2, 3)).as_matrix()
        tg = np.array([0.0, 0, 900]) + rng.normal(0, 30, 3)
        yield Re, tg + rng.normal(0, 15, 3), Rg, tg


def test_pair_errors_equal_bop_toolkits():
    """Per pair, ADD, ADD-S, MSSD, MSPD, VSD against bop_toolkit's functions (VSD with our depth renderer behind
    its renderer interface), on a model of thousands of vertices with discrete and continuous symmetries."""
    misc, pose_error, _, _ = _bop_toolkit()
    import trimesh

    cyl = trimesh.creation.cylinder(radius=40.0, height=150.0, sections=64)
    v, f = trimesh.remesh.subdivide_to_size(cyl.vertices, cyl.faces, max_edge=6.0)
    assert len(v) > 2000
    r = ModelRenderer()
    r.add(1, v, f)

    class Ren:
        def render_object(self, obj_id, R, t, fx, fy, cx, cy):
            Kr = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
            return {"depth": r.render(obj_id, R, np.asarray(t).ravel(), Kr, 640, 480)}

    infos = [{"diameter": 170.0, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}],
              "symmetries_discrete": [np.diag([1, -1, -1, 1.0]).ravel().tolist()]},
             {"diameter": 170.0, "symmetries_discrete": [np.diag([-1, -1, 1, 1.0]).ravel().tolist()]}]
    rng = np.random.default_rng(0)
    for info in infos:
        ours, theirs = pose.symmetry_transformations(info), misc.get_symmetry_transformations(info, 0.01)
        assert len(ours) == len(theirs)
        assert all(np.allclose(a["R"], b["R"]) and np.allclose(a["t"], b["t"]) for a, b in zip(ours, theirs))
        c = pose_scoring._PoseCache(v, ours)
        for Re, te_, Rg, tg in _pairs(rng):
            col = lambda x: np.asarray(x).reshape(3, 1)  # noqa: E731
            assert c.add(Re, te_, Rg, tg) == pytest.approx(pose_error.add(Re, col(te_), Rg, col(tg), v), rel=1e-3)
            assert c.adi(Re, te_, Rg, tg) == pytest.approx(pose_error.adi(Re, col(te_), Rg, col(tg), v), rel=1e-3)
            assert c.mssd(Re, te_, Rg, tg) == pytest.approx(pose_error.mssd(Re, col(te_), Rg, col(tg), v, theirs),
                                                            rel=1e-3)
            assert c.mspd(Re, te_, Rg, tg, K) == pytest.approx(
                pose_error.mspd(Re, col(te_), Rg, col(tg), K, v, theirs), rel=1e-3)
            depth = Ren().render_object(1, Rg, tg, 600, 600, 319.5, 239.5)["depth"]
            depth[200:260] = 0  # a band without depth (bop19 counts it visible)
            depth[300:] *= 0.95  # something in front of the lower part
            ours_vsd = pose.vsd(Re, te_, Rg, tg, depth, K, 15.0, pose.VSD_TAUS, True, 170.0,
                                lambda R, t: r.render(1, R, t, K, 640, 480))
            their_vsd = pose_error.vsd(Re, col(te_), Rg, col(tg), depth, K, 15.0, list(pose.VSD_TAUS), True, 170.0,
                                       Ren(), 1)
            assert np.allclose(ours_vsd, their_vsd, rtol=1e-3, atol=1e-6)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from tests.helpers import skip_without_vulkan

    skip_without_vulkan()
    import subprocess

    out = tmp_path_factory.mktemp("bopgen") / "gen"
    subprocess.run([sys.executable, "-m", "generators.cli", "run", "shelftote", "--scenes", "2", "--seed", "5",
                    "--out", str(out)], check=True, capture_output=True)
    return out


def test_ar_equals_bop_toolkit_procedure_on_a_generated_dataset(generated):
    """AR of `shelftote eval --task pose` (per view) against bop_toolkit's own matching and scoring
    (pose_matching.match_poses_scene, score.calc_localization_scores) on errors from its error functions, the
    procedure of eval_calc_errors.py / eval_calc_scores.py, on a generated dataset; within 0.005."""
    misc, pose_error, pose_matching, score = _bop_toolkit()
    from tests.bop_reference import reference_ar

    ours, ref = reference_ar(generated, misc, pose_error, pose_matching, score)
    for k in ("ar_vsd", "ar_mssd", "ar_mspd", "ar"):
        assert ours[k] == pytest.approx(ref[k], abs=1e-4), (k, ours[k], ref[k])


def test_ar_equals_bop_toolkit_with_its_own_renderer(generated):
    """The same with bop_toolkit's own vispy renderer in its VSD (where it runs: vispy and an OpenGL context,
    e.g. EGL_PLATFORM=surfaceless PYOPENGL_PLATFORM=egl): AR within 1e-4, as eval_bop19_pose.py run on our files
    would give."""
    misc, pose_error, pose_matching, score = _bop_toolkit()
    try:
        from bop_toolkit_lib.rendering import renderer_vispy
    except Exception as e:  # noqa: BLE001  (vispy missing, or no OpenGL context)
        pytest.skip(f"bop_toolkit's vispy renderer does not run here ({type(e).__name__})")
    from tests.bop_reference import reference_ar

    ours, ref = reference_ar(generated, misc, pose_error, pose_matching, score,
                             renderer=lambda w, h: renderer_vispy.RendererVispy(w, h, mode="depth"))
    for k in ("ar_vsd", "ar_mssd", "ar_mspd", "ar"):
        assert ours[k] == pytest.approx(ref[k], abs=1e-4), (k, ours[k], ref[k])


def test_scene_gt_info_equals_calc_gt_info(generated):
    """The generated dataset's scene_gt_info.json against calc_gt_info.py's computation with bop_toolkit's own
    functions (visibility, depth_im_to_dist_im_fast, calc_2d_bbox) on its rendering: boxes exactly, counts
    within 1 %."""
    misc, _, _, _ = _bop_toolkit()
    from bop_toolkit_lib import inout, visibility

    from shelftote.bop import model_renderer

    ren = model_renderer(generated / "models")
    d = generated / "test" / "000000"
    scene_gt = inout.load_scene_gt(str(d / "scene_gt.json"))
    scene_cam = inout.load_scene_camera(str(d / "scene_camera.json"))
    ours = json.loads((d / "scene_gt_info.json").read_text())
    for im_id in sorted(scene_gt)[:6]:
        depth = inout.load_depth(str(d / "depth" / f"{im_id:06d}.png")) * scene_cam[im_id]["depth_scale"]
        K = scene_cam[im_id]["cam_K"]
        H, W = depth.shape
        for gt_id, gt in enumerate(scene_gt[im_id]):
            Kl = K.copy()
            Kl[0, 2] += W
            Kl[1, 2] += H
            large = ren.render(gt["obj_id"], gt["cam_R_m2c"], gt["cam_t_m2c"].ravel(), Kl, 3 * W, 3 * H)
            depth_gt = large[H:2 * H, W:2 * W]
            dist_gt = misc.depth_im_to_dist_im_fast(depth_gt, K)
            dist_im = misc.depth_im_to_dist_im_fast(depth, K)
            visib = visibility.estimate_visib_mask_gt(dist_im, dist_gt, 15, visib_mode="bop19")
            n_all, n_vis = int((large > 0).sum()), int(visib.sum())
            e = ours[str(im_id)][gt_id]
            assert e["px_count_all"] == pytest.approx(n_all, rel=0.01)
            assert e["px_count_visib"] == pytest.approx(n_vis, rel=0.01, abs=2)
            assert e["px_count_valid"] == pytest.approx(int((dist_im[dist_gt > 0] > 0).sum()), rel=0.01, abs=2)
            if n_vis:
                ys, xs = (large > 0).nonzero()
                assert e["bbox_obj"] == [int(v) for v in misc.calc_2d_bbox(xs - W, ys - H, (W, H))]
                ys, xs = visib.nonzero()
                assert e["bbox_visib"] == [int(v) for v in misc.calc_2d_bbox(xs, ys, (W, H))]
