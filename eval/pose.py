"""6D pose error functions and the two protocols: `apc16` (the original MATLAB evaluator) and `bop`.

Pure functions; poses in meters. References:
- APC 2016: apc-vision-toolbox `evaluation/getError.m` (Zeng et al., ICRA 2017).
- BOP: Hodan et al., "BOP Challenge 2020 on 6D Object Localization", ECCV workshops 2020; bop_toolkit
  `pose_error.py` (re, te, add, adi, mssd, mspd).
"""

from __future__ import annotations

import numpy as np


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
    """Discrete + discretised continuous symmetries (bop_toolkit `get_symmetry_transformations`), units of the
    model info (mm). The continuous step is chosen so that the farthest surface point moves at most
    `max_sym_disc_step` of the diameter."""
    trans_disc = [{"R": np.eye(3), "t": np.zeros((3, 1))}]
    for sym in model_info.get("symmetries_discrete", []):
        T = np.asarray(sym, dtype=np.float64).reshape(4, 4)
        trans_disc.append({"R": T[:3, :3], "t": T[:3, 3].reshape(3, 1)})
    trans_cont = []
    diam = float(model_info.get("diameter", 1.0))
    for sym in model_info.get("symmetries_continuous", [])[:1]:  # as bop_toolkit: one continuous axis
        axis = np.asarray(sym["axis"], dtype=np.float64)
        offset = np.asarray(sym["offset"], dtype=np.float64).reshape(3, 1)
        n_steps = int(np.ceil(np.pi / np.arccos(1.0 - (max_sym_disc_step * diam) ** 2 / (2 * (diam / 2) ** 2 + 1e-12))))
        for i in range(n_steps):
            R = _axis_angle(axis, i * 2.0 * np.pi / n_steps)
            trans_cont.append({"R": R, "t": -R @ offset + offset})
    if not trans_cont:
        return trans_disc
    out = []
    for c in trans_cont:
        for d in trans_disc:
            out.append({"R": c["R"] @ d["R"], "t": c["R"] @ d["t"] + c["t"]})
    return out


def _axis_angle(axis, angle):
    axis = axis / np.linalg.norm(axis)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * Kx @ Kx


BOP_MSSD_THRESHOLDS = np.arange(1, 11) * 0.05  # fraction of the object diameter: 0.05..0.50
BOP_MSPD_THRESHOLDS = np.arange(1, 11) * 5.0  # pixels, multiplied by image width / 640


def recall_at(errors: np.ndarray, thresholds: np.ndarray, n_gt: int) -> np.ndarray:
    """Recall per threshold: (number of matched errors < threshold) / n_gt; unmatched GT count as misses."""
    errors = np.asarray(errors, dtype=np.float64)
    if n_gt == 0:
        return np.full(len(thresholds), np.nan)
    return np.array([(errors < th).sum() / n_gt for th in thresholds])
