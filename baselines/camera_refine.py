"""Camera-pose refinement before fusion: match features across a scene's views and bundle-adjust the camera
poses with pycolmap, starting from the recorded (kinematic) ones.

SIFT keypoints (OpenCV) are matched between every pair of views (Lowe's ratio test, then a RANSAC fundamental
matrix); matches are chained into tracks (union-find); each track's 3D point starts as the median of its
keypoints back-projected with their depth and the recorded poses. pycolmap then jointly refines the points and
every camera pose but the pivot's (frame 7 of a shelf bin, frame 0 of the tote, as the APC 2016 calibration),
which fixes the gauge, and the tracks that the pivot view sees with depth stay at that depth, which fixes the scale:
like the original calibration, this corrects the views relative to the pivot, not an error shared by all of them.

How well it does is measured by benchmarks/camera_refinement.py (generated shelf scenes with perturbed camera
poses, and the real sample scene against the original system's calibration; the README has the numbers): on
generated scenes, whose procedural textures repeat, the matches stay ambiguous and it does not help. Experimental;
off unless a method variant asks for it (`pose-icp-refined`, `pose-icp-gtseg-refined`); `refine_tote` stays off
(on the tote, whose views look down at a nearly planar floor, it was worse still)."""

from __future__ import annotations

import numpy as np

PIVOT = {"shelf": 7, "tote": 0}


def _features(frames, n: int = 1500):
    import cv2

    sift = cv2.SIFT_create(nfeatures=n)
    out = []
    for fr in frames:
        gray = cv2.cvtColor(fr.color, cv2.COLOR_RGB2GRAY)
        kps, desc = sift.detectAndCompute(gray, None)
        xy = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
        out.append((xy, desc if desc is not None else np.zeros((0, 128), np.float32)))
    return out


def _match(f1, f2, ratio: float = 0.75) -> np.ndarray:
    import cv2

    (xy1, d1), (xy2, d2) = f1, f2
    if len(d1) < 8 or len(d2) < 8:
        return np.zeros((0, 2), np.int64)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2)
    good = np.array([(m.queryIdx, m.trainIdx) for m, *rest in knn if rest and m.distance < ratio * rest[0].distance],
                    dtype=np.int64).reshape(-1, 2)
    if len(good) < 8:
        return np.zeros((0, 2), np.int64)
    _, inl = cv2.findFundamentalMat(xy1[good[:, 0]], xy2[good[:, 1]], cv2.FM_RANSAC, 1.5, 0.999)
    return good[inl.ravel() > 0] if inl is not None else np.zeros((0, 2), np.int64)


def _tracks(feats, matches) -> list[list[tuple[int, int]]]:
    parent = {}

    def find(a):
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for (i, j), m in matches.items():
        for a, b in m:
            ra, rb = find((i, int(a))), find((j, int(b)))
            if ra != rb:
                parent[ra] = rb
    groups = {}
    for node in list(parent):
        groups.setdefault(find(node), []).append(node)
    # a track may hold one keypoint per view only
    return [g for g in groups.values() if len(g) >= 2 and len({v for v, _ in g}) == len(g)]


def _backproject(fr, xy) -> np.ndarray | None:
    u, w = xy
    ui, wi = int(round(u)), int(round(w))
    if not (0 <= wi < fr.intrinsics.height and 0 <= ui < fr.intrinsics.width) or fr.depth[wi, ui] <= 0:
        return None
    z = float(fr.depth[wi, ui])
    p = np.array([(u - fr.intrinsics.cx) * z / fr.intrinsics.fx, (w - fr.intrinsics.cy) * z / fr.intrinsics.fy, z])
    return fr.cam_to_world[:3, :3] @ p + fr.cam_to_world[:3, 3]


def _max_reprojection_px(X, track, frames, feats) -> float:
    worst = 0.0
    for v, kp in track:
        fr = frames[v]
        w2c = np.linalg.inv(fr.cam_to_world)
        p = w2c[:3, :3] @ X + w2c[:3, 3]
        if p[2] <= 0:
            return np.inf
        u = fr.intrinsics.fx * p[0] / p[2] + fr.intrinsics.cx
        w = fr.intrinsics.fy * p[1] / p[2] + fr.intrinsics.cy
        worst = max(worst, float(np.hypot(u - feats[v][0][kp][0], w - feats[v][0][kp][1])))
    return worst


def refine_poses(frames, environment: str, min_track_views: int = 2,
                 max_init_px: float = 12.0) -> tuple[list[np.ndarray], dict]:
    """Refined camera-to-world poses (one per frame, in order) and a report (tracks, reprojection error)."""
    import pycolmap

    feats = _features(frames)
    matches = {}
    for i in range(len(frames)):
        for j in range(i + 1, len(frames)):
            m = _match(feats[i], feats[j])
            if len(m) >= 15:
                matches[(i, j)] = m
    tracks = _tracks(feats, matches)
    rec = pycolmap.Reconstruction()
    intr = frames[0].intrinsics
    # OpenCV pixel centres sit at integer coordinates, COLMAP's at +0.5
    rec.add_camera_with_trivial_rig(pycolmap.Camera(model="PINHOLE", width=intr.width, height=intr.height,
                                                    params=[intr.fx, intr.fy, intr.cx + 0.5, intr.cy + 0.5], camera_id=1))
    for k, (fr, (xy, _)) in enumerate(zip(frames, feats)):
        w2c = np.linalg.inv(fr.cam_to_world)
        img = pycolmap.Image(name=str(fr.im_id), keypoints=xy + 0.5, camera_id=1, image_id=k + 1)
        rec.add_image_with_trivial_frame(img, pycolmap.Rigid3d(w2c[:3, :]))
        rec.register_frame(k + 1)
    n_pts = 0
    pivot = PIVOT.get(environment, 0)
    pivot_k = next((k for k, fr in enumerate(frames) if fr.im_id == pivot), 0)
    anchored = []  # point ids fixed at the pivot view's depth: they carry the pivot's frame and the scale
    for tr in tracks:
        pts = [X for X in (_backproject(frames[v], feats[v][0][kp]) for v, kp in tr) if X is not None]
        if len(pts) < 1 or len(tr) < min_track_views:
            continue
        X = np.median(pts, axis=0)
        if _max_reprojection_px(X, tr, frames, feats) > max_init_px:  # a wrong match: not consistent with the poses
            continue
        pivot_obs = [kp for v, kp in tr if v == pivot_k]
        X_pivot = _backproject(frames[pivot_k], feats[pivot_k][0][pivot_obs[0]]) if pivot_obs else None
        track = pycolmap.Track()
        for v, kp in tr:
            track.add_element(v + 1, kp)
        pid = rec.add_point3D(X if X_pivot is None else X_pivot, track)
        if X_pivot is not None:
            anchored.append(pid)
        n_pts += 1
    report = {"tracks": n_pts, "pairs": len(matches)}
    if n_pts < 20:
        report["skipped"] = "too few tracks"
        return [fr.cam_to_world.copy() for fr in frames], report
    rec.update_point_3d_errors()
    report["error_before_px"] = float(rec.compute_mean_reprojection_error())
    cfg = pycolmap.BundleAdjustmentConfig()
    for k in range(len(frames)):
        cfg.add_image(k + 1)
    cfg.set_constant_rig_from_world_pose(pivot_k + 1)
    # one fixed pose leaves the scale free (and nearly planar scenes such as the tote drift): points measured in
    # the pivot view's depth stay where it puts them
    if len(anchored) >= 10:
        for pid in anchored:
            cfg.add_constant_point(pid)
    report["anchored_points"] = len(anchored)
    cfg.set_constant_cam_intrinsics(1)
    opts = pycolmap.BundleAdjustmentOptions()
    opts.refine_focal_length = opts.refine_principal_point = opts.refine_extra_params = False
    opts.print_summary = False
    opts.ceres.loss_function_type = pycolmap.LossFunctionType.CAUCHY  # robust to the wrong matches left
    opts.ceres.loss_function_scale = 1.0
    ba = pycolmap.create_default_bundle_adjuster(opts, cfg, rec)
    ba.solve()
    rec.update_point_3d_errors()
    report["error_after_px"] = float(rec.compute_mean_reprojection_error())
    out = []
    for k in range(len(frames)):
        M = np.eye(4)
        M[:3, :] = rec.image(k + 1).cam_from_world().matrix()
        out.append(np.linalg.inv(M))
    return out, report
