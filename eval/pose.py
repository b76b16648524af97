"""6D pose error functions and the two protocols: `apc16` (the original MATLAB evaluator) and `bop`.

Pure functions; poses in meters. References:
- APC 2016: apc-vision-toolbox `evaluation/getError.m` (Zeng et al., ICRA 2017).
- BOP: Hodan et al., "BOP Challenge 2020 on 6D Object Localization", ECCV workshops 2020; bop_toolkit
  `pose_error.py` (re, te, add, adi, mssd, mspd).
"""

from __future__ import annotations

import numpy as np

from shelftote.visibility import depth_to_distance, visib_mask_est, visib_mask_gt  # noqa: F401 (re-used by VSD)

# --- apc16 --------------------------------------------------------------------------------------------------

def rotm2eul_zyx(R: np.ndarray) -> np.ndarray:
    """MATLAB `rotm2eul(R)` (default 'ZYX'): nx3 angles [z, y, x] in radians for nx3x3 (or 3x3) rotations.

    R = Rz(a) Ry(b) Rx(c); a = atan2(R21, R11), b = asin(-R31), c = atan2(R32, R33), with MATLAB's
    singular branch (|R31| close to 1: a = 0 ... handled as MATLAB: c = atan2(-R23, R22) when singular).
    """
    R = np.asarray(R, dtype=np.float64)
    single = R.ndim == 2
    R = R.reshape(-1, 3, 3)
    sy = np.sqrt(R[:, 0, 0] ** 2 + R[:, 1, 0] ** 2)
    singular = sy < 10 * np.finfo(np.float64).eps
    z = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    y = np.arctan2(-R[:, 2, 0], sy)
    x = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    # MATLAB: in the singular case the first angle is 0 and the third absorbs the rotation
    z = np.where(singular, 0.0, z)
    x = np.where(singular, np.arctan2(-R[:, 1, 2], R[:, 1, 1]), x)
    out = np.stack([z, y, x], axis=1)
    return out[0] if single else out


def apc16_rotation_error_deg(R_pred: np.ndarray, R_gt: np.ndarray, symmetry) -> np.ndarray:
    """Rotation error of the APC 2016 evaluator, in degrees, for nx3x3 predictions and ground truths.

    D = R_pred^T R_gt (`inv(R_pred) * inv(R_gt)'`), e = |rotm2eul(D)| in degrees reordered to (x, y, z);
    per axis with symmetry order s: s = 90: e = |e - 90|, then min(e, 90 - e); s = 180: min(e, 180 - e);
    s = 360: 0. Error = mean of the three axes. `symmetry`: (3,) or nx3 orders.
    """
    R_pred = np.asarray(R_pred, dtype=np.float64).reshape(-1, 3, 3)
    R_gt = np.asarray(R_gt, dtype=np.float64).reshape(-1, 3, 3)
    D = np.einsum("nji,njk->nik", R_pred, R_gt)
    e = np.abs(np.rad2deg(rotm2eul_zyx(D)))[:, ::-1]  # x, y, z
    sym = np.broadcast_to(np.asarray(symmetry), e.shape)
    e = np.where(sym == 90, np.minimum(np.abs(e - 90), 90 - np.abs(e - 90)), e)
    e = np.where(sym == 180, np.minimum(e, 180 - e), e)
    e = np.where(sym == 360, 0.0, e)
    return e.mean(axis=1)


def translation_error_m(t_pred: np.ndarray, t_gt: np.ndarray) -> np.ndarray:
    """Euclidean distance ||t_pred - t_gt|| (meters) for nx3 arrays."""
    return np.linalg.norm(np.asarray(t_pred) - np.asarray(t_gt), axis=-1)


# --- bop ----------------------------------------------------------------------------------------------------

def re(R_est: np.ndarray, R_gt: np.ndarray) -> float:
    """Geodesic rotation error in degrees: arccos((tr(R_est R_gt^T) - 1) / 2) (bop_toolkit `re`)."""
    c = (np.trace(R_est @ R_gt.T) - 1.0) / 2.0
    return float(np.rad2deg(np.arccos(np.clip(c, -1.0, 1.0))))


def te(t_est: np.ndarray, t_gt: np.ndarray) -> float:
    """Translation error ||t_est - t_gt|| (bop_toolkit `te`), in the input units."""
    return float(np.linalg.norm(np.asarray(t_est).reshape(3) - np.asarray(t_gt).reshape(3)))


def _transform(R, t, pts):
    return pts @ R.T + np.asarray(t).reshape(1, 3)


def add(R_est, t_est, R_gt, t_gt, pts: np.ndarray) -> float:
    """Average Distance of Model Points (Hinterstoisser et al., ACCV 2012): mean_x ||(R_e x + t_e) - (R_g x + t_g)||.
    `pts`: nx3 model points."""
    return float(np.linalg.norm(_transform(R_est, t_est, pts) - _transform(R_gt, t_gt, pts), axis=1).mean())


def adi(R_est, t_est, R_gt, t_gt, pts: np.ndarray) -> float:
    """ADD-S / ADI (Hinterstoisser et al. 2012): mean over GT points of the distance to the nearest estimated point."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(_transform(R_est, t_est, pts)).query(_transform(R_gt, t_gt, pts), k=1)
    return float(d.mean())


def mssd(R_est, t_est, R_gt, t_gt, pts: np.ndarray, syms: list[dict]) -> float:
    """Maximum Symmetry-Aware Surface Distance (BOP 2019): min over symmetries S of max_x ||e(x) - g(S x)||.
    `syms`: list of {"R": 3x3, "t": 3x1} symmetry transformations (identity included)."""
    e = _transform(R_est, t_est, pts)
    best = np.inf
    for s in syms:
        R_gs = R_gt @ s["R"]
        t_gs = R_gt @ np.asarray(s["t"]).reshape(3, 1) + np.asarray(t_gt).reshape(3, 1)
        best = min(best, float(np.linalg.norm(e - _transform(R_gs, t_gs, pts), axis=1).max()))
    return best


def mspd(R_est, t_est, R_gt, t_gt, K: np.ndarray, pts: np.ndarray, syms: list[dict]) -> float:
    """Maximum Symmetry-Aware Projection Distance (BOP 2019), pixels: min over S of max_x ||pi(e(x)) - pi(g(S x))||."""
    def proj(p):
        q = p @ K.T
        return q[:, :2] / q[:, 2:3]

    e = proj(_transform(R_est, t_est, pts))
    best = np.inf
    for s in syms:
        R_gs = R_gt @ s["R"]
        t_gs = R_gt @ np.asarray(s["t"]).reshape(3, 1) + np.asarray(t_gt).reshape(3, 1)
        best = min(best, float(np.linalg.norm(e - proj(_transform(R_gs, t_gs, pts)), axis=1).max()))
    return best


def symmetry_transformations(model_info: dict, max_sym_disc_step: float = 0.01) -> list[dict]:
    """The symmetry transformations of a model as bop_toolkit's `misc.get_symmetry_transformations`: the
    identity and the discrete ones, each combined with every discretised continuous one (all continuous axes
    together: ceil(pi / max_sym_disc_step) steps of 2 pi / that count about each axis, t = -R o + o for its
    offset o), R = R_cont R_disc, t = R_cont t_disc + t_cont. Units of the model info (mm)."""
    trans_disc = [{"R": np.eye(3), "t": np.zeros((3, 1))}]
    for sym in model_info.get("symmetries_discrete", []):
        T = np.asarray(sym, dtype=np.float64).reshape(4, 4)
        trans_disc.append({"R": T[:3, :3], "t": T[:3, 3].reshape(3, 1)})
    trans_cont = []
    steps = int(np.ceil(np.pi / max_sym_disc_step))
    for sym in model_info.get("symmetries_continuous", []):
        axis = np.asarray(sym["axis"], dtype=np.float64)
        offset = np.asarray(sym["offset"], dtype=np.float64).reshape(3, 1)
        for i in range(steps):
            R = _axis_angle(axis, i * 2.0 * np.pi / steps)
            trans_cont.append({"R": R, "t": -R @ offset + offset})
    out = []
    for d in trans_disc:
        if trans_cont:
            out += [{"R": c["R"] @ d["R"], "t": c["R"] @ d["t"] + c["t"]} for c in trans_cont]
        else:
            out.append(d)
    return out


def _axis_angle(axis, angle):
    """Rotation by `angle` about `axis` (Rodrigues; bop_toolkit's transform.rotation_matrix)."""
    axis = axis / np.linalg.norm(axis)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * Kx @ Kx


# --- VSD ------------------------------------------------------------------------------------------------------

def vsd(R_est, t_est, R_gt, t_gt, depth_test: np.ndarray, K: np.ndarray, delta: float, taus,
        normalized_by_diameter: bool, diameter: float, render, cost_type: str = "step") -> list[float]:
    """Visible Surface Discrepancy (Hodan, Michel et al., ECCV 2018; bop_toolkit `pose_error.vsd`), one value per
    misalignment tolerance tau. `render(R, t)` -> HxW depth of the model at that pose, in the units of
    `depth_test` and t (mm); 0 where the model is not. The "step" cost counts |d_gt - d_est| >= tau on the
    intersection of the two visible surfaces; pixels in only one of them cost 1; error = cost / union."""
    return vsd_from_distances(depth_to_distance(render(R_est, t_est), K), depth_to_distance(render(R_gt, t_gt), K),
                              depth_to_distance(depth_test, K), delta, taus, normalized_by_diameter, diameter,
                              cost_type)


def vsd_from_distances(dist_est: np.ndarray, dist_gt: np.ndarray, dist_test: np.ndarray, delta: float, taus,
                       normalized_by_diameter: bool, diameter: float, cost_type: str = "step") -> list[float]:
    """`vsd` on distance images already made (`depth_to_distance` of the two renderings and the test depth), so
    that a scorer renders each pose once for all the pairs it takes part in."""
    vis_gt = visib_mask_gt(dist_test, dist_gt, delta)
    vis_est = visib_mask_est(dist_test, dist_est, vis_gt, delta)
    inter = vis_gt & vis_est
    union_count = int((vis_gt | vis_est).sum())
    comp_count = union_count - int(inter.sum())
    dists = np.abs(dist_gt[inter] - dist_est[inter])
    if normalized_by_diameter:
        dists = dists / diameter
    if union_count == 0:
        return [1.0] * len(taus)
    out = []
    for tau in taus:
        if cost_type == "step":
            costs = dists >= tau
        elif cost_type == "tlinear":
            costs = np.minimum(dists / tau, 1.0)
        else:
            raise ValueError(f"unknown VSD cost {cost_type!r}")
        out.append(float((np.sum(costs) + comp_count) / float(union_count)))
    return out


def overlapping_sphere_projections(radius: float, p1, p2) -> bool:
    """Whether the image projections of two spheres of `radius` centred at p1, p2 (camera frame) may overlap
    (bop_toolkit's approximation, which spares VSD where they cannot)."""
    p1, p2 = np.asarray(p1, dtype=np.float64).reshape(3), np.asarray(p2, dtype=np.float64).reshape(3)
    if p1[2] == 0 or p2[2] == 0:
        return False
    dist = np.linalg.norm(p1[:2] / p1[2] - p2[:2] / p2[2])
    return bool(dist < radius * (1.0 / p1[2] + 1.0 / p2[2]))


# BOP 2019 settings (bop_toolkit scripts/eval_bop19_pose.py): the same floats as its np.arange grids
VSD_DELTA_MM = 15.0
VSD_TAUS = np.arange(0.05, 0.51, 0.05)
VSD_THRESHOLDS = np.arange(0.05, 0.51, 0.05)
MAX_SYM_DISC_STEP = 0.01
BOP_MSSD_THRESHOLDS = np.arange(0.05, 0.51, 0.05)  # of the object diameter
BOP_MSPD_THRESHOLDS = np.arange(5, 51, 5)  # pixels; errors are scaled by 640 / image width


def recall_at(errors: np.ndarray, thresholds: np.ndarray, n_gt: int) -> np.ndarray:
    """Recall per threshold: (number of matched errors < threshold) / n_gt; unmatched GT count as misses."""
    errors = np.asarray(errors, dtype=np.float64)
    if n_gt == 0:
        return np.full(len(thresholds), np.nan)
    return np.array([(errors < th).sum() / n_gt for th in thresholds])
