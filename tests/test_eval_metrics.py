import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eval import affordance, pose, recognition, segmentation
from eval.pose_scoring import apc16_accumulate, apc16_match
from shelftote.predictions import PoseRows


def R_zyx(z, y, x):
    return Rotation.from_euler("ZYX", [z, y, x], degrees=True).as_matrix()


def rows(scene, obj, R, t, score=None):
    n = len(scene)
    return PoseRows(np.array(scene), np.full(n, -1), np.array(obj), np.array(score if score else [1.0] * n),
                    np.array(R, dtype=float).reshape(n, 3, 3), np.array(t, dtype=float).reshape(n, 3),
                    np.full(n, -1.0), np.arange(2, n + 2))


# --- apc16 by hand ------------------------------------------------------------------------------------------

def test_apc16_rotation_error_by_hand():
    # D = R_pred^T R_gt; with R_gt = I and R_pred = Rz(20) Ry(10) Rx(6): D = R_pred^T, whose ZYX angles are
    # not simply negated, so build D directly: R_pred = D^T
    D = R_zyx(20, 10, 6)
    err = pose.apc16_rotation_error_deg(D.T, np.eye(3), (0, 0, 0))
    assert err[0] == pytest.approx((20 + 10 + 6) / 3)
    # symmetry 180 about z: e_z = min(170, 180 - 170) = 10
    D = R_zyx(170, 0, 0)
    assert pose.apc16_rotation_error_deg(D.T, np.eye(3), (0, 0, 180))[0] == pytest.approx(10 / 3)
    assert pose.apc16_rotation_error_deg(D.T, np.eye(3), (0, 0, 0))[0] == pytest.approx(170 / 3)
    # 90 about x: e = |e - 90| then min(e, 90 - e): x = 80 -> 10 -> min(10, 80) = 10
    D = R_zyx(0, 0, 80)
    assert pose.apc16_rotation_error_deg(D.T, np.eye(3), (90, 0, 0))[0] == pytest.approx(10 / 3)
    # 360: the axis counts 0
    D = R_zyx(45, 0, 30)
    assert pose.apc16_rotation_error_deg(D.T, np.eye(3), (0, 0, 360))[0] == pytest.approx(30 / 3)


def test_apc16_matching_and_counts():
    I = np.eye(3)
    gt = rows([0, 0, 1], [5, 5, 7], [I, I, I], [[0, 0, 0], [0.3, 0, 0], [1, 1, 1]])
    est = rows([0, 0, 1, 1, 2],
               [5, 5, 7, 7, 5],
               [R_zyx(30, 0, 0).T, I, I, np.full((3, 3), np.nan), I],
               [[0.29, 0, 0], [0.04, 0, 0], [1, 1, 1.2], [np.nan] * 3, [0, 0, 0]],
               score=[0.9, 0.8, 0.0, 0.5, 1.0])
    m = apc16_match(gt, est, {5: (0, 0, 0), 7: (0, 0, 0)})
    # est 0 is nearest to GT 1 (0.01 m away) with a 30 degree z error -> rot error 10 (mean of 30, 0, 0)
    assert m.gt_row.tolist()[:3] == [1, 0, 2]
    assert m.rot_err_deg[0] == pytest.approx(10.0) and m.trans_err_m[0] == pytest.approx(0.01)
    assert m.status.tolist() == ["scored", "scored", "low_confidence", "no_pose", "no_gt"]
    acc = apc16_accumulate(m)
    assert acc["n_scored"] == 2 and acc["n_skipped"] == 2 and acc["n_no_gt"] == 1
    assert acc["rot_acc"] == 100.0 and acc["trans_acc"] == 100.0  # 0.04 < 0.05
    assert acc["rot_acc_strict"] == 50.0 and acc["trans_acc_strict"] == 50.0


# --- bop by hand --------------------------------------------------------------------------------------------

def test_bop_errors_by_hand():
    pts = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 2.0, 0]])
    I = np.eye(3)
    Rz180 = R_zyx(180, 0, 0)
    assert pose.re(Rz180, I) == pytest.approx(180)
    assert pose.te([1, 2, 3], [1, 2, 5]) == pytest.approx(2)
    assert pose.add(I, [0, 0, 1], I, [0, 0, 0], pts) == pytest.approx(1)
    # ADD vs ADD-S under a 180 flip about z: x -> -x, y -> -y
    assert pose.add(Rz180, [0, 0, 0], I, [0, 0, 0], pts) == pytest.approx((2 + 2 + 4) / 3)
    assert pose.adi(Rz180, [0, 0, 0], I, [0, 0, 0], pts) == pytest.approx(np.sqrt(5) / 3)  # (0,2,0) is sqrt(5) from (+-1,0,0)
    syms = [{"R": I, "t": np.zeros((3, 1))}, {"R": Rz180, "t": np.zeros((3, 1))}]
    assert pose.mssd(Rz180, [0, 0, 0], I, [0, 0, 0], pts, syms) == pytest.approx(0)
    assert pose.mssd(Rz180, [0, 0, 0], I, [0, 0, 0], pts, syms[:1]) == pytest.approx(4)
    K = np.array([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])
    # shifted 0.1 along x at depth 10: 1 pixel
    assert pose.mspd(I, [0.1, 0, 10], I, [0, 0, 10], K, pts, syms[:1]) == pytest.approx(1.0)


def test_symmetry_transformations_as_bop_toolkit():
    # one continuous axis: ceil(pi / 0.01) = 315 steps of 2 pi / 315 (bop_toolkit misc.get_symmetry_transformations)
    info = {"diameter": 100.0, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}
    syms = pose.symmetry_transformations(info)
    assert len(syms) == 315
    angles = sorted(np.rad2deg(np.arctan2(s["R"][1, 0], s["R"][0, 0])) % 360 for s in syms)
    assert angles[1] - angles[0] == pytest.approx(360 / 315)
    # every continuous axis (a sphere: 3 x 315), each combined with every discrete one (identity + 1 here)
    sphere = {"diameter": 74.0, "symmetries_continuous": [{"axis": list(a), "offset": [0, 0, 0]} for a in np.eye(3)],
              "symmetries_discrete": [np.diag([1, -1, -1, 1.0]).ravel().tolist()]}
    assert len(pose.symmetry_transformations(sphere)) == 3 * 315 * 2
    # an offset axis: t = -R o + o
    off = {"symmetries_continuous": [{"axis": [0, 0, 1], "offset": [10.0, 0, 0]}]}
    s = pose.symmetry_transformations(off)[315 // 2 + 1]  # close to a half turn
    assert np.allclose(s["t"].ravel(), -s["R"] @ [10.0, 0, 0] + [10.0, 0, 0])


def test_recall_at():
    assert pose.recall_at([1, 2, 3], np.array([1.5, 10]), n_gt=4).tolist() == [0.25, 0.75]


# --- segmentation by hand -----------------------------------------------------------------------------------

def test_apc16_segmentation_by_hand():
    # object A: frame 1 tp=300 fp=100 fn=0 -> P .75 R 1; frame 2 tp=150 (< 200) -> undefined
    # object B: frame 1 tp=200 fp=200 fn=200 -> P .5 R .5
    pa, ra = segmentation.apc16_object_pr([300, 150], [100, 0], [0, 50])
    pb, rb = segmentation.apc16_object_pr([200], [200], [200])
    assert (pa, ra, pb, rb) == (0.75, 1.0, 0.5, 0.5)
    s = segmentation.apc16_summary([(pa, ra), (pb, rb), (float("nan"), float("nan"))])
    P, R = 0.625, 0.75
    assert s["precision"] == pytest.approx(100 * P) and s["recall"] == pytest.approx(100 * R)
    assert s["f_score"] == pytest.approx(100 * 2 * P * R / (P + R))
    assert s["n_defined"] == 2


def test_pixel_prf():
    pred = np.zeros((4, 4), bool); pred[:2] = True
    gt = np.zeros((4, 4), bool); gt[1:3] = True
    tp, fp, fn = segmentation.confusion(pred, gt)
    assert (tp, fp, fn) == (4, 4, 4)
    r = segmentation.pixel_prf(tp, fp, fn)
    assert r["precision"] == 50 and r["recall"] == 50 and r["f_score"] == pytest.approx(50)
    assert r["iou"] == pytest.approx(100 / 3)


# --- affordances by hand ------------------------------------------------------------------------------------

def test_affordance_thresholds_by_hand():
    pred = np.zeros((10, 10)); pred[2, 3] = 0.9; pred[5, 5] = 0.8
    label = np.full((10, 10), 255, np.uint8); label[2, 3] = 128; label[5, 5] = 0
    # Top-1: only the max pixel is above max - 1e-4 -> 1 TP
    assert affordance.tp_fp(pred, label, affordance.threshold(pred, "top1")) == (1, 0)
    # 99th percentile of 100 values (MATLAB prctile): between the 99th and 100th sorted values
    thr = affordance.threshold(pred, "top1pct")
    assert 0.8 < thr < 0.9 or thr == pytest.approx(0.85)
    # Top 5 %: both labelled pixels are above -> 1 TP, 1 FP -> 50 %
    r = affordance.pooled_precision([(pred, label)], smooth=False)
    assert r["top5pct"] == 50.0 and r["counts"]["top5pct"] == {"tp": 1, "fp": 1}
    assert r["top1"] == 100.0
    # unlabeled images are skipped
    r = affordance.pooled_precision([(pred, np.full((10, 10), 255, np.uint8))], smooth=False)
    assert r["n_skipped"] == 1 and np.isnan(r["top1"])


def test_suction_smoothing_matches_imgaussfilt():
    x = np.zeros((41, 41)); x[20, 20] = 1.0
    s = affordance.smooth_suction(x)
    # imgaussfilt(x, 7): 31x31 kernel normalised to sum 1; centre value = (sum over 31 taps of g)^-2 * 1
    g = np.exp(-np.arange(-14, 15) ** 2 / (2 * 49.0))
    assert s[20, 20] == pytest.approx(0.9999 / g.sum() ** 2, rel=1e-6)
    assert s[20, 20 + 15] == 0  # outside the 31-tap support


def test_proposal_criterion():
    pos = np.zeros((20, 20), bool); pos[10, 10] = True
    assert affordance.proposal_correct(13, 10, 5.0, [(pos, 0.0)])
    assert not affordance.proposal_correct(15, 10, 5.0, [(pos, 0.0)])  # 5 px away
    assert not affordance.proposal_correct(10, 10, 20.0, [(pos, 0.0)])  # 20 degrees off
    assert affordance.proposal_correct(10, 10, 175.0, [(pos, 0.0)])  # parallel jaw: 175 ~ -5


# --- recognition by hand ------------------------------------------------------------------------------------

def test_recognition_by_hand():
    scores = np.array([[0.9, 0.1], [0.2, 0.8], [0.6, 0.4], [0.1, 0.3]])
    ans = np.array([0, 0, 0, 1])
    known = np.array([True, True, False, False])
    c = recognition.top1_correct(scores, ans)
    assert c.tolist() == [True, False, True, True]
    a = recognition.accuracies(c, known)
    assert (a["known"], a["novel"], a["mixed"]) == (50.0, 100.0, 75.0)
    nov = np.array([0.1, 0.4, 0.3, 0.9])
    t = recognition.choose_threshold(nov, known)
    assert recognition.kvn_accuracy(nov, known, t) == 75.0
    assert recognition.kvn_accuracy(nov, known, 0.35) == 50.0


def test_fast_pair_errors_equal_reference_functions():
    from eval.pose_scoring import _PoseCache

    rng = np.random.default_rng(3)
    pts = rng.normal(0, 40, (300, 3))
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    for info in ({"diameter": 200.0, "symmetries_discrete": [np.diag([1, -1, -1, 1.0]).ravel().tolist()]},
                 {"diameter": 200.0, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}):
        syms = pose.symmetry_transformations(info)
        c = _PoseCache(pts, syms)
        for _ in range(5):
            Re, Rg = Rotation.random(2, random_state=rng.integers(1 << 30)).as_matrix()
            te_, tg = rng.normal(0, 20, 3) + [0, 0, 800], rng.normal(0, 20, 3) + [0, 0, 800]
            assert c.add(Re, te_, Rg, tg) == pytest.approx(pose.add(Re, te_, Rg, tg, pts))
            assert c.adi(Re, te_, Rg, tg) == pytest.approx(pose.adi(Re, te_, Rg, tg, pts))
            assert c.mssd(Re, te_, Rg, tg) == pytest.approx(pose.mssd(Re, te_, Rg, tg, pts, syms))
            assert c.mspd(Re, te_, Rg, tg, K) == pytest.approx(pose.mspd(Re, te_, Rg, tg, K, pts, syms))


def test_suction_clipping_as_evaluate_m():
    """evaluate.m sets values >= 1 to 0.9999 and negatives to 0; values in [0.9999, 1) stay as they are."""
    from eval.affordance import smooth_suction

    p = np.zeros((40, 40))
    p[20, 20] = 0.99995
    q = p.copy()
    q[20, 20] = 1.5
    r = p.copy()
    r[20, 20] = 0.9999
    assert smooth_suction(p)[20, 20] > smooth_suction(r)[20, 20]  # kept, not clipped to 0.9999
    assert smooth_suction(q)[20, 20] == pytest.approx(smooth_suction(r)[20, 20])
    assert smooth_suction(-p).min() == 0


def test_an_unknown_occlusion_lands_in_the_last_column_as_getError_does():
    from eval.breakdowns import masks

    m = masks(["office"] * 4, ["shelf"] * 4, [2] * 4, [0.01, 0.1, 0.5, None], [False] * 4, [False] * 4, [False] * 4)
    assert m["occl_lt5"].tolist() == [True, False, False, False]
    assert m["occl_5_30"].tolist() == [False, True, False, False]
    assert m["occl_gt30"].tolist() == [False, False, True, True]  # NaN: the else branch


@pytest.mark.parametrize("model", ["ellipsoid", "ring"])  # a ring: every symmetry ties
def test_pruned_symmetry_search_equals_the_whole_array_to_the_bit(model):
    """MSSD and MSPD by _PoseCache (symmetries pruned by lower bounds) are the same floats as the min over the
    whole S x N array of distances, on dense models with continuous and discrete symmetries, near and far."""
    from eval.pose_scoring import _PoseCache

    rng = np.random.default_rng(5)
    if model == "ring":
        a = rng.uniform(0, 2 * np.pi, 6000)
        pts = np.stack([60 * np.cos(a), 60 * np.sin(a), rng.normal(0, 1, 6000)], 1)
    else:
        pts = rng.normal(0, 40, (6000, 3)) * [1, 0.5, 2]
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    for info in ({"diameter": 200.0, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]},
                 {"diameter": 200.0, "symmetries_discrete": [np.diag([1, -1, -1, 1.0]).ravel().tolist()]}):
        syms = pose.symmetry_transformations(info)
        c = _PoseCache(pts, syms)
        for near in (True, False):
            Rg = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
            Re = (Rotation.from_rotvec(rng.normal(0, 0.05, 3)).as_matrix() @ Rg if near else
                  Rotation.random(random_state=rng.integers(1 << 30)).as_matrix())
            te_, tg = rng.normal(0, 3, 3) + [0, 0, 800], np.array([0.0, 0, 800])
            e_in_gt = ((pts @ Re.T + te_) - tg) @ Rg
            whole_mssd = float(np.sqrt(((e_in_gt[None] - c.symmetric_points()) ** 2).sum(axis=2)).max(axis=1).min())
            pe_ = (pts @ Re.T + te_) @ K.T
            pe_ = pe_[:, :2] / pe_[:, 2:3]
            pg = (c.symmetric_points() @ Rg.T + tg) @ K.T
            pg = pg[..., :2] / pg[..., 2:3]
            whole_mspd = float(np.sqrt(((pe_[None] - pg) ** 2).sum(axis=2)).max(axis=1).min())
            assert c.mssd(Re, te_, Rg, tg) == whole_mssd and c.mspd(Re, te_, Rg, tg, K) == whole_mspd
