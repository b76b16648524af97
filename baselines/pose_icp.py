"""The APC 2016 model-fitting pipeline (Zeng et al., ICRA 2017): `pose-icp` on the FCN's segmentation (the full
vision system of Table 2.2), `pose-icp-gtseg` on ground-truth segmentation (its 'gt seg' upper bound), and the
table's ablations as registered variants.

Per object class in the scene: its segmented pixels in every view are projected into one world cloud with the
recorded camera poses; denoised (points outside the bin's workspace box and near the pre-scanned bin, where the scene records them; statistical
outliers; then the largest spatial cluster per instance); split by
k-means into the known number of instances; voxel-filtered (5 mm); initialised by aligning the model's principal
axes to the cloud's (the four proper sign choices tried), with the model pushed back along the mean viewing ray by
half the depth the cloud does not cover (the cameras see the near surface only); refined by coarse-to-fine ICP
(open3d, point-to-point, correspondence distance 2 cm -> 1 cm -> 0.5 cm). The start explaining most of the cloud
(ICP fitness at 0.5 cm) wins. Confidence: the mean segmentation confidence of the object's points (the thesis's),
or the ICP fitness where the segmentation gives none (ground truth). Objects with too few points get no pose.

The thesis's trimmed ICP (keeping the closest 90 %, then 45 %, of the pairs; `icp_trimmed`) is the registered
variant `pose-icp-trimmed` / `pose-icp-gtseg-trimmed` (compare them with `shelftote eval --task pose --method
pose-icp,pose-icp-trimmed`; the README has the measured table); the distance schedule stays the default, as the
trimmed ICP flips the real sample scene's chenille-stems scan (tests/test_baselines.py). Objects without depth (transparent, black, mesh) get a pose
from voxel carving: the visual hull of their masks over all views, its centre and principal axes.

Background: where the scene names a pre-scanned background (real APC 2016 scenes converted with the bin scans,
`shelftote convert apc2016 --models DIR`; generated scenes, with the empty bin's inner surfaces; the harness puts
its world points in `extra["background_points"]`), denoising also drops points within 5 mm of it (a 1 cm
margin flips the real sample scene's chenille stems). Real scenes get no workspace box from the scan (its extent cut
objects crossing the bin's open front); generated scenes record theirs."""

from __future__ import annotations

import numpy as np

from shelftote.geometry import depth_to_points
from shelftote.transforms import apply

VOXEL_M = 0.005
ICP_STAGES_M = (0.02, 0.01, 0.005)
TRIM_RATIOS = (0.9, 0.45)  # the thesis's coarse-to-fine inlier ratios (pose-icp-trimmed)
MIN_POINTS = 30
WORKSPACE_MARGIN_M = 0.01
BACKGROUND_M = 0.005  # points closer than this to the pre-scanned bin / tote are background


def _far_from(points: np.ndarray, background, dist_m: float) -> np.ndarray:
    """Boolean mask of `points` farther than `dist_m` from every background point (`background`: N x 3 points or
    a scipy cKDTree of them)."""
    from scipy.spatial import cKDTree

    tree = background if isinstance(background, cKDTree) else cKDTree(background)
    d, _ = tree.query(points, k=1, distance_upper_bound=dist_m)
    return ~np.isfinite(d)


# PCA fixes the axes up to sign: the four proper sign flips (det +1) are the starts ICP refines
PCA_FLIPS = [np.diag(d).astype(np.float64) for d in ([1, 1, 1], [-1, -1, 1], [-1, 1, -1], [1, -1, -1])]


def _pca(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    R = vt.T
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1
    return c, R


def _pcd(points):
    import open3d as o3d

    p = o3d.geometry.PointCloud()
    p.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64))
    return p


def _largest_cluster(points: np.ndarray, eps: float = 0.015) -> np.ndarray:
    labels = np.asarray(_pcd(points).cluster_dbscan(eps=eps, min_points=5))
    if (labels >= 0).sum() == 0:
        return points
    best = np.bincount(labels[labels >= 0]).argmax()
    return points[labels == best]


def _kmeans(points: np.ndarray, k: int, seed: int = 0) -> list[np.ndarray]:
    if k <= 1 or len(points) < 2 * k:
        return [points]
    from scipy.cluster.vq import kmeans2

    _, lab = kmeans2(points, k, seed=seed, minit="++")
    return [points[lab == j] for j in range(k) if (lab == j).sum() > 0]


def _icp(source, target, T, stages, iters):
    import open3d as o3d

    for d in stages:
        reg = o3d.pipelines.registration.registration_icp(
            source, target, d, T, o3d.pipelines.registration.TransformationEstimationPointToPoint(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=iters))
        T = np.asarray(reg.transformation)
    return T


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The rigid 4x4 transform minimising sum |T src - dst|^2 (Kabsch / Umeyama without scale)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    U, _, Vt = np.linalg.svd((src - cs).T @ (dst - cd))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cd - R @ cs
    return T


def icp_trimmed(model_pts: np.ndarray, cloud: np.ndarray, T: np.ndarray, ratios=TRIM_RATIOS, iters: int = 30,
                tol_m: float = 1e-5) -> np.ndarray:
    """The thesis's ICP: per stage, each observed point is paired with its nearest model point and only the
    closest `ratio` of the pairs (90 %, then 45 %) align the model; returns the refined object-to-world pose."""
    from scipy.spatial import cKDTree

    tree = cKDTree(model_pts)
    for ratio in ratios:
        for _ in range(iters):
            local = (cloud - T[:3, 3]) @ T[:3, :3]  # the cloud in the model's frame
            d, j = tree.query(local, k=1)
            keep = np.argsort(d)[: max(3, int(ratio * len(d)))]
            step = kabsch(model_pts[j[keep]], local[keep])  # model -> where the cloud is, model frame
            T = T @ step
            if np.linalg.norm(step[:3, 3]) < tol_m and np.allclose(step[:3, :3], np.eye(3), atol=1e-6):
                break
    return T


def _fitness(target, source, T) -> tuple[float, float]:
    """How much of the observed cloud the posed model explains (fitness, inlier RMSE) at the finest distance."""
    import open3d as o3d

    r = o3d.pipelines.registration.evaluate_registration(target, source, ICP_STAGES_M[-1], np.linalg.inv(T))
    return r.fitness, r.inlier_rmse


def fit_model(cloud: np.ndarray, model_pts: np.ndarray, view_dir: np.ndarray,
              stages: tuple[float, ...] = ICP_STAGES_M, trimmed: bool = False) -> tuple[np.ndarray, float]:
    """4x4 object-to-world pose of `model_pts` (model frame, m) fitted to `cloud` (world, m), and its fitness.

    Each of the four PCA starts is refined through all ICP stages; the one explaining most of the cloud wins.
    (Seeding all 24 axis-aligned rotations, fully or with a coarse pre-selection, did not beat this on the mini
    benchmark: the fitness that picks among starts is the weak part.)"""
    c_cloud, R_cloud = _pca(cloud)
    c_model, R_model = _pca(model_pts)
    target, source = _pcd(cloud), _pcd(model_pts)
    best = None
    for F in PCA_FLIPS:
        R = R_cloud @ F @ R_model.T
        # the cameras see the near side only: push the model back along the viewing ray by half of the depth the
        # cloud does not cover (none when the visible surface already spans the object, e.g. a long item lying
        # along the ray seen from above)
        unseen = np.ptp((model_pts - c_model) @ R.T @ view_dir) - np.ptp((cloud - c_cloud) @ view_dir)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, c_cloud + view_dir * max(unseen, 0.0) / 2.0 - R @ c_model
        T = icp_trimmed(model_pts, cloud, T) if trimmed else _icp(source, target, T, stages, 30)
        fit = _fitness(target, source, T)
        if best is None or (fit[0], -fit[1]) > (best[1][0], -best[1][1]):
            best = (T, fit)
    return best[0], float(best[1][0])


# the thesis's view subsets (Table 2.2): 5 shelf / 10 tote views, and 1 shelf / 2 tote views
VIEW_SUBSETS = {"5v-10v": {"shelf": (0, 4, 7, 10, 14), "tote": (0, 2, 4, 6, 8, 9, 11, 13, 15, 17)},
                "1v-2v": {"shelf": (7,), "tote": (7, 13)}}


def carve(views, lo: np.ndarray, hi: np.ndarray, voxel_m: float = VOXEL_M, min_mask_px: int = 50) -> np.ndarray:
    """Visual hull by voxel carving: centres (Nx3, world) of the voxels of the box [lo, hi] that project inside the
    object's mask in every view whose mask is not empty. `views`: [(frame, HxW bool mask)]."""
    from scipy.ndimage import binary_dilation

    axes = [np.arange(lo[k] + voxel_m / 2, hi[k], voxel_m) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    keep = np.ones(len(grid), bool)
    used = 0
    for fr, m in views:
        if m.sum() < min_mask_px:
            continue
        used += 1
        m = binary_dilation(m, iterations=2)  # tolerate the masks' and the poses' small errors
        w2c = np.linalg.inv(fr.cam_to_world)
        pc = grid @ w2c[:3, :3].T + w2c[:3, 3]
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.round(fr.intrinsics.fx * pc[:, 0] / z + fr.intrinsics.cx).astype(np.int64)
            v = np.round(fr.intrinsics.fy * pc[:, 1] / z + fr.intrinsics.cy).astype(np.int64)
        inside = (z > 0) & (u >= 0) & (u < m.shape[1]) & (v >= 0) & (v < m.shape[0])
        hit = np.zeros(len(grid), bool)
        hit[inside] = m[v[inside], u[inside]]
        keep &= hit | ~inside  # a voxel outside this view's image says nothing about it
    return grid[keep] if used else np.zeros((0, 3))


def pose_from_hull(hull: np.ndarray, model_pts: np.ndarray) -> np.ndarray:
    """The model placed at the hull's centre with its principal axes along the hull's (no depth to refine it)."""
    c_h, R_h = _pca(hull)
    c_m, R_m = _pca(model_pts)
    R = R_h @ R_m.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c_h - R @ c_m
    return T


class PoseIcp:
    """APC 2016 multi-view model fitting (ICP) on FCN segmentation: the full vision system (Table 2.2, "Full")."""

    task = "pose"
    name = "pose-icp"
    max_model_points = 3000
    # ablation switches (Table 2.2), set by the registered variants below
    views: str | None = None  # None = all views, or a key of VIEW_SUBSETS
    denoise = True  # statistical outlier removal and the largest spatial cluster
    icp_plus = True  # coarse-to-fine ICP; False: one stage at 1 cm
    trimmed_icp = False  # True: the thesis's trimmed ICP (closest 90 %, then 45 %, of the pairs)
    min_confidence = 0.0  # conf-10 / conf-70 keep estimates scoring above 0.1 / 0.7
    refine_cameras = False  # bundle-adjust the recorded camera poses first (baselines/camera_refine.py)
    refine_tote = False  # measured harmful on the tote (see camera_refine.py)
    oracle_segmentation = False
    segmentation = "FcnSeg"  # the baselines.fcn_seg method whose masks are fitted (fcn-seg-color)

    def _segmenter(self):
        from . import fcn_seg

        if getattr(self, "_seg", None) is None:
            self._seg = getattr(fcn_seg, self.segmentation)()
        return self._seg

    def weights(self) -> list:
        """The segmentation network's checkpoints (none for the ground-truth-segmentation ablations)."""
        if self.oracle_segmentation:
            return []
        return self._segmenter().weights()

    def masks(self, scene, obj_ids: list[int]):
        """{im_id: {obj_id: (HxW bool mask, HxW confidence or None)}} for the scene's objects."""
        seg = self._segmenter()
        conf, thr = seg.predict(scene)
        return {im: {oid: (c > thr[oid], c) for oid, c in per.items()} for im, per in conf.items()}

    def predict(self, scene, models):
        import dataclasses
        import time

        t0 = time.perf_counter()
        if self.views:
            keep = VIEW_SUBSETS[self.views][scene.environment]
            scene = dataclasses.replace(scene, frames=[fr for fr in scene.frames if fr.im_id in keep])
        # decode each view's images once (segmentation and projection both read them)
        scene = dataclasses.replace(scene, frames=[dataclasses.replace(fr, color_source=fr.color, depth_source=fr.depth)
                                                   for fr in scene.frames])
        if self.refine_cameras and (scene.environment == "shelf" or self.refine_tote):
            from .camera_refine import refine_poses

            refined, self.last_refinement = refine_poses(scene.frames, scene.environment)
            scene = dataclasses.replace(scene, frames=[dataclasses.replace(fr, cam_to_world=T)
                                                       for fr, T in zip(scene.frames, refined)])
        counts = {}
        for o in scene.objects:
            counts[o.obj_id] = counts.get(o.obj_id, 0) + 1
        masks = self.masks(scene, sorted(counts))
        t_seg = time.perf_counter()
        t_denoise = 0.0
        clouds, rays, confs = {}, {}, {}
        for fr in scene.frames:
            per = masks.get(fr.im_id, {})
            depth = fr.depth
            cam_center = fr.cam_to_world[:3, 3]
            for oid in counts:
                if oid not in per:
                    continue
                m, c = per[oid]
                pts, uv = depth_to_points(depth, fr.intrinsics, m)
                if len(pts) == 0:
                    continue
                step = max(1, len(pts) // 2000)
                pw = apply(fr.cam_to_world, pts[::step])
                clouds.setdefault(oid, []).append(pw)
                rays.setdefault(oid, []).append(pw.mean(axis=0) - cam_center)
                if c is not None:
                    confs.setdefault(oid, []).append(c[uv[::step, 1], uv[::step, 0]])
        out = []
        background = scene.extra.get("background_points") if self.denoise else None
        bg_tree = None
        if background is not None and len(background):
            from scipy.spatial import cKDTree

            bg_tree = cKDTree(background)  # once per scene
        for oid, n in counts.items():
            if oid not in models:
                continue
            n_pts = sum(len(c) for c in clouds.get(oid, []))
            if n_pts < MIN_POINTS:
                # no depth on this object (transparent, black, mesh): carve its visual hull from the masks
                out += self._carved(scene, masks, oid, n, models[oid])
                continue
            td = time.perf_counter()
            cloud = np.concatenate(clouds[oid])
            if self.denoise and "workspace" in scene.extra:  # drop points outside the bin / tote
                lo = np.asarray(scene.extra["workspace"]["min"]) - WORKSPACE_MARGIN_M
                hi = np.asarray(scene.extra["workspace"]["max"]) + WORKSPACE_MARGIN_M
                cloud = cloud[np.all((cloud >= lo) & (cloud <= hi), axis=1)]
            if bg_tree is not None and len(cloud):  # near the pre-scanned bin
                cloud = cloud[_far_from(cloud, bg_tree, BACKGROUND_M)]
            if len(cloud) < MIN_POINTS:
                continue
            pc = _pcd(cloud).voxel_down_sample(VOXEL_M / 2)
            if self.denoise:
                pc, _ = pc.remove_statistical_outlier(nb_neighbors=16, std_ratio=2.0)
            cloud = np.asarray(pc.points)
            t_denoise += time.perf_counter() - td
            if len(cloud) < MIN_POINTS:
                continue
            model_pts = self._model_points(models[oid])
            ray = np.mean(rays[oid], axis=0)
            ray /= np.linalg.norm(ray)
            seg_conf = float(np.mean(np.concatenate(confs[oid]))) if oid in confs else None
            for part in _kmeans(cloud, n):
                td = time.perf_counter()
                if self.denoise:
                    part = _largest_cluster(part)
                t_denoise += time.perf_counter() - td
                if len(part) < MIN_POINTS:
                    continue
                part = np.asarray(_pcd(part).voxel_down_sample(VOXEL_M).points)
                T, fitness = fit_model(part, model_pts, ray, ICP_STAGES_M if self.icp_plus else (0.01,),
                                       trimmed=self.trimmed_icp)
                # the thesis's confidence is the mean segmentation confidence of the object's points
                out.append((oid, T, seg_conf if seg_conf is not None else fitness))
        out = [e for e in out if e[2] > self.min_confidence]
        total = time.perf_counter() - t0
        # seconds per stage of the last scene (the benchmark split); projection counts as denoising
        self.last_timing = {"segmentation": t_seg - t0, "denoise": t_denoise,
                            "fit": total - (t_seg - t0) - t_denoise, "total": total}
        return out

    def _carved(self, scene, masks, oid: int, n: int, model) -> list:
        views = [(fr, masks[fr.im_id][oid][0]) for fr in scene.frames if oid in masks.get(fr.im_id, {})]
        confs = [masks[fr.im_id][oid][1][m] for fr, m in views if masks[fr.im_id][oid][1] is not None and m.any()]
        # the carving volume: the box the scene's depth spans (the bin's inside, seen from the cameras)
        pts = [apply(fr.cam_to_world, depth_to_points(fr.depth[::8, ::8], fr.intrinsics.scaled(1 / 8))[0])
               for fr in scene.frames]
        pts = np.concatenate(pts) if pts else np.zeros((0, 3))
        if len(pts) < 10:
            return []
        lo, hi = np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)
        hull = carve(views, lo, hi)
        if len(hull) < MIN_POINTS:
            return []
        conf = float(np.mean(np.concatenate(confs))) if confs else 0.5
        model_pts = self._model_points(model)
        return [(oid, pose_from_hull(part, model_pts), conf) for part in _kmeans(hull, n) if len(part) >= MIN_POINTS]

    def _model_points(self, model) -> np.ndarray:
        verts, faces = model
        step = max(1, len(verts) // self.max_model_points)
        pts = np.asarray(verts[::step], dtype=np.float64)
        if len(pts) < 200:  # few vertices (box stand-ins): sample the surface instead
            import trimesh

            pts, _ = trimesh.sample.sample_surface(trimesh.Trimesh(verts, faces, process=False), 2000, seed=0)
        return pts


class PoseIcpGtSeg(PoseIcp):
    """APC 2016 multi-view model fitting (ICP) on ground-truth segmentation (thesis 'gt seg' ablation)."""

    name = "pose-icp-gtseg"
    oracle_segmentation = True  # the harness keeps label images for this method

    def masks(self, scene, obj_ids):
        out = {}
        for fr in scene.frames:
            label = fr.label
            if label is not None:
                out[fr.im_id] = {oid: (label == oid, None) for oid in obj_ids}
        return out


def _variant(base, name: str, doc: str, **switches):
    return type(name.replace("-", "_"), (base,), {"name": name, "__doc__": doc, **switches})


PoseIcp5v10v = _variant(PoseIcp, "pose-icp-5v10v", "pose-icp on 5 shelf / 10 tote views (Table 2.2 '5v-10v').", views="5v-10v")
PoseIcp1v2v = _variant(PoseIcp, "pose-icp-1v2v", "pose-icp on 1 shelf / 2 tote views (Table 2.2 '1v-2v').", views="1v-2v")
PoseIcpNoDenoise = _variant(PoseIcp, "pose-icp-nodenoise", "pose-icp without denoising (Table 2.2 'no denoise').",
                            denoise=False)
PoseIcpNoIcpPlus = _variant(PoseIcp, "pose-icp-noicpplus", "pose-icp with one plain ICP stage (Table 2.2 'no ICP+').",
                            icp_plus=False)
PoseIcpConf10 = _variant(PoseIcp, "pose-icp-conf10", "pose-icp keeping estimates with confidence > 10 % ('conf-10').",
                         min_confidence=0.1)
PoseIcpConf70 = _variant(PoseIcp, "pose-icp-conf70", "pose-icp keeping estimates with confidence > 70 % ('conf-70').",
                         min_confidence=0.7)
PoseIcpTrimmed = _variant(PoseIcp, "pose-icp-trimmed",
                          "pose-icp with the thesis's trimmed ICP (closest 90 %, then 45 %, of the pairs).",
                          trimmed_icp=True)
PoseIcpPretrained = _variant(PoseIcp, "pose-icp-pretrained",
                             "pose-icp on fcn-seg-color-pretrained (the ImageNet-pretrained trunk's segmentation).",
                             segmentation="FcnSegColorPretrained")
PoseIcpGtSegTrimmed = _variant(PoseIcpGtSeg, "pose-icp-gtseg-trimmed",
                               "pose-icp-gtseg with the thesis's trimmed ICP (closest 90 %, then 45 %, of the pairs).",
                               trimmed_icp=True)
PoseIcpRefined = _variant(PoseIcp, "pose-icp-refined",
                          "pose-icp with camera poses bundle-adjusted (pycolmap) first; experimental, measured harmful.",
                          refine_cameras=True)
PoseIcpGtSegRefined = _variant(PoseIcpGtSeg, "pose-icp-gtseg-refined",
                               "pose-icp-gtseg with camera poses bundle-adjusted (pycolmap) first; experimental, measured harmful.",
                               refine_cameras=True)
